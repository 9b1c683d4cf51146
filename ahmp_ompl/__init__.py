"""ahmp_ompl: the Adaptive Heuristic Motion Planner (AHMP) as an OMPL planner plugin.

Implements the planner of Buchholz, Carlucho, Grimaldi, Koskinopoulou and Petillot,
"Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater Manipulation"
(IROS 2025, arXiv:2507.14099), for a BlueROV2 Heavy + Reach Alpha 5 UVMS and any URDF robot.

The public API is importable from the package root::

    from ahmp_ompl import RobotModel, Scene, PlanningContext
"""

from __future__ import annotations

from .collision import CollisionChecker, CollisionOptions
from .errors import (
    AHMPError,
    ConfigurationError,
    FingerprintMismatchError,
    InputError,
    LimitsError,
    OptionsError,
    PlanningError,
    RobotModelError,
    SceneError,
    StoreError,
    TrajectoryError,
    UnknownNameError,
    UnreachableGoalError,
)
from .ik import IKOptions, solve_position_ik
from .robot import RobotModel
from .scene import Obstacle, Pose, Scene
from .space import PlanningContext, PlanResult, SpaceOptions

__version__ = "0.1.0"

__all__ = [
    "AHMPError",
    "CollisionChecker",
    "CollisionOptions",
    "ConfigurationError",
    "FingerprintMismatchError",
    "IKOptions",
    "InputError",
    "LimitsError",
    "Obstacle",
    "OptionsError",
    "PlanResult",
    "PlanningContext",
    "PlanningError",
    "Pose",
    "RobotModel",
    "RobotModelError",
    "Scene",
    "SceneError",
    "SpaceOptions",
    "StoreError",
    "TrajectoryError",
    "UnknownNameError",
    "UnreachableGoalError",
    "__version__",
    "solve_position_ik",
]

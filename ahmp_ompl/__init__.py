"""ahmp_ompl: the Adaptive Heuristic Motion Planner (AHMP) as an OMPL planner plugin.

Implements the planner of Buchholz, Carlucho, Grimaldi, Koskinopoulou and Petillot,
"Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater Manipulation"
(IROS 2025, arXiv:2507.14099), for a BlueROV2 Heavy + Reach Alpha 5 UVMS and any URDF robot.

The public API is importable from the package root::

    from ahmp_ompl import AHMP, AHMPOptions, PlanningContext, RobotModel, Scene
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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
    StoreDamagedError,
    StoreError,
    TrajectoryError,
    UnknownNameError,
    UnreachableGoalError,
)

#: Public names and the submodule each comes from. They are imported on first use (PEP 562), so
#: ``import ahmp_ompl`` does not load OMPL, pinocchio, coal, scipy or numba (about 1 s together):
#: a program pays only for what it uses.
_LAZY: dict[str, str] = {
    "BayesianNetwork": "belief",
    "Observation": "belief",
    "PathFeatures": "belief",
    "CollisionChecker": "collision",
    "CollisionOptions": "collision",
    "HeuristicMotionSpace": "hms",
    "Primitive": "hms",
    "IKOptions": "ik",
    "solve_position_ik": "ik",
    "PlanResult": "ompl_planners",
    "plan_with_ompl": "ompl_planners",
    "AHMP": "planner",
    "AHMPOptions": "planner",
    "QueryResult": "planner",
    "make_ahmp": "planner",
    "Roadmap": "roadmap",
    "RoadmapOptions": "roadmap",
    "build_roadmap": "roadmap",
    "RobotModel": "robot",
    "Obstacle": "scene",
    "Pose": "scene",
    "Scene": "scene",
    "DisturbanceSimulator": "sim",
    "PlanningContext": "space",
    "Problem": "space",
    "SpaceOptions": "space",
    "load_problem": "space",
    "ExperienceStore": "store",
    "Fingerprint": "store",
    "Trajectory": "trajectory",
    "TrajectoryOptions": "trajectory",
    "time_parameterize": "trajectory",
    "verify_trajectory": "trajectory",
}

if TYPE_CHECKING:
    from .belief import BayesianNetwork, Observation, PathFeatures
    from .collision import CollisionChecker, CollisionOptions
    from .hms import HeuristicMotionSpace, Primitive
    from .ik import IKOptions, solve_position_ik
    from .ompl_planners import PlanResult, plan_with_ompl
    from .planner import AHMP, AHMPOptions, QueryResult, make_ahmp
    from .roadmap import Roadmap, RoadmapOptions, build_roadmap
    from .robot import RobotModel
    from .scene import Obstacle, Pose, Scene
    from .sim import DisturbanceSimulator
    from .space import PlanningContext, Problem, SpaceOptions, load_problem
    from .store import ExperienceStore, Fingerprint
    from .trajectory import Trajectory, TrajectoryOptions, time_parameterize, verify_trajectory


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ahmp_ompl' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"

__all__ = [
    "AHMP",
    "AHMPError",
    "AHMPOptions",
    "BayesianNetwork",
    "DisturbanceSimulator",
    "ExperienceStore",
    "Fingerprint",
    "HeuristicMotionSpace",
    "Observation",
    "PathFeatures",
    "Primitive",
    "QueryResult",
    "Roadmap",
    "RoadmapOptions",
    "Trajectory",
    "TrajectoryOptions",
    "build_roadmap",
    "make_ahmp",
    "time_parameterize",
    "verify_trajectory",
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
    "Problem",
    "load_problem",
    "plan_with_ompl",
    "Pose",
    "RobotModel",
    "RobotModelError",
    "Scene",
    "SceneError",
    "SpaceOptions",
    "StoreDamagedError",
    "StoreError",
    "TrajectoryError",
    "UnknownNameError",
    "UnreachableGoalError",
    "__version__",
    "solve_position_ik",
]

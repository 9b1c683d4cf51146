"""Build the viewer's :class:`~.nodes.SceneGraph` from a robot, a scene, an experience store and a
trajectory (the build and the display are split, so tests inspect the graph without viser or a
browser)."""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np

from ..belief import BayesianNetwork, Observation
from ..errors import InputError
from ..hms import HeuristicMotionSpace
from ..robot import RobotModel
from ..scene import Scene
from ..store import ExperienceStore
from .layers import (
    DEFAULT_EDGE_CAP,
    add_highways,
    add_roadmap,
    add_trajectory,
    read_trajectory,
    trajectory_rests,
    unique_edges,
)
from .nodes import SceneGraph, add_robot, add_scene

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StoreContent:
    """What the viewer draws from an experience store.

    Attributes:
        vertices: roadmap milestones (N, dof), or ``None`` without a roadmap.
        edges: undirected roadmap edges (E, 2).
        hms: the Heuristic Motion Space (empty without one).
        belief: the stored Bayesian network (at its priors without one).
    """

    vertices: np.ndarray | None
    edges: np.ndarray
    hms: HeuristicMotionSpace
    belief: BayesianNetwork


def read_store(path: str | os.PathLike[str], robot: RobotModel) -> StoreContent:
    """Read a store's roadmap, HMS and network for ``robot`` (its planning joints must be the
    store's).

    Raises:
        InputError: the file is missing, not a store, damaged, or made for other joints.
    """
    with ExperienceStore.open_existing(path) as store:
        store.check(roadmap_arrays=False)  # ahmp inspect's verdict (the load below checks the arrays)
        fp = store.fingerprint
        if tuple(fp.joint_names) != tuple(robot.joint_names):
            raise InputError(f"store {path} was made for joints {', '.join(fp.joint_names)}; the robot "
                             f"plans {', '.join(robot.joint_names)} (use the store's --robot/--joints)")
        rm = store.load_roadmap()
        hms_state = store.load_hms()
        belief_data = store.load_belief()
    vertices = None
    edges = np.zeros((0, 2), dtype=np.int64)
    if rm is not None:
        arrays, _ = rm
        if "vertices" in arrays:
            vertices = np.asarray(arrays["vertices"], dtype=float)
            edges = unique_edges(arrays)
    hms = HeuristicMotionSpace.from_state(hms_state) if hms_state else HeuristicMotionSpace(robot.dof)
    belief = BayesianNetwork.from_dict(belief_data) if belief_data else BayesianNetwork()
    return StoreContent(vertices, edges, hms, belief)


def build_scene_graph(
    robot: RobotModel,
    scene: Scene,
    q: np.ndarray,
    *,
    store: StoreContent | None = None,
    trajectory: str | os.PathLike[str] | None = None,
    observation: Observation | None = None,
    edge_cap: int = DEFAULT_EDGE_CAP,
    ee_link: str | None = None,
) -> SceneGraph:
    """The scene graph of the view.

    Args:
        robot: the robot (drawn from its collision primitives).
        scene: the obstacles and the robot's root pose.
        q: the configuration the robot is drawn at (the trajectory's first point when given).
        store: roadmap, highways and network (see :func:`read_store`).
        trajectory: a ``JointTrajectory`` JSON file to animate.
        observation: evidence the highways' uncertainty is computed under (default: calm water).
        edge_cap: roadmap edges drawn at most (with a trajectory: the ones nearest to it).
        ee_link: the link whose position draws edges, highways and the trajectory
            (default: the robot's end effector).
    """
    ee = ee_link or robot.default_ee_link()
    robot.frame_id(ee)  # unknown link: UnknownNameError listing the links
    base = scene.robot_pose.matrix()
    graph = SceneGraph()
    times = qs = None
    if trajectory is not None:
        times, qs = read_trajectory(trajectory, robot.joint_names)
        q = qs[0]
    add_robot(graph, robot, np.asarray(q, dtype=float), base)
    add_scene(graph, scene)
    near = None
    if times is not None and qs is not None:  # first: the roadmap's edges are chosen near the motion
        assert trajectory is not None
        near = add_trajectory(graph, robot, times, qs, base, ee, goals=trajectory_rests(trajectory))
    if store is not None:
        if store.vertices is not None:
            add_roadmap(graph, robot, store.vertices, store.edges, base, ee, cap=edge_cap, near=near)
        add_highways(graph, robot, store.hms, store.belief, observation or Observation(), base, ee)
    graph.info["ee_link"] = ee
    logger.info("viewer scene graph: %d nodes in layers %s", len(graph.nodes), ", ".join(graph.layers))
    return graph


__all__ = ["StoreContent", "build_scene_graph", "read_store"]

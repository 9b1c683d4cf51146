"""The viewer's planning layers: roadmap edges, highways and a trajectory, in end-effector space.

A roadmap lives in joint space; the viewer draws each edge as the segment between the
end-effector positions (forward kinematics) of its two milestones, at most a few hundred of them
so the robot and the motion stay readable: with a trajectory, the edges nearest to its
end-effector path (the part of the roadmap the motion used or could have used); without one, a
seeded uniform subset. Highways are the cached primitives of the Heuristic
Motion Space (Buchholz et al., IROS 2025, arXiv:2507.14099), drawn along their joint-space
segments (interpolated, so the end-effector curve is visible) twice: coloured by the highway
prior p(u) of their vertices (``/highways/prior``), and by the Bayesian network's uncertainty
U_i = 1 - P(success | evidence, features of M_i) of the whole primitive
(``/highways/uncertainty``). A trajectory is read from a ``JointTrajectory`` JSON and drawn in one
colour no colour map uses (magenta), thicker than the highways it often runs along, with a start
marker and a marker at each goal (the points where it rests).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..belief import BayesianNetwork, Observation, PathFeatures
from ..errors import InputError
from ..hms import HeuristicMotionSpace
from ..robot import RobotModel
from .nodes import LegendEntry, Lines, Points, SceneGraph, Solid

#: Roadmap edges drawn at most: a few hundred show where the roadmap reaches without hiding the
#: robot (2,000 made a grey hairball over it).
DEFAULT_EDGE_CAP = 300
#: Seed of the edge subsampling (the same store always shows the same edges).
EDGE_SAMPLE_SEED = 0
#: Trajectory points (at most) against which the edges' distance to the motion is measured.
EDGE_DISTANCE_POINTS = 400
#: Roadmap edge colour (a light grey-blue that recedes behind the robot) and thickness (m).
EDGE_COLOR = (140, 158, 182)
EDGE_THICKNESS_M = 0.001
#: Highway line thickness (m) and highway-node point size (m).
HIGHWAY_THICKNESS_M = 0.004
HIGHWAY_NODE_SIZE_M = 0.015
#: Largest joint-space step (rad or m) between interpolated points along a highway or edge.
INTERPOLATION_STEP = 0.05
#: Colour map of the highway prior (normalised to the largest prior: bright = preferred).
PRIOR_CMAP = "viridis"
#: Colour map of the uncertainty U in [0, 1] (green = confident, red = uncertain).
UNCERTAINTY_CMAP = "RdYlGn_r"
#: End-effector path of the trajectory: a magenta in neither colour map, and thickness (m), over
#: twice the highways' so it stays visible where it runs along one.
TRAJECTORY_COLOR = (230, 0, 200)
TRAJECTORY_THICKNESS_M = 0.01
#: Start and goal markers: spheres of this radius (m) at the end effector.
MARKER_RADIUS_M = 0.035
START_COLOR = (20, 170, 60)
GOAL_COLOR = (235, 120, 0)
#: A trajectory point whose every velocity is at most this (rad/s or m/s) is at rest (a goal).
REST_SPEED = 1e-9


def _cmap(name: str, values: np.ndarray) -> np.ndarray:
    """RGB uint8 (N, 3) of ``values`` in [0, 1] through matplotlib's colour map ``name``."""
    import matplotlib

    rgba = matplotlib.colormaps[name](np.clip(values, 0.0, 1.0))
    return (np.asarray(rgba)[..., :3] * 255).round().astype(np.uint8)


def _rgb(c: np.ndarray) -> tuple[int, int, int]:
    return int(c[0]), int(c[1]), int(c[2])


def ee_positions(robot: RobotModel, qs: np.ndarray, base: np.ndarray, ee_link: str) -> np.ndarray:
    """World positions (N, 3) of ``ee_link`` at the configurations ``qs`` (N, dof)."""
    out = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        out[i] = robot.link_position(q, ee_link)
    return out @ base[:3, :3].T + base[:3, 3]


def _interpolate(waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint-space points along the straight segments (step <= :data:`INTERPOLATION_STEP`) and,
    for each point, the index of the segment it starts."""
    pts: list[np.ndarray] = []
    seg: list[int] = []
    for i in range(len(waypoints) - 1):
        a, b = waypoints[i], waypoints[i + 1]
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / INTERPOLATION_STEP))
        for k in range(n):
            pts.append(a + (b - a) * (k / n))
            seg.append(i)
    pts.append(waypoints[-1])
    seg.append(len(waypoints) - 2)
    return np.array(pts), np.array(seg)


def _polyline(points: np.ndarray) -> np.ndarray:
    """(N - 1, 2, 3) segments joining consecutive points."""
    return np.stack([points[:-1], points[1:]], axis=1)


# ---------------------------------------------------------------------------- roadmap
def unique_edges(arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    """The roadmap's undirected edges (E, 2) with i < j, from its CSR arrays or ``edges``."""
    if "indptr" in arrays and "indices" in arrays:
        ptr, idx = arrays["indptr"], arrays["indices"]
        rows = np.repeat(np.arange(len(ptr) - 1), np.diff(ptr))
        pairs = np.stack([rows, idx], axis=1)
    elif "edges" in arrays:
        pairs = np.asarray(arrays["edges"]).reshape(-1, 2)
    else:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(pairs, axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0).astype(np.int64)


def _point_cloud_distance(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Distance of each point (N, 3) to the nearest of ``targets`` (M, 3), in chunks."""
    out = np.empty(len(points))
    chunk = max(1, 2_000_000 // max(1, len(targets)))
    for i in range(0, len(points), chunk):
        diff = points[i : i + chunk, None, :] - targets[None, :, :]
        out[i : i + chunk] = np.sqrt(np.min(np.einsum("ijk,ijk->ij", diff, diff), axis=1))
    return out


def add_roadmap(
    graph: SceneGraph, robot: RobotModel, vertices: np.ndarray, edges: np.ndarray, base: np.ndarray,
    ee_link: str, cap: int = DEFAULT_EDGE_CAP, near: np.ndarray | None = None,
) -> None:
    """Add ``/roadmap/edges``: at most ``cap`` edges between the end-effector positions of their
    milestones, and ``/roadmap/milestones`` at those positions (hidden).

    With ``near`` (end-effector points (M, 3) of the motion shown) the edges kept are the ``cap``
    whose midpoints are nearest to those points; without it, a seeded uniform subset."""
    if cap < 0:
        raise InputError(f"the roadmap edge cap must be >= 0, got {cap}")
    total = len(edges)
    selection = "all"
    pos = np.zeros((len(vertices), 3))
    if total > cap and near is not None and len(near):
        used = np.unique(edges.reshape(-1))
        pos[used] = ee_positions(robot, vertices[used], base, ee_link)
        step = max(1, math.ceil(len(near) / EDGE_DISTANCE_POINTS))
        mid = 0.5 * (pos[edges[:, 0]] + pos[edges[:, 1]])
        dist = _point_cloud_distance(mid, np.asarray(near, dtype=float)[::step])
        edges = edges[np.sort(np.argsort(dist, kind="stable")[:cap])]
        selection = "nearest to the trajectory"
    elif total > cap:
        pick = np.sort(np.random.default_rng(EDGE_SAMPLE_SEED).choice(total, cap, replace=False))
        edges = edges[pick]
        selection = "seeded uniform sample"
    used = np.unique(edges.reshape(-1)) if len(edges) else np.zeros(0, dtype=np.int64)
    if len(used) and selection != "nearest to the trajectory":
        pos[used] = ee_positions(robot, vertices[used], base, ee_link)
    segs = pos[edges] if len(edges) else np.zeros((0, 2, 3))
    colors = np.tile(np.array(EDGE_COLOR, dtype=np.uint8), (len(segs), 2, 1))
    graph.add(Lines("/roadmap/edges", segs, colors, thickness=EDGE_THICKNESS_M))
    graph.add(Points("/roadmap/milestones", pos[used], np.tile(np.array(EDGE_COLOR, dtype=np.uint8), (len(used), 1)),
                     size=0.006, visible=False))
    graph.info.update(roadmap_milestones=len(vertices), roadmap_edges=total, roadmap_edges_drawn=len(segs),
                      roadmap_edges_selection=selection)
    if len(segs):
        graph.legend.append(LegendEntry(f"roadmap: {len(segs):,} of {total:,} edges ({selection})", EDGE_COLOR,
                                        "roadmap"))


# ---------------------------------------------------------------------------- highways
def primitive_uncertainty(belief: BayesianNetwork, observation: Observation, prim: Any) -> float:
    """U_i of a primitive under ``observation`` (clearance not yet measured counts as unknown:
    the network's widest clearance bin, as the planner measures it on first use)."""
    clearance = prim.min_clearance if not math.isnan(prim.min_clearance) else math.inf
    duration = prim.duration if math.isfinite(prim.duration) and prim.duration >= 0 else None
    return float(belief.uncertainty(observation, PathFeatures(prim.length, clearance, duration)))


def add_highways(
    graph: SceneGraph, robot: RobotModel, hms: HeuristicMotionSpace, belief: BayesianNetwork,
    observation: Observation, base: np.ndarray, ee_link: str,
) -> None:
    """Add ``/highways/prior`` and ``/highways/uncertainty`` (one line set each, the second
    hidden at first) and ``/highways/nodes`` (end-effector positions of the highway nodes,
    coloured by prior)."""
    nodes = hms.highway_nodes
    priors = {int(u): hms.prior(int(u)) for u in nodes}
    top = max(priors.values(), default=0.0) or 1.0
    segs: list[np.ndarray] = []
    prior_vals: list[np.ndarray] = []
    unc_vals: list[np.ndarray] = []
    node_pos: dict[int, np.ndarray] = {}
    uncertainties: dict[int, float] = {}
    for prim in hms:
        pts, seg_of = _interpolate(np.asarray(prim.waypoints, dtype=float))
        ee = ee_positions(robot, pts, base, ee_link)
        vids = np.asarray(prim.vertex_ids)
        wp_prior = np.array([priors.get(int(v), 0.0) / top for v in vids])
        seg_prior = 0.5 * (wp_prior[:-1] + wp_prior[1:])
        u = primitive_uncertainty(belief, observation, prim)
        uncertainties[prim.pid] = u
        segs.append(_polyline(ee))
        prior_vals.append(seg_prior[seg_of[:-1]])
        unc_vals.append(np.full(len(ee) - 1, u))
        for v, q in zip(vids, prim.waypoints, strict=True):
            if int(v) >= 0 and int(v) not in node_pos:
                node_pos[int(v)] = ee_positions(robot, np.asarray(q, dtype=float)[None], base, ee_link)[0]
    if segs:
        allseg = np.concatenate(segs)
        pcol = _cmap(PRIOR_CMAP, np.concatenate(prior_vals))
        ucol = _cmap(UNCERTAINTY_CMAP, np.concatenate(unc_vals))
    else:
        allseg = np.zeros((0, 2, 3))
        pcol = ucol = np.zeros((0, 3), dtype=np.uint8)
    graph.add(Lines("/highways/prior", allseg, np.repeat(pcol[:, None], 2, axis=1), thickness=HIGHWAY_THICKNESS_M))
    graph.add(Lines("/highways/uncertainty", allseg, np.repeat(ucol[:, None], 2, axis=1),
                    thickness=HIGHWAY_THICKNESS_M, visible=False))
    ids = sorted(node_pos)
    npos = np.array([node_pos[v] for v in ids]).reshape(-1, 3)
    graph.add(Points("/highways/nodes", npos, _cmap(PRIOR_CMAP, np.array([priors[v] / top for v in ids])),
                     size=HIGHWAY_NODE_SIZE_M))
    graph.info.update(primitives=len(hms), highway_nodes=len(nodes),
                      uncertainty={str(k): round(v, 4) for k, v in uncertainties.items()})
    if len(allseg):
        low, high = (_rgb(_cmap(PRIOR_CMAP, np.array([x]))[0]) for x in (0.0, 1.0))
        graph.legend.append(LegendEntry(f"highways: {len(hms)} cached motions, colour = prior (purple low, "
                                        "yellow preferred)", high, "highways", low))


# ---------------------------------------------------------------------------- trajectory
def _seconds(value: Any, where: str) -> float:
    """``time_from_start`` as seconds: a number or a ``builtin_interfaces/Duration`` mapping."""
    if isinstance(value, Mapping):
        try:
            return float(value["sec"]) + float(value.get("nanosec", value.get("nsec", 0))) * 1e-9
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{where}: time_from_start must have 'sec' and 'nanosec', got {value!r}") from None
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise InputError(f"{where}: time_from_start must be seconds or {{sec, nanosec}}, got {value!r}")


def read_trajectory(path: str | os.PathLike[str], joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) and planning configurations (T, dof) of a ``JointTrajectory`` JSON file
    (``joint_names`` and ``points`` with ``positions`` and ``time_from_start``, at the top or
    under ``trajectory``), reordered to ``joint_names``.

    Raises:
        InputError: not JSON, no points, a robot joint missing from the file, a point of the
            wrong length, or times that are not finite and non-decreasing.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"trajectory {p}: not a readable JSON file ({exc})") from None
    if isinstance(doc, Mapping) and "points" not in doc and isinstance(doc.get("trajectory"), Mapping):
        doc = doc["trajectory"]
    if not isinstance(doc, Mapping) or not isinstance(doc.get("points"), list) or not doc["points"]:
        raise InputError(f"trajectory {p}: expected a JointTrajectory with a non-empty 'points' list")
    names = [str(n) for n in doc.get("joint_names", [])]
    missing = [n for n in joint_names if n not in names]
    if missing:
        raise InputError(f"trajectory {p}: joints {', '.join(missing)} of the robot are not in its "
                         f"joint_names ({', '.join(names) or 'none'})")
    order = [names.index(n) for n in joint_names]
    times = np.empty(len(doc["points"]))
    qs = np.empty((len(doc["points"]), len(joint_names)))
    for i, pt in enumerate(doc["points"]):
        where = f"trajectory {p}: point {i}"
        pos = pt.get("positions") if isinstance(pt, Mapping) else None
        if not isinstance(pos, list) or len(pos) != len(names):
            raise InputError(f"{where}: 'positions' must list {len(names)} values")
        times[i] = _seconds(pt.get("time_from_start", 0.0), where)
        qs[i] = [float(pos[k]) for k in order]
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(qs))):
        raise InputError(f"trajectory {p}: non-finite times or positions")
    if np.any(np.diff(times) < 0):
        raise InputError(f"trajectory {p}: time_from_start decreases")
    return times, qs


def trajectory_rests(path: str | os.PathLike[str]) -> np.ndarray:
    """Indices of the points of a ``JointTrajectory`` JSON at which it rests (every velocity
    ``<= REST_SPEED``), the last point always included: the goals of a planned motion. A file
    without velocities gives just the last point."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if isinstance(doc, Mapping) and "points" not in doc and isinstance(doc.get("trajectory"), Mapping):
        doc = doc["trajectory"]
    points = doc["points"]
    rests = {len(points) - 1}
    for i, pt in enumerate(points[1:], start=1):
        vel = pt.get("velocities") if isinstance(pt, Mapping) else None
        if isinstance(vel, list) and vel and all(abs(float(v)) <= REST_SPEED for v in vel):
            rests.add(i)
    return np.array(sorted(rests), dtype=np.int64)


def add_trajectory(
    graph: SceneGraph, robot: RobotModel, times: np.ndarray, qs: np.ndarray, base: np.ndarray, ee_link: str,
    goals: np.ndarray | None = None,
) -> np.ndarray:
    """Add ``/trajectory/ee_path``, ``/markers/start`` and ``/markers/goal_<k>`` (at the points
    ``goals``, default the last one) and keep the samples for the animation; returns the
    end-effector path (T, 3)."""
    ee = ee_positions(robot, qs, base, ee_link)
    segs = _polyline(ee) if len(ee) > 1 else np.zeros((0, 2, 3))
    graph.add(Lines("/trajectory/ee_path", segs, np.tile(np.array(TRAJECTORY_COLOR, dtype=np.uint8), (len(segs), 2, 1)),
                    thickness=TRAJECTORY_THICKNESS_M))
    graph.times, graph.configurations = times, qs
    graph.info.update(trajectory_points=len(times), trajectory_duration_s=float(times[-1] - times[0]))
    goal_idx = np.array([len(qs) - 1]) if goals is None else np.asarray(goals, dtype=np.int64)
    graph.add(_marker("/markers/start", ee[0], START_COLOR))
    for k, i in enumerate(goal_idx, start=1):
        graph.add(_marker(f"/markers/goal_{k}", ee[int(i)], GOAL_COLOR))
    graph.info["goals"] = len(goal_idx)
    n = len(goal_idx)
    graph.legend.append(LegendEntry(f"trajectory: end-effector path, {graph.info['trajectory_duration_s']:.1f} s",
                                    TRAJECTORY_COLOR, "trajectory"))
    graph.legend.append(LegendEntry("start", START_COLOR, "markers"))
    graph.legend.append(LegendEntry(f"goal{'s' if n > 1 else ''} ({n})", GOAL_COLOR, "markers"))
    return ee


def _marker(name: str, at: np.ndarray, color: tuple[int, int, int]) -> Solid:
    pose = np.eye(4)
    pose[:3, 3] = at
    return Solid(name, "sphere", (MARKER_RADIUS_M,), pose, color)


__all__ = [
    "DEFAULT_EDGE_CAP",
    "add_highways",
    "add_roadmap",
    "add_trajectory",
    "ee_positions",
    "primitive_uncertainty",
    "read_trajectory",
    "trajectory_rests",
    "unique_edges",
]

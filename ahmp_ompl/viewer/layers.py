"""The viewer's planning layers: roadmap edges, highways and a trajectory, in end-effector space.

A roadmap lives in joint space; the viewer draws each edge as the segment between the
end-effector positions (forward kinematics) of its two milestones, subsampled to a cap so a
30,000-milestone roadmap stays responsive. Highways are the cached primitives of the Heuristic
Motion Space (Buchholz et al., IROS 2025, arXiv:2507.14099), drawn along their joint-space
segments (interpolated, so the end-effector curve is visible) twice: coloured by the highway
prior p(u) of their vertices (``/highways/prior``), and by the Bayesian network's uncertainty
U_i = 1 - P(success | evidence, features of M_i) of the whole primitive
(``/highways/uncertainty``). A trajectory is read from a ``JointTrajectory`` JSON.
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
from .nodes import Lines, Points, SceneGraph

#: Roadmap edges drawn at most (a uniform random subset, seeded, beyond this).
DEFAULT_EDGE_CAP = 2000
#: Seed of the edge subsampling (the same store always shows the same edges).
EDGE_SAMPLE_SEED = 0
#: Roadmap edge colour and line thickness (m).
EDGE_COLOR = (110, 140, 170)
EDGE_THICKNESS_M = 0.001
#: Highway line thickness (m) and highway-node point size (m).
HIGHWAY_THICKNESS_M = 0.006
HIGHWAY_NODE_SIZE_M = 0.02
#: Largest joint-space step (rad or m) between interpolated points along a highway or edge.
INTERPOLATION_STEP = 0.05
#: Colour map of the highway prior (normalised to the largest prior: bright = preferred).
PRIOR_CMAP = "viridis"
#: Colour map of the uncertainty U in [0, 1] (green = confident, red = uncertain).
UNCERTAINTY_CMAP = "RdYlGn_r"
#: End-effector path of the trajectory: colour and thickness (m).
TRAJECTORY_COLOR = (220, 40, 40)
TRAJECTORY_THICKNESS_M = 0.005


def _cmap(name: str, values: np.ndarray) -> np.ndarray:
    """RGB uint8 (N, 3) of ``values`` in [0, 1] through matplotlib's colour map ``name``."""
    import matplotlib

    rgba = matplotlib.colormaps[name](np.clip(values, 0.0, 1.0))
    return (np.asarray(rgba)[..., :3] * 255).round().astype(np.uint8)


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


def add_roadmap(
    graph: SceneGraph, robot: RobotModel, vertices: np.ndarray, edges: np.ndarray, base: np.ndarray,
    ee_link: str, cap: int = DEFAULT_EDGE_CAP,
) -> None:
    """Add ``/roadmap/edges``: at most ``cap`` edges (a seeded uniform subset) between the
    end-effector positions of their milestones, and ``/roadmap/milestones`` at those positions."""
    if cap < 0:
        raise InputError(f"the roadmap edge cap must be >= 0, got {cap}")
    total = len(edges)
    if total > cap:
        pick = np.sort(np.random.default_rng(EDGE_SAMPLE_SEED).choice(total, cap, replace=False))
        edges = edges[pick]
    used = np.unique(edges.reshape(-1)) if len(edges) else np.zeros(0, dtype=np.int64)
    pos = np.zeros((len(vertices), 3))
    if len(used):
        pos[used] = ee_positions(robot, vertices[used], base, ee_link)
    segs = pos[edges] if len(edges) else np.zeros((0, 2, 3))
    colors = np.tile(np.array(EDGE_COLOR, dtype=np.uint8), (len(segs), 2, 1))
    graph.add(Lines("/roadmap/edges", segs, colors, thickness=EDGE_THICKNESS_M))
    graph.add(Points("/roadmap/milestones", pos[used], np.tile(np.array(EDGE_COLOR, dtype=np.uint8), (len(used), 1)),
                     size=0.006, visible=False))
    graph.info.update(roadmap_milestones=len(vertices), roadmap_edges=total, roadmap_edges_drawn=len(segs))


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


def add_trajectory(
    graph: SceneGraph, robot: RobotModel, times: np.ndarray, qs: np.ndarray, base: np.ndarray, ee_link: str,
) -> None:
    """Add ``/trajectory/ee_path`` and keep the samples for the animation."""
    ee = ee_positions(robot, qs, base, ee_link)
    segs = _polyline(ee) if len(ee) > 1 else np.zeros((0, 2, 3))
    graph.add(Lines("/trajectory/ee_path", segs, np.tile(np.array(TRAJECTORY_COLOR, dtype=np.uint8), (len(segs), 2, 1)),
                    thickness=TRAJECTORY_THICKNESS_M))
    graph.times, graph.configurations = times, qs
    graph.info.update(trajectory_points=len(times), trajectory_duration_s=float(times[-1] - times[0]))


__all__ = [
    "DEFAULT_EDGE_CAP",
    "add_highways",
    "add_roadmap",
    "add_trajectory",
    "ee_positions",
    "primitive_uncertainty",
    "read_trajectory",
    "unique_edges",
]

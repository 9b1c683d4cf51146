"""Geometry of joint-space polylines shared by the trajectory tests (import it)."""

from __future__ import annotations

import numpy as np


def polyline_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Euclidean distance of each point (M, dof) to the polyline through ``path`` (N, dof)."""
    best = np.full(len(points), np.inf)
    if len(path) == 1:
        return np.linalg.norm(points - path[0], axis=1)
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = b - a
        dd = float(d @ d)
        s = np.zeros(len(points)) if dd == 0.0 else np.clip(((points - a) @ d) / dd, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + s[:, None] * d), axis=1))
    return best


#: A sampled velocity below this fraction of every joint's limit counts as at rest.
REST_FRACTION = 1e-6


def interior_rests(velocities: np.ndarray, limits: np.ndarray) -> int:
    """How often a trajectory sampled as ``velocities`` (T, dof) comes to rest strictly between its
    first and last sample (each run of consecutive resting samples counts once)."""
    rest = np.all(np.abs(velocities) <= REST_FRACTION * np.asarray(limits), axis=1)
    # samples at rest that are not part of the rest at the start or at the end
    moving = np.flatnonzero(~rest)
    if moving.size == 0:
        return 0
    inner = rest[moving[0] : moving[-1] + 1]
    return int(np.sum(inner[1:] & ~inner[:-1]))

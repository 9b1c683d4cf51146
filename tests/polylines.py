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

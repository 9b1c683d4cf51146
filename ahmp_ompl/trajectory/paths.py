"""Path simplification before time parameterization: collinear waypoints dropped, random shortcuts."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ahmp_ompl.errors import ConfigurationError, OptionsError

from .options import FloatArray


# --- Path simplification -------------------------------------------------------------------------
def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    d = b - a
    dd = float(d @ d)
    s = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
    return float(np.linalg.norm(p - (a + s * d)))


def simplify_path(path: ArrayLike, tol: float) -> FloatArray:
    """Drop duplicate and collinear interior waypoints; the endpoints are always kept.

    An interior waypoint is dropped when it, and every waypoint already dropped since the last kept
    one, lies within ``tol`` (Euclidean, rad) of the *segment* from the last kept waypoint to the
    next waypoint. Using the segment rather than the line keeps reversals (a → b → back), and
    re-checking the dropped points bounds the geometric error by ``tol`` without accumulation.

    Args:
        path: (N, dof) waypoints.
        tol: ≥ 0, absolute tolerance in rad.

    Returns:
        (M, dof) array with M ≤ N, a copy.
    """
    arr = np.array(path, dtype=float)
    if arr.ndim != 2:
        raise ConfigurationError(f"path has shape {arr.shape}; expected (N, dof)")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise OptionsError(f"tol is {tol}; must be finite and >= 0")
    n = arr.shape[0]
    if n <= 2:
        return arr.copy()
    kept = [0]
    pending: list[int] = []
    for k in range(1, n - 1):
        a, b = arr[kept[-1]], arr[k + 1]
        if all(_point_segment_distance(arr[i], a, b) <= tol for i in [*pending, k]):
            pending.append(k)
        else:
            kept.append(k)
            pending = []
    kept.append(n - 1)
    return arr[kept].copy()


def shortcut_path(
    path: ArrayLike,
    motion_valid: Callable[[np.ndarray, np.ndarray], bool],
    rng: np.random.Generator | int | None = None,
    iterations: int = 100,
) -> FloatArray:
    """Random shortcutting: replace the waypoints between two random ones by a straight motion.

    Each iteration draws waypoint indices i < j - 1 and, if ``motion_valid(path[i], path[j])``,
    removes the waypoints strictly between them. The endpoints are kept. Deterministic for a given
    seed.

    Args:
        path: (N, dof) waypoints.
        motion_valid: whether the straight joint-space motion between two states is valid.
        rng: generator, seed or None.
        iterations: number of attempts, ≥ 0.
    """
    if iterations < 0:
        raise OptionsError(f"iterations is {iterations}; must be >= 0")
    gen = np.random.default_rng(rng)
    pts = list(np.array(path, dtype=float))
    for _ in range(iterations):
        if len(pts) <= 2:
            break
        i, j = sorted(int(x) for x in gen.choice(len(pts), size=2, replace=False))
        if j - i < 2:
            continue
        if motion_valid(pts[i], pts[j]):
            pts = pts[: i + 1] + pts[j:]
    return np.array(pts, dtype=float)

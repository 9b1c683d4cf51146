"""Compiled (numba) test of many swept boxes against a map change region: the inner loop of
:meth:`ahmp_ompl.ahmp.sweep.RoadmapSweep.stale`. Imported only when a map update is carried
(numba's import is deferred, as in :mod:`ahmp_ompl.roadmap.search`)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def any_box_hits(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, step: float, shape: np.ndarray,
                 grid: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out[e]`` = True when any box ``[lo[e, g], hi[e, g]]`` (float32, (E, G, 3)) meets the
    region whose marked grid cells have the summed-area table ``grid`` (the same arithmetic as
    :meth:`~ahmp_ompl.octomap.ChangeRegion.hits`, in float64)."""
    n, g = lo.shape[0], lo.shape[1]
    sx, sy, sz = shape[0] - 1, shape[1] - 1, shape[2] - 1
    ox, oy, oz = origin[0], origin[1], origin[2]
    for e in range(n):
        hit = False
        for k in range(g):
            x0 = int(np.floor((np.float64(lo[e, k, 0]) - ox) / step))
            x1 = int(np.floor((np.float64(hi[e, k, 0]) - ox) / step))
            if x1 < 0 or x0 > sx:
                continue
            y0 = int(np.floor((np.float64(lo[e, k, 1]) - oy) / step))
            y1 = int(np.floor((np.float64(hi[e, k, 1]) - oy) / step))
            if y1 < 0 or y0 > sy:
                continue
            z0 = int(np.floor((np.float64(lo[e, k, 2]) - oz) / step))
            z1 = int(np.floor((np.float64(hi[e, k, 2]) - oz) / step))
            if z1 < 0 or z0 > sz:
                continue
            x0, y0, z0 = max(x0, 0), max(y0, 0), max(z0, 0)
            x1, y1, z1 = min(x1, sx) + 1, min(y1, sy) + 1, min(z1, sz) + 1
            total = (grid[x1, y1, z1] - grid[x0, y1, z1] - grid[x1, y0, z1] - grid[x1, y1, z0]
                     + grid[x0, y0, z1] + grid[x0, y1, z0] + grid[x1, y0, z0] - grid[x0, y0, z0])
            if total > 0:
                hit = True
                break
        out[e] = hit

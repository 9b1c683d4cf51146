"""Compiled (numba) test of many swept boxes against a map change region: the inner loop of
:meth:`ahmp_ompl.ahmp.sweep.RoadmapSweep.stale`. Imported only when a map update is carried
(numba's import is deferred, as in :mod:`ahmp_ompl.search`)."""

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
    for e in range(n):
        hit = False
        for k in range(g):
            a = np.empty(3, dtype=np.int64)
            b = np.empty(3, dtype=np.int64)
            outside = False
            for d in range(3):
                ia = int(np.floor((np.float64(lo[e, k, d]) - origin[d]) / step))
                ib = int(np.floor((np.float64(hi[e, k, d]) - origin[d]) / step))
                if ib < 0 or ia > shape[d] - 1:
                    outside = True
                    break
                a[d] = min(max(ia, 0), shape[d] - 1)
                b[d] = min(max(ib, 0), shape[d] - 1) + 1
            if outside:
                continue
            x0, y0, z0, x1, y1, z1 = a[0], a[1], a[2], b[0], b[1], b[2]
            total = (grid[x1, y1, z1] - grid[x0, y1, z1] - grid[x1, y0, z1] - grid[x1, y1, z0]
                     + grid[x0, y0, z1] + grid[x0, y1, z0] + grid[x1, y0, z0] - grid[x0, y0, z0])
            if total > 0:
                hit = True
                break
        out[e] = hit

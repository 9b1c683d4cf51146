"""numba kernels of :mod:`ahmp_ompl.roadmap.search` (imported only when a roadmap is first searched).

Module-level functions so that numba's on-disk cache (``cache=True``) can store them. The open
list is a binary heap over two arrays (f values, vertex ids) ordered by ``(f, id)``.
"""

from __future__ import annotations

import math
from typing import Any

import numba

_jit = numba.njit(cache=True, nogil=True)

#: Kernel return codes (mirrored in :mod:`ahmp_ompl.roadmap.search`).
EXHAUSTED, FOUND, CHUNK_DONE, HEAP_FULL = 0, 1, 2, 3


@_jit
def heuristic(v: int, verts: Any, targets: Any, offsets: Any, scale: float, real: Any, lo: Any, hi: Any,
              lw: Any) -> float:
    """``min_k [scale d(verts[v], targets[k]) + offsets[k]]`` with the leaf metric."""
    best = math.inf
    two_pi = 2.0 * math.pi
    for k in range(targets.shape[0]):
        total = 0.0
        for leaf in range(real.shape[0]):
            if real[leaf]:
                s = 0.0
                for j in range(lo[leaf], hi[leaf]):
                    dj = verts[v, j] - targets[k, j]
                    s += dj * dj
                total += lw[leaf] * math.sqrt(s)
            else:
                j = lo[leaf]
                ad = abs(verts[v, j] - targets[k, j]) % two_pi
                total += lw[leaf] * min(ad, two_pi - ad)
        val = scale * total + offsets[k]
        if val < best:
            best = val
    return best


@_jit
def _less(fa: float, va: int, fb: float, vb: int) -> bool:
    return fa < fb or (fa == fb and va < vb)


@_jit
def _push(hf: Any, hv: Any, size: int, f: float, v: int) -> int:
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if _less(f, v, hf[p], hv[p]):
            hf[i] = hf[p]
            hv[i] = hv[p]
            i = p
        else:
            break
    hf[i] = f
    hv[i] = v
    return size + 1


@_jit
def _pop(hf: Any, hv: Any, size: int) -> int:
    """Remove the root (the caller read it); return the new size."""
    size -= 1
    f = hf[size]
    v = hv[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and _less(hf[c + 1], hv[c + 1], hf[c], hv[c]):
            c += 1
        if _less(hf[c], hv[c], f, v):
            hf[i] = hf[c]
            hv[i] = hv[c]
            i = c
        else:
            break
    if size > 0:
        hf[i] = f
        hv[i] = v
    return size


@_jit
def kernel(indptr: Any, indices: Any, weights: Any, verts: Any, targets: Any, offsets: Any, scale: float,
           real: Any, lo: Any, hi: Any, lw: Any, goal_cost: Any, g: Any, parent: Any, closed: Any, h: Any,
           hf: Any, hv: Any, state: Any, chunk: int, max_degree: int) -> int:
    """Run A* until the virtual goal (id n) is popped, the open list empties, ``chunk`` more
    vertices are expanded, or the open list might overflow; ``state`` = [heap size, expansions]
    is read and written so the search resumes where it stopped."""
    n = verts.shape[0]
    size = state[0]
    expansions = state[1]
    stop_at = expansions + chunk
    use_h = targets.shape[0] > 0
    cap = hf.shape[0]
    while size > 0:
        if size + max_degree + 1 > cap:
            state[0] = size
            state[1] = expansions
            return HEAP_FULL
        v = hv[0]
        size = _pop(hf, hv, size)
        if closed[v]:
            continue
        if v == n:
            state[0] = size
            state[1] = expansions
            return FOUND
        closed[v] = 1
        expansions += 1
        gv = g[v]
        cg = goal_cost[v]
        if cg < math.inf and gv + cg < g[n]:
            g[n] = gv + cg
            parent[n] = v
            size = _push(hf, hv, size, gv + cg, n)
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            if closed[u]:
                continue
            ng = gv + weights[k]
            if ng < g[u]:
                g[u] = ng
                parent[u] = v
                if use_h:
                    hu = h[u]
                    if hu != hu:  # NaN: not evaluated yet
                        hu = heuristic(u, verts, targets, offsets, scale, real, lo, hi, lw)
                        h[u] = hu
                    size = _push(hf, hv, size, ng + hu, u)
                else:
                    size = _push(hf, hv, size, ng, u)
        if expansions >= stop_at:
            state[0] = size
            state[1] = expansions
            return CHUNK_DONE
    state[0] = size
    state[1] = expansions
    return EXHAUSTED

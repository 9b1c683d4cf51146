"""numba kernel of :class:`~ahmp_ompl.collision.fcl_backend.FclBroadphase`: robot geometry placements, their
root-frame boxes and the box test of every checked pair, in one call per configuration.

Every geometry (robot and obstacle) has an oriented bounding box: its local AABB (centre and
half extents in its own frame) carried by its placement. A pair is a candidate for the narrow
phase only when (1) the root-frame AABBs of the two boxes, grown by the pair's margin, overlap
and (2) no separating axis of the two oriented boxes (their 3 + 3 face normals and 9 edge cross
products) separates them by the margin or more: the projection on a unit axis is 1-Lipschitz,
so a gap >= margin along any axis bounds the exact distance from below by the margin.

A module-level function so that numba's on-disk cache (``cache=True``) can store it. Arrays are
contiguous float64 / int64, laid out by :class:`~ahmp_ompl.collision.fcl_backend.FclBroadphase`.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _separated(a: int, b: int, rot: Any, half: Any, c: Any, grow: float) -> bool:
    """True when a separating axis of oriented boxes ``a`` and ``b`` (axes ``rot[x][:, k]``,
    half extents ``half[x]``, centres ``c[x]``) leaves a gap > ``grow`` between them."""
    t0, t1, t2 = c[b, 0] - c[a, 0], c[b, 1] - c[a, 1], c[b, 2] - c[a, 2]
    # dot products of the axes: m[i, j] = A_i . B_j
    m = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            m[i, j] = rot[a, 0, i] * rot[b, 0, j] + rot[a, 1, i] * rot[b, 1, j] + rot[a, 2, i] * rot[b, 2, j]
    ta = np.empty(3)  # T in A's frame
    for i in range(3):
        ta[i] = t0 * rot[a, 0, i] + t1 * rot[a, 1, i] + t2 * rot[a, 2, i]
    ha, hb = half[a], half[b]
    for i in range(3):  # A's face normals
        rb = hb[0] * abs(m[i, 0]) + hb[1] * abs(m[i, 1]) + hb[2] * abs(m[i, 2])
        if abs(ta[i]) - ha[i] - rb > grow:
            return True
    for j in range(3):  # B's face normals
        ra = ha[0] * abs(m[0, j]) + ha[1] * abs(m[1, j]) + ha[2] * abs(m[2, j])
        tb = ta[0] * m[0, j] + ta[1] * m[1, j] + ta[2] * m[2, j]
        if abs(tb) - ra - hb[j] > grow:
            return True
    for i in range(3):  # edge cross products A_i x B_j, in A's frame
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            norm = math.sqrt(max(0.0, 1.0 - m[i, j] * m[i, j]))
            if norm < 1e-6:  # (nearly) parallel edges: the face normals decide
                continue
            ra = ha[i1] * abs(m[i2, j]) + ha[i2] * abs(m[i1, j])
            rb = hb[j1] * abs(m[i, j2]) + hb[j2] * abs(m[i, j1])
            dist = abs(ta[i2] * m[i1, j] - ta[i1] * m[i2, j])
            if dist - ra - rb > grow * norm:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def broadphase(joints: Any, geom_slot: Any, offsets: Any, base: Any, rc: Any, rh: Any, pa: Any, pb: Any,
               grow: Any, g_out: Any, c_out: Any, h_out: Any, rot: Any, half: Any, cand_out: Any) -> int:
    """Place every robot geometry, box it, and list the pairs whose boxes may be within margin.

    ``g_out[i] = base * joints[geom_slot[i]] * offsets[i]`` (4x4); the AABB of geometry ``i``
    (local centre ``rc[i]``, half extents ``rh[i]`` in its own frame) is ``c_out[i]`` +-
    ``h_out[i]``, its oriented box ``c_out[i]``, ``rot[i]``, ``half[i]`` (rows after the robot's
    hold the obstacles' static boxes). Pair ``p`` joins boxes ``pa[p]`` and ``pb[p]``; it is a
    candidate when neither test of the module docstring separates them by more than ``grow[p]``
    (the pair's margin plus a rounding slack). Candidates are written to ``cand_out`` in pair
    order; returns their number.
    """
    n = geom_slot.shape[0]
    for i in range(n):
        jm = joints[geom_slot[i]]
        om = offsets[i]
        for r in range(3):
            for col in range(4):
                s = 0.0
                for k in range(3):
                    s += jm[r, k] * om[k, col]
                if col == 3:
                    s += jm[r, 3]
                g_out[i, r, col] = s
        for col in range(4):  # base * g, column by column (each column read before written)
            x, y, z = g_out[i, 0, col], g_out[i, 1, col], g_out[i, 2, col]
            for r in range(3):
                s = base[r, 0] * x + base[r, 1] * y + base[r, 2] * z
                if col == 3:
                    s += base[r, 3]
                g_out[i, r, col] = s
        g_out[i, 3, 0] = 0.0
        g_out[i, 3, 1] = 0.0
        g_out[i, 3, 2] = 0.0
        g_out[i, 3, 3] = 1.0
        for r in range(3):
            c = g_out[i, r, 3]
            h = 0.0
            for k in range(3):
                c += g_out[i, r, k] * rc[i, k]
                h += abs(g_out[i, r, k]) * rh[i, k]
            c_out[i, r] = c
            h_out[i, r] = h
            for k in range(3):
                rot[i, r, k] = g_out[i, r, k]
    count = 0
    for p in range(pa.shape[0]):
        a, b = pa[p], pb[p]
        ok = True
        for r in range(3):
            if abs(c_out[a, r] - c_out[b, r]) - h_out[a, r] - h_out[b, r] > grow[p]:
                ok = False
                break
        if ok and not _separated(a, b, rot, half, c_out, grow[p]):
            cand_out[count] = p
            count += 1
    return count


@numba.njit(cache=True, nogil=True)
def forward(full: Any, q_index: Any, q_kind: Any, parent: Any, kind: Any, axis: Any, jplace: Any, out: Any) -> None:
    """Joint placements ``out[j]`` (4x4, root frame; joint 0 is the root) of pinocchio
    configuration ``full``: ``M_j = M_parent(j) * jplace[j] * exp(axis_j value_j)`` for 1-DOF
    revolute (``kind`` 0) and prismatic (1) joints, pinocchio's convention. The value of joint j
    is ``full[q_index[j]]``, or for a continuous joint (``q_kind[j] == 1``) the angle of
    (``full[q_index[j]]``, ``full[q_index[j] + 1]``) = (cos, sin)."""
    for r in range(4):
        for col in range(4):
            out[0, r, col] = 1.0 if r == col else 0.0
    for j in range(1, parent.shape[0]):
        p = parent[j]
        iq = q_index[j]
        x = full[iq] if q_kind[j] == 0 else math.atan2(full[iq + 1], full[iq])
        for r in range(3):  # M_p * placement
            for col in range(4):
                s = out[p, r, 3] if col == 3 else 0.0
                for k in range(3):
                    s += out[p, r, k] * jplace[j, k, col]
                out[j, r, col] = s
        out[j, 3, 0] = 0.0
        out[j, 3, 1] = 0.0
        out[j, 3, 2] = 0.0
        out[j, 3, 3] = 1.0
        ux, uy, uz = axis[j, 0], axis[j, 1], axis[j, 2]
        if kind[j] == 1:
            for r in range(3):
                out[j, r, 3] += (out[j, r, 0] * ux + out[j, r, 1] * uy + out[j, r, 2] * uz) * x
            continue
        cs, sn = math.cos(x), math.sin(x)
        t = 1.0 - cs
        e00, e01, e02 = cs + ux * ux * t, ux * uy * t - uz * sn, ux * uz * t + uy * sn
        e10, e11, e12 = uy * ux * t + uz * sn, cs + uy * uy * t, uy * uz * t - ux * sn
        e20, e21, e22 = uz * ux * t - uy * sn, uz * uy * t + ux * sn, cs + uz * uz * t
        for r in range(3):
            a0, a1, a2 = out[j, r, 0], out[j, r, 1], out[j, r, 2]
            out[j, r, 0] = a0 * e00 + a1 * e10 + a2 * e20
            out[j, r, 1] = a0 * e01 + a1 * e11 + a2 * e21
            out[j, r, 2] = a0 * e02 + a1 * e12 + a2 * e22


@numba.njit(cache=True, nogil=True)
def fk_broadphase_many(fulls: Any, q_index: Any, q_kind: Any, parent: Any, kind: Any, axis: Any, jplace: Any,
                       joints: Any, geom_slot: Any, offsets: Any, base: Any, rc: Any, rh: Any, pa: Any, pb: Any,
                       grow: Any, g_out: Any, c_out: Any, h_out: Any, rot: Any, half: Any, cand_out: Any,
                       counts: Any) -> None:
    """:func:`forward` then :func:`broadphase` for K pinocchio configurations ``fulls`` (every
    output gets a leading axis of K; ``joints`` is scratch of one configuration's joint
    placements; ``geom_slot`` holds each geometry's joint index)."""
    for k in range(fulls.shape[0]):
        forward(fulls[k], q_index, q_kind, parent, kind, axis, jplace, joints)
        counts[k] = broadphase(joints, geom_slot, offsets, base, rc, rh, pa, pb, grow, g_out[k], c_out[k],
                               h_out[k], rot[k], half, cand_out[k])


@numba.njit(cache=True, nogil=True)
def broadphase_many(joints: Any, geom_slot: Any, offsets: Any, base: Any, rc: Any, rh: Any, pa: Any, pb: Any,
                    grow: Any, g_out: Any, c_out: Any, h_out: Any, rot: Any, half: Any, cand_out: Any,
                    counts: Any) -> None:
    """:func:`broadphase` for K configurations at once (every array but the shared model ones
    gets a leading axis of K; ``counts[k]`` is the number of candidates of configuration k)."""
    for k in range(joints.shape[0]):
        counts[k] = broadphase(joints[k], geom_slot, offsets, base, rc, rh, pa, pb, grow, g_out[k], c_out[k],
                               h_out[k], rot[k], half, cand_out[k])


@numba.njit(cache=True, nogil=True)
def grid_near(grid: Any, origin: Any, block: float, rot: Any, pos: Any, centre: Any, half: Any, grow: float) -> bool:
    """True when the root-frame box (``centre``, ``half``) grown by ``grow`` meets an occupied
    block of ``grid`` (boolean, blocks of ``block`` m from ``origin`` in the map frame; ``rot``,
    ``pos``: root frame to map frame)."""
    lo = np.empty(3, dtype=np.int64)
    hi = np.empty(3, dtype=np.int64)
    for r in range(3):
        c = pos[r]
        h = grow
        for k in range(3):
            c += rot[r, k] * centre[k]
            h += abs(rot[r, k]) * half[k]
        a = math.floor((c - h - origin[r]) / block)
        b = math.floor((c + h - origin[r]) / block)
        if b < 0 or a >= grid.shape[r]:
            return False
        lo[r] = max(a, 0)
        hi[r] = min(b, grid.shape[r] - 1)
    for x in range(lo[0], hi[0] + 1):
        for y in range(lo[1], hi[1] + 1):
            for z in range(lo[2], hi[2] + 1):
                if grid[x, y, z]:
                    return True
    return False

"""numba kernels of the batched roadmap build: the free-space certificate of straight motions
(:meth:`~ahmp_ompl.collision.certificate.FreeSpaceCertificate.motions`), the per-pair margins of the
motions' endpoints, and the k nearest earlier milestones inside a block.

The motion certificate. A motion a -> b is checked at the states of
:class:`~ahmp_ompl.collision.rule.MotionRule` (``n`` given per motion by the rule, the states
``q_k`` for k = 1..n evaluated here in compiled form), joint-space step ``h = |b - a| / n``. Pair p (a robot geometry and an obstacle, or a
self pair) has a speed bound ``s_p`` along the motion's direction (no point of the pair moves
faster, per unit joint motion) and, at an evaluated state, a *margin* m_p: its distance lower
bound minus what the checker needs (the tolerance; for self pairs the self padding too). With
m_p > 0 at state k the pair stays apart at every state j with ``|j - k| h s_p < m_p``: state k
*covers* ``k - R .. k + R`` for that pair, ``R = floor(m_p / (s_p h))``, on both sides.

Each pair keeps the first state it does not cover yet (``lo[p]``); the endpoints' margins
(computed once per milestone, not once per motion) cover the start and the end of every motion
that milestone is on. The next evaluation is placed ahead of the earliest uncovered state by the
radius the pairs had at their last evaluation (:data:`JUMP_FRACTION`), so that one evaluation
covers states behind it as well as ahead; a pair that does not bridge back to its ``lo`` keeps
that coverage as an *island* (merged once ``lo`` reaches it), and the next evaluation is at the
earliest uncovered state itself. Only an evaluation there can mark a state uncertified (some pair
has no positive margin at it); every other state is covered for every pair, so "certified ->
free by the exact checker with its margins" holds state by state, whatever the placement rule.

A robot geometry whose joints up to the root are all prismatic (the vehicle's links under heave)
only translates: its orientation is constant and its position affine in the joint values, so
the volume it sweeps over a whole motion is inside one stretched box (:func:`_swept_pairs`);
its scene pairs apart from that box need no state evaluated at all.

Cost notes (measured on the UVMS, 2 x 1,000-milestone blocks): an evaluation places only the
geometries of the pairs it evaluates, and the bounding-sphere test runs in the kernel's loop
(a call passing the model's arrays cost ~10x that test: 6 vs 56 us per state for 84 scene pairs).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from ._fk_kernels import (
    V_BOX,
    box_box,
    forward,
    geom_geom_lb,
    geom_obstacle_lb,
    ompl_distance,
    place,
    sphere_box,
)

_jit = numba.njit(cache=True, nogil=True)
#: the small helpers that take the model and scratch tuples are inlined at numba IR level: a
#: call passing those tuples (43 arrays) cost more than the bounding-sphere test it wraps
_tuple_inline = numba.njit(cache=True, nogil=True, inline="always")

#: Where the next evaluation of a motion goes: the earliest ``lo[p] + JUMP_FRACTION * radius``
#: over the pairs, with the radius (states) each had at its last evaluation (0 is the
#: forward-only placement; 1 puts it where an unchanged radius just bridges back). Measured on
#: 2 blocks of 1,000 UVMS milestones, 8 states refreshed ahead: 0 -> 134k states / 624k pair
#: evaluations, 0.85 -> 116k / 529k.
JUMP_FRACTION = 0.85
#: A state no pair's volumes can clear (some pair's margin m < 0) is followed by this fraction of
#: the ``-m / (s h)`` states those volumes need to get apart again, reported uncertified without
#: evaluating them (the exact check decides them, stopping at the first collision).
SKIP_FRACTION = 1.0
#: Pairs refreshed by an evaluation placed ahead of the earliest uncovered state: those whose
#: first uncovered state is at most this many states past it.
JUMP_AHEAD = 0
#: Coverage radius (states) standing for "the whole motion" (a pair that cannot move).
_FAR = 1 << 40


@_tuple_inline
def place_joints(q: Any, m: Any, scratch: Any) -> None:
    """Forward kinematics of planning configuration ``q`` into ``scratch`` (joints only: the
    volumes are placed by :func:`place_geometry` as pairs need them)."""
    src, mult, off, parent, kind, axis, jrot, jpos = m.src, m.mult, m.off, m.parent, m.kind, m.axis, m.jrot, m.jpos
    vals, orot, opos = scratch[0], scratch[1], scratch[2]
    for j in range(src.shape[0]):
        vals[j] = off[j] if src[j] < 0 else off[j] + mult[j] * q[src[j]]
    forward(vals, parent, kind, axis, jrot, jpos, orot, opos)


@_tuple_inline
def place_geometry(g: int, m: Any, scratch: Any) -> None:
    """Root-frame placement of robot geometry ``g``'s volumes (its box, bounding sphere centre and
    fine spheres) from the joint placements in ``scratch``; as :func:`place_volumes` for one."""
    g_joint, g_rot, g_pos, g_centre, s_local, s_lo, s_hi = m.g_joint, m.g_rot, m.g_pos, m.g_centre, m.s_local, m.s_lo, m.s_hi
    orot, opos, w_rot, w_pos, w_centre, w_sph = scratch[1], scratch[2], scratch[3], scratch[4], scratch[5], scratch[6]
    j = g_joint[g]
    for r in range(3):
        acc = opos[j, r]
        for c in range(3):
            acc += orot[j, r, c] * g_pos[g, c]
        w_pos[g, r] = acc
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += orot[j, r, k] * g_rot[g, k, c]
            w_rot[g, r, c] = acc
    for r in range(3):
        acc = w_pos[g, r]
        for c in range(3):
            acc += w_rot[g, r, c] * g_centre[g, c]
        w_centre[g, r] = acc
    for k in range(s_lo[g], s_hi[g]):
        for r in range(3):
            acc = w_pos[g, r]
            for c in range(3):
                acc += w_rot[g, r, c] * s_local[k, c]
            w_sph[k, r] = acc


@_tuple_inline
def pair_margin(p: int, want: float, m: Any, scratch: Any) -> float:
    """Margin of pair ``p`` (scene pairs first, then self pairs) at the configuration placed in
    ``scratch``: its distance lower bound minus what the checker needs, refined until it exceeds
    ``want`` (or cannot be refined further). <= 0 means "not certified"."""
    g_rad = m.g_rad
    g_kind = m.g_kind
    g_half = m.g_half
    s_rad = m.s_rad
    s_lo = m.s_lo
    s_hi = m.s_hi
    o_kind = m.o_kind
    o_rot = m.o_rot
    o_pos = m.o_pos
    o_half = m.o_half
    o_rad = m.o_rad
    sp_g = m.sp_g
    sp_o = m.sp_o
    pp_g = m.pp_g
    pp_h = m.pp_h
    margins = m.margins
    cap = m.cap
    _vals, _orot, _opos, w_rot, w_pos, w_centre, w_sph = scratch
    tol = margins[0]
    ns = sp_g.shape[0]
    if p < ns:
        return geom_obstacle_lb(sp_g[p], sp_o[p], tol, tol + want, g_kind, g_rad, g_half, s_lo, s_hi, s_rad, w_rot,
                                w_pos, w_centre, w_sph, o_kind, o_rot, o_pos, o_half, o_rad) - tol
    need = margins[1] + tol
    return geom_geom_lb(pp_g[p - ns], pp_h[p - ns], need, need + want, g_kind, g_rad, g_half, s_lo, s_hi, s_rad,
                        w_rot, w_pos, w_centre, w_sph, cap) - need


@_jit
def state_margins(qs: Any, want: Any, m: Any, scratch: Any, out: Any) -> None:
    """``out[i, p]``: margin of pair p at configuration ``qs[i]``, refined until it exceeds
    ``want[p]`` (``inf``: fully refined)."""
    g_rad, o_kind, o_rot, o_pos, o_half, o_rad = m.g_rad, m.o_kind, m.o_rot, m.o_pos, m.o_half, m.o_rad
    sp_g, sp_o, pp_g, pp_h, margins = m.sp_g, m.sp_o, m.pp_g, m.pp_h, m.margins
    w_centre = scratch[5]
    tol, need = margins[0], margins[1] + margins[0]
    ns = sp_g.shape[0]
    for i in range(qs.shape[0]):
        place(qs[i], m, scratch)
        for p in range(out.shape[1]):
            # the bounding spheres first, in the loop (a call per pair costs more than this test)
            if p < ns:
                g, o = sp_g[p], sp_o[p]
                if o_kind[o] == V_BOX:
                    mg = sphere_box(w_centre[g, 0], w_centre[g, 1], w_centre[g, 2], g_rad[g], o_rot[o], o_pos[o],
                                    o_half[o]) - tol
                else:
                    mg = _dist3(w_centre[g], o_pos[o]) - g_rad[g] - o_rad[o] - tol
            else:
                g, o = pp_g[p - ns], pp_h[p - ns]
                mg = _dist3(w_centre[g], w_centre[o]) - g_rad[g] - g_rad[o] - need
            out[i, p] = mg if mg > want[p] else pair_margin(p, want[p], m, scratch)


@_jit
def _swept_pairs(a: Any, b: Any, lo: Any, hi: Any, m: Any, scratch: Any, swept: Any) -> None:
    """Clear, for the whole motion a -> b, the scene pairs still to cover whose robot geometry
    only translates (every joint from it to the root is prismatic): its orientation is constant
    and its position affine in the joint values, so the volume it sweeps is its box at ``a``
    stretched along the motion, contained in the box of the same rotation centred halfway with
    half extents ``half + |R^T (p_b - p_a)| / 2``. A pair is cleared when that box is apart from
    the obstacle by more than the tolerance (the obstacle is inflated as in every test)."""
    g_half, o_kind, o_rot, o_pos, o_half, o_rad = m.g_half, m.o_kind, m.o_rot, m.o_pos, m.o_half, m.o_rad
    sp_g, sp_o, tol, g_trans = m.sp_g, m.sp_o, m.margins[0], m.g_trans
    w_rot, w_pos = scratch[3], scratch[4]
    pa, rot, centre, half = swept
    ns = sp_g.shape[0]
    todo = False
    for p in range(ns):
        if g_trans[sp_g[p]] and lo[p] <= hi[p]:
            todo = True
    if not todo:
        return
    place_joints(a, m, scratch)
    for g in range(g_trans.shape[0]):
        if g_trans[g]:
            place_geometry(g, m, scratch)
            for r in range(3):
                pa[g, r] = w_pos[g, r]
    place_joints(b, m, scratch)
    for g in range(g_trans.shape[0]):
        if g_trans[g]:
            place_geometry(g, m, scratch)
    for p in range(ns):
        g = sp_g[p]
        if not g_trans[g] or lo[p] > hi[p]:
            continue
        for r in range(3):
            centre[r] = 0.5 * (pa[g, r] + w_pos[g, r])
            for c in range(3):
                rot[r, c] = w_rot[g, r, c]
        for c in range(3):
            loc = 0.0
            for r in range(3):
                loc += w_rot[g, r, c] * (w_pos[g, r] - pa[g, r])
            half[c] = g_half[g, c] + 0.5 * abs(loc)
        o = sp_o[p]
        if o_kind[o] == V_BOX:
            lb = box_box(rot, centre, half, o_rot[o], o_pos[o], o_half[o], tol)
        else:
            q = o_pos[o]
            lb = sphere_box(q[0], q[1], q[2], o_rad[o], rot, centre, half)
        if lb > tol:
            lo[p] = hi[p] + 1


@_jit
def _dist3(a: Any, b: Any) -> float:
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@_jit
def _reach(margin: float, speed: float, h: float) -> int:
    """States on either side covered by a pair with ``margin`` > 0 moving at ``speed`` per unit
    joint motion, state spacing ``h``: the largest R with R h speed < margin (-1 without margin)."""
    if margin <= 0.0:
        return -1
    if speed <= 0.0 or h <= 0.0:
        return _FAR
    return int(min(math.floor(margin / speed * (1.0 - 1e-9) / h), _FAR))


@_jit
def motions_uncertified(verts: Any, ea: Any, eb: Any, counts: Any, ends: Any, ia: Any, ib: Any, m: Any, scratch: Any,
                        starts: Any, ks: Any, n_unc: Any, tally: Any) -> int:
    """For each motion e, the indices k (1..counts[e]) of the states the certificate cannot clear,
    ascending in ``ks[starts[e]:starts[e] + n_unc[e]]`` (see the module docstring). ``ends[ia[e]]``
    and ``ends[ib[e]]`` are the pair margins (:func:`state_margins`) at ``verts[ea[e]]`` and
    ``verts[eb[e]]``. Returns the number of states evaluated; ``tally[p]`` is incremented at
    every evaluation of pair p (a profile of where the work goes)."""
    dim = verts.shape[1]
    q = np.empty(dim)
    u = np.empty(dim)
    sp_r, pp_r, margins = m.sp_r, m.pp_r, m.margins
    horizon_steps, ahead = margins[2], int(margins[3])
    jump_fraction, jump_ahead, skip_fraction = margins[4], int(margins[5]), margins[6]
    ns = sp_r.shape[0]
    n_pairs = ns + pp_r.shape[0]
    lo = np.empty(n_pairs, dtype=np.int64)  # first state pair p does not cover yet
    hi = np.empty(n_pairs, dtype=np.int64)  # last state pair p must cover (b covers the rest)
    isl_lo = np.empty(n_pairs, dtype=np.int64)  # coverage island ahead of lo (empty: isl_lo > isl_hi)
    isl_hi = np.empty(n_pairs, dtype=np.int64)
    last = np.empty(n_pairs, dtype=np.int64)  # radius of p at its last evaluation
    sp_g, sp_o, pp_g, pp_h = m.sp_g, m.sp_o, m.pp_g, m.pp_h
    g_rad, o_kind, o_rot, o_pos, o_half, o_rad = m.g_rad, m.o_kind, m.o_rot, m.o_pos, m.o_half, m.o_rad
    w_centre = scratch[5]
    tol, need = margins[0], margins[1] + margins[0]
    placed = np.full(m.g_joint.shape[0], -1, dtype=np.int64)  # evaluation at which geometry g was placed
    g_trans = m.g_trans
    n_trans = 0
    for p in range(ns):
        n_trans += g_trans[sp_g[p]]
    swept = (np.empty((m.g_joint.shape[0], 3)), np.empty((3, 3)), np.empty(3), np.empty(3))
    speeds = np.empty(n_pairs)
    evaluated = 0
    for e in range(ea.shape[0]):
        a, b = verts[ea[e]], verts[eb[e]]
        n = counts[e]
        dist = ompl_distance(a, b)
        h = dist / n
        # speed bound of each pair along this motion: sum_k r_pk |u_k| (u the unit direction)
        for i in range(dim):
            u[i] = abs(b[i] - a[i]) / dist if dist > 0.0 else 0.0
        for p in range(n_pairs):
            acc = 0.0
            for i in range(dim):
                acc += (sp_r[p, i] if p < ns else pp_r[p - ns, i]) * u[i]
            speeds[p] = acc
            ra = _reach(ends[ia[e], p], acc, h)
            rb = _reach(ends[ib[e], p], acc, h)
            lo[p] = 1 + max(ra, 0)  # a is state 0 (known valid, never checked itself)
            hi[p] = n if rb < 0 else n - rb - 1
            isl_lo[p], isl_hi[p] = 1, 0
            last[p] = max(ra, 0)
        if n_trans:
            _swept_pairs(a, b, lo, hi, m, scratch, swept)
            placed[:] = -1
        c = 0
        base = starts[e]
        forward_next = False
        while True:
            k0 = n + 1
            for p in range(n_pairs):
                if lo[p] <= hi[p] and lo[p] < k0:
                    k0 = lo[p]
            if k0 > n:
                break
            k = k0
            if not forward_next:  # where the pair due first would just bridge back to its lo
                k = n
                for p in range(n_pairs):
                    if lo[p] <= hi[p]:
                        k = min(k, lo[p] + int(jump_fraction * last[p]))
            window = k + (ahead if k == k0 else jump_ahead)
            t = k / n
            for i in range(dim):
                q[i] = a[i] + t * (b[i] - a[i])
            evaluated += 1
            place_joints(q, m, scratch)
            failed = False
            skip = 0
            for p in range(n_pairs):
                if lo[p] > hi[p] or lo[p] > window:
                    continue
                tally[p] += 1
                for g in (sp_g[p] if p < ns else pp_g[p - ns], -1 if p < ns else pp_h[p - ns]):
                    if g >= 0 and placed[g] != evaluated:
                        place_geometry(g, m, scratch)
                        placed[g] = evaluated
                want = speeds[p] * h * horizon_steps
                if p < ns:  # the bounding spheres first, in the loop (see state_margins)
                    o = sp_o[p]
                    g = sp_g[p]
                    if o_kind[o] == V_BOX:
                        mg = sphere_box(w_centre[g, 0], w_centre[g, 1], w_centre[g, 2], g_rad[g], o_rot[o], o_pos[o],
                                        o_half[o]) - tol
                    else:
                        mg = _dist3(w_centre[g], o_pos[o]) - g_rad[g] - o_rad[o] - tol
                else:
                    g, o = pp_g[p - ns], pp_h[p - ns]
                    mg = _dist3(w_centre[g], w_centre[o]) - g_rad[g] - g_rad[o] - need
                marg = mg if mg > want else pair_margin(p, want, m, scratch)
                r = _reach(marg, speeds[p], h)
                if r >= 0:
                    last[p] = r
                    if k - r <= lo[p]:
                        lo[p] = max(lo[p], k + r + 1)
                    else:  # covers k - r .. k + r, not back to lo: kept for later
                        isl_lo[p], isl_hi[p] = k - r, k + r
                else:
                    last[p] = 0
                    if k == k0 and lo[p] == k0:
                        failed = True  # no margin at the earliest uncovered state: the exact check decides
                        lo[p] = k0 + 1
                        if speeds[p] > 0.0 and h > 0.0:  # the states its volumes need to get apart again
                            skip = max(skip, int(min(-marg / (speeds[p] * h) * skip_fraction, n)))
                if isl_lo[p] <= isl_hi[p] and isl_lo[p] <= lo[p]:
                    lo[p] = max(lo[p], isl_hi[p] + 1)
                    isl_lo[p], isl_hi[p] = 1, 0
            if failed:
                # k0 and the next `skip` states go to the exact check without being evaluated
                last_unc = min(k0 + skip, n)
                for j in range(k0, last_unc + 1):
                    ks[base + c] = j
                    c += 1
                for p in range(n_pairs):
                    if lo[p] <= last_unc:
                        lo[p] = last_unc + 1
                        if isl_lo[p] <= isl_hi[p] and isl_lo[p] <= lo[p]:
                            lo[p] = max(lo[p], isl_hi[p] + 1)
                            isl_lo[p], isl_hi[p] = 1, 0
            # a jump that left the earliest uncovered state uncovered: evaluate at that state next
            forward_next = False
            if k > k0:
                for p in range(n_pairs):
                    if lo[p] <= hi[p] and lo[p] == k0:
                        forward_next = True
                        break
        n_unc[e] = c
    return evaluated


@_jit
def block_knn(verts: Any, lo: int, hi: int, k: int, cand_d: Any, cand_j: Any, col: int) -> None:
    """For each milestone i in lo..hi-1, its ``k`` nearest among milestones lo..i-1 (OMPL's
    Euclidean distance) into ``cand_d[i - lo, col:col + k]`` / ``cand_j`` (ascending distance;
    unused slots keep their inf / -1)."""
    for i in range(lo, hi):
        row = i - lo
        got = 0
        for j in range(lo, i):
            d = ompl_distance(verts[i], verts[j])
            if got < k:
                pos = got
                got += 1
            elif d < cand_d[row, col + k - 1]:
                pos = k - 1
            else:
                continue
            while pos > 0 and cand_d[row, col + pos - 1] > d:
                cand_d[row, col + pos] = cand_d[row, col + pos - 1]
                cand_j[row, col + pos] = cand_j[row, col + pos - 1]
                pos -= 1
            cand_d[row, col + pos] = d
            cand_j[row, col + pos] = j

"""numba kernels of :mod:`ahmp_ompl.collision.certificate`: forward kinematics of a chain of 1-DOF joints,
lower bounds on the distance between bounding volumes, and the free-space certificate of one
state and of straight motions.

Module-level functions so that numba's on-disk cache (``cache=True``) can store them. Every
array argument is a contiguous float64 / int64 array laid out by :class:`~ahmp_ompl.collision.certificate.
FreeSpaceCertificate` (the argument names say what is where). No allocation inside the per-state
loop: the scratch arrays are passed in.
"""

from __future__ import annotations

import math
from typing import Any

import numba

_jit = numba.njit(cache=True, nogil=True)
#: helpers are ordinary compiled functions (LLVM inlines what pays): inlining them at numba IR
#: level (``inline="always"``) took the first compile from ~18 s to ~42 s on this 2-core machine
#: and made the 5,000-milestone build no faster (7.8/6.7 s vs 7.6/8.7 s, alternated, one run).
_inline = numba.njit(cache=True, nogil=True)

#: Joint kinds (mirrored in :mod:`ahmp_ompl.collision.certificate`).
J_REVOLUTE, J_PRISMATIC = 0, 1
#: Bounding-volume kinds: a set of spheres, an oriented box.
V_SPHERES, V_BOX = 0, 1


@_inline
def forward(vals: Any, parent: Any, kind: Any, axis: Any, jrot: Any, jpos: Any, orot: Any, opos: Any) -> None:
    """Joint placements ``orot[j], opos[j]`` (root frame) of joint values ``vals`` (joint 0 is
    the root: identity). ``M_j = M_parent(j) * placement_j * exp(axis_j vals_j)``, pinocchio's
    convention for revolute (axis through the joint origin) and prismatic joints."""
    orot[0, :, :] = 0.0
    for i in range(3):
        orot[0, i, i] = 1.0
        opos[0, i] = 0.0
    for j in range(1, parent.shape[0]):
        p = parent[j]
        # M_p * placement
        for r in range(3):
            s = opos[p, r]
            for c in range(3):
                s += orot[p, r, c] * jpos[j, c]
            opos[j, r] = s
            for c in range(3):
                acc = 0.0
                for m in range(3):
                    acc += orot[p, r, m] * jrot[j, m, c]
                orot[j, r, c] = acc
        x = vals[j]
        if kind[j] == J_PRISMATIC:
            for r in range(3):
                s = 0.0
                for c in range(3):
                    s += orot[j, r, c] * axis[j, c]
                opos[j, r] += s * x
        else:
            ux, uy, uz = axis[j, 0], axis[j, 1], axis[j, 2]
            cs, sn = math.cos(x), math.sin(x)
            t = 1.0 - cs
            e00 = cs + ux * ux * t
            e01 = ux * uy * t - uz * sn
            e02 = ux * uz * t + uy * sn
            e10 = uy * ux * t + uz * sn
            e11 = cs + uy * uy * t
            e12 = uy * uz * t - ux * sn
            e20 = uz * ux * t - uy * sn
            e21 = uz * uy * t + ux * sn
            e22 = cs + uz * uz * t
            for r in range(3):
                a0, a1, a2 = orot[j, r, 0], orot[j, r, 1], orot[j, r, 2]
                orot[j, r, 0] = a0 * e00 + a1 * e10 + a2 * e20
                orot[j, r, 1] = a0 * e01 + a1 * e11 + a2 * e21
                orot[j, r, 2] = a0 * e02 + a1 * e12 + a2 * e22


@_inline
def place_volumes(orot: Any, opos: Any, g_joint: Any, g_rot: Any, g_pos: Any, g_centre: Any, s_geom: Any,
                  s_local: Any, w_rot: Any, w_pos: Any, w_centre: Any, w_sph: Any) -> None:
    """Root-frame placement of every robot geometry (``w_rot, w_pos``), of its bounding sphere's
    centre (``w_centre``) and of its fine spheres (``w_sph``, local centres ``s_local`` in the
    geometry's frame, owner ``s_geom``)."""
    for g in range(g_joint.shape[0]):
        j = g_joint[g]
        for r in range(3):
            s = opos[j, r]
            for c in range(3):
                s += orot[j, r, c] * g_pos[g, c]
            w_pos[g, r] = s
            for c in range(3):
                acc = 0.0
                for m in range(3):
                    acc += orot[j, r, m] * g_rot[g, m, c]
                w_rot[g, r, c] = acc
        for r in range(3):
            s = w_pos[g, r]
            for c in range(3):
                s += w_rot[g, r, c] * g_centre[g, c]
            w_centre[g, r] = s
    for k in range(s_geom.shape[0]):
        g = s_geom[k]
        for r in range(3):
            s = w_pos[g, r]
            for c in range(3):
                s += w_rot[g, r, c] * s_local[k, c]
            w_sph[k, r] = s


@_inline
def place(q: Any, m: Any, scratch: Any) -> None:
    """Forward kinematics and root-frame volumes of planning configuration ``q`` into ``scratch``."""
    src, mult, off, parent, kind, axis, jrot, jpos = m.src, m.mult, m.off, m.parent, m.kind, m.axis, m.jrot, m.jpos
    vals, orot, opos, w_rot, w_pos, w_centre, w_sph = scratch
    for j in range(src.shape[0]):
        vals[j] = off[j] if src[j] < 0 else off[j] + mult[j] * q[src[j]]
    forward(vals, parent, kind, axis, jrot, jpos, orot, opos)
    place_volumes(orot, opos, m.g_joint, m.g_rot, m.g_pos, m.g_centre, m.s_geom, m.s_local, w_rot, w_pos, w_centre, w_sph)


@_inline
def sphere_box(cx: float, cy: float, cz: float, r: float, brot: Any, bpos: Any, bhalf: Any) -> float:
    """Distance between a sphere and an oriented box (negative when they overlap: then a lower
    bound of 0 minus the radius)."""
    dx, dy, dz = cx - bpos[0], cy - bpos[1], cz - bpos[2]
    s = 0.0
    for a in range(3):
        loc = brot[0, a] * dx + brot[1, a] * dy + brot[2, a] * dz
        e = abs(loc) - bhalf[a]
        if e > 0.0:
            s += e * e
    return math.sqrt(s) - r


@_inline
def box_box(ar: Any, ap: Any, ah: Any, br: Any, bp: Any, bh: Any, need: float) -> float:
    """Lower bound on the distance between two oriented boxes: the largest separation along the
    15 axes of the separating-axis test (each a unit vector, so each separation is at most the
    distance); <= 0 when the test finds no separating axis. The 9 edge-pair axes are skipped
    when a face axis already separates by more than ``need``."""
    best = -math.inf
    t = (bp[0] - ap[0], bp[1] - ap[1], bp[2] - ap[2])
    # face axes of a and of b
    for w in range(2):
        for a in range(3):
            ux = ar[0, a] if w == 0 else br[0, a]
            uy = ar[1, a] if w == 0 else br[1, a]
            uz = ar[2, a] if w == 0 else br[2, a]
            gap = _axis_gap(ux, uy, uz, t, ar, ah, br, bh)
            if gap > best:
                best = gap
    if best > need:
        return best
    for a in range(3):
        for b in range(3):
            ux = ar[1, a] * br[2, b] - ar[2, a] * br[1, b]
            uy = ar[2, a] * br[0, b] - ar[0, a] * br[2, b]
            uz = ar[0, a] * br[1, b] - ar[1, a] * br[0, b]
            n = math.sqrt(ux * ux + uy * uy + uz * uz)
            if n < 1e-9:
                continue
            gap = _axis_gap(ux / n, uy / n, uz / n, t, ar, ah, br, bh)
            if gap > best:
                best = gap
    return best


@_inline
def _axis_gap(ux: float, uy: float, uz: float, t: Any, ar: Any, ah: Any, br: Any, bh: Any) -> float:
    proj = abs(t[0] * ux + t[1] * uy + t[2] * uz)
    ra = 0.0
    rb = 0.0
    for k in range(3):
        ra += ah[k] * abs(ar[0, k] * ux + ar[1, k] * uy + ar[2, k] * uz)
        rb += bh[k] * abs(br[0, k] * ux + br[1, k] * uy + br[2, k] * uz)
    return proj - ra - rb


@_inline
def _sph_dist(a: Any, ra: float, b: Any, rb: float) -> float:
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - ra - rb


@_inline
def _spheres_box(lo: int, hi: int, fail: float, s_rad: Any, w_sph: Any, brot: Any, bpos: Any, bhalf: Any) -> float:
    """Smallest sphere-to-box distance over the spheres lo..hi; stops as soon as one is at most
    ``fail`` (the result is then at most ``fail``, not the minimum)."""
    fine = math.inf
    for k in range(lo, hi):
        s = w_sph[k]
        d = sphere_box(s[0], s[1], s[2], s_rad[k], brot, bpos, bhalf)
        if d < fine:
            fine = d
            if fine <= fail:
                break
    return fine


@_inline
def geom_obstacle_lb(g: int, o: int, fail: float, need: float, g_kind: Any, g_rad: Any, g_half: Any, s_lo: Any, s_hi: Any,
                     s_rad: Any, w_rot: Any, w_pos: Any, w_centre: Any, w_sph: Any, o_kind: Any, o_rot: Any,
                     o_pos: Any, o_half: Any, o_rad: Any) -> float:
    """Lower bound on the distance between robot geometry ``g`` and (inflated) obstacle ``o``:
    the largest of the bounding-sphere, oriented-box and sphere-cover bounds, computed in that
    order until one exceeds ``need`` (>= ``fail``). A result <= ``fail`` means "not certified"
    (the sphere cover stops early then); any larger result is a valid lower bound."""
    c = w_centre[g]
    box_obstacle = o_kind[o] == V_BOX
    if box_obstacle:
        lb = sphere_box(c[0], c[1], c[2], g_rad[g], o_rot[o], o_pos[o], o_half[o])
    else:
        lb = _sph_dist(c, g_rad[g], o_pos[o], o_rad[o])
    if lb > need:
        return lb
    if g_kind[g] == V_BOX:
        if box_obstacle:
            fine = box_box(w_rot[g], w_pos[g], g_half[g], o_rot[o], o_pos[o], o_half[o], need)
        else:
            p = o_pos[o]
            fine = sphere_box(p[0], p[1], p[2], o_rad[o], w_rot[g], w_pos[g], g_half[g])
        lb = max(lb, fine)
        if lb > need:
            return lb
    if s_hi[g] > s_lo[g]:
        if box_obstacle:
            fine = _spheres_box(s_lo[g], s_hi[g], fail, s_rad, w_sph, o_rot[o], o_pos[o], o_half[o])
        else:
            fine = math.inf
            for k in range(s_lo[g], s_hi[g]):
                fine = min(fine, _sph_dist(w_sph[k], s_rad[k], o_pos[o], o_rad[o]))
        lb = max(lb, fine)
    return lb


@_inline
def segment_distance(p1: Any, d1: Any, h1: float, p2: Any, d2: Any, h2: float) -> float:
    """Distance between the segments ``p1 + s d1``, |s| <= h1 and ``p2 + t d2``, |t| <= h2
    (``d1``, ``d2`` unit vectors); Ericson, Real-Time Collision Detection, 5.1.9."""
    rx, ry, rz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    c = d1[0] * rx + d1[1] * ry + d1[2] * rz
    f = d2[0] * rx + d2[1] * ry + d2[2] * rz
    denom = 1.0 - b * b
    s = 0.0
    if denom > 1e-12:
        s = min(max((b * f - c) / denom, -h1), h1)
    t = b * s + f
    if t < -h2 or t > h2:
        t = min(max(t, -h2), h2)
        s = min(max(b * t - c, -h1), h1)
    dx = rx + s * d1[0] - t * d2[0]
    dy = ry + s * d1[1] - t * d2[1]
    dz = rz + s * d1[2] - t * d2[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@_inline
def geom_geom_lb(g: int, h: int, fail: float, need: float, g_kind: Any, g_rad: Any, g_half: Any, s_lo: Any, s_hi: Any,
                 s_rad: Any, w_rot: Any, w_pos: Any, w_centre: Any, w_sph: Any, cap: Any) -> float:
    """Lower bound on the distance between robot geometries ``g`` and ``h``: bounding spheres,
    then capsules (``cap[g] = (radius, half length, 1)`` around the volume's z axis, or no
    capsule when ``cap[g, 2] == 0``), then the fine volumes, until one exceeds ``need``; a result
    <= ``fail`` means "not certified" (see :func:`geom_obstacle_lb`)."""
    lb = _sph_dist(w_centre[g], g_rad[g], w_centre[h], g_rad[h])
    if lb > need:
        return lb
    if cap[g, 2] > 0.0 and cap[h, 2] > 0.0:
        rg, rh = w_rot[g], w_rot[h]
        dg = (rg[0, 2], rg[1, 2], rg[2, 2])
        dh = (rh[0, 2], rh[1, 2], rh[2, 2])
        lc = segment_distance(w_pos[g], dg, cap[g, 1], w_pos[h], dh, cap[h, 1]) - cap[g, 0] - cap[h, 0]
        if lc > need:
            return lc
        lb = max(lb, lc)
    if g_kind[g] == V_BOX and g_kind[h] == V_BOX:
        lb = max(lb, box_box(w_rot[g], w_pos[g], g_half[g], w_rot[h], w_pos[h], g_half[h], need))
        if lb > need:
            return lb
    gs, hs = s_hi[g] > s_lo[g], s_hi[h] > s_lo[h]
    if gs and g_kind[h] == V_BOX:
        lb = max(lb, _spheres_box(s_lo[g], s_hi[g], fail, s_rad, w_sph, w_rot[h], w_pos[h], g_half[h]))
        if lb > need:
            return lb
    if hs and g_kind[g] == V_BOX:
        lb = max(lb, _spheres_box(s_lo[h], s_hi[h], fail, s_rad, w_sph, w_rot[g], w_pos[g], g_half[g]))
        if lb > need:
            return lb
    if gs and hs:
        fine = math.inf
        for a in range(s_lo[g], s_hi[g]):
            for b in range(s_lo[h], s_hi[h]):
                fine = min(fine, _sph_dist(w_sph[a], s_rad[a], w_sph[b], s_rad[b]))
            if fine <= fail:
                break
        lb = max(lb, fine)
    return lb


@_inline
def state_radius(q: Any, m: Any, scratch: Any) -> float:
    """Certified radius of planning configuration ``q``: a joint-space distance r >= 0 such that
    every configuration within r of ``q`` keeps every checked pair strictly apart by its margin
    (obstacles inflated by the padding; self pairs farther than the self padding), or -1 when
    the bounding volumes cannot show that at ``q`` (the exact check decides)."""
    g_kind, g_rad, g_half, s_rad, s_lo, s_hi = m.g_kind, m.g_rad, m.g_half, m.s_rad, m.s_lo, m.s_hi
    o_kind, o_rot, o_pos, o_half, o_rad = m.o_kind, m.o_rot, m.o_pos, m.o_half, m.o_rad
    sp_g, sp_o, sp_l, pp_g, pp_h, pp_l, margins, cap = m.sp_g, m.sp_o, m.sp_l, m.pp_g, m.pp_h, m.pp_l, m.margins, m.cap
    w_rot, w_pos, w_centre, w_sph = scratch[3], scratch[4], scratch[5], scratch[6]
    tol, self_margin = margins[0], margins[1]
    place(q, m, scratch)
    rho = math.inf
    for p in range(sp_g.shape[0]):
        lb = geom_obstacle_lb(sp_g[p], sp_o[p], tol, tol, g_kind, g_rad, g_half, s_lo, s_hi, s_rad, w_rot, w_pos,
                              w_centre, w_sph, o_kind, o_rot, o_pos, o_half, o_rad)
        if lb <= tol:
            return -1.0
        if sp_l[p] > 0.0:
            rho = min(rho, (lb - tol) / sp_l[p])
    need = self_margin + tol
    for p in range(pp_g.shape[0]):
        lb = geom_geom_lb(pp_g[p], pp_h[p], need, need, g_kind, g_rad, g_half, s_lo, s_hi, s_rad, w_rot, w_pos,
                          w_centre, w_sph, cap)
        if lb <= need:
            return -1.0
        if pp_l[p] > 0.0:
            rho = min(rho, (lb - need) / pp_l[p])
    return rho


@_jit
def states_certified(qs: Any, m: Any, scratch: Any, out: Any) -> None:
    """``out[i]`` = True when configuration ``qs[i]`` is certified free."""
    for i in range(qs.shape[0]):
        out[i] = state_radius(qs[i], m, scratch) >= 0.0


@_inline
def ompl_distance(a: Any, b: Any) -> float:
    """Euclidean distance summed in coordinate order, as OMPL's RealVectorStateSpace does."""
    s = 0.0
    for i in range(a.shape[0]):
        d = a[i] - b[i]
        s += d * d
    return math.sqrt(s)


@_jit
def states_clearance_bound(qs: Any, need: float, pair_on: Any, m: Any, scratch: Any, out: Any,
                           pair_out: Any) -> None:
    """``out[i]``: a lower bound on the smallest distance between the robot geometries and the
    (inflated) obstacles of the scene pairs ``p`` with ``pair_on[p]`` at configuration ``qs[i]``;
    ``-inf`` when some pair's volumes overlap (no bound then: the shapes may penetrate deeper
    than the volumes tell), ``inf`` when no pair is on. Each pair's bound is refined until it
    exceeds ``need`` (``inf``: fully refined); every value is a valid lower bound either way.
    ``pair_out[i, p]`` (when ``pair_out`` has rows): pair p's own bound (``inf`` when off)."""
    g_kind, g_rad, g_half, s_rad, s_lo, s_hi = m.g_kind, m.g_rad, m.g_half, m.s_rad, m.s_lo, m.s_hi
    o_kind, o_rot, o_pos, o_half, o_rad, sp_g, sp_o = m.o_kind, m.o_rot, m.o_pos, m.o_half, m.o_rad, m.sp_g, m.sp_o
    w_rot, w_pos, w_centre, w_sph = scratch[3], scratch[4], scratch[5], scratch[6]
    for i in range(qs.shape[0]):
        place(qs[i], m, scratch)
        best = math.inf
        keep = pair_out.shape[0] > 0
        for p in range(sp_g.shape[0]):
            if keep:
                pair_out[i, p] = math.inf
            if not pair_on[p]:
                continue
            # the bounding-sphere bound inline (no call: a call passes ~20 arrays): most pairs
            # of a state far from the obstacles stop here
            g, o = sp_g[p], sp_o[p]
            cx, cy, cz = w_centre[g, 0], w_centre[g, 1], w_centre[g, 2]
            if o_kind[o] == V_BOX:
                dx, dy, dz = cx - o_pos[o, 0], cy - o_pos[o, 1], cz - o_pos[o, 2]
                acc = 0.0
                for a in range(3):
                    e = abs(o_rot[o, 0, a] * dx + o_rot[o, 1, a] * dy + o_rot[o, 2, a] * dz) - o_half[o, a]
                    if e > 0.0:
                        acc += e * e
                lb = math.sqrt(acc) - g_rad[g]
            else:
                dx, dy, dz = cx - o_pos[o, 0], cy - o_pos[o, 1], cz - o_pos[o, 2]
                lb = math.sqrt(dx * dx + dy * dy + dz * dz) - g_rad[g] - o_rad[o]
            if lb > 0.0 and lb > need:
                if keep:
                    pair_out[i, p] = lb
                if lb < best:
                    best = lb
                continue
            # fail = -inf: the sphere covers are never cut short, so the result is a lower bound
            lb = geom_obstacle_lb(sp_g[p], sp_o[p], -math.inf, need, g_kind, g_rad, g_half, s_lo, s_hi, s_rad,
                                  w_rot, w_pos, w_centre, w_sph, o_kind, o_rot, o_pos, o_half, o_rad)
            if lb <= 0.0:
                lb = -math.inf
            if keep:
                pair_out[i, p] = lb
            elif lb == -math.inf:
                best = lb
                break
            if lb < best:
                best = lb
        out[i] = best

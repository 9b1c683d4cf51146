"""The model of the free-space certificate: the arrays its kernels read, by name.

:class:`CertificateModel` is built by :meth:`~ahmp_ompl.collision.certificate.FreeSpaceCertificate.build`
and passed whole to the kernels of :mod:`ahmp_ompl.collision._fk_kernels` and
:mod:`ahmp_ompl.collision._motion_kernels`, which read its fields by name (numba compiles a
``NamedTuple`` as a typed tuple with named fields), so adding a field shifts no reader. Every field
is a contiguous float64 or int64 array.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class CertificateModel(NamedTuple):
    """The kinematic chain, the robot's bounding volumes, the obstacles and the checked pairs."""

    #: per joint: the planning coordinate it reads (-1: fixed), its multiplier and offset
    src: np.ndarray
    mult: np.ndarray
    off: np.ndarray
    #: per joint: parent joint, kind (revolute / prismatic / fixed), axis, placement in the parent
    parent: np.ndarray
    kind: np.ndarray
    axis: np.ndarray
    jrot: np.ndarray
    jpos: np.ndarray
    #: per robot geometry: its joint, placement, bounding-sphere centre and radius, kind, half extents
    g_joint: np.ndarray
    g_rot: np.ndarray
    g_pos: np.ndarray
    g_centre: np.ndarray
    g_rad: np.ndarray
    g_kind: np.ndarray
    g_half: np.ndarray
    #: covering spheres: geometry, local centre, radius; each geometry's range [s_lo, s_hi)
    s_geom: np.ndarray
    s_local: np.ndarray
    s_rad: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    #: obstacles (in the root frame): kind, rotation, position, half extents, radius (padded)
    o_kind: np.ndarray
    o_rot: np.ndarray
    o_pos: np.ndarray
    o_half: np.ndarray
    o_rad: np.ndarray
    #: scene pairs: robot geometry, obstacle, speed bound
    sp_g: np.ndarray
    sp_o: np.ndarray
    sp_l: np.ndarray
    #: self pairs: the two geometries, speed bound
    pp_g: np.ndarray
    pp_h: np.ndarray
    pp_l: np.ndarray
    #: [certify tolerance, self margin, horizon steps, refresh ahead, jump fraction, jump ahead,
    #: skip fraction]
    margins: np.ndarray
    #: per robot geometry: (radius, half length, 1) of a cylinder or capsule, (radius, 0, 1) of a
    #: sphere, zeros otherwise (its exact distance shape)
    cap: np.ndarray
    #: per planning coordinate speed vectors of the scene and self pairs
    sp_r: np.ndarray
    pp_r: np.ndarray
    #: per robot geometry: 1 when it only translates (its swept box is exact)
    g_trans: np.ndarray

    def contiguous(self) -> CertificateModel:
        """This model with every array contiguous (what the kernels need)."""
        return CertificateModel(*(np.ascontiguousarray(a) for a in self))


__all__ = ["CertificateModel"]

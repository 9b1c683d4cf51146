"""Collision checking: the checker, its backends and kernels, motion bounds, certified motions.

Modules: ``checker`` (:class:`CollisionChecker`, :class:`CollisionOptions`, :class:`MotionBounds`),
``fcl_backend`` (the python-fcl backend; kernels in ``_fcl_kernels``), ``selfcollision`` (MoveIt
Setup Assistant's self-collision matrix), ``certificate`` (the compiled free-space certificate;
kernels in ``_fk_kernels`` and ``_motion_kernels``), ``motions`` (:class:`CertifiedMotions`, motion
checks through the certificate), ``rule`` (:class:`MotionRule`: the one code that turns a
motion into the checked states).

Importing this package is light: the names below are loaded on first use (PEP 562), so
``import ahmp_ompl.collision`` loads neither coal, pinocchio nor numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public names and the submodule each comes from (loaded on first use).
_LAZY: dict[str, str] = {
    "BACKENDS": "checker",
    "BOUND_SKIP_TOLERANCE": "checker",
    "CERTIFIED_STEP_SAFETY": "checker",
    "DEFAULT_PADDING": "checker",
    "DEFAULT_SELF_PADDING": "checker",
    "SELF_PAIR_MODES": "checker",
    "CollisionChecker": "checker",
    "CollisionOptions": "checker",
    "MotionBounds": "checker",
    "is_octree": "fcl_backend",
    "CertifiedMotions": "motions",
    "COUNT_EPSILON": "rule",
    "DEFAULT_MOTION_RESOLUTION": "rule",
    "MotionRule": "rule",
    "FreeSpaceCertificate": "certificate",
}

if TYPE_CHECKING:
    from .certificate import FreeSpaceCertificate
    from .checker import (
        BACKENDS,
        BOUND_SKIP_TOLERANCE,
        CERTIFIED_STEP_SAFETY,
        DEFAULT_PADDING,
        DEFAULT_SELF_PADDING,
        SELF_PAIR_MODES,
        CollisionChecker,
        CollisionOptions,
        MotionBounds,
    )
    from .fcl_backend import is_octree
    from .motions import CertifiedMotions
    from .rule import COUNT_EPSILON, DEFAULT_MOTION_RESOLUTION, MotionRule


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "BACKENDS",
    "BOUND_SKIP_TOLERANCE",
    "CERTIFIED_STEP_SAFETY",
    "COUNT_EPSILON",
    "DEFAULT_MOTION_RESOLUTION",
    "DEFAULT_PADDING",
    "DEFAULT_SELF_PADDING",
    "SELF_PAIR_MODES",
    "CertifiedMotions",
    "CollisionChecker",
    "CollisionOptions",
    "FreeSpaceCertificate",
    "MotionBounds",
    "MotionRule",
    "is_octree",
]

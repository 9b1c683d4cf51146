"""The :class:`Fingerprint` of a planning problem that a store's experience belongs to, and
the tolerances its comparison allows."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import StoreError

#: Absolute tolerance on the planning-space bounds in :meth:`Fingerprint.mismatch` (radians or
#: metres): bounds go through float text in URDF/JSON round trips, so exact equality is too strict.
BOUNDS_ATOL = 1e-9

#: Relative tolerance on the motion-validity resolution in :meth:`Fingerprint.mismatch`.
RESOLUTION_RTOL = 1e-9


@dataclass(frozen=True)
class Fingerprint:
    """What a store's experience is valid for; a store refuses a problem with another one.

    Attributes:
        format_version: store layout version, :data:`FORMAT_VERSION`.
        package_version: ``ahmp_ompl.__version__`` that wrote the store (recorded; a mismatch only
            logs a warning).
        robot_hash: sha256 hex digest of the URDF text, ``None`` for plain OMPL problems.
        joint_names: names of the planning coordinates, in order.
        lower, upper: bounds of the planning space (same length; rad or m).
        resolution: motion-validity resolution, the joint-space step of edge checks (> 0).

    Sequences are converted to tuples (of ``str`` / ``float``), so numpy arrays may be passed.
    """

    format_version: int
    package_version: str
    robot_hash: str | None
    joint_names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    resolution: float

    def __post_init__(self) -> None:
        try:
            set_ = object.__setattr__
            set_(self, "format_version", int(self.format_version))
            set_(self, "package_version", str(self.package_version))
            if self.robot_hash is not None:
                set_(self, "robot_hash", str(self.robot_hash))
            set_(self, "joint_names", tuple(str(n) for n in self.joint_names))
            set_(self, "lower", tuple(float(x) for x in self.lower))
            set_(self, "upper", tuple(float(x) for x in self.upper))
            set_(self, "resolution", float(self.resolution))
        except (TypeError, ValueError) as exc:
            raise StoreError(f"invalid fingerprint field: {exc}") from exc
        if len(self.lower) != len(self.upper):
            raise StoreError(
                f"fingerprint bounds differ in length: {len(self.lower)} lower, "
                f"{len(self.upper)} upper"
            )
        if any(math.isnan(x) for x in self.lower + self.upper):
            raise StoreError("fingerprint bounds contain NaN")
        if not (math.isfinite(self.resolution) and self.resolution > 0.0):
            raise StoreError(
                f"fingerprint resolution must be finite and > 0, got {self.resolution}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (lists for the tuples)."""
        return {
            "format_version": self.format_version,
            "package_version": self.package_version,
            "robot_hash": self.robot_hash,
            "joint_names": list(self.joint_names),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "resolution": self.resolution,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Fingerprint:
        """Inverse of :meth:`to_dict`; missing keys raise :class:`StoreError` naming them."""
        names = (
            "format_version", "package_version", "robot_hash", "joint_names", "lower",
            "upper", "resolution",
        )
        if not isinstance(d, Mapping):
            raise StoreError(f"a fingerprint must be a mapping, got {type(d).__name__}")
        missing = [n for n in names if n not in d]
        if missing:
            raise StoreError(f"fingerprint lacks {missing}; present: {sorted(d)}")
        return cls(**{n: d[n] for n in names})

    def mismatch(self, other: Fingerprint) -> list[str]:
        """Human-readable differences of the compared fields; ``self`` is the store's fingerprint.

        Compared: ``format_version``, ``robot_hash``, ``joint_names``, ``lower`` / ``upper``
        (absolute tolerance :data:`BOUNDS_ATOL`) and ``resolution`` (relative tolerance
        :data:`RESOLUTION_RTOL`). ``package_version`` is not compared. Each entry reads
        ``"<field>: store has <value>, this problem has <value>"``; an empty list means compatible.
        """
        out: list[str] = []

        def differ(name: str, mine: Any, theirs: Any, note: str = "") -> None:
            out.append(f"{name}: store has {mine!r}, this problem has {theirs!r}{note}")

        if self.format_version != other.format_version:
            differ("format_version", self.format_version, other.format_version)
        if self.robot_hash != other.robot_hash:
            differ("robot_hash", self.robot_hash, other.robot_hash)
        if self.joint_names != other.joint_names:
            differ("joint_names", list(self.joint_names), list(other.joint_names))
        for name in ("lower", "upper"):
            mine, theirs = getattr(self, name), getattr(other, name)
            if len(mine) != len(theirs):
                differ(name, list(mine), list(theirs), f" (length {len(mine)} vs {len(theirs)})")
                continue
            bad = [i for i, (a, b) in enumerate(zip(mine, theirs, strict=True))
                   if not (a == b or abs(a - b) <= BOUNDS_ATOL)]
            if bad:
                labels = [self.joint_names[i] if i < len(self.joint_names) else f"#{i}"
                          for i in bad]
                differ(name, list(mine), list(theirs), f" (differs at {', '.join(labels)})")
        a, b = self.resolution, other.resolution
        if abs(a - b) > RESOLUTION_RTOL * max(abs(a), abs(b)):
            differ("resolution", a, b)
        return out


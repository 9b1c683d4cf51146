"""Typed exception hierarchy of ahmp_ompl.

Every error raised on purpose by the library derives from :class:`AHMPError`, so callers can
catch one type. Messages name the offending item and, where there is a finite set of valid
choices (joints, links, backends), list them.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


def _listing(items: Iterable[str], limit: int = 40) -> str:
    items = list(items)
    shown = ", ".join(items[:limit])
    if len(items) > limit:
        shown += f", ... ({len(items) - limit} more)"
    return shown


class AHMPError(Exception):
    """Base class of every error raised by ahmp_ompl."""


class InputError(AHMPError, ValueError):
    """Bad user input: a malformed file, an unknown name, a value out of range."""


class RobotModelError(InputError):
    """The URDF cannot be loaded or does not describe a usable robot."""


class UnknownNameError(InputError, KeyError):
    """A joint, link or frame name that does not exist; the message lists the ones that do."""

    def __init__(self, kind: str, name: str, available: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.available = list(available)
        super().__init__(f"unknown {kind} {name!r}; available: {_listing(self.available)}")

    def __str__(self) -> str:  # KeyError would quote the whole message otherwise
        return str(self.args[0])


class SceneError(InputError):
    """A scene file is malformed; the message names the file, the entry and the field."""


class ConfigurationError(InputError):
    """A configuration has the wrong size, is not finite, is outside the limits or collides."""


class UnreachableGoalError(InputError):
    """An end-effector position goal has no collision-free inverse-kinematics solution."""


class OptionsError(InputError):
    """An options dataclass got an invalid value; the message states the allowed range."""


class PlanningError(AHMPError):
    """Planning failed in a way that is not a plain 'no solution found' status."""


class RoadmapBuildError(PlanningError):
    """A sharded roadmap build failed on a worker: its set-up (another code version or robot
    file on that node), one block's validation, or the worker process lost; the message names
    the block and the worker."""


class StoreError(AHMPError):
    """The experience store cannot be read or written."""


class StoreDamagedError(StoreError):
    """The store file is damaged (corrupt SQLite pages, a checksum or array check failed, a
    table is missing); the message names the file, the damage and how to rebuild it."""


class FingerprintMismatchError(StoreError):
    """The store was made for another robot, joint set, scene family or format version."""


class TrajectoryError(AHMPError):
    """Time parameterization failed; the message names the segment and the joint."""


class LimitsError(TrajectoryError, InputError):
    """Invalid kinematic limits (zero, negative, NaN or missing) were given."""


class ViewerError(AHMPError):
    """The 3D viewer cannot run: viser is not installed, no headless browser was found for a
    screenshot, or the page did not load or render in time; the message says what to install or try."""


class BenchTaskError(AHMPError):
    """One or more benchmark tasks failed (raised, on a worker or by losing it); the message
    names each failed task and its error. The other tasks' results were still collected:
    ``result`` holds them (a :class:`~ahmp_ompl.bench.runner.BenchResult` whose ``failed``
    names the failed tasks), to be written out and completed with ``ahmp bench --resume``."""

    def __init__(self, message: str, result: Any = None) -> None:
        super().__init__(message)
        self.result = result

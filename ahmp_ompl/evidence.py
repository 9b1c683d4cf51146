"""Evidence and outcomes of a real system, read from files: the sensor log that becomes the
Bayesian network's evidence (``ahmp plan --evidence-file``) and the execution outcomes that teach
a stored network (``ahmp record``).

**Evidence log** (CSV with a header row, or JSON: a list of objects or ``{"readings": [...]}``):
a time series of ``current`` (m/s; also ``current_speed``), ``visibility`` (0..1) and ``skerr``
(m; also ``station_keeping_error``), optionally ``time`` (s, increasing). A reading may leave a
field empty: the last value given before it holds (a sensor that did not report). The evidence is
the latest reading, or with a ``window`` (s, needs ``time``) the mean of each field over the
readings within ``window`` of the last one.

**Outcomes** (CSV or JSON, ``{"outcomes": [...]}`` or a list): one execution per row with
``primitive`` (the cached primitive id ``ahmp plan --json`` reported as ``primitive_id``),
``success`` (true/false, 1/0, yes/no, success/fail), the readings at execution time (``current``,
``visibility``, ``skerr``; a row without one takes calm, clear water: current 0 m/s, visibility 1,
skerr 0 m, and ``ahmp record`` says which rows did) and optionally ``tracking_error`` (the
measured tracking error, same units as clearance).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .belief import Observation
from .errors import InputError

__all__ = ["READING_DEFAULTS", "READING_KEYS", "Outcome", "evidence_from_log", "read_outcomes", "read_readings"]

#: Accepted column names of a reading and the :class:`Observation` field each sets.
READING_KEYS: Mapping[str, str] = {
    "current": "current_speed",
    "current_speed": "current_speed",
    "visibility": "visibility",
    "skerr": "station_keeping_error",
    "station_keeping_error": "station_keeping_error",
}
_FIELDS = ("current_speed", "visibility", "station_keeping_error")
#: The value an outcome row's missing reading takes (calm, clear water: :class:`Observation`'s
#: defaults), by its short column name; ``ahmp record`` says which rows used them.
READING_DEFAULTS: Mapping[str, float] = {"current": 0.0, "visibility": 1.0, "skerr": 0.0}
_SHORT = {"current_speed": "current", "visibility": "visibility", "station_keeping_error": "skerr"}
_TRUE = {"true", "1", "yes", "success", "ok"}
_FALSE = {"false", "0", "no", "fail", "failure"}


def _rows(path: Path, list_key: str) -> list[dict[str, Any]]:
    """Rows of a CSV (by header) or JSON file (a list, or a mapping holding ``list_key``)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from exc
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON: {exc}") from None
        rows = doc.get(list_key) if isinstance(doc, dict) else doc
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise InputError(f"{path}: expected a list of objects (or a mapping with '{list_key}')")
        return [{str(k).strip().lower(): v for k, v in r.items()} for r in rows]
    reader = csv.DictReader(text.splitlines())
    if reader.fieldnames is None:
        raise InputError(f"{path}: empty file (a CSV needs a header row)")
    return [{str(k).strip().lower(): v for k, v in r.items() if k is not None} for r in reader]


def _number(value: Any, what: str) -> float | None:
    """A finite number, ``None`` for an empty cell; :class:`InputError` naming ``what`` otherwise."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if isinstance(value, bool):
        raise InputError(f"{what} must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} is not a number: {value!r}") from None
    if not math.isfinite(out):
        raise InputError(f"{what} must be finite, got {value!r}")
    return out


def read_readings(path: str | Path) -> tuple[np.ndarray | None, np.ndarray]:
    """The readings of an evidence log: times (n,) or ``None`` (no ``time`` column) and values
    (n, 3) in the order current speed, visibility, station-keeping error (held forward where a
    reading leaves a field empty; calm, clear defaults before the first value)."""
    p = Path(path)
    rows = _rows(p, "readings")
    if not rows:
        raise InputError(f"{p}: no readings")
    known = set(READING_KEYS) | {"time"}
    unknown = sorted({k for r in rows for k in r} - known)
    if unknown:
        raise InputError(f"{p}: unknown columns {unknown}; valid: time, {', '.join(READING_KEYS)}")
    if not any(k in READING_KEYS for r in rows for k in r):
        raise InputError(f"{p}: no reading columns; expected some of {', '.join(READING_KEYS)}")
    defaults = Observation()
    current = [defaults.current_speed, defaults.visibility, defaults.station_keeping_error]
    values, times = [], []
    has_time = any(r.get("time") not in (None, "") for r in rows)
    for n, r in enumerate(rows, 1):
        for key, field in READING_KEYS.items():
            v = _number(r.get(key), f"{p}: reading {n}, {key}")
            if v is not None:
                current[_FIELDS.index(field)] = v
        try:
            Observation(*current)  # range checks with the field named
        except InputError as exc:
            raise InputError(f"{p}: reading {n}: {exc}") from None
        values.append(list(current))
        if has_time:
            t = _number(r.get("time"), f"{p}: reading {n}, time")
            if t is None:
                raise InputError(f"{p}: reading {n} has no time (the other readings have one)")
            times.append(t)
    if has_time and any(b <= a for a, b in zip(times[:-1], times[1:], strict=True)):
        raise InputError(f"{p}: times must be strictly increasing")
    return (np.array(times) if has_time else None), np.array(values)


def evidence_from_log(path: str | Path, window: float | None = None) -> Observation:
    """The evidence of an evidence log: its latest reading, or with ``window`` (s, > 0) the mean
    over the readings within ``window`` of the last one (the log needs a ``time`` column)."""
    times, values = read_readings(path)
    if window is None:
        return Observation(*values[-1])
    if not (math.isfinite(window) and window > 0):
        raise InputError(f"the evidence window must be a positive number of seconds, got {window}")
    if times is None:
        raise InputError(f"{path}: a window mean needs a 'time' column")
    keep = times >= times[-1] - window
    return Observation(*values[keep].mean(axis=0))


@dataclass(frozen=True)
class Outcome:
    """One execution outcome of a cached primitive (a row of an outcomes file); ``defaulted``
    names the readings the row did not give (they take :data:`READING_DEFAULTS`)."""

    primitive: int
    success: bool
    observation: Observation
    tracking_error: float | None = None
    defaulted: tuple[str, ...] = ()


def _bool(value: Any, what: str) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise InputError(f"{what} must be true/false (1/0, yes/no, success/fail), got {value!r}")


def read_outcomes(path: str | Path) -> list[Outcome]:
    """The outcomes of an outcomes file (module docstring), every row checked."""
    p = Path(path)
    rows = _rows(p, "outcomes")
    if not rows:
        raise InputError(f"{p}: no outcomes")
    known = set(READING_KEYS) | {"primitive", "success", "tracking_error", "time"}
    unknown = sorted({k for r in rows for k in r} - known)
    if unknown:
        raise InputError(f"{p}: unknown columns {unknown}; valid: {', '.join(sorted(known))}")
    out: list[Outcome] = []
    for n, r in enumerate(rows, 1):
        where = f"{p}: outcome {n}"
        pid = _number(r.get("primitive"), f"{where}, primitive")
        if pid is None or pid != int(pid) or pid < 0:
            raise InputError(f"{where}: primitive must be a primitive id (an integer >= 0), got {r.get('primitive')!r}")
        if r.get("success") in (None, ""):
            raise InputError(f"{where}: success is missing")
        values: dict[str, float] = {}
        for key, field in READING_KEYS.items():
            v = _number(r.get(key), f"{where}, {key}")
            if v is not None:
                values[field] = v
        te = _number(r.get("tracking_error"), f"{where}, tracking_error")
        if te is not None and te < 0:
            raise InputError(f"{where}: tracking_error must be >= 0, got {te}")
        try:
            obs = Observation(**values)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
        missing = tuple(_SHORT[f] for f in _FIELDS if f not in values)
        out.append(Outcome(int(pid), _bool(r["success"], f"{where}, success"), obs, te, missing))
    return out

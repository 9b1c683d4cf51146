"""The whole result of an ``ahmp bench`` run as plain data: ``bench_result.json`` in the output
folder, read back by ``ahmp bench --rewrite`` to re-write the outputs without re-running.

The file is JSON (``NaN`` / ``Infinity`` tokens for non-finite numbers, as Python's ``json``
writes them, so a result reads back exactly) and reading it runs no code: it is parsed with
:func:`json.loads` and turned into the result's dataclasses field by field, so a folder received
from someone else is as safe to ``--rewrite`` as any JSON file. Results of earlier versions were
pickled (``bench_result.pkl``); such a file is refused, never unpickled (unpickling runs whatever
code the file names).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..results import Source, Status
from .config import BenchConfig
from .protocols import DisturbanceRun, Fig6Run, Table1Test
from .records import Leg
from .runner import BenchResult

__all__ = ["LEGACY_RESULT_PICKLE", "RESULT_FILE", "RESULT_FORMAT", "load_result", "result_from_dict",
           "result_to_dict", "save_result"]

#: File in which :func:`save_result` writes the whole result (``ahmp bench --rewrite`` reads it).
RESULT_FILE = "bench_result.json"
#: Version of the file's layout (``format`` key); another version is refused with a message.
RESULT_FORMAT = 1
#: The pickled result of versions before :data:`RESULT_FORMAT` 1: never opened.
LEGACY_RESULT_PICKLE = "bench_result.pkl"


def _plain(obj: Any) -> Any:
    """``obj`` as JSON values (enums as their strings, tuples as lists), floats kept as they are."""
    if isinstance(obj, Status | Source):
        return obj.value
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _leg_dict(leg: Leg) -> dict[str, Any]:
    return {f.name: _plain(getattr(leg, f.name)) for f in fields(leg) if f.name != "path"}


def result_to_dict(result: BenchResult) -> dict[str, Any]:
    """The JSON document of ``result`` (waypoints are not kept: results hold digests)."""
    return {
        "format": RESULT_FORMAT,
        "config": _plain(asdict(result.config)),
        "seed": result.seed, "jobs": result.jobs, "wall_time_s": result.wall_time_s,
        "machine": _plain(result.machine), "command": result.command,
        "task_times": _plain(result.task_times), "executor": result.executor,
        "task_workers": _plain(result.task_workers), "failed": _plain(result.failed),
        "fig6": [{**{f.name: _plain(getattr(r, f.name)) for f in fields(r) if f.name != "legs"},
                  "legs": {p: [_leg_dict(leg) for leg in ls] for p, ls in r.legs.items()}} for r in result.fig6],
        "table1": [_plain(asdict(t)) for t in result.table1],
        "disturbance": [_plain(asdict(d)) for d in result.disturbance],
    }


def _tuples(v: Any) -> Any:
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def _mapping(doc: Any, what: str) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise ValueError(f"{what} must be an object, got {type(doc).__name__}")
    return doc


def _config(doc: Any) -> BenchConfig:
    d = dict(_mapping(doc, "config"))
    tupled = {f.name for f in fields(BenchConfig) if isinstance(f.default, tuple)}
    return BenchConfig(**{k: _tuples(v) if k in tupled else v for k, v in d.items()})


def _float(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"expected a number, got {v!r}")
    return float(v)


def _leg(doc: Any) -> Leg:
    d = dict(_mapping(doc, "leg"))
    d["status"] = Status(d["status"])
    d["source"] = None if d.get("source") is None else Source(d["source"])
    for key in ("time_s", "length", "cost"):
        if key in d:
            d[key] = _float(d[key])
    return Leg(**d)


def _fig6(doc: Any) -> Fig6Run:
    d = dict(_mapping(doc, "fig6 run"))
    legs = _mapping(d.pop("legs"), "fig6 legs")
    return Fig6Run(**d, legs={str(p): [_leg(x) for x in ls] for p, ls in legs.items()})


def _disturbance(doc: Any) -> DisturbanceRun:
    d = dict(_mapping(doc, "disturbance run"))
    sources = _mapping(d.pop("sources"), "disturbance sources")
    return DisturbanceRun(**d, sources={p: [None if s is None else Source(s) for s in ls] for p, ls in sources.items()})


def result_from_dict(doc: Any) -> BenchResult:
    """The :class:`BenchResult` of a :func:`result_to_dict` document.

    Raises:
        ValueError, KeyError, TypeError: the document is not a result of :data:`RESULT_FORMAT`
            (:func:`load_result` turns them into an :class:`InputError` naming the file).
    """
    d = dict(_mapping(doc, "the document"))
    fmt = d.pop("format", None)
    if fmt != RESULT_FORMAT:
        raise ValueError(f"format {fmt!r}, this ahmp_ompl reads format {RESULT_FORMAT}")
    return BenchResult(
        config=_config(d.pop("config")),
        fig6=[_fig6(x) for x in d.pop("fig6")],
        table1=[Table1Test(**_mapping(x, "table1 test")) for x in d.pop("table1")],
        disturbance=[_disturbance(x) for x in d.pop("disturbance")],
        **d,
    )


def save_result(result: BenchResult, out_dir: str | os.PathLike[str]) -> Path:
    """Write :data:`RESULT_FILE` into ``out_dir`` (atomically) and return its path."""
    path = Path(out_dir) / RESULT_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(result_to_dict(result), indent=1, allow_nan=True), encoding="utf-8")
    os.replace(tmp, path)
    return path


def load_result(out_dir: str | os.PathLike[str]) -> BenchResult:
    """The :class:`BenchResult` that :func:`save_result` wrote into ``out_dir`` (to re-write the
    outputs, e.g. after a change of the summary's layout, without re-running). Runs no code from
    the file (module docstring).

    Raises:
        InputError: no result file, a pickled result of an older version (refused, not opened),
            or a file that is not a result of this format; the message names the file.
    """
    folder = Path(out_dir)
    path = folder / RESULT_FILE
    if not path.is_file():
        legacy = folder / LEGACY_RESULT_PICKLE
        if legacy.is_file():
            raise InputError(
                f"{legacy} is a pickled result of an older ahmp_ompl; it is not opened (unpickling a file "
                f"can run any code it names): re-run 'ahmp bench --out {out_dir}' to write {RESULT_FILE}"
            )
        raise InputError(f"no {RESULT_FILE} in {out_dir} (run 'ahmp bench --out {out_dir}' first)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from exc
    try:
        return result_from_dict(json.loads(text))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not a readable bench result (not JSON: {exc}); "
                         "re-run 'ahmp bench' without --rewrite") from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{path} is not a readable bench result ({type(exc).__name__}: {exc}); "
                         "re-run 'ahmp bench' without --rewrite") from None

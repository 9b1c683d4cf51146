"""Experience store: one SQLite file per robot + scene family holding everything AHMP learns.

The file keeps the PRM roadmap arrays, the Heuristic Motion Space (HMS) of Buchholz et al.,
"Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater Manipulation"
(IROS 2025, arXiv:2507.14099), the Bayesian network's CPD counts, free-form metadata, an outcome
log and a :class:`Fingerprint` of the planning problem the experience belongs to (format version,
package version, URDF hash, planning joint names and bounds, motion-validity resolution).

Guarantees:

* **Fingerprinted.** Opening a store with a fingerprint that differs in any compared field raises
  :class:`~ahmp_ompl.errors.FingerprintMismatchError` naming the file and every differing field
  with both values. A different package version only logs a warning.
* **Transactional.** Every write method is one SQLite transaction (``BEGIN IMMEDIATE`` ...
  ``COMMIT``); :meth:`ExperienceStore.transaction` groups several. The rollback journal
  (``journal_mode=DELETE``, ``synchronous=FULL``) makes a crash or power loss mid-write leave the
  previous committed state; the next opener rolls the hot journal back. A rollback journal rather
  than WAL keeps the store a single file between sessions (easy to copy) and lets
  :meth:`ExperienceStore.read_fingerprint` work on read-only media.
* **Self-describing.** ``PRAGMA application_id`` marks the file as an AHMP store and
  ``PRAGMA user_version`` holds :data:`FORMAT_VERSION`; arrays are ``.npy`` bytes
  (``allow_pickle=False``), everything else JSON (``NaN``/``Infinity`` tokens allowed, as Python's
  :mod:`json` writes them).

Schema of format version 1::

    info(key TEXT PRIMARY KEY, value TEXT)       -- JSON: fingerprint, created, updated,
                                                 --       roadmap_meta, belief
    meta(key TEXT PRIMARY KEY, value TEXT)       -- JSON: user metadata (set_meta/get_meta)
    roadmap_array(name TEXT PRIMARY KEY, dtype TEXT, shape TEXT, data BLOB)   -- .npy bytes
    hms(id = 0, dim, alpha, next_pid, weights BLOB)                   -- header + weights .npy
    hms_primitive(pid INTEGER PRIMARY KEY, waypoints BLOB, vertex_ids BLOB, world_version,
                  created, length, energy, duration, min_clearance, uses, successes,
                  failures, extra TEXT)                               -- one row per primitive
    outcome(id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL, record TEXT)
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import math
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FingerprintMismatchError, StoreError

logger = logging.getLogger(__name__)

#: Version of the file layout described in the module docstring; bump on incompatible change.
FORMAT_VERSION: int = 1

#: ``PRAGMA application_id`` of an AHMP store: the ASCII bytes "AHMP" as a big-endian int32.
APPLICATION_ID = 0x41484D50

#: Seconds a connection waits for another process's write lock before failing (SQLite busy
#: timeout). Long enough for a large HMS save by another planner process.
BUSY_TIMEOUT_S = 30.0

#: Absolute tolerance on the planning-space bounds in :meth:`Fingerprint.mismatch` (radians or
#: metres): bounds go through float text in URDF/JSON round trips, so exact equality is too strict.
BOUNDS_ATOL = 1e-9

#: Relative tolerance on the motion-validity resolution in :meth:`Fingerprint.mismatch`.
RESOLUTION_RTOL = 1e-9

#: Keys that :meth:`ExperienceStore.outcomes` adds to every record (so a record may not hold them).
OUTCOME_RESERVED_KEYS = ("id", "timestamp")

_SCHEMA = """
CREATE TABLE info (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE roadmap_array (
    name TEXT PRIMARY KEY, dtype TEXT NOT NULL, shape TEXT NOT NULL, data BLOB NOT NULL
);
CREATE TABLE hms (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    dim INTEGER NOT NULL, alpha REAL, next_pid INTEGER NOT NULL, weights BLOB NOT NULL
);
CREATE TABLE hms_primitive (
    pid INTEGER PRIMARY KEY,
    waypoints BLOB NOT NULL, vertex_ids BLOB NOT NULL,
    world_version INTEGER NOT NULL, created REAL,
    length REAL, energy REAL, duration REAL, min_clearance REAL,
    uses INTEGER NOT NULL, successes INTEGER NOT NULL, failures INTEGER NOT NULL,
    extra TEXT NOT NULL
);
CREATE TABLE outcome (
    id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL NOT NULL, record TEXT NOT NULL
);
"""

_TABLES = frozenset({"info", "meta", "roadmap_array", "hms", "hms_primitive", "outcome"})

#: Float and int columns of ``hms_primitive`` besides the arrays (SQLite REAL keeps +-inf; NaN
#: becomes NULL and is read back as NaN).
_PRIM_FLOATS = ("created", "length", "energy", "duration", "min_clearance")
_PRIM_INTS = ("world_version", "uses", "successes", "failures")
_PRIM_COLUMNS = ("pid", "waypoints", "vertex_ids", *_PRIM_INTS, *_PRIM_FLOATS, "extra")
_PRIM_KNOWN = frozenset(_PRIM_COLUMNS) - {"extra"}

_WEIGHTS_DTYPE = np.dtype([("pid", "<i8"), ("weight", "<f8")])


# --------------------------------------------------------------------------------------------
# Fingerprint
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Encoding helpers
# --------------------------------------------------------------------------------------------


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def _dumps(value: Any, what: str) -> str:
    try:
        return json.dumps(value, default=_json_default, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} is not JSON-serialisable: {exc}") from exc


def _loads(text: str, what: str) -> Any:
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"stored {what} is not valid JSON: {exc}") from exc


def _npy(array: Any, what: str) -> bytes:
    buf = io.BytesIO()
    try:
        np.save(buf, np.asarray(array), allow_pickle=False)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} cannot be stored as .npy without pickling: {exc}") from exc
    return buf.getvalue()


def _unnpy(data: bytes, what: str) -> np.ndarray:
    try:
        return np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise StoreError(f"stored {what} is not a valid .npy array: {exc}") from exc


def _float(value: float | None) -> float:
    return math.nan if value is None else float(value)


# --------------------------------------------------------------------------------------------
# The store
# --------------------------------------------------------------------------------------------


class ExperienceStore:
    """An open experience store file (see the module docstring).

    Args:
        path: the SQLite file; created (with ``fingerprint``) when missing or empty.
        fingerprint: the fingerprint of the current planning problem.
        create: when False, a missing file raises :class:`StoreError` instead of being created.

    Raises:
        FingerprintMismatchError: the file was made for another problem (the message names the
            file and every differing field with both values).
        StoreError: the file is not SQLite, is a foreign SQLite database, is malformed, its parent
            directory does not exist, or it is missing and ``create`` is False.

    Attributes:
        path: the file.
        fingerprint: the fingerprint stored in the file.

    A store object is used from the thread that opened it (SQLite's default check).
    """

    path: Path
    fingerprint: Fingerprint

    def __init__(
        self, path: str | os.PathLike[str], fingerprint: Fingerprint, *, create: bool = True
    ) -> None:
        self.path = Path(path)
        self._conn: sqlite3.Connection | None = None
        self._depth = 0
        self._dirty = False
        if self.path.is_dir():
            raise StoreError(f"experience store {self.path} is a directory, not a file")
        exists = self.path.exists()
        if not exists:
            if not create:
                raise StoreError(f"experience store {self.path} does not exist (create=False)")
            if not self.path.parent.is_dir():
                raise StoreError(
                    f"cannot create experience store {self.path}: directory "
                    f"{self.path.parent} does not exist"
                )
        conn = _connect(self.path, "rwc" if create else "rw")
        try:
            self._conn = conn
            self._setup()
            self.fingerprint = self._open_or_init(fingerprint)
        except BaseException:
            self._conn = None
            conn.close()
            raise
        logger.debug("opened experience store %s", self.path)

    # ---------------------------------------------------------------- opening

    def _setup(self) -> None:
        conn = self._connection()
        with self._errors("read the file"):
            conn.execute("PRAGMA journal_mode=DELETE").fetchone()
            conn.execute("PRAGMA synchronous=FULL")

    def _open_or_init(self, fingerprint: Fingerprint) -> Fingerprint:
        conn = self._connection()
        with self._errors("read the file"):
            kind = _classify(conn)
        if kind == "empty":
            with self.transaction():
                kind = _classify(conn)  # another process may have initialised it meanwhile
                if kind == "empty":
                    self._init_schema(fingerprint)
                    logger.info("created experience store %s", self.path)
                    return fingerprint
        if kind == "foreign":
            raise StoreError(
                f"{self.path} is an SQLite database but not an ahmp_ompl experience store "
                f"(application_id is not {APPLICATION_ID:#x}); choose another file"
            )
        with self._errors("read the fingerprint"):
            stored = _read_fingerprint(conn, self.path, fingerprint)
        diffs = stored.mismatch(fingerprint)
        if diffs:
            raise FingerprintMismatchError(
                f"experience store {self.path} was made for a different planning problem: "
                + "; ".join(diffs)
                + ". Use another store file for this problem, or delete this one."
            )
        if stored.package_version != fingerprint.package_version:
            logger.warning(
                "experience store %s was written by ahmp_ompl %s; this is %s",
                self.path, stored.package_version, fingerprint.package_version,
            )
        return stored

    def _init_schema(self, fingerprint: Fingerprint) -> None:
        conn = self._connection()
        for statement in _SCHEMA.split(";"):
            if statement.strip():
                conn.execute(statement)
        now = time.time()
        self._put_info("fingerprint", fingerprint.to_dict())
        self._put_info("created", now)
        conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        conn.execute(f"PRAGMA user_version = {int(fingerprint.format_version)}")
        self._dirty = True

    @staticmethod
    def read_fingerprint(path: str | os.PathLike[str]) -> Fingerprint:
        """The fingerprint stored in ``path``, read without taking a write lock or creating it.

        The file is opened read-only. Only when a crashed writer left a hot journal, which a
        read-only connection cannot roll back, is it reopened read-write (no create) so SQLite
        restores the last committed state; nothing else is written.

        Raises:
            StoreError: the file is missing, not SQLite, not an AHMP store, or malformed.
        """
        p = Path(path)
        if not p.is_file():
            raise StoreError(f"experience store {p} does not exist")
        try:
            return _fingerprint_of(p, "ro")
        except sqlite3.Error as exc:
            if not (isinstance(exc, sqlite3.OperationalError) and "readonly" in str(exc)):
                raise StoreError(_describe(p, "read the fingerprint", exc)) from exc
            logger.info("%s has a hot journal (a writer crashed); rolling it back", p)
        try:
            return _fingerprint_of(p, "rw")
        except sqlite3.Error as exc:
            raise StoreError(_describe(p, "read the fingerprint", exc)) from exc

    # ---------------------------------------------------------------- plumbing

    def _connection(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"experience store {self.path} is closed")
        return self._conn

    @contextlib.contextmanager
    def _errors(self, action: str) -> Iterator[None]:
        try:
            yield
        except sqlite3.Error as exc:
            raise StoreError(_describe(self.path, action, exc)) from exc

    @contextlib.contextmanager
    def transaction(self) -> Iterator[None]:
        """Group writes atomically: ``BEGIN IMMEDIATE`` ... ``COMMIT``, ``ROLLBACK`` on exception.

        Nested use is allowed; an inner block is a no-op (the outermost block commits or rolls
        back everything, so an exception caught *inside* the outer block does not undo the inner
        block's writes).
        """
        conn = self._connection()
        if self._depth > 0:
            self._depth += 1
            try:
                yield
            finally:
                self._depth -= 1
            return
        with self._errors("begin a transaction"):
            conn.execute("BEGIN IMMEDIATE")
        self._depth = 1
        self._dirty = False
        try:
            yield
        except BaseException:
            self._depth = 0
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise
        try:
            with self._errors("commit"):
                if self._dirty:
                    self._put_info("updated", time.time())
                conn.execute("COMMIT")
        except BaseException:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise
        finally:
            self._depth = 0

    @contextlib.contextmanager
    def _write(self, action: str) -> Iterator[sqlite3.Connection]:
        conn = self._connection()
        with self.transaction(), self._errors(action):
            yield conn
            self._dirty = True

    def _put_info(self, key: str, value: Any) -> None:
        self._connection().execute(
            "INSERT OR REPLACE INTO info(key, value) VALUES (?, ?)", (key, _dumps(value, key))
        )

    def _get_info(self, key: str) -> Any:
        with self._errors(f"read {key}"):
            row = self._connection().execute(
                "SELECT value FROM info WHERE key = ?", (key,)
            ).fetchone()
        return None if row is None else _loads(row[0], key)

    # ---------------------------------------------------------------- roadmap

    def has_roadmap(self) -> bool:
        """Whether a roadmap was saved."""
        with self._errors("read the roadmap"):
            row = self._connection().execute(
                "SELECT 1 FROM info WHERE key = 'roadmap_meta'"
            ).fetchone()
        return row is not None

    def save_roadmap(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        """Replace the roadmap: named arrays (as ``.npy`` bytes) and a JSON metadata dict."""
        rows = []
        for name, array in arrays.items():
            if not isinstance(name, str):
                raise StoreError(f"roadmap array names must be str, got {name!r}")
            a = np.asarray(array)
            rows.append((name, a.dtype.str, _dumps(list(a.shape), name),
                         _npy(a, f"roadmap array {name!r}")))
        meta_json = _dumps(dict(meta), "roadmap meta")
        with self._write("save the roadmap") as conn:
            conn.execute("DELETE FROM roadmap_array")
            conn.executemany(
                "INSERT INTO roadmap_array(name, dtype, shape, data) VALUES (?, ?, ?, ?)", rows
            )
            conn.execute(
                "INSERT OR REPLACE INTO info(key, value) VALUES ('roadmap_meta', ?)", (meta_json,)
            )
        logger.debug("saved roadmap (%d arrays) to %s", len(rows), self.path)

    def load_roadmap(self) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
        """The saved roadmap arrays and metadata, or ``None`` when no roadmap was saved."""
        meta = self._get_info("roadmap_meta")
        if meta is None:
            return None
        with self._errors("read the roadmap"):
            rows = self._connection().execute(
                "SELECT name, data FROM roadmap_array ORDER BY name"
            ).fetchall()
        arrays = {name: _unnpy(data, f"roadmap array {name!r}") for name, data in rows}
        return arrays, meta

    # ---------------------------------------------------------------- HMS

    def save_hms(
        self,
        state: Mapping[str, Any],
        *,
        changed: Iterable[int] | None = None,
        removed: Iterable[int] = (),
    ) -> None:
        """Save a :meth:`HeuristicMotionSpace.to_state` snapshot in one transaction.

        ``changed=None`` rewrites every primitive. Otherwise only the primitives whose pid is in
        ``changed`` are upserted (a changed pid absent from ``state`` is deleted) and the pids in
        ``removed`` are deleted. The header (dim, alpha, next_pid) and the weights (one blob) are
        always rewritten.
        """
        try:
            dim = int(state["dim"])
            header = (dim, float(state["alpha"]), int(state["next_pid"]))
            weights = state["weights"]
            wblob = np.array(
                [(int(k), float(v)) for k, v in weights.items()], dtype=_WEIGHTS_DTYPE
            )
            prims = {int(rec["pid"]): rec for rec in state["primitives"]}
            changed_ids = None if changed is None else {int(p) for p in changed}
            removed_ids = {int(p) for p in removed}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise StoreError(f"malformed HMS state (expected HeuristicMotionSpace.to_state()): "
                             f"{type(exc).__name__}: {exc}") from exc
        if changed_ids is None:
            upsert = list(prims.values())
            delete: set[int] = set()
        else:
            upsert = [prims[p] for p in sorted(changed_ids) if p in prims]
            delete = removed_ids | {p for p in changed_ids if p not in prims}
        rows = [_primitive_row(rec, dim) for rec in upsert]
        weights_npy = _npy(wblob, "HMS weights")
        with self._write("save the HMS") as conn:
            conn.execute(
                "INSERT OR REPLACE INTO hms(id, dim, alpha, next_pid, weights) "
                "VALUES (0, ?, ?, ?, ?)", (*header, weights_npy),
            )
            if changed_ids is None:
                conn.execute("DELETE FROM hms_primitive")
            elif delete:
                conn.executemany(
                    "DELETE FROM hms_primitive WHERE pid = ?", [(p,) for p in sorted(delete)]
                )
            conn.executemany(
                f"INSERT OR REPLACE INTO hms_primitive({', '.join(_PRIM_COLUMNS)}) "
                f"VALUES ({', '.join('?' * len(_PRIM_COLUMNS))})", rows,
            )
        logger.debug("saved HMS (%d primitives written, %d deleted, full=%s) to %s",
                     len(rows), len(delete), changed_ids is None, self.path)

    def load_hms(self) -> dict[str, Any] | None:
        """The saved HMS in :meth:`HeuristicMotionSpace.to_state` shape, or ``None``."""
        conn = self._connection()
        with self._errors("read the HMS"):
            head = conn.execute("SELECT dim, alpha, next_pid, weights FROM hms").fetchone()
            if head is None:
                return None
            rows = conn.execute(
                f"SELECT {', '.join(_PRIM_COLUMNS)} FROM hms_primitive ORDER BY pid"
            ).fetchall()
        dim, alpha, next_pid, wdata = head
        w = _unnpy(wdata, "HMS weights")
        primitives = []
        for row in rows:
            rec = dict(zip(_PRIM_COLUMNS, row, strict=True))
            extra = _loads(rec.pop("extra"), f"extra fields of primitive {rec['pid']}")
            out: dict[str, Any] = {
                "pid": int(rec["pid"]),
                "waypoints": _unnpy(rec["waypoints"], f"waypoints of primitive {rec['pid']}"),
                "vertex_ids": _unnpy(rec["vertex_ids"], f"vertex ids of primitive {rec['pid']}"),
            }
            out.update({k: int(rec[k]) for k in _PRIM_INTS})
            out.update({k: _float(rec[k]) for k in _PRIM_FLOATS})
            out.update(extra)
            primitives.append(out)
        return {
            "dim": int(dim),
            "alpha": _float(alpha),
            "next_pid": int(next_pid),
            "weights": {int(p): float(v) for p, v in zip(w["pid"], w["weight"], strict=True)},
            "primitives": primitives,
        }

    # ---------------------------------------------------------------- belief, meta, outcomes

    def save_belief(self, data: Mapping[str, Any]) -> None:
        """Replace the Bayesian network (``BayesianNetwork.to_dict()``), stored as JSON."""
        text = _dumps(dict(data), "belief")
        with self._write("save the belief") as conn:
            conn.execute("INSERT OR REPLACE INTO info(key, value) VALUES ('belief', ?)", (text,))

    def load_belief(self) -> dict[str, Any] | None:
        """The saved Bayesian network dict, or ``None``."""
        value = self._get_info("belief")
        return None if value is None else dict(value)

    def set_meta(self, key: str, value: Any) -> None:
        """Store a JSON-serialisable value under ``key`` (tuples come back as lists)."""
        if not isinstance(key, str):
            raise StoreError(f"meta keys must be str, got {key!r}")
        text = _dumps(value, f"meta value {key!r}")
        with self._write(f"set meta {key!r}") as conn:
            conn.execute("INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (key, text))

    def get_meta(self, key: str, default: Any = None) -> Any:
        """The value stored under ``key``, or ``default``."""
        with self._errors(f"read meta {key!r}"):
            row = self._connection().execute(
                "SELECT value FROM meta WHERE key = ?", (key,)
            ).fetchone()
        return default if row is None else _loads(row[0], f"meta value {key!r}")

    def append_outcomes(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append outcome records (JSON each) with an autoincrement id and the current UNIX time.

        Records may not contain the keys of :data:`OUTCOME_RESERVED_KEYS`, which
        :meth:`outcomes` adds.
        """
        now = time.time()
        rows = []
        for i, rec in enumerate(records):
            clash = [k for k in OUTCOME_RESERVED_KEYS if k in rec]
            if clash:
                raise StoreError(
                    f"outcome record {i} uses reserved keys {clash} "
                    f"(the store adds {list(OUTCOME_RESERVED_KEYS)})"
                )
            rows.append((now, _dumps(dict(rec), f"outcome record {i}")))
        if not rows:
            return
        with self._write("append outcomes") as conn:
            conn.executemany("INSERT INTO outcome(timestamp, record) VALUES (?, ?)", rows)

    def outcomes(self) -> list[dict[str, Any]]:
        """All outcome records in append order, each with its ``id`` and ``timestamp`` added."""
        with self._errors("read outcomes"):
            rows = self._connection().execute(
                "SELECT id, timestamp, record FROM outcome ORDER BY id"
            ).fetchall()
        return [{**_loads(rec, f"outcome {oid}"), "id": int(oid), "timestamp": float(ts)}
                for oid, ts, rec in rows]

    # ---------------------------------------------------------------- inspection

    def summary(self) -> dict[str, Any]:
        """Overview for ``ahmp inspect`` (no large blob is decoded).

        Keys: ``path``, ``size_bytes``, ``fingerprint`` (dict), ``has_roadmap``,
        ``roadmap_vertices`` / ``roadmap_edges`` (from the roadmap meta keys ``n_vertices`` /
        ``n_edges``, else from the shapes of the ``vertices`` array and of ``edges`` (rows) or
        ``indices`` (CSR, both directions: half its length); ``None`` if unknown),
        ``n_primitives``, ``n_highway_nodes`` (number of weights), ``n_outcomes``,
        ``has_belief``, ``meta_keys``, ``created``, ``updated`` (UNIX times).
        """
        conn = self._connection()
        meta = self._get_info("roadmap_meta")
        with self._errors("summarise the store"):
            shapes = {name: _loads(shape, name) for name, shape in conn.execute(
                "SELECT name, shape FROM roadmap_array").fetchall()}
            n_prims = conn.execute("SELECT COUNT(*) FROM hms_primitive").fetchone()[0]
            wrow = conn.execute("SELECT weights FROM hms").fetchone()
            n_out = conn.execute("SELECT COUNT(*) FROM outcome").fetchone()[0]
            meta_keys = [k for (k,) in conn.execute("SELECT key FROM meta ORDER BY key")]
            has_belief = conn.execute(
                "SELECT 1 FROM info WHERE key = 'belief'").fetchone() is not None
        vertices = edges = None
        if meta is not None:
            if isinstance(meta.get("n_vertices"), int):
                vertices = meta["n_vertices"]
            elif shapes.get("vertices"):
                vertices = shapes["vertices"][0]
            if isinstance(meta.get("n_edges"), int):
                edges = meta["n_edges"]
            elif shapes.get("edges"):
                edges = shapes["edges"][0]
            elif shapes.get("indices"):
                edges = shapes["indices"][0] // 2
        return {
            "path": str(self.path),
            "size_bytes": self.path.stat().st_size,
            "fingerprint": self.fingerprint.to_dict(),
            "has_roadmap": meta is not None,
            "roadmap_vertices": vertices,
            "roadmap_edges": edges,
            "n_primitives": int(n_prims),
            "n_highway_nodes": 0 if wrow is None else int(_unnpy(wrow[0], "HMS weights").size),
            "n_outcomes": int(n_out),
            "has_belief": has_belief,
            "meta_keys": meta_keys,
            "created": self._get_info("created"),
            "updated": self._get_info("updated"),
        }

    # ---------------------------------------------------------------- lifetime

    def close(self) -> None:
        """Close the file (idempotent); an open transaction is rolled back."""
        if self._conn is not None:
            conn, self._conn = self._conn, None
            self._depth = 0
            conn.close()

    def __enter__(self) -> ExperienceStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._conn is None else "open"
        return f"ExperienceStore({str(self.path)!r}, {state})"


# --------------------------------------------------------------------------------------------
# Module helpers
# --------------------------------------------------------------------------------------------


def _connect(path: Path, mode: str) -> sqlite3.Connection:
    uri = f"{path.resolve().as_uri()}?mode={mode}"
    try:
        return sqlite3.connect(uri, uri=True, isolation_level=None, timeout=BUSY_TIMEOUT_S)
    except sqlite3.Error as exc:
        raise StoreError(_describe(path, "open the file", exc)) from exc


def _describe(path: Path, action: str, exc: sqlite3.Error) -> str:
    text = str(exc)
    if isinstance(exc, sqlite3.DatabaseError) and (
        "not a database" in text or "malformed" in text
    ):
        return (f"{path} is not an SQLite database (or is corrupt), so not an ahmp_ompl "
                f"experience store: {text}")
    return f"experience store {path}: could not {action}: {text}"


def _classify(conn: sqlite3.Connection) -> str:
    """``"store"``, ``"empty"`` (fresh SQLite file) or ``"foreign"`` (another SQLite database)."""
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    tables = {name for (name,) in conn.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table'")}
    if app_id == APPLICATION_ID:
        return "store"
    if app_id == 0 and not tables:
        return "empty"
    return "foreign"


def _fingerprint_of(path: Path, mode: str) -> Fingerprint:
    """Open ``path`` with ``mode`` ("ro" or "rw"), return its fingerprint, close it."""
    conn = _connect(path, mode)
    try:
        kind = _classify(conn)
        if kind != "store":
            raise StoreError(f"{path} is not an ahmp_ompl experience store ({kind} database)")
        return _read_fingerprint(conn, path, None)
    finally:
        conn.close()


def _read_fingerprint(
    conn: sqlite3.Connection, path: Path, expected: Fingerprint | None
) -> Fingerprint:
    """The stored fingerprint; a file of another format version yields a mismatch error."""
    version = int(conn.execute("PRAGMA user_version").fetchone()[0])
    tables = {name for (name,) in conn.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table'")}
    row = None
    if "info" in tables:
        row = conn.execute("SELECT value FROM info WHERE key = 'fingerprint'").fetchone()
    if row is None or (version == FORMAT_VERSION and not _TABLES.issubset(tables)):
        if version != FORMAT_VERSION:
            theirs = FORMAT_VERSION if expected is None else expected.format_version
            raise FingerprintMismatchError(
                f"experience store {path} was made for a different planning problem: "
                f"format_version: store has {version!r}, this problem has {theirs!r}"
            )
        raise StoreError(f"experience store {path} is malformed: no fingerprint or missing "
                         f"tables {sorted(_TABLES - tables)}")
    try:
        return Fingerprint.from_dict(_loads(row[0], "fingerprint"))
    except StoreError as exc:
        raise StoreError(f"experience store {path} has a malformed fingerprint: {exc}") from exc


def _primitive_row(rec: Mapping[str, Any], dim: int) -> tuple[Any, ...]:
    """One ``hms_primitive`` row from a primitive record of ``to_state()``."""
    try:
        pid = int(rec["pid"])
        wp = np.asarray(rec["waypoints"], dtype=np.float64)
        vid = np.asarray(rec["vertex_ids"], dtype=np.int64)
        ints = [int(rec[k]) for k in _PRIM_INTS]
        floats = [float(rec[k]) for k in _PRIM_FLOATS]
    except (KeyError, TypeError, ValueError) as exc:
        raise StoreError(
            f"malformed HMS primitive {rec.get('pid', '?')!r}: {type(exc).__name__}: {exc}"
        ) from exc
    if wp.ndim != 2 or wp.shape[1] != dim:
        raise StoreError(f"HMS primitive {pid}: waypoints have shape {wp.shape}, expected (N, {dim})")
    if vid.ndim != 1:
        raise StoreError(f"HMS primitive {pid}: vertex_ids have shape {vid.shape}, expected (N,)")
    extra = {k: v for k, v in rec.items() if k not in _PRIM_KNOWN}
    return (pid, _npy(wp, f"waypoints of primitive {pid}"),
            _npy(vid, f"vertex ids of primitive {pid}"), *ints, *floats,
            _dumps(extra, f"extra fields of primitive {pid}"))

"""Experience store: one SQLite file per robot + scene family holding everything AHMP learns.

The file keeps the PRM roadmap arrays (complete or partial, with what is needed to resume its
growth), the Heuristic Motion Space (HMS) of Buchholz et al., "Context-Aware Behavior Learning
with Heuristic Motion Memory for Underwater Manipulation" (IROS 2025, arXiv:2507.14099), the
Bayesian network's CPD counts, free-form metadata, an outcome log and a :class:`Fingerprint` of
the planning problem the experience belongs to (format version, package version, URDF hash,
planning joint names and bounds, motion-validity resolution).

Guarantees:

* **Fingerprinted.** Opening a store with a fingerprint that differs in any compared field raises
  :class:`~ahmp_ompl.errors.FingerprintMismatchError` naming the file and every differing field
  with both values. A different package version only logs a warning. A file of an older format
  version is refused with the advice to rebuild it with ``ahmp roadmap build``.
* **Shared by processes without loss.** Primitive ids come from SQLite (``INTEGER PRIMARY KEY
  AUTOINCREMENT``, assigned at insert by :meth:`ExperienceStore.add_primitive`, never reused).
  Every later change is written as an *increment*: a connection remembers the counters, highway
  weights and CPD counts it last read or wrote and stores the difference
  (``UPDATE ... SET uses = uses + ?``), so the updates of concurrent processes add up instead of
  overwriting each other. Priors are one row per highway vertex, the CPD counts one row per table
  cell. :meth:`ExperienceStore.pull_hms` and ``PRAGMA data_version`` hand a process what the others
  added since it last looked.
* **Transactional and crash safe.** Every write method is one SQLite transaction (``BEGIN
  IMMEDIATE`` ... ``COMMIT``); :meth:`ExperienceStore.transaction` groups several. The journal is
  a write-ahead log (``journal_mode=WAL``): readers never block the writer, and a writer waits up
  to :data:`BUSY_TIMEOUT_S` for another. ``synchronous=NORMAL`` (see :data:`SYNCHRONOUS`): a
  process killed at any moment loses nothing committed (the WAL is in the OS cache) and an
  interrupted transaction leaves the previous state; a power cut can lose the last few commits
  but never corrupts the file. FULL would add one fsync to every query's commit for protection
  against power loss of experience that a later query regenerates. The WAL is folded back into
  the file when the last connection closes, so a closed store is one file again.
* **Damage is detected and named.** Arrays carry a CRC-32 of their bytes; :meth:`ExperienceStore.check`
  runs ``PRAGMA integrity_check`` and verifies every array (checksum, dtype, shape, index ranges,
  CSR consistency, finite vertices), the HMS and the belief; opening runs ``PRAGMA quick_check``.
  Each failure raises :class:`~ahmp_ompl.errors.StoreDamagedError` naming the file and the damage.
* **Self-describing.** ``PRAGMA application_id`` marks the file as an AHMP store and
  ``PRAGMA user_version`` holds :data:`FORMAT_VERSION`; arrays are ``.npy`` bytes
  (``allow_pickle=False``), everything else JSON (``NaN``/``Infinity`` tokens allowed, as Python's
  :mod:`json` writes them).

Schema of format version 2::

    info(key TEXT PRIMARY KEY, value TEXT)       -- JSON: fingerprint, created, updated,
                                                 --       roadmap_meta (complete, max_samples,
                                                 --       n_vertices, resume state, ...)
    meta(key TEXT PRIMARY KEY, value TEXT)       -- JSON: user metadata (set_meta/get_meta)
    roadmap_array(name TEXT PRIMARY KEY, dtype TEXT, shape TEXT, crc INTEGER, data BLOB)
    hms(id = 0, dim INTEGER, alpha REAL)                              -- header
    hms_primitive(pid INTEGER PRIMARY KEY AUTOINCREMENT, waypoints BLOB, vertex_ids BLOB,
                  crc INTEGER, world_version, created, length, energy, duration, min_clearance,
                  uses, successes, failures, extra TEXT)              -- one row per primitive
    hms_node(pid, vertex)                        -- which primitive passes which roadmap vertex
    hms_weight(vertex INTEGER PRIMARY KEY, weight REAL)               -- highway prior w(u)
    belief(id = 0, prior TEXT, num_outcomes INTEGER)  -- JSON network at its priors + outcomes
    belief_count(node TEXT, cell INTEGER, count REAL)  -- learned counts added to the prior
    outcome(id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL, record TEXT)

The CPD counts are stored as increments over the priors rather than recomputed from the outcome
log: a log record lacks the path features the network was updated with (duration) and the
options of the network that learned it, and replaying a growing log on every open costs
O(outcomes) where the increments cost O(CPD cells).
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
import zlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FingerprintMismatchError, StoreDamagedError, StoreError

logger = logging.getLogger(__name__)

#: Version of the file layout described in the module docstring; bump on incompatible change.
#: 2: ids from SQLite, increments, per-vertex priors, per-cell CPD counts, CRCs, WAL.
FORMAT_VERSION: int = 2

#: ``PRAGMA application_id`` of an AHMP store: the ASCII bytes "AHMP" as a big-endian int32.
APPLICATION_ID = 0x41484D50

#: Seconds a connection waits for another process's write lock before failing (SQLite busy
#: timeout). Long enough for another planner process to save a 30k-milestone roadmap (~1 s).
BUSY_TIMEOUT_S = 30.0

#: ``PRAGMA synchronous`` level; NORMAL is crash safe with WAL (see the module docstring).
#: Measured on the development VM's disk: a small commit takes 0.37 ms with NORMAL, 3.2 ms with
#: FULL (one fsync), against 0.3 ms for a cache hit inside the planner.
SYNCHRONOUS = "NORMAL"

#: Absolute tolerance on the planning-space bounds in :meth:`Fingerprint.mismatch` (radians or
#: metres): bounds go through float text in URDF/JSON round trips, so exact equality is too strict.
BOUNDS_ATOL = 1e-9

#: Relative tolerance on the motion-validity resolution in :meth:`Fingerprint.mismatch`.
RESOLUTION_RTOL = 1e-9

#: Keys that :meth:`ExperienceStore.outcomes` adds to every record (so a record may not hold them).
OUTCOME_RESERVED_KEYS = ("id", "timestamp")

#: Relative size below which a highway-weight increment is float round-off (``a + (b - a)``
#: after taking in another process's increments), not a reinforcement: the smallest real gain,
#: exp(-alpha * length), is above 1e-6 for any path the planner caches. Not written.
WEIGHT_NOISE_RTOL = 1e-12

#: Advice appended to every damage message.
REBUILD_ADVICE = "delete it (or move it away) and rebuild it with `ahmp roadmap build --store {path}`"

_SCHEMA = """
CREATE TABLE info (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE roadmap_array (
    name TEXT PRIMARY KEY, dtype TEXT NOT NULL, shape TEXT NOT NULL, crc INTEGER NOT NULL,
    data BLOB NOT NULL
);
CREATE TABLE hms (
    id INTEGER PRIMARY KEY CHECK (id = 0), dim INTEGER NOT NULL, alpha REAL
);
CREATE TABLE hms_primitive (
    pid INTEGER PRIMARY KEY AUTOINCREMENT,
    waypoints BLOB NOT NULL, vertex_ids BLOB NOT NULL, crc INTEGER NOT NULL,
    world_version INTEGER NOT NULL, created REAL,
    length REAL, energy REAL, duration REAL, min_clearance REAL,
    uses INTEGER NOT NULL, successes INTEGER NOT NULL, failures INTEGER NOT NULL,
    extra TEXT NOT NULL
);
CREATE TABLE hms_node (
    pid INTEGER NOT NULL, vertex INTEGER NOT NULL, PRIMARY KEY (pid, vertex)
) WITHOUT ROWID;
CREATE INDEX hms_node_vertex ON hms_node(vertex);
CREATE TABLE hms_weight (vertex INTEGER PRIMARY KEY, weight REAL NOT NULL);
CREATE TABLE belief (
    id INTEGER PRIMARY KEY CHECK (id = 0), prior TEXT NOT NULL, num_outcomes INTEGER NOT NULL
);
CREATE TABLE belief_count (
    node TEXT NOT NULL, cell INTEGER NOT NULL, count REAL NOT NULL, PRIMARY KEY (node, cell)
) WITHOUT ROWID;
CREATE TABLE outcome (
    id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL NOT NULL, record TEXT NOT NULL
);
"""

_TABLES = frozenset({
    "info", "meta", "roadmap_array", "hms", "hms_primitive", "hms_node", "hms_weight", "belief",
    "belief_count", "outcome",
})

#: Float and int columns of ``hms_primitive`` besides the arrays (SQLite REAL keeps +-inf; NaN
#: becomes NULL and is read back as NaN).
_PRIM_FLOATS = ("created", "length", "energy", "duration", "min_clearance")
_PRIM_INTS = ("world_version", "uses", "successes", "failures")
_PRIM_SCALARS = ("world_version", *_PRIM_FLOATS)
_PRIM_COLUMNS = ("pid", "waypoints", "vertex_ids", "crc", *_PRIM_INTS, *_PRIM_FLOATS, "extra")
_PRIM_HEAD = ("pid", *_PRIM_INTS, *_PRIM_FLOATS, "extra")
_PRIM_KNOWN = frozenset(_PRIM_COLUMNS) - {"extra", "crc"}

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


def _float(value: float | None) -> float:
    return math.nan if value is None else float(value)


# --------------------------------------------------------------------------------------------
# What other processes changed
# --------------------------------------------------------------------------------------------


@dataclass
class HMSPull:
    """HMS changes other processes committed since this connection last read or wrote the HMS.

    Attributes:
        new: full primitive records (:meth:`ExperienceStore.load_hms` shape) of primitives this
            connection has not seen.
        counters: pid -> ``(uses, successes, failures)`` added by others to known primitives.
        weights: highway vertex -> weight added by others.
        removed: pids this connection knew that others deleted.
    """

    new: list[dict[str, Any]] = field(default_factory=list)
    counters: dict[int, tuple[int, int, int]] = field(default_factory=dict)
    weights: dict[int, float] = field(default_factory=dict)
    removed: set[int] = field(default_factory=set)

    def __bool__(self) -> bool:
        return bool(self.new or self.counters or self.weights or self.removed)


# --------------------------------------------------------------------------------------------
# The store
# --------------------------------------------------------------------------------------------


class ExperienceStore:
    """An open experience store file (see the module docstring).

    Args:
        path: the SQLite file; created (with ``fingerprint``) when missing or empty.
        fingerprint: the fingerprint of the current planning problem.
        create: when False, a missing file raises :class:`StoreError` instead of being created.
        quick_check: run ``PRAGMA quick_check`` on open (a damaged file then fails here).

    Raises:
        FingerprintMismatchError: the file was made for another problem or format version (the
            message names the file and every differing field with both values).
        StoreDamagedError: the file is damaged or not SQLite at all.
        StoreError: the file is a foreign SQLite database, its parent directory does not exist,
            or it is missing and ``create`` is False.

    Attributes:
        path: the file.
        fingerprint: the fingerprint stored in the file.

    A store object is used from the thread that opened it (SQLite's default check). It remembers
    what it last read or wrote of the HMS counters, priors and CPD counts (its *baseline*) and
    writes the differences, so call :meth:`load_hms` / :meth:`load_belief` (or
    :meth:`add_primitive`) before saving changes to what is already stored.
    """

    path: Path
    fingerprint: Fingerprint

    def __init__(
        self, path: str | os.PathLike[str], fingerprint: Fingerprint, *, create: bool = True,
        quick_check: bool = True,
    ) -> None:
        self.path = Path(path)
        self._conn: sqlite3.Connection | None = None
        self._depth = 0
        self._dirty = False
        self._on_commit: list[Any] = []
        self._seen_prims: dict[int, tuple[int, int, int]] = {}
        self._seen_weights: dict[int, float] = {}
        self._seen_belief: tuple[dict[str, np.ndarray], int] | None = None
        self._data_version: int | None = None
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
            self.fingerprint = self._open_or_init(fingerprint, quick_check)
        except BaseException:
            self._conn = None
            conn.close()
            raise
        logger.debug("opened experience store %s", self.path)

    # ---------------------------------------------------------------- opening

    def _setup(self) -> None:
        conn = self._connection()
        with self._errors("set the journal mode"):
            mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            conn.execute(f"PRAGMA synchronous={SYNCHRONOUS}")
        if str(mode).lower() != "wal":
            logger.warning("experience store %s: journal mode is %s, not WAL", self.path, mode)

    def _open_or_init(self, fingerprint: Fingerprint, quick_check: bool) -> Fingerprint:
        conn = self._connection()
        with self._errors("read the file"):
            kind = _classify(conn)
        if kind == "empty":
            self._setup()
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
        if kind == "damaged-id":
            raise self._damaged(f"its application_id is not {APPLICATION_ID:#x} although it "
                                f"holds the tables of a store")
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
        self._setup()
        if quick_check:
            self._integrity("quick_check")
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

        The file is opened read-only. When that fails (SQLite cannot open a WAL file read-only
        without its shared-memory index, or a crashed writer left a journal to roll back) it is
        reopened read-write (no create); nothing is written.

        Raises:
            StoreDamagedError: the file is damaged or not SQLite.
            StoreError: the file is missing, not an AHMP store, or malformed.
        """
        p = Path(path)
        if not p.is_file():
            raise StoreError(f"experience store {p} does not exist")
        try:
            return _fingerprint_of(p, "ro")
        except sqlite3.Error as exc:
            if _is_corruption(exc):
                raise _damage_error(p, "read the fingerprint", exc) from exc
            logger.info("%s cannot be read read-only (%s); reopening it read-write", p, exc)
        try:
            return _fingerprint_of(p, "rw")
        except sqlite3.Error as exc:
            raise _damage_error(p, "read the fingerprint", exc) from exc

    # ---------------------------------------------------------------- plumbing

    def _connection(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"experience store {self.path} is closed")
        return self._conn

    def _damaged(self, damage: str) -> StoreDamagedError:
        return StoreDamagedError(
            f"experience store {self.path} is damaged: {damage}; "
            + REBUILD_ADVICE.format(path=self.path)
        )

    @contextlib.contextmanager
    def _errors(self, action: str) -> Iterator[None]:
        try:
            yield
        except sqlite3.Error as exc:
            raise _damage_error(self.path, action, exc) from exc

    @contextlib.contextmanager
    def transaction(self) -> Iterator[None]:
        """Group writes atomically: ``BEGIN IMMEDIATE`` ... ``COMMIT``, ``ROLLBACK`` on exception.

        Nested use is allowed; an inner block is a no-op (the outermost block commits or rolls
        back everything, so an exception caught *inside* the outer block does not undo the inner
        block's writes). The connection's baseline (see the class docstring) follows the commit:
        a rolled-back block leaves it as it was.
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
        self._on_commit = []
        try:
            yield
        except BaseException:
            self._depth = 0
            self._on_commit = []
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise
        try:
            with self._errors("commit"):
                if self._dirty:
                    self._put_info("updated", time.time())
                conn.execute("COMMIT")
        except BaseException:
            self._on_commit = []
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise
        finally:
            self._depth = 0
        callbacks, self._on_commit = self._on_commit, []
        for callback in callbacks:
            callback()

    @contextlib.contextmanager
    def _snapshot(self, action: str) -> Iterator[sqlite3.Connection]:
        """A consistent read: one read transaction unless inside a write transaction."""
        conn = self._connection()
        if self._depth > 0:
            with self._errors(action):
                yield conn
            return
        with self._errors(action):
            conn.execute("BEGIN DEFERRED")
            try:
                yield conn
            finally:
                conn.execute("COMMIT")

    @contextlib.contextmanager
    def _write(self, action: str) -> Iterator[sqlite3.Connection]:
        conn = self._connection()
        with self.transaction(), self._errors(action):
            yield conn
            self._dirty = True

    def _after_commit(self, callback: Any) -> None:
        """Run ``callback`` once the outermost transaction has committed."""
        self._on_commit.append(callback)

    def _put_info(self, key: str, value: Any) -> None:
        self._connection().execute(
            "INSERT OR REPLACE INTO info(key, value) VALUES (?, ?)", (key, _dumps(value, key))
        )

    def _get_info(self, key: str) -> Any:
        with self._errors(f"read {key}"):
            row = self._connection().execute(
                "SELECT value FROM info WHERE key = ?", (key,)
            ).fetchone()
        return None if row is None else self._json(row[0], f"info {key!r}")

    def _json(self, text: str, what: str) -> Any:
        try:
            return json.loads(text)
        except (TypeError, ValueError) as exc:
            raise self._damaged(f"{what} is not valid JSON ({exc})") from exc

    def _array(self, data: bytes, crc: int | None, what: str) -> np.ndarray:
        if crc is not None and zlib.crc32(data) != int(crc):
            raise self._damaged(f"{what} fails its checksum (CRC-32 {zlib.crc32(data):#010x}, "
                                f"stored {int(crc):#010x})")
        try:
            return np.load(io.BytesIO(data), allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise self._damaged(f"{what} is not a valid .npy array ({exc})") from exc

    def changed_by_others(self) -> bool:
        """Whether another connection committed since this one last read the HMS (``PRAGMA
        data_version``, a few microseconds)."""
        with self._errors("read the data version"):
            version = int(self._connection().execute("PRAGMA data_version").fetchone()[0])
        return version != self._data_version

    def _mark_read(self, conn: sqlite3.Connection) -> None:
        self._data_version = int(conn.execute("PRAGMA data_version").fetchone()[0])

    # ---------------------------------------------------------------- integrity

    def _integrity(self, pragma: str) -> None:
        try:
            rows = self._connection().execute(f"PRAGMA {pragma}").fetchall()
        except sqlite3.Error as exc:
            raise _damage_error(self.path, f"run {pragma}", exc) from exc
        problems = [str(r[0]) for r in rows if str(r[0]) != "ok"]
        if problems:
            more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
            raise self._damaged(f"SQLite {pragma} reports " + "; ".join(problems[:3]) + more)

    def check(self, *, full: bool = True) -> dict[str, Any]:
        """Verify the whole file; raise :class:`StoreDamagedError` naming the first damage.

        Runs ``PRAGMA integrity_check`` (``quick_check`` when ``full`` is False), checks that
        every table exists, decodes every array verifying its checksum, and checks the roadmap
        (dtypes, shapes, CSR consistency, index ranges, finite vertices and weights), the HMS
        (waypoint shapes and finiteness, vertex ids and highway vertices within the roadmap,
        finite non-negative weights), the belief and every JSON value. The baseline is not
        changed. Returns what was checked (counts and seconds spent).
        """
        t0 = time.perf_counter()
        self._integrity("integrity_check" if full else "quick_check")
        t_sql = time.perf_counter() - t0
        conn = self._connection()
        with self._snapshot("check the store"):
            tables = {name for (name,) in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not _TABLES.issubset(tables):
                raise self._damaged(f"tables {sorted(_TABLES - tables)} are missing")
            for table, key in (("info", "key"), ("meta", "key")):
                for k, value in conn.execute(f"SELECT {key}, value FROM {table}"):
                    self._json(value, f"{table} {k!r}")
            n_vertices = None
            loaded = self._read_roadmap(conn)
            if loaded is not None:
                arrays, _ = loaded
                if "vertices" in arrays:
                    n_vertices = int(arrays["vertices"].shape[0])
            state = self._read_hms(conn, n_vertices)
            belief = self._read_belief(conn)
            for oid, rec in conn.execute("SELECT id, record FROM outcome"):
                self._json(rec, f"outcome {oid}")
        report = {
            "integrity": "integrity_check" if full else "quick_check",
            "sqlite_s": t_sql,
            "total_s": time.perf_counter() - t0,
            "roadmap_vertices": n_vertices,
            "primitives": 0 if state is None else len(state["primitives"]),
            "belief": belief is not None,
        }
        logger.debug("checked %s: %s", self.path, report)
        return report

    # ---------------------------------------------------------------- roadmap

    def has_roadmap(self) -> bool:
        """Whether a roadmap (complete or partial) was saved."""
        with self._errors("read the roadmap"):
            row = self._connection().execute(
                "SELECT 1 FROM info WHERE key = 'roadmap_meta'"
            ).fetchone()
        return row is not None

    def roadmap_meta(self) -> dict[str, Any] | None:
        """The saved roadmap's metadata (no array decoded), or ``None``."""
        meta = self._get_info("roadmap_meta")
        return None if meta is None else dict(meta)

    def save_roadmap(
        self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any], *, force: bool = False
    ) -> bool:
        """Replace the roadmap: named arrays (``.npy`` bytes with a CRC-32) and a JSON meta dict.

        A partial roadmap (``meta["complete"]`` False) never replaces a complete one nor a
        partial one of more milestones (``meta["n_vertices"]``), and a complete one never
        replaces a complete one of more milestones (grown past ``max_samples`` for a query):
        another process got further, and its roadmap is kept (returns False, logs why).
        ``force`` replaces in any case.
        Returns whether the roadmap was written.

        When the new ``vertices`` do not begin with the stored ones (another roadmap, not the
        same one grown further), the primitives keep their waypoints but lose their roadmap
        vertex ids (all set to -1) and the highway priors are dropped: they referred to the old
        vertices. Replace a roadmap only while no planner process uses the store.
        """
        rows = []
        for name, array in arrays.items():
            if not isinstance(name, str):
                raise StoreError(f"roadmap array names must be str, got {name!r}")
            a = np.asarray(array)
            data = _npy(a, f"roadmap array {name!r}")
            rows.append((name, a.dtype.str, _dumps(list(a.shape), name), zlib.crc32(data), data))
        meta_json = _dumps(dict(meta), "roadmap meta")
        with self._write("save the roadmap") as conn:
            if not force and not self._roadmap_improves(conn, meta):
                return False
            if not self._extends_stored_vertices(conn, arrays.get("vertices")):
                self._detach_primitives(conn)
            conn.execute("DELETE FROM roadmap_array")
            conn.executemany(
                "INSERT INTO roadmap_array(name, dtype, shape, crc, data) VALUES (?, ?, ?, ?, ?)",
                rows,
            )
            conn.execute(
                "INSERT OR REPLACE INTO info(key, value) VALUES ('roadmap_meta', ?)", (meta_json,)
            )
        logger.debug("saved roadmap (%d arrays) to %s", len(rows), self.path)
        return True

    def _roadmap_improves(self, conn: sqlite3.Connection, meta: Mapping[str, Any]) -> bool:
        row = conn.execute("SELECT value FROM info WHERE key = 'roadmap_meta'").fetchone()
        if row is None:
            return True
        old = self._json(row[0], "info 'roadmap_meta'")
        if meta.get("complete", True):
            # a roadmap grown past max_samples (a query needed more) is not undone by a smaller one
            if old.get("complete", True) and int(old.get("n_vertices", 0)) > int(meta.get("n_vertices", 0)):
                logger.info("%s holds a roadmap of %s milestones; one of %s does not replace it",
                            self.path, old.get("n_vertices"), meta.get("n_vertices"))
                return False
            return True
        if old.get("complete", True):
            logger.info("%s holds a complete roadmap; a partial one does not replace it", self.path)
            return False
        if int(old.get("n_vertices", 0)) > int(meta.get("n_vertices", 0)):
            logger.info("%s holds a partial roadmap of %s milestones; one of %s does not replace it",
                        self.path, old.get("n_vertices"), meta.get("n_vertices"))
            return False
        return True

    def _extends_stored_vertices(self, conn: sqlite3.Connection, vertices: Any) -> bool:
        row = conn.execute(
            "SELECT crc, data FROM roadmap_array WHERE name = 'vertices'").fetchone()
        if row is None:
            return True
        old = self._array(row[1], row[0], "roadmap array 'vertices'")
        new = None if vertices is None else np.asarray(vertices)
        return (new is not None and new.ndim == old.ndim and len(new) >= len(old)
                and np.array_equal(new[: len(old)], old))

    def _detach_primitives(self, conn: sqlite3.Connection) -> None:
        rows = conn.execute("SELECT pid, waypoints, vertex_ids FROM hms_primitive").fetchall()
        for pid, wblob, vblob in rows:
            vid = self._array(vblob, None, f"vertex ids of primitive {pid}")
            detached = _npy(np.full(vid.shape, -1, dtype=np.int64), f"vertex ids of {pid}")
            conn.execute("UPDATE hms_primitive SET vertex_ids = ?, crc = ? WHERE pid = ?",
                         (detached, zlib.crc32(detached, zlib.crc32(wblob)), pid))
        conn.execute("DELETE FROM hms_node")
        conn.execute("DELETE FROM hms_weight")
        if rows:
            logger.warning("%s: the roadmap is replaced by another one; %d primitives keep their "
                           "waypoints but no longer name roadmap vertices", self.path, len(rows))
        self._after_commit(self._seen_weights.clear)

    def load_roadmap(self) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
        """The saved roadmap arrays and metadata, or ``None`` when no roadmap was saved.

        Raises:
            StoreDamagedError: an array fails its checksum or the roadmap checks of :meth:`check`.
        """
        with self._snapshot("read the roadmap") as conn:
            return self._read_roadmap(conn)

    def _read_roadmap(
        self, conn: sqlite3.Connection
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
        row = conn.execute("SELECT value FROM info WHERE key = 'roadmap_meta'").fetchone()
        if row is None:
            return None
        meta = self._json(row[0], "info 'roadmap_meta'")
        if not isinstance(meta, dict):
            raise self._damaged(f"the roadmap meta is a {type(meta).__name__}, not a mapping")
        arrays: dict[str, np.ndarray] = {}
        for name, dtype, shape, crc, data in conn.execute(
            "SELECT name, dtype, shape, crc, data FROM roadmap_array ORDER BY name"
        ):
            a = self._array(data, crc, f"roadmap array {name!r}")
            if a.dtype.str != dtype or list(a.shape) != self._json(shape, f"shape of {name!r}"):
                raise self._damaged(f"roadmap array {name!r} is {a.dtype.str}{list(a.shape)}, "
                                    f"its row says {dtype}{shape}")
            arrays[name] = a
        problem = _roadmap_problem(arrays, len(self.fingerprint.joint_names))
        if problem:
            raise self._damaged(problem)
        return arrays, meta

    # ---------------------------------------------------------------- HMS

    def add_primitive(self, record: Mapping[str, Any], dim: int, alpha: float) -> int:
        """Insert a new primitive and return the id SQLite assigned to it (never reused).

        ``record`` has the fields of a primitive of :meth:`HeuristicMotionSpace.to_state`
        (``pid`` is ignored); ``dim`` and ``alpha`` initialise the HMS header when absent. The
        highway weights are not touched (the caller reinforces them and saves with
        :meth:`save_hms`).
        """
        rec = {**dict(record), "pid": None}
        row = _primitive_row(rec, int(dim))
        with self._write("add a primitive") as conn:
            self._put_header(conn, int(dim), float(alpha))
            cur = conn.execute(
                f"INSERT INTO hms_primitive({', '.join(_PRIM_COLUMNS)}) "
                f"VALUES ({', '.join('?' * len(_PRIM_COLUMNS))})", row,
            )
            pid = int(cur.lastrowid or 0)
            self._put_nodes(conn, pid, rec["vertex_ids"])
            counters = _counters(rec)
            self._after_commit(lambda: self._seen_prims.__setitem__(pid, counters))
        return pid

    def _put_header(self, conn: sqlite3.Connection, dim: int, alpha: float) -> None:
        head = conn.execute("SELECT dim FROM hms").fetchone()
        if head is None:
            conn.execute("INSERT INTO hms(id, dim, alpha) VALUES (0, ?, ?)", (dim, alpha))
        elif int(head[0]) != dim:
            raise StoreError(f"experience store {self.path} holds an HMS of dimension {head[0]}; "
                             f"this one has dimension {dim}")

    @staticmethod
    def _put_nodes(conn: sqlite3.Connection, pid: int, vertex_ids: Any) -> None:
        nodes = sorted({int(v) for v in np.asarray(vertex_ids).reshape(-1).tolist() if v >= 0})
        conn.executemany("INSERT OR IGNORE INTO hms_node(pid, vertex) VALUES (?, ?)",
                         [(pid, v) for v in nodes])

    def save_hms(
        self,
        state: Mapping[str, Any],
        *,
        changed: Iterable[int] | None = None,
        removed: Iterable[int] = (),
    ) -> None:
        """Write the changes of a :meth:`HeuristicMotionSpace.to_state` snapshot in one transaction.

        ``changed=None`` means every primitive of ``state``; otherwise only the primitives whose
        pid is in ``changed`` (a changed pid absent from ``state`` is deleted) and the pids in
        ``removed`` are deleted, with the priors of highway vertices no stored primitive passes
        any more. A primitive this connection knows gets its counters *incremented* by what
        changed since this connection last read or wrote them and its scalar fields
        (``min_clearance``, ``world_version``, ...) replaced; one it does not know is inserted
        under its pid (an id from :meth:`add_primitive` or, for a new store, the HMS's own).
        Weights are incremented the same way. Rows other processes wrote are never deleted
        unless named in ``changed``/``removed``.

        Raises:
            StoreError: the state is malformed, or names a pid that another writer stored and
                this connection never read (ids must come from :meth:`add_primitive`).
        """
        try:
            dim = int(state["dim"])
            alpha = float(state["alpha"])
            weights = {int(k): float(v) for k, v in state["weights"].items()}
            prims = {int(rec["pid"]): rec for rec in state["primitives"]}
            changed_ids = None if changed is None else {int(p) for p in changed}
            removed_ids = {int(p) for p in removed}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise StoreError(f"malformed HMS state (expected HeuristicMotionSpace.to_state()): "
                             f"{type(exc).__name__}: {exc}") from exc
        if changed_ids is None:
            upsert = list(prims.values())
            delete = set(removed_ids)
        else:
            upsert = [prims[p] for p in sorted(changed_ids) if p in prims]
            delete = removed_ids | {p for p in changed_ids if p not in prims}
        rows = {int(rec["pid"]): _primitive_row(rec, dim) for rec in upsert}
        seen_w = self._seen_weights
        dw = {v: w - seen_w.get(v, 0.0) for v, w in weights.items()
              if abs(w - seen_w.get(v, 0.0)) > WEIGHT_NOISE_RTOL * max(1.0, abs(w))}
        forgotten = [v for v in seen_w if v not in weights]
        with self._write("save the HMS") as conn:
            self._put_header(conn, dim, alpha)
            if delete:
                self._delete_primitives(conn, sorted(delete))
            counters: dict[int, tuple[int, int, int]] = {}
            for pid, row in rows.items():
                rec = prims[pid]
                now = _counters(rec)
                counters[pid] = now
                seen = self._seen_prims.get(pid)
                if seen is None:
                    if conn.execute("SELECT 1 FROM hms_primitive WHERE pid = ?",
                                    (pid,)).fetchone() is not None:
                        raise StoreError(
                            f"experience store {self.path}: primitive id {pid} was stored by "
                            f"another writer and never read here; new primitives must take "
                            f"their id from ExperienceStore.add_primitive")
                    conn.execute(
                        f"INSERT INTO hms_primitive({', '.join(_PRIM_COLUMNS)}) "
                        f"VALUES ({', '.join('?' * len(_PRIM_COLUMNS))})", row,
                    )
                    self._put_nodes(conn, pid, rec["vertex_ids"])
                    continue
                du, ds, df = (a - b for a, b in zip(now, seen, strict=True))
                named = dict(zip(_PRIM_COLUMNS, row, strict=True))
                conn.execute(
                    "UPDATE hms_primitive SET uses = uses + ?, successes = successes + ?, "
                    "failures = failures + ?, "
                    + ", ".join(f"{k} = ?" for k in (*_PRIM_SCALARS, "extra"))
                    + " WHERE pid = ?",
                    (du, ds, df, *(named[k] for k in (*_PRIM_SCALARS, "extra")), pid),
                )
            conn.executemany(
                "INSERT INTO hms_weight(vertex, weight) VALUES (?, ?) "
                "ON CONFLICT(vertex) DO UPDATE SET weight = weight + excluded.weight",
                sorted(dw.items()),
            )

            def commit() -> None:
                for pid in delete:
                    self._seen_prims.pop(pid, None)
                self._seen_prims.update(counters)
                for v in forgotten:
                    seen_w.pop(v, None)
                seen_w.update(weights)

            self._after_commit(commit)
        logger.debug("saved HMS (%d primitives written, %d deleted, %d weights) to %s",
                     len(rows), len(delete), len(dw), self.path)

    @staticmethod
    def _delete_primitives(conn: sqlite3.Connection, pids: list[int]) -> None:
        marks = ", ".join("?" * len(pids))
        vertices = [v for (v,) in conn.execute(
            f"SELECT DISTINCT vertex FROM hms_node WHERE pid IN ({marks})", pids)]
        conn.execute(f"DELETE FROM hms_primitive WHERE pid IN ({marks})", pids)
        conn.execute(f"DELETE FROM hms_node WHERE pid IN ({marks})", pids)
        conn.executemany(
            "DELETE FROM hms_weight WHERE vertex = ? AND NOT EXISTS "
            "(SELECT 1 FROM hms_node WHERE hms_node.vertex = hms_weight.vertex)",
            [(v,) for v in vertices],
        )

    def load_hms(self) -> dict[str, Any] | None:
        """The saved HMS in :meth:`HeuristicMotionSpace.to_state` shape, or ``None``; it becomes
        this connection's baseline. ``next_pid`` is one more than the largest id ever assigned.

        Raises:
            StoreDamagedError: a primitive fails its checksum or shape checks.
        """
        with self._snapshot("read the HMS") as conn:
            self._mark_read(conn)
            meta = self._read_roadmap_meta_vertices(conn)
            state = self._read_hms(conn, meta)
        if state is None:
            self._seen_prims, self._seen_weights = {}, {}
            return None
        self._seen_prims = {int(p["pid"]): _counters(p) for p in state["primitives"]}
        self._seen_weights = dict(state["weights"])
        return state

    def _read_roadmap_meta_vertices(self, conn: sqlite3.Connection) -> int | None:
        row = conn.execute("SELECT shape FROM roadmap_array WHERE name = 'vertices'").fetchone()
        if row is None:
            return None
        shape = self._json(row[0], "shape of 'vertices'")
        return int(shape[0]) if isinstance(shape, list) and shape else None

    def _read_hms(self, conn: sqlite3.Connection, n_vertices: int | None) -> dict[str, Any] | None:
        head = conn.execute("SELECT dim, alpha FROM hms").fetchone()
        if head is None:
            return None
        dim, alpha = int(head[0]), _float(head[1])
        rows = conn.execute(
            f"SELECT {', '.join(_PRIM_COLUMNS)} FROM hms_primitive ORDER BY pid").fetchall()
        primitives = [self._primitive(dict(zip(_PRIM_COLUMNS, r, strict=True)), dim, n_vertices)
                      for r in rows]
        weights = self._read_weights(conn, n_vertices)
        seq = conn.execute(
            "SELECT seq FROM sqlite_sequence WHERE name = 'hms_primitive'").fetchone()
        top = max([int(seq[0]) if seq is not None else -1]
                  + [int(p["pid"]) for p in primitives])
        return {"dim": dim, "alpha": alpha, "next_pid": top + 1, "weights": weights,
                "primitives": primitives}

    def _read_weights(self, conn: sqlite3.Connection, n_vertices: int | None) -> dict[int, float]:
        weights: dict[int, float] = {}
        for v, w in conn.execute("SELECT vertex, weight FROM hms_weight ORDER BY vertex"):
            if not (isinstance(w, float | int) and math.isfinite(w) and w >= 0):
                raise self._damaged(f"the prior weight of highway vertex {v} is {w!r}")
            if n_vertices is not None and not 0 <= int(v) < n_vertices:
                raise self._damaged(f"highway vertex {v} is outside the roadmap [0, {n_vertices})")
            weights[int(v)] = float(w)
        return weights

    def _primitive(self, rec: dict[str, Any], dim: int, n_vertices: int | None) -> dict[str, Any]:
        pid = int(rec["pid"])
        crc = zlib.crc32(rec["vertex_ids"], zlib.crc32(rec["waypoints"]))
        if crc != int(rec["crc"]):
            raise self._damaged(f"primitive {pid} fails its checksum")
        wp = self._array(rec["waypoints"], None, f"waypoints of primitive {pid}")
        vid = self._array(rec["vertex_ids"], None, f"vertex ids of primitive {pid}")
        if wp.dtype != np.float64 or wp.ndim != 2 or wp.shape[1] != dim or len(wp) < 2:
            raise self._damaged(f"primitive {pid} has waypoints {wp.dtype}{list(wp.shape)}, "
                                f"expected float64[N >= 2, {dim}]")
        if not np.all(np.isfinite(wp)):
            raise self._damaged(f"primitive {pid} has non-finite waypoints")
        if vid.dtype != np.int64 or vid.shape != (len(wp),):
            raise self._damaged(f"primitive {pid} has vertex ids {vid.dtype}{list(vid.shape)}, "
                                f"expected int64[{len(wp)}]")
        top = n_vertices if n_vertices is not None else np.iinfo(np.int64).max
        if vid.size and (vid.min() < -1 or vid.max() >= top):
            raise self._damaged(f"primitive {pid} has vertex ids outside [-1, {top})")
        extra = self._json(rec["extra"], f"extra fields of primitive {pid}")
        out: dict[str, Any] = {"pid": pid, "waypoints": wp, "vertex_ids": vid}
        out.update({k: int(rec[k]) for k in _PRIM_INTS})
        out.update({k: _float(rec[k]) for k in _PRIM_FLOATS})
        out.update(extra)
        return out

    def pull_hms(self) -> HMSPull | None:
        """What other processes committed to the HMS since this connection last read or wrote it
        (``None`` when nothing changed: one ``PRAGMA data_version``); the baseline moves on.

        Only the ids and counters of known primitives and the weights are read; blobs only for
        new primitives.
        """
        if not self.changed_by_others():
            return None
        with self._snapshot("pull HMS changes") as conn:
            self._mark_read(conn)
            n_vertices = self._read_roadmap_meta_vertices(conn)
            head = conn.execute("SELECT dim FROM hms").fetchone()
            if head is None:
                return HMSPull()
            dim = int(head[0])
            stored = {int(p): (int(u), int(s), int(f)) for p, u, s, f in conn.execute(
                "SELECT pid, uses, successes, failures FROM hms_primitive")}
            new_ids = sorted(set(stored) - set(self._seen_prims))
            new = []
            for lo in range(0, len(new_ids), 500):
                chunk = new_ids[lo:lo + 500]
                rows = conn.execute(
                    f"SELECT {', '.join(_PRIM_COLUMNS)} FROM hms_primitive WHERE pid IN "
                    f"({', '.join('?' * len(chunk))}) ORDER BY pid", chunk).fetchall()
                new += [self._primitive(dict(zip(_PRIM_COLUMNS, r, strict=True)), dim, n_vertices)
                        for r in rows]
            weights = self._read_weights(conn, n_vertices)
        pull = HMSPull(new=new, removed=set(self._seen_prims) - set(stored))
        for pid, now in stored.items():
            seen = self._seen_prims.get(pid)
            if seen is not None and seen != now:
                pull.counters[pid] = (now[0] - seen[0], now[1] - seen[1], now[2] - seen[2])
        seen_w = self._seen_weights
        for v, w in weights.items():
            if w != seen_w.get(v, 0.0):
                pull.weights[v] = w - seen_w.get(v, 0.0)
        self._seen_prims = stored
        self._seen_weights = weights
        return pull

    # ---------------------------------------------------------------- belief

    def save_belief(self, data: Mapping[str, Any]) -> None:
        """Write a Bayesian network (``BayesianNetwork.to_dict()``): the CPD counts it gained since
        this connection last read or wrote the belief are *added* to the stored counts, so the
        outcomes of concurrent processes add up.

        Raises:
            StoreError: ``data`` is not a valid network dict, or its options (thresholds, prior
                strength) differ from those of the network already stored.
        """
        counts, num, prior = _belief_parts(data)
        seen = self._seen_belief if self._seen_belief is not None else _belief_parts(prior)[:2]
        base_counts, base_num = seen
        with self._write("save the belief") as conn:
            row = conn.execute("SELECT prior FROM belief").fetchone()
            if row is None:
                conn.execute("INSERT INTO belief(id, prior, num_outcomes) VALUES (0, ?, 0)",
                             (_dumps(prior, "belief prior"),))
            else:
                stored = self._json(row[0], "the belief prior")
                if stored.get("options") != prior["options"]:
                    raise StoreError(
                        f"experience store {self.path} holds a Bayesian network with options "
                        f"{stored.get('options')}; this one has {prior['options']}")
            cells = []
            for node, array in counts.items():
                delta = (array - base_counts[node]).reshape(-1)
                cells += [(node, int(i), float(delta[i])) for i in np.flatnonzero(delta)]
            conn.executemany(
                "INSERT INTO belief_count(node, cell, count) VALUES (?, ?, ?) "
                "ON CONFLICT(node, cell) DO UPDATE SET count = count + excluded.count", cells)
            conn.execute("UPDATE belief SET num_outcomes = num_outcomes + ?", (num - base_num,))
            snapshot = ({k: v.copy() for k, v in counts.items()}, num)
            self._after_commit(lambda: setattr(self, "_seen_belief", snapshot))

    def load_belief(self) -> dict[str, Any] | None:
        """The saved Bayesian network dict (priors plus every stored increment), or ``None``;
        it becomes this connection's baseline."""
        with self._snapshot("read the belief") as conn:
            data = self._read_belief(conn)
        if data is not None:
            counts, num, _ = _belief_parts(data)
            self._seen_belief = (counts, num)
        return data

    def _read_belief(self, conn: sqlite3.Connection) -> dict[str, Any] | None:
        row = conn.execute("SELECT prior, num_outcomes FROM belief").fetchone()
        if row is None:
            return None
        prior = self._json(row[0], "the belief prior")
        try:
            counts, _, _ = _belief_parts(prior)
        except StoreError as exc:
            raise self._damaged(f"the belief prior is malformed ({exc})") from exc
        flat = {node: a.reshape(-1).copy() for node, a in counts.items()}
        for node, cell, count in conn.execute("SELECT node, cell, count FROM belief_count"):
            if node not in flat or not 0 <= int(cell) < flat[node].size:
                raise self._damaged(f"belief count cell {node!r}[{cell}] does not exist")
            flat[node][int(cell)] += float(count)
        data = dict(prior)
        data["counts"] = {node: a.reshape(counts[node].shape).tolist() for node, a in flat.items()}
        data["num_outcomes"] = int(row[1])
        try:
            _belief_parts(data)
        except StoreError as exc:
            raise self._damaged(f"the stored belief is invalid ({exc})") from exc
        return data

    # ---------------------------------------------------------------- meta, outcomes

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
        return default if row is None else self._json(row[0], f"meta value {key!r}")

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
        return [{**self._json(rec, f"outcome {oid}"), "id": int(oid), "timestamp": float(ts)}
                for oid, ts, rec in rows]

    # ---------------------------------------------------------------- inspection

    def summary(self) -> dict[str, Any]:
        """Overview for ``ahmp inspect`` (no large blob is decoded).

        Keys: ``path``, ``size_bytes``, ``fingerprint`` (dict), ``has_roadmap``,
        ``roadmap_vertices`` / ``roadmap_edges`` (from the roadmap meta keys ``n_vertices`` /
        ``n_edges``, else from the shapes of the ``vertices`` array and of ``edges`` (rows) or
        ``indices`` (CSR, both directions: half its length); ``None`` if unknown),
        ``roadmap_complete`` (meta ``complete``, True when absent), ``roadmap_max_samples``,
        ``n_primitives``, ``n_highway_nodes`` (number of weights), ``n_outcomes``,
        ``has_belief``, ``meta_keys``, ``created``, ``updated`` (UNIX times).
        """
        meta = self._get_info("roadmap_meta")
        with self._snapshot("summarise the store") as conn:
            shapes = {name: self._json(shape, f"shape of {name!r}") for name, shape in
                      conn.execute("SELECT name, shape FROM roadmap_array").fetchall()}
            n_prims = conn.execute("SELECT COUNT(*) FROM hms_primitive").fetchone()[0]
            n_weights = conn.execute("SELECT COUNT(*) FROM hms_weight").fetchone()[0]
            n_out = conn.execute("SELECT COUNT(*) FROM outcome").fetchone()[0]
            meta_keys = [k for (k,) in conn.execute("SELECT key FROM meta ORDER BY key")]
            has_belief = conn.execute("SELECT 1 FROM belief").fetchone() is not None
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
            "roadmap_complete": None if meta is None else bool(meta.get("complete", True)),
            "roadmap_max_samples": None if meta is None else meta.get("max_samples"),
            "n_primitives": int(n_prims),
            "n_highway_nodes": int(n_weights),
            "n_outcomes": int(n_out),
            "has_belief": has_belief,
            "meta_keys": meta_keys,
            "created": self._get_info("created"),
            "updated": self._get_info("updated"),
        }

    # ---------------------------------------------------------------- lifetime

    def close(self) -> None:
        """Close the file (idempotent); an open transaction is rolled back. The last connection
        to close folds the write-ahead log back into the file."""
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
        raise _damage_error(path, "open the file", exc) from exc


def _is_corruption(exc: sqlite3.Error) -> bool:
    text = str(exc)
    return isinstance(exc, sqlite3.DatabaseError) and (
        "not a database" in text or "malformed" in text or "corrupt" in text
        or "Could not decode" in text  # a TEXT value where a BLOB belongs
    )


def _damage_error(path: Path, action: str, exc: sqlite3.Error) -> StoreError:
    """A :class:`StoreDamagedError` for SQLite's corruption errors, else a :class:`StoreError`."""
    text = str(exc)
    if _is_corruption(exc):
        return StoreDamagedError(
            f"experience store {path} is damaged or not SQLite at all (SQLite: {' '.join(text.split())}, "
            f"while trying to {action}); " + REBUILD_ADVICE.format(path=path)
        )
    return StoreError(f"experience store {path}: could not {action}: {text}")


def _classify(conn: sqlite3.Connection) -> str:
    """``"store"``, ``"empty"`` (fresh SQLite file), ``"damaged-id"`` (a store's tables under a
    wrong application id) or ``"foreign"`` (another SQLite database)."""
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    tables = {name for (name,) in conn.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table'")}
    if app_id == APPLICATION_ID:
        return "store"
    if app_id == 0 and not tables:
        return "empty"
    if {"info", "hms_primitive", "roadmap_array"} <= tables:
        return "damaged-id"
    return "foreign"


def _fingerprint_of(path: Path, mode: str) -> Fingerprint:
    """Open ``path`` with ``mode`` ("ro" or "rw"), return its fingerprint, close it."""
    conn = _connect(path, mode)
    try:
        kind = _classify(conn)
        if kind == "damaged-id":
            raise StoreDamagedError(
                f"experience store {path} is damaged: its application_id is not "
                f"{APPLICATION_ID:#x} although it holds the tables of a store; "
                + REBUILD_ADVICE.format(path=path))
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
    if version != FORMAT_VERSION:
        theirs = FORMAT_VERSION if expected is None else expected.format_version
        older = " (an older layout)" if version < FORMAT_VERSION else ""
        raise FingerprintMismatchError(
            f"experience store {path} was made for a different planning problem: "
            f"format_version: store has {version!r}, this problem has {theirs!r}{older}; "
            f"rebuild it with `ahmp roadmap build --store {path}` after moving it away"
        )
    if not _TABLES.issubset(tables):
        raise StoreDamagedError(
            f"experience store {path} is damaged: tables {sorted(_TABLES - tables)} are "
            f"missing; " + REBUILD_ADVICE.format(path=path))
    row = conn.execute("SELECT value FROM info WHERE key = 'fingerprint'").fetchone()
    if row is None:
        raise StoreDamagedError(f"experience store {path} is damaged: it has no fingerprint; "
                                + REBUILD_ADVICE.format(path=path))
    try:
        return Fingerprint.from_dict(_loads(row[0], "fingerprint"))
    except StoreError as exc:
        raise StoreDamagedError(f"experience store {path} is damaged: malformed fingerprint "
                                f"({exc}); " + REBUILD_ADVICE.format(path=path)) from exc


def _counters(rec: Mapping[str, Any]) -> tuple[int, int, int]:
    """``(uses, successes, failures)`` of a primitive record."""
    return int(rec["uses"]), int(rec["successes"]), int(rec["failures"])


def _primitive_row(rec: Mapping[str, Any], dim: int) -> tuple[Any, ...]:
    """One ``hms_primitive`` row from a primitive record of ``to_state()`` (pid may be None)."""
    try:
        pid = None if rec["pid"] is None else int(rec["pid"])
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
    if vid.ndim != 1 or vid.shape[0] != wp.shape[0]:
        raise StoreError(f"HMS primitive {pid}: vertex_ids have shape {vid.shape}, "
                         f"expected ({wp.shape[0]},)")
    extra = {k: v for k, v in rec.items() if k not in _PRIM_KNOWN}
    wblob = _npy(wp, f"waypoints of primitive {pid}")
    vblob = _npy(vid, f"vertex ids of primitive {pid}")
    return (pid, wblob, vblob, zlib.crc32(vblob, zlib.crc32(wblob)), *ints, *floats,
            _dumps(extra, f"extra fields of primitive {pid}"))


def _roadmap_problem(arrays: Mapping[str, np.ndarray], dim: int) -> str | None:
    """What is wrong with the standard roadmap arrays (those present), or ``None``.

    ``vertices`` float[N, dim] finite; ``indptr`` int[N + 1] from 0, non-decreasing, ending at
    ``len(indices)``; ``indices`` int in [0, N); ``weights`` float, one per index, finite >= 0;
    ``component`` int[N]; ``edges`` int[E, 2] in [0, N).
    """
    v = arrays.get("vertices")
    n = None
    if v is not None:
        if v.dtype.kind != "f" or v.ndim != 2 or (dim and v.shape[1] != dim):
            return f"roadmap array 'vertices' is {v.dtype}{list(v.shape)}, expected float[N, {dim}]"
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
            return f"roadmap vertex {bad} is not finite ({v[bad].tolist()})"
        n = int(v.shape[0])
    ints = {k: arrays[k] for k in ("indptr", "indices", "component", "edges") if k in arrays}
    for k, a in ints.items():
        if a.dtype.kind not in "iu":
            return f"roadmap array {k!r} has dtype {a.dtype}, expected an integer type"
    idx = ints.get("indices")
    if idx is not None:
        if idx.ndim != 1:
            return f"roadmap array 'indices' has shape {list(idx.shape)}, expected 1-D"
        if n is not None and idx.size and (idx.min() < 0 or idx.max() >= n):
            return (f"roadmap indices lie in [{int(idx.min())}, {int(idx.max())}], outside the "
                    f"{n} vertices [0, {n})")
    ptr = ints.get("indptr")
    if ptr is not None:
        m = None if idx is None else idx.size
        if ptr.ndim != 1 or (n is not None and ptr.size != n + 1):
            return f"roadmap array 'indptr' has shape {list(ptr.shape)}, expected [{n} + 1]"
        if ptr.size and (ptr[0] != 0 or np.any(np.diff(ptr) < 0) or (m is not None and ptr[-1] != m)):
            return (f"roadmap CSR is inconsistent: indptr must rise from 0 to len(indices)={m}, "
                    f"got {int(ptr[0])} .. {int(ptr[-1])}")
    w = arrays.get("weights")
    if w is not None:
        if w.dtype.kind != "f" or w.ndim != 1 or (idx is not None and w.size != idx.size):
            return (f"roadmap array 'weights' is {w.dtype}{list(w.shape)}, expected "
                    f"float[{None if idx is None else idx.size}]")
        if not np.all(np.isfinite(w) & (w >= 0)):
            return "roadmap edge weights are not all finite and >= 0"
    comp = ints.get("component")
    if comp is not None and n is not None and comp.shape != (n,):
        return f"roadmap array 'component' has shape {list(comp.shape)}, expected [{n}]"
    edges = ints.get("edges")
    if edges is not None and n is not None and edges.size and (
            edges.ndim != 2 or edges.min() < 0 or edges.max() >= n):
        return f"roadmap edges lie outside the {n} vertices"
    return None


def _belief_parts(data: Any) -> tuple[dict[str, np.ndarray], int, dict[str, Any]]:
    """The counts, the outcome count and the network at its priors of a network dict."""
    from .belief import BayesianNetwork
    from .errors import InputError

    try:
        net = BayesianNetwork.from_dict(data)
    except InputError as exc:
        raise StoreError(f"not a BayesianNetwork.to_dict() network: {exc}") from exc
    out = net.to_dict()
    counts = {node: np.asarray(c, dtype=np.float64) for node, c in out["counts"].items()}
    prior = BayesianNetwork(net.options).to_dict()
    return counts, int(out["num_outcomes"]), prior

"""The public :class:`ExperienceStore`: opening or creating the file, the fingerprint check,
the whole-file check, the summary and closing; the tables are read and written by the parts
it is made of (roadmap, HMS, network and log)."""

from __future__ import annotations

import logging
import os
import sqlite3
import time
from pathlib import Path
from typing import Any

from ..errors import FingerprintMismatchError, InputError, StoreError
from .fingerprint import Fingerprint
from .hms_records import HMSRecords
from .records import NetworkAndLog
from .roadmap_blobs import RoadmapArrays
from .schema import _SCHEMA, _TABLES, APPLICATION_ID, SYNCHRONOUS
from .sqlfile import (
    _classify,
    _connect,
    _damage_error,
    _fingerprint_of,
    _is_corruption,
    _read_fingerprint,
)

logger = logging.getLogger(__name__)


class ExperienceStore(RoadmapArrays, HMSRecords, NetworkAndLog):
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
        self._conn = None
        self._depth = 0
        self._dirty = False
        self._on_commit = []
        self._seen_prims = {}
        self._seen_weights = {}
        self._seen_belief = None
        self._data_version = None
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

    @classmethod
    def open_existing(cls, path: str | os.PathLike[str]) -> ExperienceStore:
        """Open a store file a user named, under the fingerprint it holds (for tools that read a
        store without the problem it was made for: ``ahmp inspect``, the viewer).

        Raises:
            InputError: the file does not exist, or is not an AHMP store of this format (the
                message is :meth:`read_fingerprint`'s).
            StoreDamagedError: the file fails ``PRAGMA quick_check`` on opening.
        """
        p = Path(path)
        if not p.is_file():
            raise InputError(f"store file not found: {path}")
        try:
            fp = cls.read_fingerprint(p)
        except StoreError as exc:
            raise InputError(str(exc)) from exc
        return cls(p, fp, create=False)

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

    def check(self, *, full: bool = True, roadmap_arrays: bool = True) -> dict[str, Any]:
        """Verify the whole file; raise :class:`StoreDamagedError` naming the first damage.

        Runs ``PRAGMA integrity_check`` (``quick_check`` when ``full`` is False), checks that
        every table exists, decodes every array verifying its checksum, and checks the roadmap
        (dtypes, shapes, CSR consistency, index ranges, finite vertices and weights), the HMS
        (waypoint shapes and finiteness, vertex ids and highway vertices within the roadmap,
        finite non-negative weights), the belief and every JSON value. The baseline is not
        changed. Returns what was checked (counts and seconds spent).

        ``roadmap_arrays=False`` leaves out decoding the roadmap's arrays, for a caller that
        loads them next (:meth:`load_roadmap` runs exactly those checks): the verdict is the same,
        the large arrays are decoded once.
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
            if roadmap_arrays:
                loaded = self._read_roadmap(conn)
                if loaded is not None:
                    arrays, _ = loaded
                    if "vertices" in arrays:
                        n_vertices = int(arrays["vertices"].shape[0])
            else:
                row = conn.execute("SELECT shape FROM roadmap_array WHERE name = 'vertices'").fetchone()
                if row is not None:
                    shape = self._json(row[0], "shape of 'vertices'")
                    if not (isinstance(shape, list) and shape and isinstance(shape[0], int)):
                        raise self._damaged(f"roadmap array 'vertices' has the shape {shape!r}")
                    n_vertices = int(shape[0])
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

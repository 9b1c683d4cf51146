"""Opening the SQLite file: connecting, telling a store from an empty or foreign database,
turning SQLite's corruption errors into :class:`~ahmp_ompl.errors.StoreDamagedError`, and
reading the stored fingerprint."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from ..errors import FingerprintMismatchError, StoreDamagedError, StoreError
from .encoding import _loads
from .fingerprint import Fingerprint
from .schema import _TABLES, APPLICATION_ID, BUSY_TIMEOUT_S, FORMAT_VERSION, REBUILD_ADVICE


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

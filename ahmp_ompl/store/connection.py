"""The connection under an :class:`~ahmp_ompl.store.ExperienceStore`: transactions
(``BEGIN IMMEDIATE`` with nesting and commit callbacks), consistent reads, SQLite errors named
as store errors, the ``info`` table, checked JSON and arrays, and what others committed."""

from __future__ import annotations

import contextlib
import io
import json
import sqlite3
import time
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import StoreDamagedError, StoreError
from .encoding import _dumps, _npy_view
from .fingerprint import Fingerprint
from .schema import REBUILD_ADVICE
from .sqlfile import _damage_error


class StoreConnection:
    """The state of one open store and the plumbing every part of it uses (see
    :class:`~ahmp_ompl.store.ExperienceStore`, which sets the attributes when it opens)."""

    path: Path
    fingerprint: Fingerprint
    _conn: sqlite3.Connection | None
    _depth: int
    _dirty: bool
    _on_commit: list[Any]
    _seen_prims: dict[int, tuple[int, int, int]]
    _seen_weights: dict[int, float]
    _seen_belief: tuple[dict[str, np.ndarray], int] | None
    _data_version: int | None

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

    def _array(self, data: bytes, crc: int | None, what: str, *, view: bool = False) -> np.ndarray:
        """The array of a ``.npy`` blob (checksum first); ``view``: a read-only view of the blob's
        bytes instead of a copy (the roadmap's arrays: ~35 MB at 100k milestones)."""
        if crc is not None and zlib.crc32(data) != int(crc):
            raise self._damaged(f"{what} fails its checksum (CRC-32 {zlib.crc32(data):#010x}, "
                                f"stored {int(crc):#010x})")
        try:
            return _npy_view(data) if view else np.load(io.BytesIO(data), allow_pickle=False)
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

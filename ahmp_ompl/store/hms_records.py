"""The Heuristic Motion Space in the store: primitives (ids from SQLite), highway priors, and
the increments that let concurrent processes add up their changes (:class:`HMSPull`)."""

from __future__ import annotations

import logging
import math
import sqlite3
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import StoreError
from .connection import StoreConnection
from .encoding import _dumps, _float, _npy
from .schema import _PRIM_COLUMNS, _PRIM_FLOATS, _PRIM_INTS, _PRIM_KNOWN, _PRIM_SCALARS

logger = logging.getLogger(__name__)

#: Relative size below which a highway-weight increment is float round-off (``a + (b - a)``
#: after taking in another process's increments), not a reinforcement: the smallest real gain,
#: exp(-alpha * length), is above 1e-6 for any path the planner caches. Not written.
WEIGHT_NOISE_RTOL = 1e-12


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


class HMSRecords(StoreConnection):
    """Adding, saving, loading and pulling the HMS of an experience store."""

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

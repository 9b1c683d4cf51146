"""The roadmap in the store: named arrays as ``.npy`` blobs with a CRC-32, its metadata, the
rule of which roadmap replaces which, and the checks of a loaded roadmap."""

from __future__ import annotations

import logging
import sqlite3
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import StoreError
from .connection import StoreConnection
from .encoding import _dumps, _npy

logger = logging.getLogger(__name__)


class RoadmapArrays(StoreConnection):
    """Saving, loading and replacing the roadmap of an experience store."""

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
        """The saved roadmap arrays (read-only views of the stored bytes) and metadata, or
        ``None`` when no roadmap was saved.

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
            a = self._array(data, crc, f"roadmap array {name!r}", view=True)
            if a.dtype.str != dtype or list(a.shape) != self._json(shape, f"shape of {name!r}"):
                raise self._damaged(f"roadmap array {name!r} is {a.dtype.str}{list(a.shape)}, "
                                    f"its row says {dtype}{shape}")
            arrays[name] = a
        problem = _roadmap_problem(arrays, len(self.fingerprint.joint_names))
        if problem:
            raise self._damaged(problem)
        return arrays, meta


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

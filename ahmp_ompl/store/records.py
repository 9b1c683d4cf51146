"""The Bayesian network's CPD counts (increments over its priors), user metadata and the
outcome log of an experience store."""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..errors import StoreError
from .connection import StoreConnection
from .encoding import _dumps

#: Keys that :meth:`ExperienceStore.outcomes` adds to every record (so a record may not hold them).
OUTCOME_RESERVED_KEYS = ("id", "timestamp")


class NetworkAndLog(StoreConnection):
    """The belief, the metadata and the outcomes of an experience store."""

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


def _belief_parts(data: Any) -> tuple[dict[str, np.ndarray], int, dict[str, Any]]:
    """The counts, the outcome count and the network at its priors of a network dict."""
    from ..belief import BayesianNetwork
    from ..errors import InputError

    try:
        net = BayesianNetwork.from_dict(data)
    except InputError as exc:
        raise StoreError(f"not a BayesianNetwork.to_dict() network: {exc}") from exc
    out = net.to_dict()
    counts = {node: np.asarray(c, dtype=np.float64) for node, c in out["counts"].items()}
    prior = BayesianNetwork(net.options).to_dict()
    return counts, int(out["num_outcomes"]), prior

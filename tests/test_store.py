"""Tests of ahmp_ompl.store: the fingerprinted, transactional experience store file."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import multiprocessing
import os
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl import __version__
from ahmp_ompl.belief import BayesianNetwork
from ahmp_ompl.errors import FingerprintMismatchError, InputError, StoreDamagedError, StoreError
from ahmp_ompl.hms import HeuristicMotionSpace
from ahmp_ompl.store import FORMAT_VERSION, ExperienceStore, Fingerprint

DIM = 3
TESTS_DIR = str(Path(__file__).resolve().parent)


# --------------------------------------------------------------------------------------------
# Helpers (module level so a spawned child process can import them)
# --------------------------------------------------------------------------------------------


def make_fingerprint(**changes: Any) -> Fingerprint:
    """The fingerprint used by these tests, with optional field replacements."""
    fp = Fingerprint(
        format_version=FORMAT_VERSION,
        package_version=__version__,
        robot_hash="ab" * 32,
        joint_names=("j1", "j2", "j3"),
        lower=(-1.0, -2.0, -3.0),
        upper=(1.0, 2.0, 3.0),
        resolution=0.05,
    )
    return dataclasses.replace(fp, **changes)


def make_primitive(pid: int, n: int, rng: np.random.Generator, **overrides: Any) -> dict[str, Any]:
    """One primitive record in HeuristicMotionSpace.to_state() shape."""
    rec: dict[str, Any] = {
        "pid": pid,
        "waypoints": rng.standard_normal((n, DIM)),
        "vertex_ids": np.concatenate([[-1], rng.integers(0, 10_000, max(n - 2, 0)), [-1]])[:n]
        .astype(np.int64),
        "world_version": 3,
        "created": 1_700_000_000.25 + pid,
        "length": 1.5 + pid,
        "energy": 0.25,
        "duration": 2.0,
        "min_clearance": 0.125,
        "uses": 4,
        "successes": 3,
        "failures": 1,
    }
    rec.update(overrides)
    return rec


def make_state(n_prims: int, n_wp: int = 5, seed: int = 0) -> dict[str, Any]:
    """An HMS state with ``n_prims`` primitives of ``n_wp`` waypoints each."""
    rng = np.random.default_rng(seed)
    prims = [make_primitive(pid, n_wp, rng) for pid in range(n_prims)]
    weights = {int(u): 0.5 + 0.01 * i
               for i, u in enumerate(sorted({int(v) for p in prims for v in p["vertex_ids"]
                                             if v >= 0}))}
    return {"dim": DIM, "alpha": 0.05, "next_pid": n_prims, "weights": weights,
            "primitives": prims}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def assert_hms_equal(got: dict[str, Any] | None, want: dict[str, Any]) -> None:
    """HMS states are equal field by field (arrays by dtype, shape and values; NaN == NaN)."""
    assert got is not None
    assert {k: got[k] for k in ("dim", "alpha", "next_pid", "weights")} == {
        k: want[k] for k in ("dim", "alpha", "next_pid", "weights")}
    got_p = {p["pid"]: p for p in got["primitives"]}
    want_p = {p["pid"]: p for p in want["primitives"]}
    assert sorted(got_p) == sorted(want_p)
    for pid, w in want_p.items():
        g = got_p[pid]
        assert g.keys() == w.keys(), pid
        for key in w:
            assert _same(g[key], np.asarray(w[key]) if isinstance(w[key], np.ndarray)
                         else w[key]), (pid, key, g[key], w[key])


def digest(path: str) -> str:
    """sha256 of everything a store holds, read through a fresh ExperienceStore."""
    h = hashlib.sha256()

    def feed(obj: Any) -> None:
        if isinstance(obj, np.ndarray):
            h.update(f"nd:{obj.dtype.str}:{obj.shape}:".encode())
            h.update(np.ascontiguousarray(obj).tobytes())
        elif isinstance(obj, dict):
            h.update(b"{")
            for k in sorted(obj, key=repr):
                feed(k)
                feed(obj[k])
            h.update(b"}")
        elif isinstance(obj, list | tuple):
            h.update(b"[")
            for x in obj:
                feed(x)
            h.update(b"]")
        else:
            h.update(repr((type(obj).__name__, obj)).encode())

    fp = ExperienceStore.read_fingerprint(path)
    with ExperienceStore(path, fp, create=False) as store:
        summary = store.summary()
        feed(fp.to_dict())
        feed(store.load_roadmap())
        feed(store.load_hms())
        feed(store.load_belief())
        feed({k: store.get_meta(k) for k in summary["meta_keys"]})
        feed(store.outcomes())
    return h.hexdigest()


def _crash_child(path: str, n_prims: int) -> None:
    """Open the store, write a big HMS and a roadmap inside one transaction, die before COMMIT."""
    store = ExperienceStore(path, make_fingerprint())
    store.load_hms()
    with store.transaction():
        store.save_hms(make_state(n_prims, n_wp=1000, seed=99))
        store.save_roadmap({"vertices": np.ones((10, DIM))}, {"crashed": True})
        os._exit(1)


@pytest.fixture
def store_path(tmp_path: Path) -> Path:
    """Path of a not yet existing store file."""
    return tmp_path / "exp.ahmp"


@pytest.fixture
def store(store_path: Path) -> Any:
    """A freshly created store, closed after the test."""
    s = ExperienceStore(store_path, make_fingerprint())
    yield s
    s.close()


# --------------------------------------------------------------------------------------------
# Round trips
# --------------------------------------------------------------------------------------------


def test_empty_store_has_nothing(store: ExperienceStore) -> None:
    """A new store holds no roadmap, HMS, belief, meta or outcomes."""
    assert not store.has_roadmap()
    assert store.load_roadmap() is None
    assert store.load_hms() is None
    assert store.load_belief() is None
    assert store.get_meta("x") is None
    assert store.get_meta("x", 7) == 7
    assert store.outcomes() == []
    assert store.fingerprint == make_fingerprint()


def test_roadmap_round_trip_keeps_dtype_shape_values(store: ExperienceStore) -> None:
    """Roadmap arrays come back with the same dtype, shape and values; meta as JSON."""
    rng = np.random.default_rng(1)
    arrays: dict[str, np.ndarray] = {
        "vertices": rng.standard_normal((50, DIM)),
        "indptr": np.arange(0, 101, 2, dtype=np.int64),
        "indices": rng.integers(0, 50, 100).astype(np.int32),
        "weights": rng.random(100).astype(np.float32),
        "special": np.array([0.5, np.inf, np.nan], dtype=np.float32),
        "empty": np.zeros((0, DIM)),
        "format_version": np.array(2),
        "complete": np.array(True),
        "metric_kinds": np.array(["RealVectorStateSpace", "SO2"]),
        "fortran": np.asfortranarray(rng.standard_normal((4, 3))),
    }
    meta = {"seed": 5, "name": "prm", "nested": {"a": [1, 2.5, None]}, "n_vertices": 50}
    store.save_roadmap(arrays, meta)
    assert store.has_roadmap()
    loaded = store.load_roadmap()
    assert loaded is not None
    got, got_meta = loaded
    assert got_meta == meta
    assert sorted(got) == sorted(arrays)
    for name, a in arrays.items():
        assert _same(got[name], a), name


def test_save_roadmap_replaces_previous(store: ExperienceStore) -> None:
    """A second save_roadmap drops arrays of the first."""
    store.save_roadmap({"a": np.ones(3), "b": np.zeros(2)}, {"v": 1})
    store.save_roadmap({"c": np.arange(4)}, {"v": 2})
    loaded = store.load_roadmap()
    assert loaded is not None
    assert sorted(loaded[0]) == ["c"]
    assert loaded[1] == {"v": 2}


def test_roadmap_object_array_is_refused(store: ExperienceStore) -> None:
    """Arrays that would need pickling raise StoreError and leave the store unchanged."""
    with pytest.raises(StoreError, match="pickling"):
        store.save_roadmap({"bad": np.array([{"x": 1}], dtype=object)}, {})
    assert not store.has_roadmap()


def test_hms_round_trip_with_inf_nan_and_extra_fields(store: ExperienceStore) -> None:
    """HMS state round-trips exactly, including inf/NaN metrics and unknown extra keys."""
    state = make_state(4)
    state["primitives"][0]["min_clearance"] = math.inf
    state["primitives"][1]["energy"] = math.nan
    state["primitives"][2]["duration"] = -math.inf
    state["primitives"][3]["note"] = {"source": "demo"}
    store.save_hms(state)
    got = store.load_hms()
    assert_hms_equal(got, state)
    assert got is not None
    assert got["primitives"][0]["waypoints"].dtype == np.float64
    assert got["primitives"][0]["vertex_ids"].dtype == np.int64
    assert all(isinstance(k, int) for k in got["weights"])


def test_hms_keeps_the_conditions_a_primitive_was_chosen_under(store: ExperienceStore) -> None:
    """Primitive.chosen_under survives the store (a new process sees the decision contexts); a
    row written without it loads as chosen under unknown conditions."""
    from ahmp_ompl.hms import HeuristicMotionSpace

    state = make_state(2)
    state["primitives"][0]["chosen_under"] = [[3, 0, 0, 6]]
    store.save_hms(state)
    got = store.load_hms()
    assert got is not None
    hms = HeuristicMotionSpace.from_state(got)
    pids = [int(r["pid"]) for r in state["primitives"]]
    assert hms.primitives[pids[0]].chosen_under == {(3, 0, 0, 6)}
    assert hms.primitives[pids[1]].chosen_under == set()


def test_hms_empty_state_round_trip(store: ExperienceStore) -> None:
    """An HMS with no primitives and no weights round-trips (and is not None)."""
    state = {"dim": DIM, "alpha": 0.1, "next_pid": 0, "weights": {}, "primitives": []}
    store.save_hms(state)
    assert store.load_hms() == state


def test_hms_incremental_changed_and_removed(store: ExperienceStore) -> None:
    """changed/removed: counters grow by the change, scalars are replaced, new pids inserted,
    removed pids deleted with the priors of vertices no stored primitive passes; weights add."""
    state = make_state(5)
    store.save_hms(state)
    rng = np.random.default_rng(7)
    prims = {p["pid"]: dict(p) for p in state["primitives"]}
    prims[1].update(uses=40, min_clearance=0.5)            # changed
    prims[5] = make_primitive(5, 3, rng)                   # added
    del prims[2]                                           # removed explicitly
    del prims[3]                                           # gone from state, listed as changed
    prims[0] = dict(prims[0], uses=99)                     # edited but not listed: store keeps old
    u1 = int(prims[1]["vertex_ids"][1])
    weights = {v: w for v, w in state["weights"].items()}
    weights[u1] += 1.0
    new = {"dim": DIM, "alpha": 0.07, "next_pid": 6, "weights": weights,
           "primitives": list(prims.values())}
    store.save_hms(new, changed=[1, 5, 3], removed=[2])
    orig = {p["pid"]: p for p in state["primitives"]}
    kept = {int(v) for pid in (0, 1, 4) for v in orig[pid]["vertex_ids"] if v >= 0}
    want_w = {v: w for v, w in state["weights"].items() if v in kept}
    want_w[u1] += 1.0
    want = {"dim": DIM, "alpha": 0.05, "next_pid": 6, "weights": want_w,
            "primitives": [orig[0], orig[4], prims[1], prims[5]]}
    assert_hms_equal(store.load_hms(), want)


def test_hms_save_never_deletes_unnamed_primitives(store: ExperienceStore) -> None:
    """changed=None writes the state's primitives but deletes none it does not name."""
    store.save_hms(make_state(5))
    small = make_state(5)
    small["primitives"] = small["primitives"][:2]
    store.save_hms(small)
    got = store.load_hms()
    assert got is not None and [p["pid"] for p in got["primitives"]] == [0, 1, 2, 3, 4]


def test_hms_malformed_state_raises_and_keeps_previous(store: ExperienceStore) -> None:
    """A malformed state raises StoreError naming the problem; the stored HMS is unchanged."""
    state = make_state(2)
    store.save_hms(state)
    bad = make_state(2)
    del bad["primitives"][1]["uses"]
    with pytest.raises(StoreError, match="uses"):
        store.save_hms(bad)
    wrong_dim = make_state(2)
    wrong_dim["primitives"][0]["waypoints"] = np.zeros((3, DIM + 1))
    with pytest.raises(StoreError, match="shape"):
        store.save_hms(wrong_dim)
    with pytest.raises(StoreError, match="dim"):
        store.save_hms({"alpha": 1.0})
    assert_hms_equal(store.load_hms(), state)


def test_real_hms_and_belief_round_trip(store: ExperienceStore) -> None:
    """HeuristicMotionSpace.to_state and BayesianNetwork.to_dict survive save/load/rebuild."""
    hms = HeuristicMotionSpace(DIM, alpha=0.2)
    rng = np.random.default_rng(4)
    for k in range(3):
        hms.add(rng.standard_normal((4, DIM)), np.array([-1, 10 + k, 20 + k, -1]),
                length=1.0 + k, energy=0.5, duration=2.0)
    store.save_hms(hms.to_state())
    rebuilt = HeuristicMotionSpace.from_state(store.load_hms() or {})
    assert_hms_equal(rebuilt.to_state(), hms.to_state())
    bn = BayesianNetwork()
    store.save_belief(bn.to_dict())
    loaded = store.load_belief()
    assert loaded == bn.to_dict()
    assert BayesianNetwork.from_dict(loaded).to_dict() == bn.to_dict()


def test_belief_must_be_a_network_and_learned_counts_round_trip(store: ExperienceStore) -> None:
    """save_belief refuses a dict that is not a network; a learned network comes back."""
    with pytest.raises(StoreError, match="BayesianNetwork"):
        store.save_belief({"counts": {"A": [[0.5, 1.25]]}, "n": 3})
    assert store.load_belief() is None
    bn = _learned_network(5)
    store.save_belief(bn.to_dict())
    back = BayesianNetwork.from_dict(store.load_belief() or {})
    assert back.num_outcomes == 5
    for node in bn.to_dict()["counts"]:
        np.testing.assert_allclose(back.counts(node), bn.counts(node), rtol=1e-12)


def test_belief_increments_of_two_connections_add_up(store: ExperienceStore,
                                                     store_path: Path) -> None:
    """Two connections that each learn outcomes from the same start store the sum of both."""
    with ExperienceStore(store_path, make_fingerprint()) as other:
        a, b = _learned_network(3, seed=1), _learned_network(4, seed=2)
        store.save_belief(a.to_dict())
        other.save_belief(b.to_dict())
        got = BayesianNetwork.from_dict(other.load_belief() or {})
    prior = BayesianNetwork()
    assert got.num_outcomes == 7
    for node in prior.to_dict()["counts"]:
        np.testing.assert_allclose(
            got.counts(node), a.counts(node) + b.counts(node) - prior.counts(node), rtol=1e-12)


def test_meta_round_trip_and_overwrite(store: ExperienceStore) -> None:
    """set_meta/get_meta store JSON values; setting a key again replaces it."""
    store.set_meta("scene", {"digest": "abc", "obstacles": [1, 2]})
    store.set_meta("world_version", 3)
    store.set_meta("world_version", 4)
    store.set_meta("none", None)
    assert store.get_meta("scene") == {"digest": "abc", "obstacles": [1, 2]}
    assert store.get_meta("world_version") == 4
    assert store.get_meta("none", "default") is None
    with pytest.raises(StoreError, match="JSON"):
        store.set_meta("bad", object())


def test_outcomes_append_with_id_and_timestamp(store: ExperienceStore) -> None:
    """Outcome records come back in order with increasing ids and a timestamp added."""
    store.append_outcomes([{"status": "success", "t": 0.5}, {"status": "timeout"}])
    store.append_outcomes(iter([{"status": "success", "path": [1, 2]}]))
    store.append_outcomes([])
    out = store.outcomes()
    assert [o["status"] for o in out] == ["success", "timeout", "success"]
    assert [o["id"] for o in out] == sorted(o["id"] for o in out)
    assert len({o["id"] for o in out}) == 3
    assert all(isinstance(o["timestamp"], float) and o["timestamp"] > 1e9 for o in out)
    assert {k: v for k, v in out[2].items() if k not in ("id", "timestamp")} == {
        "status": "success", "path": [1, 2]}


def test_outcome_reserved_key_raises(store: ExperienceStore) -> None:
    """A record holding 'id' or 'timestamp' raises StoreError and appends nothing."""
    with pytest.raises(StoreError, match="reserved"):
        store.append_outcomes([{"ok": 1}, {"timestamp": 3.0}])
    assert store.outcomes() == []


# --------------------------------------------------------------------------------------------
# Persistence across processes and crashes
# --------------------------------------------------------------------------------------------


def _learned_network(n: int, seed: int = 0) -> BayesianNetwork:
    """A network updated with ``n`` random outcomes."""
    from ahmp_ompl.belief import Observation, PathFeatures

    rng = np.random.default_rng(seed)
    bn = BayesianNetwork()
    for _ in range(n):
        bn.update(Observation(current_speed=float(rng.uniform(0, 1))),
                  PathFeatures(float(rng.uniform(0.1, 3)), float(rng.uniform(0, 0.3))),
                  bool(rng.integers(2)))
    return bn


def _fill(store: ExperienceStore) -> dict[str, Any]:
    state = make_state(6)
    state["primitives"][0]["min_clearance"] = math.inf
    store.save_hms(state)
    store.save_roadmap({"vertices": np.arange(30_000.0).reshape(10_000, DIM),  # > every vertex id
                        "indices": np.arange(8, dtype=np.int64)}, {"seed": 1})
    store.save_belief(_learned_network(2).to_dict())
    store.set_meta("scene", "s1")
    store.append_outcomes([{"status": "success"}])
    return state


def test_reopen_in_new_process_gives_identical_data(store: ExperienceStore,
                                                    store_path: Path) -> None:
    """A new Python process reading the file gets exactly what this process reads."""
    state = _fill(store)
    store.close()
    code = f"import sys; sys.path.insert(0, {TESTS_DIR!r}); import test_store; " \
           f"print(test_store.digest({str(store_path)!r}))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == digest(str(store_path))
    with ExperienceStore(store_path, make_fingerprint(), create=False) as again:
        assert_hms_equal(again.load_hms(), state)


def test_crash_mid_transaction_leaves_previous_state(store: ExperienceStore,
                                                     store_path: Path) -> None:
    """A writer killed inside a transaction (after its data hit the file) changes nothing."""
    state = _fill(store)
    store.close()
    before = digest(str(store_path))
    size_before = store_path.stat().st_size
    ctx = multiprocessing.get_context("spawn")
    child = ctx.Process(target=_crash_child, args=(str(store_path), 600))
    child.start()
    child.join(timeout=120)
    assert child.exitcode == 1
    journal = store_path.with_name(store_path.name + "-wal")
    assert journal.exists() and journal.stat().st_size > 0   # uncommitted frames were written
    assert store_path.stat().st_size == size_before         # to the log, not to the file
    assert ExperienceStore.read_fingerprint(store_path) == make_fingerprint()
    assert digest(str(store_path)) == before
    with ExperienceStore(store_path, make_fingerprint()) as again:
        assert_hms_equal(again.load_hms(), state)
        again.set_meta("after", True)                        # still writable
        assert again.get_meta("after") is True
    assert not journal.exists()


def test_transaction_rolls_back_on_exception(store: ExperienceStore) -> None:
    """An exception inside transaction() undoes every write of the block, nested ones too."""
    store.set_meta("k", 1)
    with pytest.raises(RuntimeError), store.transaction():
        store.set_meta("k", 2)
        with store.transaction():
            store.save_belief(BayesianNetwork().to_dict())
            store.append_outcomes([{"s": 1}])
        raise RuntimeError("boom")
    assert store.get_meta("k") == 1
    assert store.load_belief() is None
    assert store.outcomes() == []


def test_nested_transaction_commits_at_outermost(store: ExperienceStore,
                                                 store_path: Path) -> None:
    """Writes of an inner block are invisible to another connection until the outer commits."""
    with ExperienceStore(store_path, make_fingerprint()) as reader:
        with store.transaction():
            with store.transaction():
                store.set_meta("k", "v")
            assert reader.get_meta("k") is None
        assert reader.get_meta("k") == "v"


# --------------------------------------------------------------------------------------------
# Fingerprints
# --------------------------------------------------------------------------------------------

MISMATCH_CASES = [
    ("format_version", FORMAT_VERSION + 1,
     f"format_version: store has {FORMAT_VERSION}, this problem has {FORMAT_VERSION + 1}"),
    ("robot_hash", None, f"robot_hash: store has {'ab' * 32!r}, this problem has None"),
    ("joint_names", ("j1", "j2", "jX"),
     "joint_names: store has ['j1', 'j2', 'j3'], this problem has ['j1', 'j2', 'jX']"),
    ("lower", (-1.0, -2.5, -3.0),
     "lower: store has [-1.0, -2.0, -3.0], this problem has [-1.0, -2.5, -3.0]"),
    ("upper", (1.0, 2.0, 3.5),
     "upper: store has [1.0, 2.0, 3.0], this problem has [1.0, 2.0, 3.5]"),
    ("resolution", 0.1, "resolution: store has 0.05, this problem has 0.1"),
]


@pytest.mark.parametrize(("field", "value", "expected"), MISMATCH_CASES,
                         ids=[c[0] for c in MISMATCH_CASES])
def test_fingerprint_mismatch_names_field_and_both_values(
    store: ExperienceStore, store_path: Path, field: str, value: Any, expected: str
) -> None:
    """Each compared field, when different, fails the open naming the file, field and values."""
    store.close()
    with pytest.raises(FingerprintMismatchError) as info:
        ExperienceStore(store_path, make_fingerprint(**{field: value}))
    msg = str(info.value)
    assert expected in msg
    assert str(store_path) in msg
    assert ExperienceStore.read_fingerprint(store_path) == make_fingerprint()


def test_fingerprint_mismatch_lists_every_field(store: ExperienceStore, store_path: Path) -> None:
    """A problem differing in several fields gets all of them in one message."""
    store.close()
    other = make_fingerprint(joint_names=("a", "b", "c"), resolution=0.2, robot_hash="ff")
    with pytest.raises(FingerprintMismatchError) as info:
        ExperienceStore(store_path, other)
    msg = str(info.value)
    for field in ("joint_names", "resolution", "robot_hash"):
        assert f"{field}: store has" in msg
    for field in ("format_version", "lower", "upper"):
        assert f"{field}:" not in msg
    assert isinstance(info.value, StoreError)


def test_fingerprint_tolerances() -> None:
    """Bounds within 1e-9 and resolution within relative 1e-9 match; larger differences do not."""
    fp = make_fingerprint()
    assert fp.mismatch(make_fingerprint(lower=(-1.0 + 1e-12, -2.0, -3.0),
                                        resolution=0.05 * (1 + 1e-12))) == []
    assert fp.mismatch(make_fingerprint(package_version="0.0.0")) == []
    diffs = fp.mismatch(make_fingerprint(lower=(-1.0, -2.0, -3.0 + 1e-6)))
    assert len(diffs) == 1 and diffs[0].startswith("lower:") and "j3" in diffs[0]
    assert fp.mismatch(make_fingerprint(resolution=0.05 * (1 + 1e-6)))[0].startswith("resolution")
    fewer = fp.mismatch(make_fingerprint(joint_names=("j1", "j2"), lower=(-1.0, -2.0),
                                         upper=(1.0, 2.0)))
    assert [d.split(":")[0] for d in fewer] == ["joint_names", "lower", "upper"]
    assert "length 3 vs 2" in fewer[1]


def test_package_version_mismatch_only_warns(store: ExperienceStore, store_path: Path,
                                             caplog: pytest.LogCaptureFixture) -> None:
    """Another package version opens the store and logs one warning naming both versions."""
    store.close()
    with caplog.at_level(logging.WARNING, logger="ahmp_ompl.store"), \
            ExperienceStore(store_path, make_fingerprint(package_version="9.9.9")) as s:
        assert s.fingerprint.package_version == __version__
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert "9.9.9" in warnings[0].getMessage() and __version__ in warnings[0].getMessage()


def test_fingerprint_dict_round_trip_and_validation() -> None:
    """to_dict is JSON-able and from_dict inverts it; sequences become tuples; bad input raises."""
    fp = make_fingerprint(lower=np.array([-1.0, -2.0, -3.0]), joint_names=["j1", "j2", "j3"])
    assert fp == make_fingerprint()
    assert Fingerprint.from_dict(json.loads(json.dumps(fp.to_dict()))) == fp
    with pytest.raises(StoreError, match="resolution"):
        Fingerprint.from_dict({k: v for k, v in fp.to_dict().items() if k != "resolution"})
    with pytest.raises(StoreError, match="resolution"):
        make_fingerprint(resolution=0.0)
    with pytest.raises(StoreError, match="length"):
        make_fingerprint(upper=(1.0,))
    plain = make_fingerprint(robot_hash=None)
    assert Fingerprint.from_dict(plain.to_dict()).robot_hash is None


def test_read_fingerprint_does_not_need_the_problem(store: ExperienceStore,
                                                    store_path: Path) -> None:
    """read_fingerprint returns the stored fingerprint of a file (even while it is open)."""
    assert ExperienceStore.read_fingerprint(store_path) == make_fingerprint()
    with pytest.raises(StoreError, match="does not exist"):
        ExperienceStore.read_fingerprint(store_path.with_name("missing.ahmp"))


def test_open_existing_uses_the_stored_fingerprint(store: ExperienceStore, store_path: Path,
                                                   tmp_path: Path) -> None:
    """open_existing opens a store under its own fingerprint, and names a missing file or a
    file that is not a store as an input error (the file is not created)."""
    store.set_meta("k", 7)
    with ExperienceStore.open_existing(store_path) as s:
        assert s.fingerprint == make_fingerprint() and s.get_meta("k") == 7
    missing = tmp_path / "missing.ahmp"
    with pytest.raises(InputError, match="store file not found"):
        ExperienceStore.open_existing(missing)
    assert not missing.exists()
    text = tmp_path / "notes.txt"
    text.write_bytes(b"this is not a database\n" * 200)
    with pytest.raises(InputError, match="not SQLite"):
        ExperienceStore.open_existing(text)


# --------------------------------------------------------------------------------------------
# Bad files and paths
# --------------------------------------------------------------------------------------------


def test_non_sqlite_file_raises_store_error(tmp_path: Path) -> None:
    """A file that is not SQLite raises StoreError saying so, and is left untouched."""
    path = tmp_path / "notes.txt"
    content = b"this is not a database\n" * 200
    path.write_bytes(content)
    with pytest.raises(StoreError, match="not SQLite"):
        ExperienceStore(path, make_fingerprint())
    with pytest.raises(StoreError, match="not SQLite"):
        ExperienceStore.read_fingerprint(path)
    assert path.read_bytes() == content


def test_foreign_sqlite_db_raises_store_error(tmp_path: Path) -> None:
    """An SQLite database of another application raises StoreError and is not modified."""
    path = tmp_path / "other.db"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE runs (x INTEGER)")
    conn.commit()
    conn.close()
    with pytest.raises(StoreError, match="not an ahmp_ompl experience store"):
        ExperienceStore(path, make_fingerprint())
    with pytest.raises(StoreError, match="not an ahmp_ompl experience store"):
        ExperienceStore.read_fingerprint(path)
    conn = sqlite3.connect(path)
    tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master")]
    conn.close()
    assert tables == ["runs"]


def test_zero_byte_file_becomes_a_store(tmp_path: Path) -> None:
    """An empty existing file is initialised like a new one."""
    path = tmp_path / "empty.ahmp"
    path.touch()
    with ExperienceStore(path, make_fingerprint(), create=False) as s:
        s.set_meta("k", 1)
    assert ExperienceStore.read_fingerprint(path) == make_fingerprint()


def test_create_false_on_missing_file_raises(store_path: Path) -> None:
    """create=False refuses to create a missing file."""
    with pytest.raises(StoreError, match="does not exist"):
        ExperienceStore(store_path, make_fingerprint(), create=False)
    assert not store_path.exists()


def test_missing_parent_directory_raises(tmp_path: Path) -> None:
    """A path whose directory does not exist raises StoreError naming the directory."""
    path = tmp_path / "nope" / "exp.ahmp"
    with pytest.raises(StoreError, match="nope"):
        ExperienceStore(path, make_fingerprint())


def test_directory_path_raises(tmp_path: Path) -> None:
    """A directory given as the store path raises StoreError."""
    with pytest.raises(StoreError, match="directory"):
        ExperienceStore(tmp_path, make_fingerprint())


def test_closed_store_raises(store_path: Path) -> None:
    """Using a closed store raises StoreError; close is idempotent; `with` closes."""
    with ExperienceStore(store_path, make_fingerprint()) as s:
        s.set_meta("k", 1)
    with pytest.raises(StoreError, match="closed"):
        s.get_meta("k")
    s.close()


# --------------------------------------------------------------------------------------------
# Summary
# --------------------------------------------------------------------------------------------


def test_summary_counts(store: ExperienceStore, store_path: Path) -> None:
    """summary reports sizes and counts from shapes, or from roadmap meta when given."""
    s0 = store.summary()
    assert s0["has_roadmap"] is False and s0["roadmap_vertices"] is None
    assert s0["n_primitives"] == 0 and s0["n_highway_nodes"] == 0 and s0["has_belief"] is False
    state = _fill(store)
    s1 = store.summary()
    assert s1["path"] == str(store_path)
    assert s1["size_bytes"] == store_path.stat().st_size
    assert s1["fingerprint"] == make_fingerprint().to_dict()
    assert (s1["roadmap_vertices"], s1["roadmap_edges"]) == (10_000, 4)   # indices: both ways
    assert s1["n_primitives"] == 6
    assert s1["n_highway_nodes"] == len(state["weights"])
    assert s1["n_outcomes"] == 1
    assert s1["has_belief"] is True
    assert s1["meta_keys"] == ["scene"]
    assert s0["created"] == s1["created"] <= s1["updated"]
    store.save_roadmap({"vertices": np.zeros((3, DIM))}, {"n_vertices": 11, "n_edges": 22})
    assert (store.summary()["roadmap_vertices"], store.summary()["roadmap_edges"]) == (11, 22)
    json.dumps(store.summary())


# --------------------------------------------------------------------------------------------
# Damage detection
# --------------------------------------------------------------------------------------------

#: Roadmap of the damage tests: vertices and PRM neighbours per vertex (edges both ways).
DAMAGE_N, DAMAGE_DEG = 400, 6


def _sound_store(path: Path) -> None:
    """A closed store with a CSR roadmap, primitives on it, a learned network and outcomes."""
    import scipy.sparse as sp

    rng = np.random.default_rng(11)
    n = DAMAGE_N
    a = np.repeat(np.arange(n), DAMAGE_DEG // 2)
    b = (a + rng.integers(1, n, a.size)) % n
    m = sp.csr_matrix((np.ones(2 * a.size), (np.concatenate([a, b]), np.concatenate([b, a]))),
                      shape=(n, n))
    m.sort_indices()
    vertices = rng.uniform(-1.0, 1.0, (n, DIM))
    with ExperienceStore(path, make_fingerprint()) as store:
        store.save_roadmap({"vertices": vertices, "indptr": m.indptr.astype(np.int64),
                            "indices": m.indices.astype(np.int64),
                            "weights": rng.uniform(0.1, 1.0, m.nnz)},
                           {"n_vertices": n, "complete": True})
        state = make_state(8)
        for p in state["primitives"]:
            p["vertex_ids"] = np.where(p["vertex_ids"] >= 0, p["vertex_ids"] % n, -1)
        state["weights"] = {int(v) % n: 0.5 for p in state["primitives"]
                            for v in p["vertex_ids"] if v >= 0}
        store.save_hms(state)
        store.save_belief(_learned_network(4).to_dict())
        store.append_outcomes([{"status": "success"}] * 3)
    assert not path.with_name(path.name + "-wal").exists()


def _rewrite_array(path: Path, name: str, change: Any) -> None:
    """Replace roadmap array ``name`` by ``change(array)`` with a matching dtype, shape and CRC
    (damage a checksum cannot see: a buggy writer, not a bit flip)."""
    import contextlib
    import io
    import zlib

    with contextlib.closing(sqlite3.connect(path)) as conn, conn:
        (data,) = conn.execute("SELECT data FROM roadmap_array WHERE name = ?", (name,)).fetchone()
        a = change(np.load(io.BytesIO(data)))
        buf = io.BytesIO()
        np.save(buf, a)
        blob = buf.getvalue()
        conn.execute("UPDATE roadmap_array SET data = ?, crc = ?, dtype = ?, shape = ? WHERE name = ?",
                     (blob, zlib.crc32(blob), a.dtype.str, json.dumps(list(a.shape)), name))


def _sql(path: Path, statement: str) -> None:
    import contextlib

    with contextlib.closing(sqlite3.connect(path)) as conn, conn:
        conn.execute(statement)


def _poke(path: Path, offset: int, data: bytes) -> None:
    with path.open("r+b") as f:
        f.seek(offset)
        f.write(data)


def _set(a: np.ndarray, index: tuple[int, ...], value: Any) -> np.ndarray:
    a = a.copy()
    a[index] = value
    return a


DAMAGE = {
    "truncated file": (lambda p: os.truncate(p, p.stat().st_size // 2), "damaged"),
    "random bytes in the middle": (
        lambda p: _poke(p, p.stat().st_size // 2, np.random.default_rng(1).bytes(512)), "damaged"),
    "garbage header": (lambda p: _poke(p, 0, np.random.default_rng(2).bytes(100)), "not SQLite"),
    "wrong application id": (lambda p: _sql(p, "PRAGMA application_id = 7"), "application_id"),
    "a table dropped": (lambda p: _sql(p, "DROP TABLE hms_weight"), "['hms_weight'] are missing"),
    "corrupted npy blob": (
        lambda p: _sql(p, "UPDATE roadmap_array SET data = CAST(substr(data, 1, 80) || "
                          "zeroblob(64) AS BLOB) WHERE name = 'indices'"), "checksum"),
    "out-of-range roadmap index": (
        lambda p: _rewrite_array(p, "indices", lambda a: _set(a, (3,), DAMAGE_N)),
        f"outside the {DAMAGE_N} vertices"),
    "NaN vertex": (lambda p: _rewrite_array(p, "vertices", lambda a: _set(a, (5, 1), np.nan)),
                   "vertex 5 is not finite"),
    "wrong dtype": (lambda p: _rewrite_array(p, "indices", lambda a: a.astype(np.float64)),
                    "expected an integer type"),
    "not SQLite at all": (lambda p: p.write_text("roadmap: none\n" * 300), "not SQLite"),
}


@pytest.mark.parametrize("kind", list(DAMAGE), ids=list(DAMAGE))
def test_inspect_names_the_store_and_the_damage(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """ahmp inspect on a damaged store exits 2 with one line naming the file and the damage."""
    from ahmp_ompl.cli import run

    path = tmp_path / "damaged.ahmp"
    _sound_store(path)
    assert run(["inspect", "--store", str(path)]) == 0
    capsys.readouterr()
    damage, expected = DAMAGE[kind]
    damage(path)
    assert run(["inspect", "--store", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and expected in err, err


def test_check_passes_on_a_sound_store_and_reports_what_it_read(tmp_path: Path) -> None:
    """check() on an undamaged store returns the counts it verified."""
    path = tmp_path / "sound.ahmp"
    _sound_store(path)
    with ExperienceStore(path, make_fingerprint()) as store:
        report = store.check()
    assert (report["roadmap_vertices"], report["primitives"], report["belief"]) == (DAMAGE_N, 8, True)
    assert report["integrity"] == "integrity_check" and report["total_s"] >= report["sqlite_s"] >= 0.0


def test_damaged_primitive_fails_load_with_store_damaged_error(tmp_path: Path) -> None:
    """A flipped byte in a primitive's waypoints fails load_hms naming the primitive."""
    path = tmp_path / "prim.ahmp"
    _sound_store(path)
    _sql(path, "UPDATE hms_primitive SET waypoints = CAST(substr(waypoints, 1, 200) || x'00' || "
               "substr(waypoints, 202) AS BLOB) WHERE pid = 3")
    with ExperienceStore(path, make_fingerprint()) as store, \
            pytest.raises(StoreDamagedError, match="primitive 3 fails its checksum"):
        store.load_hms()


def test_old_format_is_refused_with_rebuild_advice(tmp_path: Path) -> None:
    """A store of format version 1 is refused, naming both versions and `ahmp roadmap build`."""
    path = tmp_path / "old.ahmp"
    ExperienceStore(path, make_fingerprint()).close()
    _sql(path, "PRAGMA user_version = 1")
    with pytest.raises(FingerprintMismatchError, match="store has 1, this problem has 2.*ahmp roadmap build"):
        ExperienceStore(path, make_fingerprint())


def test_primitive_ids_come_from_sqlite_and_are_never_reused(store: ExperienceStore,
                                                            store_path: Path) -> None:
    """add_primitive on two connections hands out distinct ids; a deleted id is not reused."""
    rec = make_primitive(0, 4, np.random.default_rng(0))
    with ExperienceStore(store_path, make_fingerprint()) as other:
        ids = [store.add_primitive(rec, DIM, 0.05), other.add_primitive(rec, DIM, 0.05),
               store.add_primitive(rec, DIM, 0.05)]
    assert len(set(ids)) == 3
    state = store.load_hms()
    assert state is not None
    store.save_hms(state, changed=[], removed=[max(ids)])
    assert store.add_primitive(rec, DIM, 0.05) == max(ids) + 1


def test_counter_and_weight_increments_of_two_connections_add_up(store: ExperienceStore,
                                                                store_path: Path) -> None:
    """Two connections that each add uses and prior weight to one primitive store the sums;
    pull_hms hands each the other's increments."""
    rec = make_primitive(0, 4, np.random.default_rng(0), uses=1, successes=0, failures=0)
    pid = store.add_primitive(rec, DIM, 0.05)
    u = int(rec["vertex_ids"][1])
    with ExperienceStore(store_path, make_fingerprint()) as other:
        mine, theirs = store.load_hms(), other.load_hms()
        assert mine is not None and theirs is not None
        for state, uses, w in ((mine, 3, 0.25), (theirs, 5, 0.5)):
            state["primitives"][0]["uses"] = uses
            state["weights"][u] = state["weights"].get(u, 0.0) + w
        store.save_hms(mine, changed=[pid])
        other.save_hms(theirs, changed=[pid])
        pull = store.pull_hms()
        assert pull is not None and pull.counters == {pid: (4, 0, 0)}
        assert pull.weights == {u: pytest.approx(0.5)}
        assert store.pull_hms() is None   # nothing new since
    final = store.load_hms()
    assert final is not None
    assert final["primitives"][0]["uses"] == 1 + 2 + 4
    assert final["weights"][u] == pytest.approx(0.75)


def test_another_roadmap_detaches_primitives_a_longer_one_keeps_them(tmp_path: Path) -> None:
    """Replacing the roadmap by another one sets primitive vertex ids to -1 and drops priors;
    the same roadmap grown further (a resumed build) keeps both."""
    path = tmp_path / "replace.ahmp"
    _sound_store(path)
    with ExperienceStore(path, make_fingerprint()) as store:
        arrays, _ = store.load_roadmap() or ({}, {})
        before = store.load_hms()
        assert before is not None and before["weights"]
        grown = np.vstack([arrays["vertices"], np.zeros((5, DIM))])
        store.save_roadmap({"vertices": grown}, {"n_vertices": len(grown)})
        kept = store.load_hms()
        assert kept is not None and kept["weights"] == before["weights"]
        store.save_roadmap({"vertices": np.ones((50, DIM))}, {"n_vertices": 50}, force=True)
        after = store.load_hms()
        store.check()
    assert after is not None and after["weights"] == {}
    assert all(np.all(p["vertex_ids"] == -1) for p in after["primitives"])
    for old, new in zip(before["primitives"], after["primitives"], strict=True):
        assert np.array_equal(old["waypoints"], new["waypoints"])


# --------------------------------------------------------------------------------------------
# The planner's roadmap in the store: symmetry checked once, when written
# --------------------------------------------------------------------------------------------


def _planner_roadmap(n: int = 300) -> Any:
    from ahmp_ompl.roadmap import Roadmap

    rng = np.random.default_rng(8)
    v = rng.uniform(-1.0, 1.0, (n, DIM))
    a = np.arange(n - 1)
    src, dst = np.concatenate([a, a + 1]), np.concatenate([a + 1, a])  # a chain
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))])
    return Roadmap(v, indptr, dst, np.linalg.norm(v[src] - v[dst], axis=1))


def test_planner_store_checks_symmetry_when_writing_not_when_loading(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A roadmap the planner stores is checked for symmetry once, at the write; loading it runs
    no second check (0.1-0.4 s at 100k milestones) and hands back the same roadmap, read-only."""
    from ahmp_ompl.ahmp.persistence import PlannerStore
    from ahmp_ompl.roadmap import graph

    rm = _planner_roadmap()
    calls: list[int] = []
    real = graph._symmetric
    monkeypatch.setattr(graph, "_symmetric", lambda *a: calls.append(1) or real(*a))
    store = PlannerStore(tmp_path / "sym.ahmp", make_fingerprint(), None)
    store.save_roadmap(rm, {"n_vertices": rm.n_vertices, "complete": True})
    store.close()
    assert calls == [1]
    loaded = PlannerStore(tmp_path / "sym.ahmp", make_fingerprint(), None).load().roadmap
    assert calls == [1] and loaded is not None
    np.testing.assert_array_equal(loaded.indices, rm.indices)
    np.testing.assert_array_equal(loaded.weights, rm.weights)
    assert not loaded.indices.flags.writeable and not loaded.vertices.flags.writeable


def test_planner_store_refuses_an_asymmetric_roadmap(tmp_path: Path) -> None:
    """A roadmap whose edge weights differ by direction is not written (the load would trust it)."""
    from ahmp_ompl.ahmp.persistence import PlannerStore
    from ahmp_ompl.roadmap import Roadmap

    rm = _planner_roadmap()
    w = np.array(rm.weights)
    w[0] += 0.5
    bad = Roadmap(rm.vertices, rm.indptr, rm.indices, w)
    store = PlannerStore(tmp_path / "bad.ahmp", make_fingerprint(), None)
    with pytest.raises(StoreError, match="not symmetric"):
        store.save_roadmap(bad, {"n_vertices": bad.n_vertices, "complete": True})
    assert not store.has_roadmap


def test_roadmap_stored_without_the_flag_is_checked_at_load(tmp_path: Path) -> None:
    """A roadmap written without the write-time check (an older store) is still checked when
    loaded: an asymmetric one is reported as damage."""
    from ahmp_ompl.ahmp.persistence import PlannerStore
    from ahmp_ompl.errors import StoreDamagedError as Damaged

    arrays = _planner_roadmap().to_arrays()
    arrays["weights"] = arrays["weights"].copy()
    arrays["weights"][0] += 0.5
    with ExperienceStore(tmp_path / "old.ahmp", make_fingerprint()) as raw:
        raw.save_roadmap(arrays, {"n_vertices": 300, "complete": True})
    with pytest.raises(Damaged, match="symmetric"):
        PlannerStore(tmp_path / "old.ahmp", make_fingerprint(), None).load()

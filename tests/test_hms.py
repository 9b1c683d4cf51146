"""The Heuristic Motion Space: primitives, priors, exact reuse lookup, off-ramp selection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ahmp_ompl.errors import StoreError
from ahmp_ompl.hms import CHOSEN_UNDER_KEY, HeuristicMotionSpace

VERTICES = np.array([[0.5, 0.5], [0.3, 0.1], [0.7, 0.1], [5.0, 5.0]])


def _hms() -> HeuristicMotionSpace:
    hms = HeuristicMotionSpace(2, alpha=0.1)
    hms.add(np.array([[0.0, 0.0], [0.3, 0.1], [0.5, 0.5], [0.7, 0.1], [1.0, 0.0]]),
            np.array([-1, 1, 0, 2, -1]), length=2.0)
    return hms


def test_priors_are_normalised_and_grow_with_use() -> None:
    """p(u) sums to one over the highway nodes and a reused primitive's nodes gain weight."""
    hms = _hms()
    other = hms.add(np.array([[0.0, 1.0], [5.0, 5.0]]), np.array([-1, 3]), length=6.0)
    total = sum(hms.prior(u) for u in hms.highway_nodes)
    assert total == pytest.approx(1.0)
    before = hms.prior(3)
    hms.reinforce(other)
    assert hms.prior(3) > before
    assert hms.weights[0] == pytest.approx(math.exp(-0.1 * 2.0))


def test_exact_lookup_finds_both_directions_and_removal_forgets() -> None:
    """find_exact matches a primitive forwards and backwards; remove drops its highway nodes."""
    hms = _hms()
    fwd = hms.find_exact(np.array([0.0, 0.0]), np.array([1.0, 0.0]), 1e-9)
    rev = hms.find_exact(np.array([1.0, 0.0]), np.array([0.0, 0.0]), 1e-9)
    assert fwd is not None and not fwd[1]
    assert rev is not None and rev[1]
    assert hms.find_exact(np.array([0.0, 0.1]), np.array([1.0, 0.0]), 1e-3) is None
    hms.remove(fwd[0].pid)
    assert len(hms) == 0 and len(hms.highway_nodes) == 0 and not hms.weights


def test_offramp_at_a_vertex_near_the_goal() -> None:
    """With a highway vertex within tau of the goal, it is the off-ramp."""
    hms = _hms()
    ramp = hms.select_offramp(VERTICES, np.array([0.02, 0.0]), np.array([0.72, 0.14]),
                              tau=0.1, lam=1.0, uncertainty=lambda p: 0.0)
    assert ramp is not None
    assert ramp.off_vertex == 2 and ramp.i_off == 3
    assert ramp.i_on == 0 and ramp.on_vertex == -1  # the exact start configuration


def test_offramp_at_an_exact_end_when_no_vertex_is_near() -> None:
    """A goal near a cached end configuration but far from every highway vertex leaves the
    highway at that end (vertex id -1)."""
    hms = _hms()
    ramp = hms.select_offramp(VERTICES, np.array([0.02, 0.0]), np.array([1.05, 0.0]),
                              tau=0.2, lam=1.0, uncertainty=lambda p: 0.0)
    assert ramp is not None
    assert (ramp.i_on, ramp.i_off, ramp.on_vertex, ramp.off_vertex) == (0, 4, -1, -1)
    seg_q, seg_v = hms.segment(ramp.pid, ramp.i_on, ramp.i_off)
    assert len(seg_q) == 5 and list(seg_v) == [-1, 1, 0, 2, -1]


def test_no_offramp_when_start_or_goal_is_far() -> None:
    """Nothing within tau of the goal, or no waypoint within tau of the start: no highway."""
    hms = _hms()
    assert hms.select_offramp(VERTICES, np.array([0.0, 0.0]), np.array([3.0, 3.0]),
                              tau=0.2, lam=1.0, uncertainty=lambda p: 0.0) is None
    assert hms.select_offramp(VERTICES, np.array([0.0, 3.0]), np.array([1.0, 0.0]),
                              tau=0.2, lam=1.0, uncertainty=lambda p: 0.0) is None


def test_state_round_trip() -> None:
    """to_state / from_state keep primitives, metrics and priors."""
    hms = _hms()
    back = HeuristicMotionSpace.from_state(hms.to_state())
    assert list(back.primitives) == list(hms.primitives)
    np.testing.assert_array_equal(back.primitives[0].waypoints, hms.primitives[0].waypoints)
    assert back.weights == hms.weights


def test_state_keeps_the_decision_contexts_and_a_record_without_them_is_unknown() -> None:
    """to_state / from_state keep Primitive.chosen_under; a record without the field (a store
    written before it) gives a primitive chosen under unknown conditions (the empty set)."""
    hms = _hms()
    hms.primitives[0].chosen_under = {(2, 0, 1, 6), ()}
    state = hms.to_state()
    assert state["primitives"][0][CHOSEN_UNDER_KEY] == [[], [2, 0, 1, 6]]
    assert HeuristicMotionSpace.from_state(state).primitives[0].chosen_under == {(2, 0, 1, 6), ()}
    del state["primitives"][0][CHOSEN_UNDER_KEY]
    assert HeuristicMotionSpace.from_state(state).primitives[0].chosen_under == set()
    state["primitives"][0][CHOSEN_UNDER_KEY] = "calm"
    with pytest.raises(StoreError, match="chosen_under"):
        HeuristicMotionSpace.from_state(state)


def test_external_pid_is_used_and_the_local_counter_moves_past_it() -> None:
    """add(pid=...) keeps the given id (the store's); later local ids never collide with it."""
    hms = _hms()
    prim = hms.add(np.array([[0.0, 1.0], [5.0, 5.0]]), np.array([-1, 3]), length=6.0, pid=41)
    assert prim.pid == 41
    assert hms.add(np.array([[1.0, 1.0], [5.0, 5.0]]), np.array([-1, 3]), length=6.0).pid == 42
    with pytest.raises(ValueError, match="41 is already in use"):
        hms.add(np.array([[2.0, 1.0], [5.0, 5.0]]), np.array([-1, 3]), length=6.0, pid=41)


def test_merge_adds_others_primitives_and_increments_to_local_changes() -> None:
    """merge inserts new primitives at the given world version, adds counter and weight
    increments on top of unsaved local changes, and drops removed ids."""
    hms = _hms()
    mine = hms.primitives[0]
    mine.uses = 5                                   # a local change not yet saved
    other = {k: v for k, v in _hms().to_state()["primitives"][0].items()}
    other.update(pid=9, waypoints=np.array([[0.0, 1.0], [5.0, 5.0]]), vertex_ids=np.array([-1, 3]),
                 world_version=4, uses=2)
    w0 = hms.weights[0]
    added = hms.merge([other], counters={0: (3, 1, 0)}, weights={0: 0.5, 3: 0.25}, world_version=0)
    assert added == 1 and sorted(hms.primitives) == [0, 9]
    assert hms.primitives[9].world_version == 0 and hms.primitives[9].uses == 2
    assert (mine.uses, mine.successes) == (8, 1)
    assert hms.weights[0] == pytest.approx(w0 + 0.5) and hms.weights[3] == pytest.approx(0.25)
    assert 3 in hms.highway_nodes.tolist()
    assert hms.merge([other]) == 0                  # a known id is not added twice
    hms.merge(removed=[9])
    assert sorted(hms.primitives) == [0] and 3 not in hms.highway_nodes.tolist()


def _offramp_eager(hms: HeuristicMotionSpace, vertices, start, goal, tau, lam, unc, usable):  # type: ignore[no-untyped-def]
    """The off-ramp choice with every candidate scored first (the reference of the lazy one)."""
    g = np.asarray(goal, float)
    total = sum(hms.weights.values()) or 1.0
    scored = []
    for u, d in hms.near_highway(vertices, g, tau):
        through = hms._through[u]
        best_u = min(unc(hms.primitives[p]) for p, _ in through)
        scored.append(((hms.weights[u] / total) * math.exp(-lam * best_u) / (1.0 + d), (0, u), list(through)))
    for prim in hms.primitives.values():
        last = len(prim.waypoints) - 1
        for idx, nxt in ((0, 1), (last, last - 1)):
            d = math.dist(prim.waypoints[idx], g)
            if prim.vertex_ids[idx] >= 0 or d > tau:
                continue
            w = hms.weights.get(int(prim.vertex_ids[nxt]), math.exp(-hms.alpha * prim.length))
            scored.append(((w / total) * math.exp(-lam * unc(prim)) / (1.0 + d), (1, prim.pid * 2 + (idx > 0)),
                           [(prim.pid, idx)]))
    scored.sort(key=lambda t: (-t[0], t[1]))
    s = np.asarray(start, float)
    for score, _, entries in scored:
        best = None
        for pid, i_off in entries:
            prim = hms.primitives[pid]
            if not usable(prim):
                continue
            dists = np.linalg.norm(prim.waypoints - s, axis=1)
            k = int(np.argmin(dists))
            if dists[k] > tau or k == i_off:
                continue
            key = (unc(prim), float(dists[k]), pid, k, i_off)
            best = key if best is None or key < best else best
        if best is not None:
            return best[2], best[3], best[4], score
    return None


def _random_motion_space(seed: int) -> tuple[np.random.Generator, np.ndarray, HeuristicMotionSpace]:
    """300 random 3-D vertices and 40 random primitives through them, some reinforced."""
    rng = np.random.default_rng(seed)
    verts = rng.uniform(0.0, 1.0, size=(300, 3))
    hms = HeuristicMotionSpace(3, alpha=0.2)
    for _ in range(40):
        ids = rng.choice(300, size=int(rng.integers(2, 8)), replace=False)
        wp = np.vstack([rng.uniform(0, 1, 3), verts[ids], rng.uniform(0, 1, 3)])
        prim = hms.add(wp, np.concatenate([[-1], ids, [-1]]), length=float(rng.uniform(0.5, 3.0)))
        for _ in range(int(rng.integers(0, 4))):
            hms.reinforce(prim)
    return rng, verts, hms


def test_offramp_scores_lazily_and_chooses_as_scoring_everything() -> None:
    """The off-ramp scores candidates only while they can still win (their bound exp(-lam U) <= 1),
    asks fewer uncertainties than scoring every candidate, and chooses the same ramp."""
    rng, verts, hms = _random_motion_space(4)
    u_of = {p: float(rng.uniform(0.0, 1.0)) for p in hms.primitives}
    bad = set(rng.choice(list(hms.primitives), size=8, replace=False).tolist())
    asked_lazy = asked_eager = chosen = 0
    for _ in range(60):
        s, g = rng.uniform(0, 1, 3), rng.uniform(0, 1, 3)
        for lam in (0.0, 2.0, -1.0):
            calls: list[int] = []

            def unc(p, calls=calls):  # type: ignore[no-untyped-def]
                calls.append(p.pid)
                return u_of[p.pid]

            ramp = hms.select_offramp(verts, s, g, tau=0.3, lam=lam, uncertainty=unc,
                                      usable=lambda p: p.pid not in bad)
            lazy_calls = len(set(calls))
            calls.clear()
            ref = _offramp_eager(hms, verts, s, g, 0.3, lam, unc, lambda p: p.pid not in bad)
            assert (None if ramp is None else (ramp.pid, ramp.i_on, ramp.i_off, ramp.score)) == ref
            if lam > 0:
                asked_lazy += lazy_calls
                asked_eager += len(set(calls))
            chosen += ramp is not None
    assert chosen > 30
    assert asked_lazy < 0.8 * asked_eager


def test_offramp_with_uncertainty_bounds_chooses_as_scoring_everything_and_asks_less() -> None:
    """Given bounds on each primitive's uncertainty (its clearance states), the off-ramp choice
    is the one of scoring every candidate exactly, and asks far fewer exact uncertainties."""
    rng, verts, hms = _random_motion_space(7)
    # each primitive's exact uncertainty is one of three states' values (as the network's)
    states = {p: np.sort(rng.uniform(0.0, 0.3, 3)) for p in hms.primitives}
    u_of = {p: float(states[p][rng.integers(0, 3)]) for p in hms.primitives}
    asked_bounded = asked_exact = chosen = 0
    for _ in range(80):
        s, g = rng.uniform(0, 1, 3), rng.uniform(0, 1, 3)
        for lam in (0.0, 2.0, 8.0):
            calls: list[int] = []

            def unc(p, calls=calls):  # type: ignore[no-untyped-def]
                calls.append(p.pid)
                return u_of[p.pid]

            ramp = hms.select_offramp(verts, s, g, tau=0.3, lam=lam, uncertainty=unc,
                                      uncertainty_bounds=lambda p: (float(states[p.pid][0]), float(states[p.pid][-1])))
            n_bounded = len(set(calls))
            got = None if ramp is None else (ramp.pid, ramp.i_on, ramp.i_off, ramp.score)
            calls.clear()
            assert got == _offramp_eager(hms, verts, s, g, 0.3, lam, unc, lambda p: True)
            asked_bounded += n_bounded
            asked_exact += len(set(calls))
            chosen += ramp is not None
    assert chosen > 60
    assert asked_bounded < 0.5 * asked_exact


def test_every_primitive_change_goes_through_update_and_marks_it_dirty() -> None:
    """add/use/record_outcome/update mark a primitive dirty; loading, assume_world and remove do not."""
    from ahmp_ompl.errors import UnknownNameError

    hms = _hms()
    prim = hms.add(np.array([[0.0, 1.0], [5.0, 5.0]]), np.array([-1, 3]), length=6.0, uses=1, created=12.5)
    assert prim.uses == 1 and prim.created == 12.5 and prim.pid in hms.dirty()
    clean = HeuristicMotionSpace.from_state(hms.to_state())
    assert clean.dirty() == set()
    clean.assume_world(7)
    assert clean.dirty() == set() and all(p.world_version == 7 for p in clean)
    hms.mark_clean()
    assert hms.dirty() == set()
    weight = hms.weights[3]
    hms.use(prim, world_version=4)
    assert prim.uses == 2 and prim.world_version == 4 and hms.weights[3] > weight and hms.dirty() == {prim.pid}
    hms.mark_clean([prim.pid])
    hms.record_outcome(prim, True)
    hms.record_outcome(prim, False)
    assert (prim.successes, prim.failures) == (1, 1) and hms.dirty() == {prim.pid}
    hms.mark_clean()
    hms.update(prim, min_clearance=0.25)
    assert prim.min_clearance == 0.25 and hms.dirty() == {prim.pid}
    with pytest.raises(UnknownNameError, match="available: .*min_clearance"):
        hms.update(prim, length=1.0)
    with pytest.raises(UnknownNameError, match="unknown primitive"):
        clean.update(prim, uses=9)  # not a primitive of that HMS
    hms.remove(prim.pid)
    assert hms.dirty() == set()


#: Attributes of a :class:`~ahmp_ompl.hms.Primitive` that only ``hms.py`` may assign.
_PRIMITIVE_FIELDS = ("uses", "successes", "failures", "world_version", "min_clearance", "created", "chosen_under")


def test_no_module_outside_the_hms_assigns_a_primitive_field() -> None:
    """Primitive changes go through HeuristicMotionSpace.update: no `x.uses = ...` elsewhere."""
    import ast
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "ahmp_ompl"
    offenders = []
    for path in sorted(package.rglob("*.py")):
        if path.name == "hms.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = node.targets if isinstance(node, ast.Assign) else (
                [node.target] if isinstance(node, ast.AugAssign) else [])
            for t in targets:
                for sub in ast.walk(t):
                    if (isinstance(sub, ast.Attribute) and sub.attr in _PRIMITIVE_FIELDS
                            and not (isinstance(sub.value, ast.Name) and sub.value.id == "self")):
                        offenders.append(f"{path.relative_to(package)}:{sub.lineno} .{sub.attr}")
    assert offenders == []


def _find_exact_all_by_array(hms: HeuristicMotionSpace, start: np.ndarray, goal: np.ndarray,
                             tol: float) -> list[tuple[int, bool]]:
    """The reuse lookup as one array pass over every primitive's ends (the former code)."""
    pids = list(hms.primitives)
    if not pids:
        return []
    ends = np.array([[hms.primitives[p].start, hms.primitives[p].goal] for p in pids])
    q = np.array([start, goal], dtype=float)
    near = np.sqrt(((ends[:, :, None, :] - q[None, None, :, :]) ** 2).sum(axis=-1)) <= tol
    fwd = near[:, 0, 0] & near[:, 1, 1]
    rev = near[:, 0, 1] & near[:, 1, 0]
    return [(p, False) for p, f in zip(pids, fwd, strict=True) if f] + [
        (p, True) for p, r in zip(pids, rev, strict=True) if r]


def test_reuse_lookup_matches_a_scan_of_every_end() -> None:
    """find_exact_all (sorted first-coordinate bound) returns what a full array pass over every
    end returns, in the same order, as primitives are added and removed (seeded random HMS:
    cycled goals, duplicates, queries at, near, just outside and far from the ends)."""
    rng = np.random.default_rng(7)
    tol = 1e-3
    for trial in range(10):
        dim = int(rng.integers(2, 6))
        hms = HeuristicMotionSpace(dim)
        goals = rng.uniform(-1, 1, size=(6, dim))
        goals[1, 0] = goals[0, 0]  # ends sharing the bounded coordinate
        goals[2] = goals[0] + tol * 0.5 / math.sqrt(dim)  # an end within tol of another
        for step in range(20):
            a, b = rng.choice(len(goals), size=2, replace=False)
            wp = np.vstack([goals[a], rng.uniform(-1, 1, size=(int(rng.integers(0, 3)), dim)), goals[b]])
            hms.add(wp, np.full(len(wp), -1), length=1.0)
            if step % 7 == 6:
                hms.remove(int(rng.choice(list(hms.primitives))))
            for _ in range(6):
                s, g = goals[rng.choice(len(goals), size=2, replace=False)]
                kind = int(rng.integers(0, 4))
                if kind == 1:  # near: inside tol
                    s = s + rng.normal(size=dim) * tol * 0.3 / math.sqrt(dim)
                elif kind == 2:  # just outside tol in the first coordinate only
                    s = s.copy()
                    s[0] += tol * 1.001
                elif kind == 3:
                    s = rng.uniform(-1, 1, size=dim)
                got = [(p.pid, r) for p, r in hms.find_exact_all(s, g, tol)]
                assert got == _find_exact_all_by_array(hms, s, g, tol), (trial, step)


def test_offramp_early_exit_chooses_as_the_full_scan_and_skips_it_when_nothing_is_near() -> None:
    """The bounding-box exit of the off-ramp choice (seeded random HMS, primitives added and
    removed between queries, ends near, at tau and far): the choice equals the full scan's
    (``_offramp_eager``) on every query, and where no primitive's waypoint box lies within tau
    of both ends, the highway nodes are not scanned at all."""
    rng = np.random.default_rng(11)
    verts = rng.uniform(0.0, 4.0, size=(400, 3))
    exits = chosen = 0
    for trial in range(4):
        hms = HeuristicMotionSpace(3, alpha=0.2)
        for step in range(30):
            centre = verts[int(rng.integers(len(verts)))]  # a local motion: its waypoints near one another
            ids = np.argsort(np.linalg.norm(verts - centre, axis=1))[:int(rng.integers(1, 6))]
            wp = np.vstack([centre + rng.uniform(-0.4, 0.4, 3), verts[ids], centre + rng.uniform(-0.4, 0.4, 3)])
            hms.add(wp, np.concatenate([[-1], ids, [-1]]), length=float(rng.uniform(0.5, 3.0)))
            if step % 9 == 8:
                hms.remove(int(rng.choice(list(hms.primitives))))
            for _ in range(5):
                prim = hms.primitives[int(rng.choice(list(hms.primitives)))]
                kind = int(rng.integers(0, 3))
                if kind == 0:  # anywhere: mostly nothing near
                    s, g = rng.uniform(0, 4, 3), rng.uniform(0, 4, 3)
                else:  # near one primitive's waypoints, inside or just past tau
                    r = 0.3 * (0.5 if kind == 1 else 1.0 + 1e-6)
                    s = prim.waypoints[0] + r * _unit(rng)
                    g = prim.waypoints[-2] + r * _unit(rng)
                scanned: list[int] = []
                full_scan = hms.near_highway

                def spy(*args, scanned=scanned, full_scan=full_scan):  # type: ignore[no-untyped-def]
                    scanned.append(1)
                    return full_scan(*args)

                hms.near_highway = spy  # type: ignore[method-assign]
                ramp = hms.select_offramp(verts, s, g, tau=0.3, lam=1.0, uncertainty=lambda p: 0.1)
                del hms.near_highway
                got = None if ramp is None else (ramp.pid, ramp.i_on, ramp.i_off, ramp.score)
                assert got == _offramp_eager(hms, verts, s, g, 0.3, 1.0, lambda p: 0.1, lambda p: True), (trial, step)
                if not any(_box_distance(p.waypoints, g) <= 0.3 and _box_distance(p.waypoints, s) <= 0.3
                           for p in hms.primitives.values()):
                    assert got is None and not scanned  # no waypoint box within tau of both ends
                    exits += 1
                chosen += got is not None
    assert exits > 100 and chosen > 50, (exits, chosen)


def _box_distance(points: np.ndarray, q: np.ndarray) -> float:
    """Euclidean distance of ``q`` to the bounding box of ``points`` (0 inside)."""
    return float(np.linalg.norm(np.maximum(np.maximum(points.min(axis=0) - q, q - points.max(axis=0)), 0.0)))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)

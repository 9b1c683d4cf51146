"""AHMP persistence: solve -> save -> a new process loads the store -> recall without rebuilding."""

from __future__ import annotations

import json
import shutil
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from ahmp_ompl.cli import run
from ahmp_ompl.errors import FingerprintMismatchError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.store import ExperienceStore

ROOT = Path(__file__).resolve().parents[1]
GOALS = ROOT / "urdf" / "scenes" / "tank_goals.yaml"

_CHILD = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np, yaml
    from ahmp_ompl.robot import RobotModel
    from ahmp_ompl.scene import Scene
    from ahmp_ompl.space import PlanningContext
    from ahmp_ompl.planner import AHMP, AHMPOptions
    root, store = sys.argv[1], sys.argv[2]
    doc = yaml.safe_load(open(root + "/urdf/scenes/tank_goals.yaml"))
    robot = RobotModel.from_urdf(root + "/urdf/uvms.urdf")
    ctx = PlanningContext(robot, Scene.from_yaml(root + "/urdf/scenes/tank.yaml"), reference=np.array(doc["home"]))
    pl = AHMP(ctx.si, AHMPOptions(max_samples=800, seed=0, store=store), context=ctx)
    loaded = pl.roadmap is not None
    checks0 = ctx.checker.checks
    legs = pl.plan_sequence(np.array(doc["home"]), [np.array(g) for g in doc["goals"][:4]])
    out = {"loaded": loaded, "prm": pl.prm is not None, "sources": [l.source for l in legs],
           "expansions": [l.expansions for l in legs], "checks": ctx.checker.checks - checks0,
           "valid": [bool(ctx.path_is_valid(l.path)) for l in legs],
           "paths": [l.path.tolist() for l in legs], "outcomes": pl.belief.num_outcomes}
    print(json.dumps(out))
    """
)


def _run_child(store: Path) -> dict[str, object]:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(ROOT), str(store)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")][-1]
    return json.loads(line)  # type: ignore[no-any-return]


def test_store_survives_a_new_process_and_answers_from_recall(tmp_path: Path) -> None:
    """A second process loads roadmap + HMS + network from the store and answers the repeated
    goal sequence by reuse alone: no roadmap rebuild, no search, no motion re-validation."""
    store = tmp_path / "uvms.ahmp"
    first = _run_child(store)
    assert not first["loaded"] and all(first["valid"])  # type: ignore[union-attr]
    second = _run_child(store)
    assert second["loaded"] and not second["prm"]
    assert second["sources"] == ["reuse"] * 4
    assert second["expansions"] == [0, 0, 0, 0]
    assert second["checks"] <= 2 * 4  # only each leg's start and goal are checked
    assert all(second["valid"])  # type: ignore[arg-type]
    for a, b in zip(first["paths"], second["paths"], strict=True):  # type: ignore[call-overload]
        np.testing.assert_allclose(np.array(a), np.array(b))


def test_outcomes_and_network_persist(tmp_path: Path, uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Recorded outcomes update the network, are logged, and come back after a reopen."""
    from ahmp_ompl.belief import Observation

    store = tmp_path / "b.ahmp"
    pl = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    res = pl.query(np.array(tank_goals["home"]), np.array(tank_goals["goals"][0]))
    assert res.primitive_id is not None
    obs = Observation(current_speed=0.5, visibility=0.4, station_keeping_error=0.1)
    before = pl.primitive_uncertainty(pl.hms.primitives[res.primitive_id], obs)
    for _ in range(5):
        pl.record_outcome(res.primitive_id, False, observation=obs)
    after = pl.primitive_uncertainty(pl.hms.primitives[res.primitive_id], obs)
    assert after > before
    pl.close()
    again = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    assert again.belief.num_outcomes == 5
    assert again.hms.primitives[res.primitive_id].failures == 5
    assert again.primitive_uncertainty(again.hms.primitives[res.primitive_id], obs) == pytest.approx(after)
    with ExperienceStore(store, again.fingerprint()) as st:
        assert len(st.outcomes()) == 5


def test_store_of_another_joint_set_is_refused(tmp_path: Path, uvms_robot, tank_goals, _shared_tank_scene) -> None:  # type: ignore[no-untyped-def]
    """Opening a store made for another planning-joint set fails and names the field."""
    from ahmp_ompl.robot import RobotModel
    from ahmp_ompl.space import PlanningContext

    store = tmp_path / "j.ahmp"
    ctx = PlanningContext(uvms_robot, _shared_tank_scene, reference=np.array(tank_goals["home"]))
    AHMP(ctx.si, AHMPOptions(max_samples=200, store=store), context=ctx).close()
    arm_only = RobotModel.from_urdf(
        uvms_robot.urdf_path, joints=["axis_e", "axis_d", "axis_c", "axis_b"], fixed_values={"heave": 1.2}
    )
    ctx2 = PlanningContext(arm_only, _shared_tank_scene, reference=np.array(tank_goals["home"][1:]))
    with pytest.raises(FingerprintMismatchError) as err:
        AHMP(ctx2.si, AHMPOptions(max_samples=200, store=store), context=ctx2)
    assert "joint_names" in str(err.value)


def test_store_reopened_in_a_changed_scene_revalidates(tmp_path: Path, uvms_robot, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """A store saved in the tank and reopened with an obstacle added across a cached path never
    returns that path: it is re-checked, dropped, and the query is answered around the obstacle."""
    from ahmp_ompl.collision import CollisionChecker, CollisionOptions
    from ahmp_ompl.resources import default_scene
    from ahmp_ompl.scene import Obstacle, Pose, Scene
    from ahmp_ompl.space import PlanningContext

    store = tmp_path / "scene.ahmp"
    home = np.array(tank_goals["home"])
    goal = np.array(tank_goals["pairs"][1][1])  # home -> goals[4]: the straight motion hits the block
    ctx = PlanningContext(uvms_robot, Scene.from_yaml(default_scene()), reference=home)
    pl = AHMP(ctx.si, AHMPOptions(max_samples=1500, store=store), context=ctx)
    first = pl.query(home, goal)
    assert first.solved and first.path is not None and len(first.path) >= 3
    pl.close()
    # a sphere part way along the cached path's length (not at a waypoint: a shortened path's
    # middle waypoint may sit next to home), leaving home and the goal free
    wp = first.path
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    for frac in (0.5, 0.4, 0.6, 0.3, 0.7):
        k = min(int(np.searchsorted(cum, frac * cum[-1], side="right")) - 1, len(wp) - 2)
        mid = wp[k] + (wp[k + 1] - wp[k]) * ((frac * cum[-1] - cum[k]) / (cum[k + 1] - cum[k]))
        changed = Scene.from_yaml(default_scene())
        changed.add(Obstacle("intruder", "sphere", Pose(tuple(uvms_robot.link_position(mid, "m1_link"))), radius=0.04))
        probe = CollisionChecker(uvms_robot, changed, CollisionOptions(backend="fcl").exact(), reference=home)
        if not (probe.in_collision(home) or probe.in_collision(goal)):
            break
    ctx2 = PlanningContext(uvms_robot, changed, reference=home)
    fcl = CollisionChecker(uvms_robot, changed, CollisionOptions(backend="fcl").exact(), reference=home)
    assert fcl.in_collision(mid)
    pl2 = AHMP(ctx2.si, AHMPOptions(max_samples=1500, store=store), context=ctx2)
    assert pl2.roadmap is not None and len(pl2.hms) == 1
    again = pl2.query(home, goal)
    assert again.solved and again.source != "reuse" and again.path is not None
    assert fcl.first_invalid_segment(again.path, 0.005) is None
    assert first.primitive_id not in pl2.hms.primitives


def test_stored_motion_carries_its_clearance(tmp_path: Path, uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """A path cached with a store is saved with its clearance feature measured, so a planner
    reopening the store reuses it without measuring clearances (no clearance kernels to load)."""
    store = tmp_path / "c.ahmp"
    pl = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    res = pl.query(np.array(tank_goals["home"]), np.array(tank_goals["goals"][0]))
    assert res.primitive_id is not None
    pl.close()
    again = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    clearance = again.hms.primitives[res.primitive_id].min_clearance
    assert np.isfinite(clearance) and clearance > 0.0


def _stored_primitives(store: Path, fingerprint: object) -> dict[int, dict[str, object]]:
    """The primitives as a new connection to the store file reads them."""
    with ExperienceStore(store, fingerprint) as st:  # type: ignore[arg-type]
        state = st.load_hms()
    assert state is not None
    return {int(r["pid"]): r for r in state["primitives"]}


def _same(stored: dict[str, object], prim: object) -> bool:
    """Every changeable field of ``prim`` equals the stored record's (nan equals nan)."""
    for name in ("uses", "successes", "failures", "world_version", "min_clearance", "created"):
        a, b = float(stored[name]), float(getattr(prim, name))  # type: ignore[arg-type]
        if not (a == b or (np.isnan(a) and np.isnan(b))):
            return False
    return True


def test_every_primitive_change_is_persisted_by_the_store(tmp_path: Path, uvms_robot, uvms_srdf,
                                                          tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Cache, reuse, outcomes, re-validation after a change, carry across a far map update: after
    each, a new ExperienceStore on the file reads the primitive exactly as the planner holds it."""
    from ahmp_ompl.collision import CollisionOptions
    from ahmp_ompl.resources import default_scene
    from ahmp_ompl.scene import Scene
    from ahmp_ompl.space import PlanningContext

    store = tmp_path / "d.ahmp"
    home, goal = np.array(tank_goals["home"]), np.array(tank_goals["goals"][0])
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf), reference=home)
    pl = AHMP(ctx.si, AHMPOptions(max_samples=400, store=store), context=ctx)
    fp = pl.fingerprint()

    def persisted(pid: int) -> bool:
        return _same(_stored_primitives(store, fp)[pid], pl.hms.primitives[pid])

    first = pl.query(home, goal)  # cached (min_clearance measured with a store)
    pid = first.primitive_id
    assert pid is not None and persisted(pid) and pl.hms.primitives[pid].uses == 1
    assert pl.query(home, goal).source == "reuse" and pl.hms.primitives[pid].uses == 2 and persisted(pid)
    pl.record_outcome(pid, True)
    pl.record_outcome(pid, False)
    prim = pl.hms.primitives[pid]
    assert (prim.successes, prim.failures) == (1, 1) and persisted(pid)
    pl.invalidate()  # anything may have changed: re-checked before reuse, clearance measured again
    assert pl._primitive_valid(prim, pl.world.version) and np.isnan(prim.min_clearance)
    pl._flush()
    assert persisted(pid)
    again = pl.query(home, goal)
    assert again.solved and again.primitive_id == pid and prim.world_version == scene.version and persisted(pid)
    scene.update_map(np.array([[40.0, 40.0, 40.0]]))  # far away: carried, not re-checked
    carried = pl.map_repair.stats.get("primitives_carried", 0)
    last = pl.query(home, goal)
    assert last.primitive_id == pid and prim.world_version == scene.version and persisted(pid)
    assert pl.map_repair.stats.get("primitives_carried", 0) == carried + 1
    assert pl.hms.dirty() == set()  # everything written
    pl.close()


def _copy_store(src: Path, dst: Path) -> None:
    """A copy of an experience store (its file and write-ahead log) that no process has open."""
    shutil.copy(src, dst)
    wal = src.with_name(src.name + "-wal")
    if wal.exists():
        shutil.copy(wal, dst.with_name(dst.name + "-wal"))


def _plan_goal1(store: Path, tmp_path: Path, name: str, current: str, new_process: bool = False
                ) -> dict:  # type: ignore[type-arg]
    """``ahmp plan`` of tank goal 1 with ``--w-uncertainty 3`` at a current, in this process or a
    new Python process (nothing carried over in memory)."""
    goal = yaml.safe_load(GOALS.read_text())["goals"][1]
    out = tmp_path / f"{name}.json"
    argv = ["plan", "--planner", "ahmp", "--store", str(store), "--goal", ",".join(map(str, goal)),
            "--w-uncertainty", "3", "--evidence", f"current={current}", "--json", str(out)]
    if new_process:
        proc = subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", *argv], cwd=ROOT, capture_output=True,
                              text=True, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr[-2000:]
    else:
        assert run(argv) == 0
    return json.loads(out.read_text())  # type: ignore[no-any-return]


@pytest.mark.slow
def test_stored_primitive_is_reused_only_under_the_conditions_it_was_chosen_under(cli_store: Path,
                                                                                   tmp_path: Path) -> None:
    """A motion planned at 0.6 m/s and stored is not repeated by a later calm-water plan in a new
    process (that one plans afresh, as on a store without it); at 0.6 m/s it is still reused. A
    store written without the decision contexts gives motions chosen under unknown conditions:
    planned afresh too."""
    # the only user of this module's cli_store: its network is untaught, so the choices below hold
    store, fresh, legacy = tmp_path / "s.ahmp", tmp_path / "fresh.ahmp", tmp_path / "legacy.ahmp"
    _copy_store(cli_store, store)
    _copy_store(cli_store, fresh)
    strong = _plan_goal1(store, tmp_path, "strong", "0.6")
    assert strong["source"] != "reuse"
    calm_fresh = _plan_goal1(fresh, tmp_path, "calm_fresh", "0")
    assert calm_fresh["path"] != strong["path"]  # the current changes the choice: the test can fail
    _copy_store(store, legacy)
    calm = _plan_goal1(store, tmp_path, "calm", "0", new_process=True)
    assert calm["source"] != "reuse" and calm["legs"][0]["source"] != "reuse"
    np.testing.assert_allclose(calm["path"], calm_fresh["path"])  # what a calm plan chooses
    again = _plan_goal1(store, tmp_path, "again", "0.6", new_process=True)
    assert (again["source"], again["primitive_id"]) == ("reuse", strong["primitive_id"])
    np.testing.assert_allclose(again["path"], strong["path"])
    with sqlite3.connect(legacy) as db:  # as a store written before the contexts were kept
        db.execute("UPDATE hms_primitive SET extra = '{}'")
    db.close()
    old = _plan_goal1(legacy, tmp_path, "old", "0.6")
    assert old["source"] != "reuse"
    np.testing.assert_allclose(old["path"], strong["path"])


def test_a_path_that_cannot_be_a_primitive_never_reaches_the_store(tmp_path: Path, uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """A path the motion memory refuses (one waypoint) raises before the store is written, so the
    store stays undamaged and reopens with the primitives it had."""
    store = tmp_path / "r.ahmp"
    pl = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    res = pl.query(np.array(tank_goals["home"]), np.array(tank_goals["goals"][0]))
    assert res.primitive_id is not None
    one = np.array([tank_goals["goals"][1]], dtype=np.float64)
    with pytest.raises(ValueError, match="1 waypoint"):
        pl._cache(one, np.array([-1], dtype=np.int64), pl.world.version)
    pl.close()
    again = AHMP(uvms_context.si, AHMPOptions(max_samples=400, store=store), context=uvms_context)
    assert sorted(again.hms.primitives) == [res.primitive_id]
    again.close()

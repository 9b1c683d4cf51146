"""The MuJoCo UVMS (ahmp_ompl.sim.mujoco_uvms) and ``ahmp simulate``: model, buoyancy, station
keeping, the current, contacts and the CLI's exit codes."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from ahmp_ompl.cli.main import run as cli_run  # noqa: E402
from ahmp_ompl.resources import data_dir  # noqa: E402
from ahmp_ompl.scene import Obstacle, Pose, Scene  # noqa: E402
from ahmp_ompl.sim import mujoco_uvms  # noqa: E402
from ahmp_ompl.sim.mujoco_uvms import Current, MujocoOptions, MujocoUVMS  # noqa: E402

URDF = data_dir() / "uvms.urdf"
NAMES = ["heave", "axis_e", "axis_d", "axis_c", "axis_b"]
HOME = np.array([1.2, 3.1, 0.7, 0.4, 2.1])
#: Short executions for the tests: 1 s of warm-up, no settling.
FAST = MujocoOptions(warmup_s=1.0, settle_s=0.0)


def _hold(seconds: float, q: np.ndarray = HOME) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds + 1e-9, 0.02)
    return t, np.tile(q, (t.size, 1))


def test_model_has_one_body_per_link_and_the_urdf_mass() -> None:
    """Every URDF link but the root is a body, and the model's mass is the URDF's total."""
    root = ET.parse(URDF).getroot()
    links = root.findall("link")
    mass = sum(float(m.get("value")) for m in root.iter("mass"))
    sim = MujocoUVMS(URDF)
    assert sim.model.nbody == len(links)  # the world body stands for the root link
    assert set(sim.body_names) == {el.get("name") for el in links} - {"world"}
    assert sim.total_mass == pytest.approx(mass)
    assert sim.model.nu == 8 + 4  # 8 thrusters, 4 arm servos
    assert sim.buoyancy_n > sim.total_mass * mujoco_uvms.GRAVITY  # floats slightly


def test_buoyancy_makes_it_rise_slowly_with_thrusters_off() -> None:
    """With the thrusters off in still water the UVMS rises, and slowly (under 0.2 m/s)."""
    sim = MujocoUVMS(URDF, options=MujocoOptions(warmup_s=0.0, settle_s=0.0, station_keeping=False))
    t, q = _hold(4.0)
    out = sim.execute(t, q, NAMES, current=Current(0.0, turbulence_intensity=0.0), seed=0)
    dz = out.final_vehicle_offset[2]
    assert 0.0 < dz < 0.2 * 4.0
    assert abs(out.final_vehicle_offset[0]) < dz and abs(out.final_vehicle_offset[1]) < dz


def test_controller_holds_station_in_still_water() -> None:
    """In still, clear water the station-keeping PID keeps the vehicle within 0.1 m of its set
    point and the tool within the goal tolerance."""
    sim = MujocoUVMS(URDF, options=FAST)
    t, q = _hold(3.0)
    out = sim.execute(t, q, NAMES, seed=1)
    assert out.success and not out.contact
    assert out.max_vehicle_offset_m < 0.1
    assert out.tcp_error_m < 0.1


def test_current_pushes_the_vehicle_downstream() -> None:
    """A 0.6 m/s current towards +y leaves the vehicle displaced towards +y, more than sideways,
    and farther than in still water."""
    sim = MujocoUVMS(URDF, options=FAST)
    t, q = _hold(3.0)
    calm = sim.execute(t, q, NAMES, seed=2)
    out = sim.execute(t, q, NAMES, current=Current(0.6, 90.0), seed=2)
    off = out.final_vehicle_offset
    assert off[1] > 0.05 and off[1] > abs(off[0])
    assert out.max_vehicle_offset_m > calm.max_vehicle_offset_m


def test_a_restored_warm_up_gives_the_outcome_of_a_fresh_one() -> None:
    """Two paths from one start with one seed: the second, whose warm-up is restored from the
    saved state, has bit-for-bit the outcome it has in a simulator that warms up afresh."""
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    s = np.clip(t / 2.5, 0.0, 1.0)[:, None]
    q1 = HOME + (np.array([1.1, 2.5, 1.0, 0.8, 1.5]) - HOME) * s
    q2 = HOME + (np.array([1.3, 2.8, 1.4, 1.0, 1.8]) - HOME) * s
    cur = Current(0.6, 30.0)
    shared = MujocoUVMS(URDF, options=FAST)
    shared.execute(t, q1, NAMES, current=cur, visibility=0.5, seed=[3, 1])
    restored = shared.execute(t, q2, NAMES, current=cur, visibility=0.5, seed=[3, 1])
    assert shared.warmup_hits == 1
    fresh = MujocoUVMS(URDF, options=FAST).execute(t, q2, NAMES, current=cur, visibility=0.5, seed=[3, 1])
    assert restored == fresh
    other_seed = shared.execute(t, q2, NAMES, current=cur, visibility=0.5, seed=[3, 2])
    assert shared.warmup_hits == 1 and other_seed != fresh  # another seed is another warm-up


def _box_at_tool(sim: MujocoUVMS, q: np.ndarray) -> Scene:
    tool = sim.tool_position(sim.set_pose({"heave": float(q[0])}), q[1:])
    return Scene([Obstacle("target_box", "box", Pose(tuple(float(v) for v in tool)), size=(0.05, 0.05, 0.05))])


def test_trajectory_into_an_obstacle_is_a_contact_with_the_pair_named() -> None:
    """A motion whose goal puts the tool inside a box is reported as a contact naming the box."""
    goal = np.array([1.2, 2.0, 2.0, 1.5, 2.1])
    scene = _box_at_tool(MujocoUVMS(URDF), goal)
    sim = MujocoUVMS(URDF, scene, options=FAST)
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    s = np.clip(t / 2.5, 0.0, 1.0)
    q = HOME + (goal - HOME) * (s * s * (3 - 2 * s))[:, None]
    out = sim.execute(t, q, NAMES, seed=0)
    assert out.contact and not out.success
    assert out.contact_pairs and all(p.endswith("|target_box") for p in out.contact_pairs)
    assert out.first_contact_time is not None and out.first_contact_time > 0.0


def _write_trajectory(path: Path, goal: np.ndarray, seconds: float = 2.0) -> None:
    t = np.linspace(0.0, seconds, 11)
    s = t / seconds
    pts = [{"positions": (HOME + (goal - HOME) * (x * x * (3 - 2 * x))).tolist(), "velocities": [0.0] * 5,
            "accelerations": [0.0] * 5, "effort": [], "time_from_start": {"sec": int(v), "nanosec": int((v % 1) * 1e9)}}
           for v, x in zip(t, s, strict=True)]
    path.write_text(json.dumps({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                                "joint_names": NAMES, "points": pts}))


def test_cli_exit_codes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """ahmp simulate: 0 on success (JSON written), 1 on a contact, 2 on bad input and when mujoco
    is missing (with the install hint)."""
    traj, out = tmp_path / "t.json", tmp_path / "out.json"
    goal = np.array([1.2, 2.0, 2.0, 1.5, 2.1])
    _write_trajectory(traj, goal)
    assert cli_run(["simulate", "--trajectory", str(traj), "--scene", "none", "--seed", "1",
                         "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    for key in ("success", "contact", "contact_pairs", "tcp_error_m", "max_vehicle_offset_m"):
        assert key in doc
    assert doc["success"] is True and doc["contact"] is False
    scene = tmp_path / "box.yaml"
    sim = MujocoUVMS(URDF)
    tool = sim.tool_position(sim.set_pose({"heave": float(goal[0])}), goal[1:])
    scene.write_text(f"name: box\nversion: 1\nobstacles:\n  - name: target_box\n    type: box\n"
                     f"    size: [0.05, 0.05, 0.05]\n    pose: {{xyz: {tool.tolist()}, rpy: [0, 0, 0]}}\n")
    assert cli_run(["simulate", "--trajectory", str(traj), "--scene", str(scene), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["contact_pairs"]
    capsys.readouterr()
    assert cli_run(["simulate", "--trajectory", str(traj), "--visibility", "2"]) == 2
    assert "--visibility" in capsys.readouterr().err
    assert cli_run(["simulate", "--trajectory", str(traj), "--current", "fast"]) == 2
    assert cli_run(["simulate", "--trajectory", str(tmp_path / "missing.json")]) == 2
    monkeypatch.setattr(mujoco_uvms, "mujoco_available", lambda: False)
    capsys.readouterr()
    assert cli_run(["simulate", "--trajectory", str(traj), "--scene", "none"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'ahmp_ompl[sim]'" in err and len(err.strip().splitlines()) == 1


def test_bn_mujoco_scenes_are_disjoint_and_load() -> None:
    """The MuJoCo experiment's training, validation and test scenes are disjoint and every one
    loads into the MuJoCo model (its structures become scene geoms)."""
    from ahmp_ompl.bench.bn_mujoco import SCENES

    names = [s for split in SCENES.values() for s in split]
    assert len(names) == len(set(names))
    for name in names:
        sim = MujocoUVMS(URDF, data_dir() / "scenes" / f"{name}.yaml")
        assert sim.model.ngeom > len(sim.scene)  # scene geoms plus the robot's


def test_bn_mujoco_rules_and_weight_tuning() -> None:
    """The fixed-rule baselines answer by clearance bin and never learn; the margin grows with the
    current; the penalty weight is the validation winner (ties: the smaller weight)."""
    from ahmp_ompl.belief import Observation, PathFeatures
    from ahmp_ompl.bench.bn_mujoco import RuleBelief, required_margin, tune_penalty_weight

    rule = RuleBelief((0.1, 0.5, 1.0), (0.05, 0.10))
    obs = Observation(current_speed=0.8)
    assert [rule.p_success_at_clearance(obs, c) for c in (0.01, 0.07, 0.2)] == [0.1, 0.5, 1.0]
    rule.update(obs, PathFeatures(1.0, 0.01), False)
    assert rule.p_success(obs, PathFeatures(1.0, 0.01)) == 0.1
    assert required_margin(0.8) > required_margin(0.0) > 0.0
    rows = [{"weight": 1.0, "solved": True, "successes": 3, "executions": 10},
            {"weight": 3.0, "solved": True, "successes": 7, "executions": 10},
            {"weight": 10.0, "solved": True, "successes": 7, "executions": 10}]
    assert tune_penalty_weight(rows, (1.0, 3.0, 10.0)) == 3.0


def test_bench_bn_mujoco_without_mujoco_is_bad_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """ahmp bench --config bn-mujoco-smoke exits 2 with the install hint when mujoco is missing."""
    monkeypatch.setattr(mujoco_uvms, "mujoco_available", lambda: False)
    assert cli_run(["bench", "--config", "bn-mujoco-smoke", "--out", str(tmp_path / "out")]) == 2
    assert "pip install 'ahmp_ompl[sim]'" in capsys.readouterr().err


def test_the_same_path_and_seed_give_the_identical_outcome() -> None:
    """MuJoCo is deterministic here: one trajectory with one seed gives bit-for-bit the same
    outcome on a fresh simulator, on the same one again (no warm-up restore: another start), and
    a different seed gives another outcome (the test can tell them apart)."""
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    s = np.clip(t / 2.5, 0.0, 1.0)[:, None]
    q = HOME + (np.array([1.1, 2.5, 1.0, 0.8, 1.5]) - HOME) * s
    cur = Current(0.5, 120.0)
    first = MujocoUVMS(URDF, options=FAST)
    a = first.execute(t, q, NAMES, current=cur, visibility=0.3, seed=[7, 0])
    b = MujocoUVMS(URDF, options=FAST).execute(t, q, NAMES, current=cur, visibility=0.3, seed=[7, 0])
    assert a == b and a.to_dict() == b.to_dict()
    again = first.execute(t, q, NAMES, current=cur, visibility=0.3, seed=[7, 0])
    assert again == a
    assert first.execute(t, q, NAMES, current=cur, visibility=0.3, seed=[7, 1]) != a

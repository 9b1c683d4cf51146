"""``ahmp bench --config bn-mujoco-smoke`` end to end (every stage on one scene per split) and the
validation of the MuJoCo experiment's configuration."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

import numpy as np  # noqa: E402

from ahmp_ompl.bench.bn_mujoco import (  # noqa: E402
    MJ_PLANNERS,
    SCENES,
    BnMujocoConfig,
    pair_means,
    train_schedule,
)
from ahmp_ompl.bench.bn_mujoco_report import MJ_LEG_COLUMNS  # noqa: E402
from ahmp_ompl.cli import run as cli_run  # noqa: E402
from ahmp_ompl.errors import OptionsError  # noqa: E402

#: The issue's columns of bn_legs.csv.
ISSUE_COLUMNS = ("scene", "split", "level", "current_mps", "planner", "leg", "executions", "successes", "length")


@pytest.mark.slow
def test_bn_mujoco_smoke_runs_every_stage_on_one_scene_per_split(tmp_path: Path,
                                                                  capfd: pytest.CaptureFixture[str]) -> None:
    """The smoke config trains, tunes clearance_penalty on validation and tests every planner on
    a held-out scene (one scene per split), writing bn_legs.csv with the issue's columns and the
    summary; its worker processes exit without nanobind's leak screen."""
    out = tmp_path / "smoke"
    summary_json = tmp_path / "summary.json"
    assert cli_run(["bench", "--config", "bn-mujoco-smoke", "--out", str(out), "--seed", "0", "--jobs", "2",
                    "--json", str(summary_json)]) == 0
    assert "leaked" not in capfd.readouterr().err
    with (out / "bn_legs.csv").open(encoding="utf-8") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames is not None and tuple(reader.fieldnames) == MJ_LEG_COLUMNS
        assert reader.fieldnames[:len(ISSUE_COLUMNS)] == list(ISSUE_COLUMNS)
        rows = list(reader)
    scenes = {split: {r["scene"] for r in rows if r["split"] == split} for split in SCENES}
    assert all(len(s) == 1 for s in scenes.values()), scenes  # one scene per split
    assert not (scenes["train"] & scenes["validation"] or scenes["train"] & scenes["test"]
                or scenes["validation"] & scenes["test"])
    for split, names in scenes.items():
        assert names <= set(SCENES[split])
    test = [r for r in rows if r["split"] == "test"]
    assert {r["planner"] for r in test} == set(MJ_PLANNERS)
    assert {r["level"] for r in test} == {"calm", "strong"}
    assert all(r["solved"] == "True" and int(r["executions"]) == 2 for r in test)
    assert {r["planner"] for r in rows if r["split"] == "validation"} == {"clearance_penalty"}
    assert {float(r["weight"]) for r in rows if r["split"] == "validation"} == {1.0, 3.0}
    summary = json.loads((out / "bn_mujoco_summary.json").read_text(encoding="utf-8"))
    assert summary == json.loads(summary_json.read_text(encoding="utf-8"))
    assert summary["train_outcomes"] > 0 and summary["clearance_penalty_weight"] in (1.0, 3.0)
    assert {k: set(v) for k, v in summary["scenes"].items()} == scenes
    for level in summary["levels"].values():
        assert set(level["planners"]) == set(MJ_PLANNERS) and level["legs"] >= 1
    assert [p["outcomes"] for p in summary["learning_curve"]] == [0, 4]
    for name in ("bn_curves.csv", "bn_learning.csv", "bn_mujoco_summary.md", "tradeoff.png", "calibration.png",
                 "learning_curve.png"):
        assert (out / name).is_file()


def test_bn_mujoco_config_scenes_are_validated() -> None:
    """A configuration's scenes must name every split once, with distinct scenes of that split."""
    ok = BnMujocoConfig("x", scenes=(("train", ("mj_gap_12",)), ("validation", ("mj_frame",)),
                                     ("test", ("mj_gap_08",))), learning_points=(0, 24))
    assert ok.split_scenes("test") == ("mj_gap_08",) and ok.train_outcomes == ok.train_legs * ok.train_executions
    assert BnMujocoConfig("y").split_scenes("train") == SCENES["train"]
    bad = [(("train", ("mj_gap_12",)), ("validation", ("mj_frame",))),  # a split missing
           (("train", ("mj_gap_08",)), ("validation", ("mj_frame",)), ("test", ("mj_gap_08",))),  # test in train
           (("train", ()), ("validation", ("mj_frame",)), ("test", ("mj_gap_08",))),  # empty
           (("train", ("mj_gap_12", "mj_gap_12")), ("validation", ("mj_frame",)), ("test", ("mj_gap_08",)))]
    for scenes in bad:
        with pytest.raises(OptionsError, match="scenes"):
            BnMujocoConfig("z", scenes=scenes)
    with pytest.raises(OptionsError, match="warmup_s"):
        BnMujocoConfig("w", warmup_s=-1.0)


@pytest.mark.parametrize("levels", [2, 3])
def test_training_meets_every_level_with_both_explorers(levels: int) -> None:
    """Within two rounds of levels, the training legs give every (level, explorer) combination
    (with the explorer as leg index mod 2 and two levels, the cautious explorer only ever saw
    the strong current)."""
    sched = train_schedule(2 * levels, levels)
    assert sorted(sched) == [(lv, e) for lv in range(levels) for e in (0, 1)]
    assert [lv for lv, _ in train_schedule(5, levels)] == [i % levels for i in range(5)]


def test_pair_means_average_both_directions_of_a_pose_pair() -> None:
    """The bootstrap unit is the pose pair: p1-s2 and s2-p1 of one scene are one unit, the same
    labels in another scene another."""
    keys = [("a", 0), ("a", 1), ("a", 2), ("b", 0)]
    rows = {("a", 0): {"pair": "p1-s2"}, ("a", 1): {"pair": "s2-p1"}, ("a", 2): {"pair": "p3-s2"},
            ("b", 0): {"pair": "p1-s2"}}
    out = pair_means(keys, rows, np.array([1.0, 0.0, 0.25, 0.75]))
    assert sorted(out.tolist()) == [0.25, 0.5, 0.75]


def test_calm_executions_apply_to_every_level_but_the_strongest() -> None:
    """``calm_executions`` sets the executions of the levels below the strongest current (None:
    ``executions`` everywhere) and must be a positive integer."""
    cfg = BnMujocoConfig("c", levels=(("calm", 0.0), ("medium", 0.3), ("strong", 0.5)), executions=30,
                         calm_executions=10)
    assert [cfg.level_executions(i) for i in range(3)] == [10, 10, 30]
    assert BnMujocoConfig("d", executions=7).level_executions(0) == 7
    with pytest.raises(OptionsError, match="calm_executions"):
        BnMujocoConfig("e", calm_executions=0)


@pytest.mark.slow
def test_a_shared_execution_gives_the_rows_of_separate_ones() -> None:
    """Two planners returning the same path on a leg share its MuJoCo executions: the rows they
    get from one executor equal the rows each gets from its own, and only one path's executions
    are simulated."""
    from ahmp_ompl.bench import bn_mujoco as bm
    from ahmp_ompl.bench.problem import make_ablation

    cfg = bm.get_bn_mujoco_config("bn-mujoco-smoke")
    sc = bm._load_scene("mj_gap_16", cfg, 0, 1)
    obs, current, key = bm._conditions(sc, cfg, 0, 1, 0)

    def prm() -> bm.AHMP:
        return make_ablation(sc.problem.ctx, sc.problem.shared, sc.base)

    shared = bm._Executor(sc)
    together = [bm._row(sc, shared, prm(), name, "validation", cfg.levels[1], 0, obs, current, key, 3)
                for name in ("a", "b")]
    assert shared.simulated == 3
    apart = []
    for name in ("a", "b"):
        own = bm._Executor(sc)
        apart.append(bm._row(sc, own, prm(), name, "validation", cfg.levels[1], 0, obs, current, key, 3))
        assert own.simulated == 3
    assert together == apart
    assert together[0]["digest"] == together[1]["digest"] and together[0]["solved"]

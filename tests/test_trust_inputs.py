"""Trust in what users hand the command line: no code runs from a received results folder, bad
point clouds are refused or their dropped rows counted, and every input is checked (one policy)
before any work: a refused command changes nothing."""

from __future__ import annotations

import json
import math
import pickle
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.cli import run
from ahmp_ompl.cli.main import build_parser

#: A collision-free UVMS goal (tank_goals.yaml goals[0]); reached in one straight motion.
GOAL = "1.332,3.063,0.917,0.78,2.533"
#: Milestones of this module's store: a primitive needs only the straight motion to GOAL.
STORE_SAMPLES = 60


class _Payload:
    """A pickle that, when loaded, creates the file it names (what an attacker's would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


# ------------------------------------------------------------------ 1. no code from a results folder
@pytest.mark.parametrize("name", ["bench_result.pkl", "bench_result.json"])
def test_bench_rewrite_never_runs_code_from_a_crafted_pickle(
    name: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """`ahmp bench --rewrite` on a folder holding a crafted pickle (old or new file name): exit 2
    naming the file, and the payload never ran (its marker file does not exist)."""
    out, marker = tmp_path / "received", tmp_path / "pwned"
    out.mkdir()
    (out / name).write_bytes(pickle.dumps(_Payload(marker)))
    assert run(["bench", "--rewrite", "--out", str(out)]) == 2
    err = capfd.readouterr().err
    assert not marker.exists()
    assert str(out / name) in err and err.count("\n") == 1, err
    if name.endswith(".pkl"):
        assert "is not opened" in err


def test_bench_result_round_trips_exactly_as_json(tmp_path: Path) -> None:
    """A bench result (inf lengths, no source, enums, tuples) saved as JSON reads back equal."""
    from ahmp_ompl.bench import SMOKE, BenchResult, DisturbanceRun, Fig6Run, Leg, Table1Test
    from ahmp_ompl.bench.result_file import load_result, save_result
    from ahmp_ompl.results import Source, Status

    legs = [Leg(planner="ahmp", index=0, time_s=0.125, status=Status.EXACT_SOLUTION, length=1.5, cost=1.5,
                source=Source.SEARCH, expansions=12, digest="abc"),
            Leg(planner="ahmp", index=1, time_s=0.5, status=Status.TIMEOUT)]
    result = BenchResult(
        config=SMOKE, seed=3, jobs=2, wall_time_s=12.5, machine={"cpus": 2}, command="ahmp bench",
        task_times={"fig6/1000/3": 1.0}, executor="local", task_workers={"fig6/1000/3": "h:1"},
        fig6=[Fig6Run(samples=1000, seed=3, build_time_s=1.0, n_vertices=1000, n_edges=5000, n_components=1,
                      goals_digest="d", train_time_s=0.5, train_legs=10, legs={"ahmp": legs},
                      ompl_milestones_before=1000, ompl_milestones_after=1010)],
        table1=[Table1Test(test=0, samples=1000, seed=3, legs=5, pairs={"prm_ahmp": {"mean": 0.3}},
                           digests={"ahmp": ["a"]})],
        disturbance=[DisturbanceRun(level="high", current_speed=0.6, samples=1000, seed=3, trials=5,
                                    successes={"prm": [5]}, lengths={"prm": [np.float64(1.0)]}, clearances={"prm": [0.02]},
                                    sources={"prm": [None], "ahmp_bn": [Source.REUSE]}, digests={"prm": ["x"]},
                                    train_outcomes=4, skipped_legs=0)],
    )
    path = save_result(result, tmp_path)
    json.loads(path.read_text())  # plain JSON
    back = load_result(tmp_path)
    assert back == result
    assert back.fig6[0].legs["ahmp"][1].length == math.inf and back.config.samples == SMOKE.samples


# ------------------------------------------------------------------ 2. bad point clouds
def _clouds(folder: Path) -> dict[str, Path]:
    """Malformed clouds: a PLY and a PCD cut short (header 100 points, 10 in the file), an
    empty .npy, an all-NaN .npy."""
    from ahmp_ompl.octomap import save_points

    pts = np.random.default_rng(0).uniform(-1, 1, (100, 3))
    save_points(folder / "full.ply", pts)
    save_points(folder / "full.pcd", pts)
    ply = (folder / "full.ply").read_bytes()
    end = ply.index(b"end_header\n") + len(b"end_header\n")
    (folder / "cut.ply").write_bytes(ply[: end + 12 * 10])
    pcd = (folder / "full.pcd").read_bytes()
    end = pcd.index(b"DATA binary\n") + len(b"DATA binary\n")
    (folder / "cut.pcd").write_bytes(pcd[: end + 12 * 10])
    np.save(folder / "empty.npy", np.zeros((0, 3)))
    np.save(folder / "allnan.npy", np.full((5, 3), np.nan))
    return {"cut.ply": folder / "cut.ply", "cut.pcd": folder / "cut.pcd", "empty.npy": folder / "empty.npy",
            "allnan.npy": folder / "allnan.npy"}


#: cloud -> what the one error line must say.
BAD_CLOUDS = {
    "cut.ply": "early end-of-file",
    "cut.pcd": "the header says POINTS 100, the file holds 10 rows",
    "empty.npy": "the point cloud is empty (0 points)",
    "allnan.npy": "all 5 points have NaN or inf coordinates",
}


@pytest.mark.parametrize("cloud", sorted(BAD_CLOUDS))
def test_plan_refuses_a_malformed_cloud_naming_the_file(
    cloud: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """`ahmp plan --map` with a truncated PLY/PCD, an empty or all-NaN cloud: exit 2, one line
    naming the file and what is wrong (never an internal error, never a partial cloud)."""
    path = _clouds(tmp_path)[cloud]
    assert run(["plan", "--goal", GOAL, "--map", str(path)]) == 2
    err = capfd.readouterr().err.strip()
    assert err.startswith("ahmp: error: ") and "\n" not in err, err
    assert str(path) in err and BAD_CLOUDS[cloud] in err, err


def test_plan_counts_dropped_nonfinite_rows(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """Rows with NaN or inf are dropped, counted in a warning on stderr and in the JSON."""
    pts = np.random.default_rng(1).uniform(-0.2, 0.2, (50, 3)) + [1.2, 1.2, 0.3]  # a corner of the tank
    pts[[3, 7, 9]] = np.nan
    pts[11, 1] = np.inf
    np.save(tmp_path / "nan.npy", pts)
    out = tmp_path / "plan.json"
    code = run(["plan", "--goal", GOAL, "--map", str(tmp_path / "nan.npy"), "--json", str(out), "--time", "2"])
    err = capfd.readouterr().err
    assert code == 0, err
    assert "dropped 4 of 50 points with NaN or inf coordinates" in err
    assert json.loads(out.read_text())["map"] == {"file": str(tmp_path / "nan.npy"), "points": 46, "rows": 50,
                                                 "dropped_nonfinite": 4}


def test_library_warns_about_dropped_rows(caplog: pytest.LogCaptureFixture) -> None:
    """as_points drops non-finite rows with a warning that counts them (not at debug level)."""
    from ahmp_ompl.octomap import as_points

    with caplog.at_level("WARNING", logger="ahmp_ompl.octomap"):
        assert as_points([[0, 0, 0], [np.nan, 0, 0]]).shape == (1, 3)
    assert "dropped 1 of 2 points" in caplog.text


# ------------------------------------------------------------------ 3. inputs checked before any work
def test_every_comma_list_option_takes_a_leading_negative_number() -> None:
    """`--goal-pose -0.5,0.2,...` as users type it: for every option whose metavar is a comma
    list, a value starting with a minus sign is the option's argument, not an option."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    checked = 0
    for name, cmd in sub.choices.items():  # type: ignore[union-attr]
        for action in cmd._actions:
            flag = next((o for o in action.option_strings if o.startswith("--")), None)
            if flag is None or not isinstance(action.metavar, str) or "," not in action.metavar:
                continue
            # argparse's own test: None means "an argument, not an option" (required flags of
            # the command aside, which a full parse would also ask for)
            assert cmd._parse_optional("-0.5,0.2,1e-3") is None, f"ahmp {name} {flag} -0.5,0.2,1e-3"
            checked += 1
    assert checked >= 5  # --start, --goal, --goal-xyz, --goal-pose, --map-frame at least
    args = parser.parse_args(["plan", "--goal-pose", "-0.5,0.2,0.3,0,0,0,1", "--start", "-1,2"])
    assert args.goal_pose == ["-0.5,0.2,0.3,0,0,0,1"] and args.start == "-1,2"


def _no_ik(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Replace the IK solvers the plan command calls by a recorder that refuses to run (the
    command imports them from their modules when it runs, so those are patched)."""
    import ahmp_ompl.ik as ik_mod
    import ahmp_ompl.wholebody_ik as wb_mod

    calls: list[str] = []

    def refuse(*_: object, **__: object) -> list[np.ndarray]:
        calls.append("ik")
        raise AssertionError("IK ran")

    monkeypatch.setattr(ik_mod, "solve_position_ik", refuse)
    monkeypatch.setattr(wb_mod, "solve_wholebody_ik", refuse)
    return calls


def test_non_unit_quaternion_is_refused_with_its_norm(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """--goal-pose / --map-frame with a quaternion of norm 2: exit 2 stating the norm, before IK."""
    calls = _no_ik(monkeypatch)
    assert run(["plan", "--goal-pose", "0.5,0,1,0,0,0,2"]) == 2
    err = capfd.readouterr().err
    assert "--goal-pose 0.5,0,1,0,0,0,2: the pose quaternion (0, 0, 0, 2) has norm 2, not 1" in err, err
    assert calls == []
    np.save(tmp_path / "x.npy", np.ones((4, 3)))
    assert run(["plan", "--goal", GOAL, "--map", str(tmp_path / "x.npy"), "--map-frame", "0,0,0,0.5,0,0,0.5"]) == 2
    assert "has norm 0.707107" in capfd.readouterr().err
    from ahmp_ompl.octomap import pose_from_xyz_quat

    assert pose_from_xyz_quat([0, 0, 0, 0, 0, 0.7071, 0.7071])[2, 2] == pytest.approx(1.0)  # typed rounding: fine


@pytest.mark.parametrize("robot", ["uvms", "wholebody"])
def test_unreachable_position_fails_the_reach_check_before_ik(
    robot: str, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """A pose or position far out of the workspace: exit 2 by the reach bound, IK never runs."""
    from ahmp_ompl.resources import wholebody_robot

    calls = _no_ik(monkeypatch)
    base = ["plan"] if robot == "uvms" else ["plan", "--robot", str(wholebody_robot())]
    assert run([*base, "--goal-pose", "3,0,0,0,0,0,1"]) == 2
    err = capfd.readouterr().err
    assert "is unreachable, out of reach of link 'tcp'" in err and "no IK was run" in err, err
    assert run([*base, "--goal-xyz", "-5,4,0.2"]) == 2
    assert "out of reach" in capfd.readouterr().err
    assert calls == []


def test_reach_bound_holds_every_sampled_configuration() -> None:
    """The reach bound contains the end effector of 3,000 random configurations (it is a bound)
    and is not loose by more than the arm's length."""
    from ahmp_ompl.reach import reach_bound
    from ahmp_ompl.resources import wholebody_robot
    from ahmp_ompl.robot import RobotModel
    from ahmp_ompl.space import load_problem

    for urdf in (None, wholebody_robot()):
        r: RobotModel = load_problem(urdf).context.robot
        bound = reach_bound(r, "tcp")
        assert bound is not None
        rng = np.random.default_rng(0)
        worst = max(bound.distance_outside(r.link_position(rng.uniform(r.lower, r.upper), "tcp"))
                    for _ in range(3000))
        assert -bound.radius < worst <= 0.0


def test_messages_print_plain_numbers(capfd: pytest.CaptureFixture[str]) -> None:
    """A pose of 3 numbers: the message lists 1, 2, 3, never np.float64(1.0)."""
    assert run(["plan", "--goal-pose", "1,2,3"]) == 2
    err = capfd.readouterr().err
    assert "got 3: [1, 2, 3]" in err and "np." not in err, err


def test_robot_srdf_reports_the_samples_drawn(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """`robot srdf --samples 2000` on the UVMS stops drawing once no candidate pair is left and
    says how many configurations it drew, in the message and in the SRDF's comment."""
    from ahmp_ompl.resources import data_dir

    out = tmp_path / "m.srdf"
    assert run(["robot", "srdf", str(data_dir() / "uvms.urdf"), "--samples", "2000", "--out", str(out)]) == 0
    line = capfd.readouterr().out
    drawn = int(line.split("in the ")[1].split(" configurations drawn")[0])
    assert 1 <= drawn < 2000 and "of --samples 2000" in line and "drawing stops" in line, line
    assert f"all of {drawn} random configurations" in out.read_text()


# ---------------------------------------------------------------- stores: one verdict, no writes on refusal
@pytest.fixture(scope="module")
def store_with_primitive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small UVMS store holding one primitive (the straight motion home -> GOAL)."""
    path = tmp_path_factory.mktemp("store") / "s.ahmp"
    assert run(["roadmap", "build", "--samples", str(STORE_SAMPLES), "--store", str(path)]) == 0
    assert run(["plan", "--planner", "ahmp", "--store", str(path), "--goal", GOAL, "--time", "5"]) == 0
    return path


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def test_record_without_readings_says_which_defaults_it_used(
    store_with_primitive: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """Outcomes with only primitive,success: recorded with the documented defaults, which a note
    on stderr and the JSON name (not silently assumed)."""
    store = _copy(store_with_primitive, tmp_path / "s.ahmp")
    outcomes = tmp_path / "o.csv"
    outcomes.write_text("primitive,success\n1,true\n1,false\n")
    out = tmp_path / "r.json"
    assert run(["record", "--store", str(store), "--outcomes", str(outcomes), "--json", str(out)]) == 0
    err = capfd.readouterr().err
    assert ("readings not given were recorded with their defaults (calm, clear water): current 0 m/s in 2 of 2 "
            "rows, visibility 1 in 2 of 2 rows, skerr 0 m in 2 of 2 rows") in err, err
    assert json.loads(out.read_text())["defaulted_readings"] == {"current": 2, "visibility": 2, "skerr": 2}


def test_refused_record_changes_nothing_in_the_store(
    store_with_primitive: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """A record refused for an unknown primitive leaves the store byte for byte as it was
    (``info.updated`` included)."""
    store = _copy(store_with_primitive, tmp_path / "s.ahmp")
    before = store.read_bytes()
    outcomes = tmp_path / "o.csv"
    outcomes.write_text("primitive,success\n99999,false\n")
    assert run(["record", "--store", str(store), "--outcomes", str(outcomes)]) == 2
    assert "primitives [99999] are not in" in capfd.readouterr().err
    assert store.read_bytes() == before


#: damage -> the SQL that does it.
DAMAGES = {
    "a JSON value plan does not read": "INSERT INTO info(key, value) VALUES ('note', '{not json')",
    "a roadmap array's checksum": "UPDATE roadmap_array SET crc = crc + 1 WHERE name = 'weights'",
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_plan_refuses_a_store_inspect_calls_damaged(
    damage: str, store_with_primitive: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """A damaged store: inspect and plan --store give the same verdict (exit 2, the same line)."""
    store = _copy(store_with_primitive, tmp_path / "s.ahmp")
    with sqlite3.connect(store) as conn:
        conn.execute(DAMAGES[damage])
    conn.close()
    assert run(["inspect", "--store", str(store)]) == 2
    verdict = capfd.readouterr().err.strip()
    assert "damaged" in verdict, verdict
    assert run(["plan", "--planner", "ahmp", "--store", str(store), "--goal", GOAL]) == 2
    assert capfd.readouterr().err.strip() == verdict
    from ahmp_ompl.errors import StoreDamagedError
    from ahmp_ompl.space import load_problem
    from ahmp_ompl.viewer.build import read_store

    with pytest.raises(StoreDamagedError) as err:  # the viewer's reading too
        read_store(store, load_problem().context.robot)
    assert f"ahmp: error: {err.value}" == verdict


def test_inspect_a_store_without_roadmap_never_prints_none(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """A store a build created but never saved a roadmap into (a crash): inspect says there is
    none and how to build one, never "None milestones"."""
    from ahmp_ompl.ahmp.persistence import problem_fingerprint
    from ahmp_ompl.space import load_problem
    from ahmp_ompl.store import ExperienceStore

    ctx = load_problem().context
    path = tmp_path / "crashed.ahmp"
    ExperienceStore(path, problem_fingerprint(ctx.si, ctx)).close()
    assert run(["inspect", "--store", str(path)]) == 0
    out = capfd.readouterr().out
    assert "None" not in out and f"roadmap: none stored (build one with 'ahmp roadmap build --store {path}')" in out


def test_no_module_of_the_package_can_run_code_from_a_file() -> None:
    """No unpickling, unsafe YAML or pickled numpy loads anywhere in ahmp_ompl (received files are
    data: docs/guide.md lists them)."""
    import ast

    import ahmp_ompl

    package = Path(ahmp_ompl.__file__).resolve().parent
    found = []
    files = sorted(package.rglob("*.py"))
    assert len(files) > 50
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            name = ast.unparse(node.func)
            unsafe_kw = any(k.arg == "allow_pickle" and not (isinstance(k.value, ast.Constant) and k.value.value is False)
                            for k in node.keywords)
            if name in ("pickle.load", "pickle.loads", "yaml.load", "yaml.unsafe_load", "yaml.full_load",
                        "marshal.loads", "cloudpickle.load", "cloudpickle.loads") or unsafe_kw:
                found.append(f"{path.relative_to(package)}:{node.lineno} {name}")
    assert found == []

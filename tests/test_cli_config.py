"""Planning configuration files (``--config``): the file's values become the command's defaults,
a flag on the command line wins, relative paths follow the file, bad keys and values are input
errors naming what is wrong, and a store is built and used from the file alone."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from ahmp_ompl.cli.ahmp import ahmp_options
from ahmp_ompl.cli.config import apply_config
from ahmp_ompl.cli.main import build_parser, run
from ahmp_ompl.errors import InputError, OptionsError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "urdf" / "config" / "uvms_planning.yaml"
GOAL = "0.813,2.518,1.518,3.031,1.134"


def _args(argv: list[str]):
    parser = build_parser()
    return apply_config(argv, parser, parser.parse_args(argv))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg" / "team.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_file_values_are_defaults_and_flags_win(tmp_path: Path) -> None:
    cfg = _write(tmp_path, "time: 3.5\nplanner: prm\nseed: 4\njoints: [heave, axis_e]\n"
                 "evidence: {current: 0.4, visibility: 0.7}\nstore: stores/u.ahmp\nno_hms: true\n")
    args = _args(["plan", "--config", str(cfg), "--goal", GOAL])
    assert (args.time, args.planner, args.seed, args.no_hms) == (3.5, "prm", 4, True)
    assert args.joints == "heave,axis_e"
    assert args.evidence == "current=0.4,visibility=0.7"
    assert args.store == str((cfg.parent / "stores" / "u.ahmp").resolve())  # relative to the file
    args = _args(["plan", "--config", str(cfg), "--goal", GOAL, "--time", "7", "--planner", "rrt"])
    assert (args.time, args.planner, args.seed) == (7.0, "rrt", 4)
    plain = _args(["plan", "--goal", GOAL])
    assert (plain.time, plain.planner, plain.planning_config) == (5.0, "rrtconnect", None)


def test_ahmp_section_reaches_the_options_and_flags_win(tmp_path: Path) -> None:
    cfg = _write(tmp_path, "ahmp:\n  tau: 0.9\n  w_uncertainty: 2.0\n  success_floor: 0.7\n")
    problem = SimpleNamespace(clearance_links=None)
    opts = ahmp_options(_args(["plan", "--config", str(cfg), "--goal", GOAL]), problem)  # type: ignore[arg-type]
    assert (opts.tau, opts.w_uncertainty, opts.success_floor) == (0.9, 2.0, 0.7)
    opts = ahmp_options(_args(["plan", "--config", str(cfg), "--goal", GOAL, "--tau", "0.4"]), problem)  # type: ignore[arg-type]
    assert (opts.tau, opts.w_uncertainty) == (0.4, 2.0)


@pytest.mark.parametrize(
    ("text", "error", "needle"),
    [
        ("tme: 3\n", InputError, "unknown option 'tme'"),
        ("planner: dijkstra\n", InputError, "must be one of"),
        ("time: fast\n", InputError, "'time'"),
        ("verify: 3\n", InputError, "switch"),
        ("ahmp:\n  taux: 1\n", InputError, "unknown AHMP option 'taux'"),
        ("ahmp:\n  max_samples: 10\n", InputError, "'samples'"),
        ("ahmp:\n  tau: -1\n", OptionsError, "tau"),
        ("- a list\n", InputError, "mapping"),
        ("time: [1\n", InputError, "cannot read config"),
    ],
)
def test_bad_files_are_input_errors(tmp_path: Path, text: str, error: type[Exception], needle: str) -> None:
    cfg = _write(tmp_path, text)
    with pytest.raises(error, match=None) as info:
        _args(["plan", "--config", str(cfg), "--goal", GOAL])
    assert needle in str(info.value)
    assert run(["plan", "--config", str(cfg), "--goal", GOAL]) == 2


def test_shipped_example_loads() -> None:
    args = _args(["plan", "--config", str(EXAMPLE), "--goal", GOAL])
    assert Path(args.robot).is_file() and Path(args.scene).is_file() and Path(args.srdf).is_file()
    assert args.planner == "ahmp" and args.evidence.startswith("current=")


def test_store_from_the_file_builds_and_plans(tmp_path: Path) -> None:
    """`roadmap build` takes its required store from the file; `plan` then answers from it."""
    cfg = _write(tmp_path, "planner: ahmp\nsamples: 150\ntime: 10\nstore: team.ahmp\n")
    assert run(["roadmap", "build", "--config", str(cfg)]) == 0
    store = cfg.parent / "team.ahmp"
    assert store.is_file()
    out = tmp_path / "plan.json"
    assert run(["plan", "--config", str(cfg), "--goal", GOAL, "--json", str(out)]) in (0, 1)
    report = json.loads(out.read_text(encoding="utf-8"))
    assert report["planner"] == "AHMP"
    assert report["ahmp"]["roadmap_milestones"] == 150  # the file's samples, from the store
    assert report["ahmp"]["roadmap_build_s"] is None  # loaded, not regrown
    assert run(["roadmap", "build", "--samples", "10"]) == 2  # no store anywhere


#: A team's one file for every command: plan's, roadmap build's, view's and bench's keys together.
TEAM = ("planner: rrtconnect\ntime: 4\nseed: 1\nsamples: 150\nstore: team.ahmp\nmode: blend\naccel: 3.0\n"
        "jerk: [20, 20, 20, 20, 20]\nedges: 500\njobs: 1\nbench: smoke\nahmp:\n  tau: 0.9\n")


def test_numbers_and_lists_reach_string_options_as_the_command_line_writes_them(tmp_path: Path) -> None:
    """`accel: 3.0` and `jerk: [20, ...]` become the text "3.0" and "20,20,..": no internal error."""
    cfg = _write(tmp_path, "accel: 3.0\njerk: [20, 20, 20, 20, 20]\n")
    args = _args(["plan", "--config", str(cfg), "--goal", GOAL])
    assert (args.accel, args.jerk) == ("3.0", "20,20,20,20,20")
    out = tmp_path / "plan.json"
    assert run(["plan", "--config", str(cfg), "--goal", GOAL, "--trajectory", str(tmp_path / "t.json"),
                "--json", str(out)]) == 0
    assert json.loads(out.read_text(encoding="utf-8"))["trajectory"]["verified"] in (True, None)


def test_file_settings_wait_for_the_run_that_uses_them(tmp_path: Path) -> None:
    """mode/accel/jerk and AHMP keys in the file do not break a plain OMPL `plan`; the same flags on
    the command line still need --trajectory / --planner ahmp (exit 2)."""
    cfg = _write(tmp_path, TEAM)
    assert run(["plan", "--config", str(cfg), "--goal", GOAL]) == 0
    args = _args(["plan", "--config", str(cfg), "--goal", GOAL])
    assert {"mode", "accel", "jerk", "store"} <= args.config_keys
    assert run(["plan", "--config", str(cfg), "--goal", GOAL, "--accel", "2"]) == 2
    assert run(["plan", "--config", str(cfg), "--goal", GOAL, "--tau", "0.5"]) == 2


def test_one_file_serves_view_and_bench(tmp_path: Path) -> None:
    """`ahmp view --config` reads the team file (its edges key), `ahmp bench --config FILE` takes the
    protocol from `bench:` and its jobs; a bad protocol in the file is exit 2."""
    from ahmp_ompl.cli.config import config_parser, read_team_file

    cfg = _write(tmp_path, TEAM)
    view = _args(["view", "--config", str(cfg)])
    assert view.edges == 500 and view.store == str((cfg.parent / "team.ahmp").resolve())
    argv = ["bench", "--config", str(cfg)]
    bench = build_parser().parse_args(argv)
    read_team_file(bench, argv, config_parser(" bench"))
    assert (bench.config, bench.jobs, bench.seed) == ("smoke", 1, 1)
    argv = ["bench", "--config", str(cfg), "--jobs", "2"]
    bench = build_parser().parse_args(argv)
    read_team_file(bench, argv, config_parser(" bench"))
    assert bench.jobs == 2  # the command line wins
    bad = _write(tmp_path, "bench: nope\n")
    assert run(["bench", "--config", str(bad), "--out", str(tmp_path / "b")]) == 2


def test_keys_a_command_does_not_use_are_listed_at_verbose(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """`ahmp view -v --config team.yaml` logs the keys view ignores (plan's time, bench's jobs)."""
    cfg = _write(tmp_path, TEAM)
    with caplog.at_level("INFO", logger="ahmp_ompl.cli.config"):
        _args(["view", "--config", str(cfg)])
    text = " ".join(r.getMessage() for r in caplog.records)
    assert "not used by `ahmp view`" in text and "time" in text and "jobs" in text and "bench" in text

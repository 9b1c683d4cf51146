"""The evidence path of a real system: ``ahmp plan --evidence-file LOG`` and ``ahmp record``
(real execution outcomes teach the stored network), and the readers of ahmp_ompl.evidence."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from ahmp_ompl.belief import Observation
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError
from ahmp_ompl.evidence import evidence_from_log, read_outcomes

ROOT = Path(__file__).resolve().parents[1]
GOALS = ROOT / "urdf" / "scenes" / "tank_goals.yaml"

LOG_CSV = """time,current,visibility,skerr
0.0,0.10,0.9,0.02
1.0,0.50,,0.10
2.0,0.70,0.4,
"""


def test_latest_reading_holds_missing_fields_forward(tmp_path: Path) -> None:
    """The evidence is the last reading, with fields it left empty held from earlier readings."""
    log = tmp_path / "log.csv"
    log.write_text(LOG_CSV)
    assert evidence_from_log(log) == Observation(0.70, 0.4, 0.10)


def test_window_mean_of_a_json_log(tmp_path: Path) -> None:
    """With a window, each field is the mean over the readings within it of the last one."""
    log = tmp_path / "log.json"
    log.write_text(json.dumps({"readings": [{"time": 0, "current": 0.1}, {"time": 5, "current": 0.4, "skerr": 0.2},
                                            {"time": 6, "current": 0.6, "skerr": 0.1}]}))
    obs = evidence_from_log(log, window=1.5)
    assert obs.current_speed == pytest.approx(0.5) and obs.station_keeping_error == pytest.approx(0.15)
    assert evidence_from_log(log, window=100.0).current_speed == pytest.approx(1.1 / 3)


@pytest.mark.parametrize(
    ("text", "match"),
    [("time,current\n1,0.1\n0,0.2\n", "strictly increasing"), ("current,speed\n0.1,2\n", "unknown columns"),
     ("current,visibility\n0.1,1.5\n", r"reading 1: visibility must be in \[0, 1\]"), ("current\nfast\n", "not a number"),
     ("time,current\n", "no readings")],
)
def test_bad_logs_are_named(tmp_path: Path, text: str, match: str) -> None:
    """A malformed log raises InputError naming the file and what is wrong."""
    log = tmp_path / "bad.csv"
    log.write_text(text)
    with pytest.raises(InputError, match=match):
        evidence_from_log(log)


def test_window_needs_times(tmp_path: Path) -> None:
    """A window mean of a log without times is refused."""
    log = tmp_path / "log.csv"
    log.write_text("current\n0.2\n")
    with pytest.raises(InputError, match="time"):
        evidence_from_log(log, window=2.0)


def test_outcomes_are_read_and_checked(tmp_path: Path) -> None:
    """Outcome rows give primitive, success, evidence and tracking error; bad rows are named."""
    f = tmp_path / "out.csv"
    f.write_text("primitive,success,current,visibility,skerr,tracking_error\n3,yes,0.6,0.5,0.1,0.02\n4,fail,,,,\n")
    a, b = read_outcomes(f)
    assert (a.primitive, a.success, a.observation, a.tracking_error) == (3, True, Observation(0.6, 0.5, 0.1), 0.02)
    assert (b.primitive, b.success, b.observation, b.tracking_error) == (4, False, Observation(), None)
    f.write_text("primitive,success\n1.5,true\n")
    with pytest.raises(InputError, match="outcome 1: primitive"):
        read_outcomes(f)
    f.write_text("primitive,success\n1,maybe\n")
    with pytest.raises(InputError, match="true/false"):
        read_outcomes(f)


def _plan(cli_store: Path, tmp_path: Path, *extra: str) -> dict:  # type: ignore[type-arg]
    goal = yaml.safe_load(GOALS.read_text())["goals"][2]
    out = tmp_path / "plan.json"
    code = run(["plan", "--planner", "ahmp", "--store", str(cli_store), "--goal", ",".join(map(str, goal)),
                "--json", str(out), *extra])
    assert code == 0
    return json.loads(out.read_text())  # type: ignore[no-any-return]


def test_plan_takes_its_evidence_from_a_log(cli_store: Path, tmp_path: Path) -> None:
    """plan --evidence-file uses the log's latest reading as the network's evidence."""
    log = tmp_path / "log.csv"
    log.write_text(LOG_CSV)
    doc = _plan(cli_store, tmp_path, "--evidence-file", str(log))
    ev = doc["ahmp"]["evidence"]
    assert (ev["current_speed"], ev["visibility"], ev["station_keeping_error"]) == (0.7, 0.4, 0.1)
    assert ev["from"] == str(log)


def test_plan_refuses_bad_evidence_before_any_work(cli_store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing or malformed log, both evidence flags, or a window without a log: exit 2, one line."""
    goal = ",".join(map(str, yaml.safe_load(GOALS.read_text())["goals"][2]))
    base = ["plan", "--planner", "ahmp", "--store", str(cli_store), "--goal", goal]
    assert run([*base, "--evidence-file", str(tmp_path / "missing.csv")]) == 2
    assert "evidence log file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("current\n-1\n")
    assert run([*base, "--evidence-file", str(bad)]) == 2
    assert "current_speed must be finite and >= 0" in capsys.readouterr().err
    assert run([*base, "--evidence-file", str(bad), "--evidence", "current=0.1"]) == 2
    assert "not both" in capsys.readouterr().err
    assert run([*base, "--evidence-window", "3"]) == 2
    assert "--evidence-window needs --evidence-file" in capsys.readouterr().err
    assert run(["plan", "--goal", goal, "--evidence-file", str(bad)]) == 2  # an OMPL planner takes no evidence
    assert "only apply to --planner ahmp" in capsys.readouterr().err


def test_record_teaches_the_stored_network(cli_store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Outcomes recorded with ahmp record are learned by the store's network: failures in a strong
    current lower the primitive's P(success) there, and the next plan sees the learned counts."""
    pid = _plan(cli_store, tmp_path, "--evidence", "current=0.6")["primitive_id"]
    assert run(["inspect", "--store", str(cli_store), "--json", str(tmp_path / "i0.json")]) == 0
    n0 = json.loads((tmp_path / "i0.json").read_text())["belief"]["learned_outcomes"]
    outcomes = tmp_path / "outcomes.json"
    outcomes.write_text(json.dumps({"outcomes": [{"primitive": pid, "success": False, "current": 0.6}] * 6}))
    out = tmp_path / "record.json"
    assert run(["record", "--store", str(cli_store), "--outcomes", str(outcomes), "--json", str(out)]) == 0
    rec = json.loads(out.read_text())
    assert rec["recorded"] == 6 and rec["learned_outcomes"] == n0 + 6
    p = rec["primitives"][str(pid)]
    assert p["p_success_after"] < p["p_success_before"] - 0.05
    assert run(["inspect", "--store", str(cli_store), "--json", str(tmp_path / "i1.json")]) == 0
    assert json.loads((tmp_path / "i1.json").read_text())["belief"]["learned_outcomes"] == n0 + 6


def test_record_refuses_unknown_primitives_and_records_nothing(cli_store: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    """An outcome of a primitive the store does not hold: exit 2 naming it, no outcome learned."""
    assert run(["inspect", "--store", str(cli_store), "--json", str(tmp_path / "a.json")]) == 0
    n0 = json.loads((tmp_path / "a.json").read_text())["belief"]["learned_outcomes"]
    outcomes = tmp_path / "outcomes.csv"
    outcomes.write_text("primitive,success\n99999,false\n")
    assert run(["record", "--store", str(cli_store), "--outcomes", str(outcomes)]) == 2
    assert "primitives [99999] are not in" in capsys.readouterr().err
    assert run(["inspect", "--store", str(cli_store), "--json", str(tmp_path / "b.json")]) == 0
    assert json.loads((tmp_path / "b.json").read_text())["belief"]["learned_outcomes"] == n0
    assert run(["record", "--store", str(tmp_path / "none.ahmp"), "--outcomes", str(outcomes)]) == 2
    assert "store file not found" in capsys.readouterr().err


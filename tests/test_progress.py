"""Progress without a terminal: timed lines with percent, rate and ETA (pipe, CI, notebook), and
the plan summary saying how long the roadmap build took."""

from __future__ import annotations

import io
import json

from ahmp_ompl.cli import common, run
from ahmp_ompl.cli.common import ProgressLines, progress_reporter


class FakeClock:
    """A clock the test advances by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_progress_lines_at_intervals_with_percent_rate_and_eta():
    """A line every interval and one at completion; percent, rate and ETA follow the counts."""
    clock, out = FakeClock(), io.StringIO()
    lines = ProgressLines("growing roadmap", 1000, out, unit="milestones", interval=10.0, clock=clock)
    clock.t += 5.0
    lines.update(100, 1000)  # before the first interval: nothing
    assert out.getvalue() == ""
    clock.t += 5.0
    lines.update(250, 1000)  # 10 s, 250 done: 25/s, 750 left -> 30 s
    clock.t += 2.0
    lines.update(300, 1000)  # 2 s after the last line: nothing
    clock.t += 8.0
    lines.update(500, 1000)
    clock.t += 1.0
    lines.update(1000, 1000)  # completion always reported, once
    lines.update(1000, 1000)
    got = out.getvalue().splitlines()
    assert got == [
        "ahmp: growing roadmap: 250/1,000 milestones (25%), 25 milestones/s, elapsed 10 s, ETA 30 s",
        "ahmp: growing roadmap: 500/1,000 milestones (50%), 25 milestones/s, elapsed 20 s, ETA 20 s",
        "ahmp: growing roadmap: 1,000/1,000 milestones (100%), 47.6 milestones/s, elapsed 21 s, ETA 0 s",
    ]


def test_a_note_forces_a_line():
    """A finished benchmark task is reported at once, with the progress so far."""
    clock, out = FakeClock(), io.StringIO()
    lines = ProgressLines("bench", 4, out, unit="tasks", clock=clock)
    clock.t += 120.0
    lines.update(1, 4, note="done fig6/prm/1000")
    assert out.getvalue() == ("ahmp: bench: 1/4 tasks (25%), 0.5 tasks/min, elapsed 2.0 min, ETA 6.0 min; "
                              "done fig6/prm/1000\n")


def test_non_tty_stream_gets_lines_not_a_bar():
    """progress_reporter on a non-terminal stream writes plain lines (no escape codes)."""
    out = io.StringIO()
    update, stop = progress_reporter("growing roadmap", 10, unit="milestones", stream=out, interval=0.0)
    for k in range(1, 11):
        update(k, 10)
    stop()
    text = out.getvalue()
    assert "\x1b" not in text and text.count("\n") == 10 and "10/10 milestones (100%)" in text


def test_plan_summary_says_how_long_the_roadmap_build_took(tmp_path, tank_goals, monkeypatch, capsys):
    """`ahmp plan --planner ahmp` through a pipe: progress lines on stderr, and the summary line
    states the roadmap build time, which the JSON records and which exceeds the query time."""
    monkeypatch.setattr(common, "PROGRESS_INTERVAL_S", 0.0)
    goal = ",".join(f"{x:.6g}" for x in tank_goals["goals"][0])
    out = tmp_path / "out.json"
    code = run(["plan", "--planner", "ahmp", "--samples", "150", "--goal", goal, "--seed", "0", "--json", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "ahmp: growing roadmap: 150/150 milestones (100%)" in captured.err and "ETA" in captured.err
    build = json.loads(out.read_text())["ahmp"]["roadmap_build_s"]
    assert build > 0
    assert f"after building the roadmap in {build:.1f} s" in captured.out


def test_a_count_that_starts_again_is_a_labelled_phase():
    """A build that reports 20,000/20,000 and then counts from zero again (a resumed roadmap loaded
    into OMPL's PRM, then grown by it) prints the second count under its own label, never backwards
    under one."""
    out = io.StringIO()
    update, stop = progress_reporter("growing roadmap", 20000, unit="milestones", stream=out, interval=0.0,
                                     phases=common.ROADMAP_PHASES)
    for done in (10000, 20000, 6300, 12600, 20000):
        update(done, 20000)
    stop()
    lines = out.getvalue().splitlines()
    assert [line.split(": ")[1] for line in lines] == ["growing roadmap"] * 2 + [
        "growing roadmap, phase 2 (loading it into OMPL's PRM)"] * 3
    for label in {line.split(": ")[1] for line in lines}:  # within a label the count only grows
        counts = [int(line.split(": ")[2].split("/")[0].replace(",", "")) for line in lines
                  if line.split(": ")[1] == label]
        assert counts == sorted(counts)


def test_the_demo_writes_under_the_current_folder():
    """`ahmp demo`'s default picture is under the folder it runs in, not a shared temporary folder."""
    import tempfile

    from ahmp_ompl.cli.main import DEMO_PLOT

    assert not DEMO_PLOT.is_absolute() and tempfile.gettempdir() not in str(DEMO_PLOT)


def test_a_slow_first_ahmp_answer_explains_the_one_off_work():
    """An AHMP plan whose first answer took over 0.5 s says that later answers in one process take
    milliseconds; a fast one and an OMPL planner's say nothing."""
    from ahmp_ompl.cli.main import first_use_note

    note = first_use_note("ahmp", [2.8, 0.017])
    assert note is not None and "one-off work" in note and "milliseconds" in note
    assert first_use_note("ahmp", [0.004]) is None and first_use_note("rrtconnect", [2.8]) is None

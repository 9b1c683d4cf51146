"""AHMP's graph size in ``ompl.tools.Benchmark`` logs.

OMPL's Benchmark fills a run's ``graph states`` and ``graph motions`` from ``getPlannerData``,
which a Python ``ob.Planner`` cannot override in OMPL 2.0.1's bindings (the binding aborts when C++
calls it), so AHMP's runs read 0. The Benchmark's post-run event receives the planner, but its
``RunProperties`` argument is a copy in these bindings: what the event writes there is not logged
(checked: a written key neither appears nor replaces a value). So :class:`BenchmarkGraphRecorder`
is the post-run event that *records* each AHMP run's roadmap size (milestones, and stored edge
directions as OMPL's PRM exports both), and :meth:`BenchmarkGraphRecorder.patch_log` writes the
recorded values into the saved log's ``graph states`` / ``graph motions`` columns of the AHMP
planner blocks, which is what Planner Arena and ``ompl_benchmark_statistics`` read::

    recorder = BenchmarkGraphRecorder()
    bench.setPostRunEvent(recorder)
    bench.benchmark(request)
    bench.saveResultsToFile("run.log")
    recorder.patch_log("run.log")
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["GRAPH_MOTIONS", "GRAPH_STATES", "BenchmarkGraphRecorder"]

logger = logging.getLogger(__name__)

#: The run properties OMPL's Benchmark fills from ``getPlannerData`` (log names with their type).
GRAPH_STATES = "graph states INTEGER"
GRAPH_MOTIONS = "graph motions INTEGER"
_RUN_PROPERTIES_SUFFIX = " properties for each run"
_RUNS_SUFFIX = " runs"


class BenchmarkGraphRecorder:
    """Post-run event for ``ompl.tools.Benchmark.setPostRunEvent``: records the roadmap size of
    every AHMP run (other planners are left to OMPL), per planner name, in run order."""

    def __init__(self) -> None:
        self.sizes: dict[str, list[tuple[int, int]]] = {}

    def __call__(self, planner: Any, run: Any) -> None:
        from .planner import AHMP  # noqa: PLC0415 - the planner module imports OMPL's bindings

        if not isinstance(planner, AHMP):
            return
        rm = planner.roadmap
        size = (rm.n_vertices, int(rm.indices.size)) if rm is not None else (0, 0)
        self.sizes.setdefault(planner.getName(), []).append(size)

    def patch_log(self, path: str | os.PathLike[str]) -> None:
        """Write the recorded sizes into the ``graph states`` and ``graph motions`` columns of the
        AHMP planner blocks of the saved Benchmark log ``path`` (rewritten in place)."""
        file = Path(path)
        lines = file.read_text(encoding="utf-8").split("\n")
        for name, sizes in self.sizes.items():
            _patch_block(lines, name, sizes, file)
        file.write_text("\n".join(lines), encoding="utf-8")


def _patch_block(lines: list[str], name: str, sizes: list[tuple[int, int]], file: Path) -> None:
    heads = [i for i, ln in enumerate(lines) if ln == name or ln.endswith("_" + name)]
    if len(heads) != 1:
        raise InputError(f"{file}: expected one planner block named {name!r}, found {len(heads)}")
    i = next(k for k in range(heads[0], len(lines))
             if lines[k].endswith(_RUN_PROPERTIES_SUFFIX) and "progress" not in lines[k])
    n_props = int(lines[i].split()[0])
    props = lines[i + 1 : i + 1 + n_props]
    runs_at = i + 1 + n_props
    n_runs = int(lines[runs_at].removesuffix(_RUNS_SUFFIX))
    if n_runs != len(sizes):
        raise InputError(f"{file}: planner {name!r} has {n_runs} runs, {len(sizes)} were recorded")
    cols = {p: props.index(p) for p in (GRAPH_STATES, GRAPH_MOTIONS) if p in props}
    for r, (states, motions) in enumerate(sizes):
        k = runs_at + 1 + r
        cells = lines[k].split("; ")
        if GRAPH_STATES in cols:
            cells[cols[GRAPH_STATES]] = str(states)
        if GRAPH_MOTIONS in cols:
            cells[cols[GRAPH_MOTIONS]] = str(motions)
        lines[k] = "; ".join(cells)
    logger.debug("%s: graph sizes of %d runs of %s written", file, n_runs, name)

"""Soak in the suite: a few hundred randomized UVMS queries with scene changes, every path
re-checked by python-fcl on the exact geometry at <= 1 mm, with limits and endpoints."""

from __future__ import annotations

import pytest

from ahmp_ompl.bench.soak import SoakOptions, run_soak


@pytest.mark.slow
def test_soak_no_invalid_path_no_crash_no_wrong_status() -> None:
    """200 queries (repeated, near and new goals; obstacles dropped on cached paths, removed and
    moved): 0 invalid paths, 0 crashes, 0 wrong statuses, and most queries solved."""
    # The solved share swings with the seed: a start left in a pocket of free space the roadmap
    # does not reach times out until growth joins it (seeds 1-4: 127-173 of 200 solved with
    # AHMPOptions.shorten off, 159-167 with it on; seed 7: 165 off, 134 on). Seed 1 solves 160
    # either way, so the 70 % floor checks the planner, not where one sequence got stuck.
    rep = run_soak(SoakOptions(queries=200, seed=1, max_samples=800, time_limit=1.0))
    assert rep.ok, rep.failures[:10]
    assert rep.queries >= 190 and rep.scene_changes >= 15
    # the floor is over the queries posed with a valid start and goal (an obstacle dropped on a
    # goal makes it unsolvable by design)
    posed = rep.queries - rep.invalid_start - rep.invalid_goal
    assert posed >= 0.5 * rep.queries and rep.solved >= 0.7 * posed, rep
    assert rep.sources.get("reuse", 0) > 0 and rep.sources.get("search", 0) + rep.sources.get("highway", 0) > 0

"""The benchmark's shared roadmap taken from a store, and the split of OMPL PRM's query time."""

from __future__ import annotations

import numpy as np
import pytest

from ahmp_ompl import AHMP, AHMPOptions
from ahmp_ompl import bench as ex
from ahmp_ompl.bench.planners import ompl_prm_leg
from ahmp_ompl.bench.prm_split import _TimedMotionValidator, ompl_prm_split_leg, summarize_splits
from ahmp_ompl.errors import InputError
from ahmp_ompl.roadmap import RoadmapOptions

SAMPLES = 200


@pytest.fixture(scope="module")
def ctx():
    return ex.load_uvms_problem()


@pytest.fixture(scope="module")
def stored(ctx, tmp_path_factory):
    """A store holding a SAMPLES-milestone roadmap grown by AHMP, and that roadmap."""
    path = tmp_path_factory.mktemp("store") / "rm.ahmp"
    planner = AHMP(ctx.si, AHMPOptions(store=path, max_samples=SAMPLES, seed=0), context=ctx)
    rm = planner.ensure_roadmap()
    planner.close()
    return path, rm


def test_shared_roadmap_from_store_is_the_stored_graph(ctx, stored):
    """The replayed og.PRM holds exactly the stored milestones and edges, and answers queries."""
    path, rm = stored
    shared = ex.SharedRoadmap.from_store(ctx, path, RoadmapOptions(max_samples=SAMPLES, seed=0))
    assert shared.milestones == rm.n_vertices == SAMPLES
    np.testing.assert_array_equal(shared.roadmap.vertices, rm.vertices)
    np.testing.assert_array_equal(shared.roadmap.indptr, rm.indptr)
    np.testing.assert_array_equal(shared.roadmap.indices, rm.indices)
    a, b = rm.vertices[0], rm.vertices[rm.indices[rm.indptr[0]]]  # an edge: PRM solves at once
    leg = ompl_prm_leg(shared, ctx, 0, a, b)
    assert leg.path is not None


def test_shared_roadmap_from_store_refuses_other_options(ctx, stored):
    """A store grown with another max_samples or seed is refused with a message naming it."""
    path, _ = stored
    with pytest.raises(InputError, match="max_samples"):
        ex.SharedRoadmap.from_store(ctx, path, RoadmapOptions(max_samples=SAMPLES + 1, seed=0))
    with pytest.raises(InputError, match="seed"):
        ex.SharedRoadmap.from_store(ctx, path, RoadmapOptions(max_samples=SAMPLES, seed=1))


def test_prm_split_phases_add_up_and_instrumentation_is_removed(ctx, stored):
    """setup + connect + search is the query's time; start and goal connections are counted;
    the wrapped checker and validator are gone afterwards."""
    path, rm = stored
    shared = ex.SharedRoadmap.from_store(ctx, path, RoadmapOptions(max_samples=SAMPLES, seed=0))
    before = ctx.si.getMotionValidator()
    home, goals = ex.load_tank_goals()
    splits = [ompl_prm_split_leg(shared, ctx, s, g, 10.0) for s, g in ((home, goals[0]), (goals[0], goals[1]))]
    for sp in splits:
        assert sp.setup_s + sp.connect_s + sp.search_s == pytest.approx(sp.total_s, rel=1e-9)
        assert min(sp.setup_s, sp.connect_s, sp.search_s) >= 0.0
        assert sp.connect_checks >= 2 + 1  # validity of start and goal, at least one motion
        assert sp.connect_states >= sp.connect_checks
        assert 0.0 <= sp.growth_s <= sp.search_s
    assert not isinstance(ctx.si.getMotionValidator(), _TimedMotionValidator)
    assert ctx.si.getMotionValidator() is before or type(ctx.si.getMotionValidator()) is type(before)
    summary = summarize_splits(splits)
    assert summary["legs"] == 2
    assert summary["connect_share"] + summary["search_share"] + summary["setup_share"] == pytest.approx(1.0)


CHILD = r"""
import sys, threading
import numpy as np
from ahmp_ompl import AHMP, AHMPOptions, load_problem
ctx = load_problem().context
planner = AHMP(ctx.si, AHMPOptions(store=sys.argv[1], max_samples=int(sys.argv[2]), seed=0), context=ctx)
busy = any(t.name == "ahmp-prepare" for t in threading.enumerate()) or "numba" in sys.modules
res = planner.query(np.array(eval(sys.argv[3])), np.array(eval(sys.argv[4])))
planner.setup()
print(busy, res.source.value, "numba" in sys.modules)
import os
os._exit(0)
"""


def test_store_answer_from_memory_does_not_wait_for_numba(ctx, stored, tmp_path):
    """A new process opening a store starts nothing compiled before its first answer (an answer
    from memory shares the GIL with nobody); setup() then has the compiled search loaded."""
    import shutil
    import subprocess
    import sys

    path, rm = stored
    copy = tmp_path / "copy.ahmp"
    shutil.copyfile(path, copy)
    a, b = rm.vertices[0], rm.vertices[rm.indices[rm.indptr[0]]]
    planner = AHMP(ctx.si, AHMPOptions(store=copy, max_samples=SAMPLES, seed=0), context=ctx)
    assert planner.query(a, b).solved  # cached in the store
    planner.close()
    out = subprocess.run([sys.executable, "-c", CHILD, str(copy), str(SAMPLES), repr(a.tolist()), repr(b.tolist())],
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "reuse", "True"]

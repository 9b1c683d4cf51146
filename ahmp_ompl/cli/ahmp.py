"""The AHMP parts of the ``ahmp`` command: ``roadmap build``, ``inspect`` and ``plan --planner ahmp``
(the experience-store handling in one place; :mod:`ahmp_ompl.cli.main` owns the parser).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError, OptionsError
from . import facts
from .common import (
    JSON_OUT,
    ROADMAP_PHASES,
    ROBOT_PATHS,
    PathArg,
    PathKind,
    add_json_arg,
    add_robot_args,
    atomic_write,
    emit_json,
    names,
    problem_from_args,
    progress_reporter,
)
from .config import add_config_arg

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    import numpy as np

    from ..belief import Observation
    from ..evidence import Outcome
    from ..ompl_planners import PlanResult
    from ..planner import AHMP, AHMPOptions
    from ..space import Problem

if TYPE_CHECKING:
    from ..roadmap.batch import Executor

#: ``ahmp roadmap build --executor``: where the validation blocks run (with ``--workers``).
ROADMAP_EXECUTORS = ("threads", "processes", "ray")
#: Roadmap milestones when the command builds one: the planner's own default, stated there once.
DEFAULT_SAMPLES = facts.DEFAULT_SAMPLES  # a copy checked by tests/test_startup.py: the parser imports no planner

#: The path arguments of ``roadmap build``.
ROADMAP_BUILD_PATHS = (
    *ROBOT_PATHS,
    PathArg("store", "--store", PathKind.STORE, "store"),
    PathArg("export_ompl", "--export-ompl", PathKind.OUTPUT_FILE),
    JSON_OUT,
)
#: The path arguments of ``inspect``.
INSPECT_PATHS = (
    PathArg("store", "--store", PathKind.FILE_INPUT, "store"),
    JSON_OUT,
)
#: The path arguments of ``plan`` that only ``--planner ahmp`` uses.
AHMP_PLAN_PATHS = (
    PathArg("store", "--store", PathKind.STORE, "store"),
    PathArg("evidence_file", "--evidence-file", PathKind.TEXT_INPUT, "evidence log"),
)
#: The path arguments of ``record``.
RECORD_PATHS = (
    *ROBOT_PATHS,
    PathArg("store", "--store", PathKind.FILE_INPUT, "store"),
    PathArg("outcomes", "--outcomes", PathKind.TEXT_INPUT, "outcomes"),
    JSON_OUT,
)
#: Statuses of an AHMP query reported as they are (a search without a path reads ``timeout``).
AHMP_REPORTED = ("exact_solution", "timeout", "invalid_start", "invalid_goal")


def add_store_subcommands(sub: Any) -> None:
    """Register ``roadmap build`` and ``inspect`` on the ``ahmp`` sub-parser set."""
    r = sub.add_parser(
        "roadmap",
        help="build and store the AHMP roadmap",
        description="Roadmap commands. 'ahmp roadmap build' builds PRM's roadmap of --samples milestones "
        "(seeded, its motions checked in batches) and writes it into the experience store.",
    )
    rsub = r.add_subparsers(dest="roadmap_command", metavar="ACTION", parser_class=type(r))
    rsub.required = True
    b = rsub.add_parser(
        "build",
        help="grow the roadmap and save it in a store",
        description="Build PRM's roadmap of --samples milestones on the robot + scene (seeded, its motions "
        "checked in batches) and save it (with its fingerprint) in --store. Exit 0 on success, 2 on bad input.",
    )
    add_config_arg(b)
    add_robot_args(b)
    b.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, metavar="N",
                   help=f"milestones (default {DEFAULT_SAMPLES})")
    b.add_argument("--k", type=int, default=facts.DEFAULT_K_NEIGHBORS, metavar="K",
                   help=f"PRM neighbours per milestone (default {facts.DEFAULT_K_NEIGHBORS})")
    _add_roadmap_mode_arg(b)
    b.add_argument("--store", metavar="FILE", help="experience store file (SQLite; created if absent; required, "
                   "here or as 'store:' in --config)")
    b.add_argument("--seed", type=int, default=facts.DEFAULT_SEED, help=f"seed of the roadmap sampler (default {facts.DEFAULT_SEED})")
    b.add_argument("--force", action="store_true", help="replace a roadmap already in the store")
    b.add_argument("--export-ompl", metavar="FILE", help="also write the roadmap as an OMPL PlannerDataStorage file")
    add_json_arg(b, "a summary")
    b.add_argument("--workers", type=int, metavar="N",
                   help="validate the roadmap's blocks on N workers (default 1: in this process; with "
                   "--executor ray and no N: one per CPU of the cluster); the roadmap is the same for any N")
    b.add_argument("--executor", choices=ROADMAP_EXECUTORS,
                   help="where the workers run: threads, processes (default with --workers > 1) or ray "
                   "(Ray actors; pip install 'ahmp_ompl[ray]'; docs/cluster.md)")
    b.add_argument("--ray-address", metavar="auto|local|HOST:PORT",
                   help="with --executor ray: join a running cluster ('auto': the one this machine joined with "
                   "'ray start'; 'local': a private instance even with RAY_ADDRESS set); default: the cluster "
                   "named by RAY_ADDRESS if set, else a private local instance (loopback only)")
    b.set_defaults(func=cmd_roadmap_build, paths=ROADMAP_BUILD_PATHS)

    i = sub.add_parser(
        "inspect",
        help="show what an experience store holds",
        description="Roadmap size, cached primitives, highway nodes, the Bayesian network's CPDs and the "
        "outcome log of an experience store.",
    )
    i.add_argument("--store", required=True, metavar="FILE", help="experience store file")
    add_json_arg(i, "the summary")
    i.add_argument("--cpds", action="store_true", help="print every CPD of the Bayesian network")
    i.set_defaults(func=cmd_inspect, paths=INSPECT_PATHS)

    rec = sub.add_parser(
        "record",
        help="teach a store's Bayesian network the outcomes of real executions",
        description="Read execution outcomes (CSV or JSON rows: primitive, success, current, visibility, skerr, "
        "optional tracking_error) of primitives cached in --store (the primitive_id 'ahmp plan --json' "
        "reports) and learn each in the store's Bayesian network and outcome log. The robot and scene "
        "arguments must match the store's. Every row is checked before anything is recorded. "
        "Exit 0 recorded, 2 bad input.",
    )
    add_robot_args(rec)
    rec.add_argument("--store", required=True, metavar="FILE", help="experience store file (must exist)")
    rec.add_argument("--outcomes", required=True, metavar="FILE", help="outcomes file (.csv or .json)")
    add_json_arg(rec, "a summary")
    rec.set_defaults(func=cmd_record, paths=RECORD_PATHS, seed=0)


def _add_roadmap_mode_arg(p: Any) -> None:
    p.add_argument("--roadmap", dest="roadmap_mode", choices=facts.ROADMAP_MODES,
                   help="how a new roadmap's edges are checked: eager (default; every edge at build, as OMPL's "
                   "PRM) or lazy (milestones at build, each edge when a search first uses it: builds ~5-10x "
                   "faster, first searches slower); a stored roadmap keeps the mode it was built in")


def add_ahmp_plan_args(p: argparse.ArgumentParser) -> None:
    """Options of ``ahmp plan`` that only apply to ``--planner ahmp``."""
    g = p.add_argument_group("AHMP (with --planner ahmp)")
    g.add_argument("--store", metavar="FILE", help="experience store (roadmap, HMS, network); built if absent")
    g.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, metavar="N",
                   help=f"roadmap milestones when building (default {DEFAULT_SAMPLES})")
    _add_roadmap_mode_arg(g)
    g.add_argument(
        "--evidence",
        metavar="K=V,..",
        help="sensor readings for the Bayesian network: current=M/S,visibility=0..1,skerr=M "
        "(units, ranges and what they change: docs/guide.md)",
    )
    g.add_argument(
        "--evidence-file",
        metavar="LOG",
        help="sensor log (CSV with a header, or JSON) of current, visibility, skerr (and time) readings: the "
        "latest reading is the evidence, or the mean over --evidence-window seconds",
    )
    g.add_argument("--evidence-window", type=float, metavar="SECONDS",
                   help="with --evidence-file: average the readings of the last SECONDS (needs a time column)")
    g.add_argument("--tau", type=float, metavar="RAD", help="off-ramp radius (default from AHMPOptions)")
    g.add_argument(
        "--w-uncertainty",
        type=float,
        metavar="W",
        help="weight of the Bayesian network's uncertainty in the search cost (default 0: path length); "
        "> 0 makes the search avoid tight passages under the current evidence",
    )
    g.add_argument(
        "--clearance-links",
        metavar="L1,L2,..",
        help="links whose obstacle distance is the network's clearance feature (default: the SRDF group "
        "'clearance', else every link)",
    )
    g.add_argument("--no-hms", action="store_true", help="plain A* on the roadmap (the ablation)")


def _progress_bar(total: int, label: str) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """Roadmap progress on stderr: a bar on a terminal, timed lines (percent, rate, ETA) elsewhere."""
    return progress_reporter(label, total, unit="milestones", phases=ROADMAP_PHASES)


def ahmp_options(args: argparse.Namespace, problem: Problem) -> AHMPOptions:
    """AHMP's options from the command line (clearance links: ``--clearance-links``, else the
    problem's SRDF group; ``--no-simplify``: paths unshortened). On a robot with vehicle joints
    ``w_energy`` left unset is the library's :data:`~ahmp_ompl.ahmp.options.VEHICLE_W_ENERGY`."""
    from ..planner import AHMPOptions

    kwargs: dict[str, Any] = {
        "max_samples": int(getattr(args, "samples", DEFAULT_SAMPLES)),
        "seed": int(args.seed),
        "store": args.store,
        "use_hms": not getattr(args, "no_hms", False),
    }
    if getattr(args, "k", None) is not None:
        kwargs["k_neighbors"] = int(args.k)
    if getattr(args, "tau", None) is not None:
        kwargs["tau"] = float(args.tau)
    if getattr(args, "roadmap_mode", None) is not None:
        kwargs["roadmap_mode"] = str(args.roadmap_mode)
    if getattr(args, "w_uncertainty", None) is not None:
        kwargs["w_uncertainty"] = float(args.w_uncertainty)
    if getattr(args, "no_simplify", False):
        kwargs["shorten"] = False
    links = names(getattr(args, "clearance_links", None)) or problem.clearance_links
    if links:
        kwargs["clearance_links"] = links
    config = getattr(args, "planning_config", None)
    if config is not None:  # the file's ahmp: fields; a flag given above wins
        kwargs = {**dict(config.ahmp), **kwargs}
    return AHMPOptions(**kwargs)


def verify_store(path: str | os.PathLike[str] | None) -> dict[str, Any] | None:
    """The full check ``ahmp inspect`` runs (:meth:`ExperienceStore.check`), on an existing
    store before a command uses it: a store ``inspect`` calls damaged is refused by every
    command with the same :class:`~ahmp_ompl.errors.StoreDamagedError` (exit 2). Returns the
    check's report, ``None`` when there is no file yet (or an empty one: it is created)."""
    from ..store import ExperienceStore

    if path is None:
        return None
    p = Path(path)
    if not p.is_file() or p.stat().st_size == 0:
        return None
    with ExperienceStore.open_existing(p) as store:
        return store.check(roadmap_arrays=False)  # the planner's load decodes them with the same checks


def make_planner(problem: Problem, args: argparse.Namespace) -> AHMP:
    """An AHMP planner on the problem's context, opened on ``--store`` if given (the path was
    checked before any work, the file as ``ahmp inspect`` checks it: :func:`verify_store`)."""
    from ..planner import AHMP

    ctx = problem.context
    verify_store(args.store)
    return AHMP(ctx.si, ahmp_options(args, problem), context=ctx)


def _roadmap_executor(args: argparse.Namespace, stack: contextlib.ExitStack) -> tuple[Executor | None, str, int | None]:
    """The block executor ``--workers``, ``--executor`` and ``--ray-address`` ask for (checked
    before any work: a missing ray exits 2 with the install hint), its name and worker count."""
    from ..roadmap.shard import ProcessBlockExecutor

    workers = getattr(args, "workers", None)
    kind = getattr(args, "executor", None)
    address = getattr(args, "ray_address", None)
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if address is not None and kind != "ray":
        raise InputError("--ray-address applies to --executor ray")
    if kind is None:
        kind = "processes" if workers is not None and workers > 1 else "serial"
    if kind == "serial":
        return None, kind, 1
    if kind == "threads":
        from concurrent.futures import ThreadPoolExecutor

        pool = stack.enter_context(ThreadPoolExecutor(workers or 1))
        return pool.map, kind, workers or 1
    if kind == "processes":
        return ProcessBlockExecutor(workers or 1), kind, workers or 1
    from ..bench.executors import RayBlockExecutor, RayOptions, import_ray  # noqa: PLC0415 - ray: only here

    try:
        options = RayOptions(address=address)
    except OptionsError as exc:
        raise InputError(str(exc).replace("RayOptions.address", "--ray-address")) from exc
    target = options.target()  # RAY_ADDRESS honoured (a malformed one exits 2 here)
    import_ray(loopback_only=not target.joins)  # InputError with the install hint
    if not target.joins and workers is None:
        workers = os.cpu_count() or 1
    return RayBlockExecutor(options, workers=workers), kind, workers


def cmd_roadmap_build(args: argparse.Namespace) -> int:
    """``ahmp roadmap build``."""
    if not args.store:
        raise InputError("ahmp roadmap build needs --store FILE (or 'store:' in the --config file)")
    if args.samples < 1:
        raise InputError(f"--samples must be >= 1, got {args.samples}")
    with contextlib.ExitStack() as stack:
        executor, kind, workers = _roadmap_executor(args, stack)
        return _roadmap_build(args, executor, kind, workers)


def _roadmap_build(args: argparse.Namespace, executor: Executor | None, kind: str, workers: int | None) -> int:
    problem = problem_from_args(args)
    ctx = problem.context
    planner = make_planner(problem, args)
    if planner.roadmap is not None and planner.roadmap.complete and not args.force:
        rm = planner.roadmap
        print(f"{args.store} already holds a roadmap of {rm.n_vertices} milestones ({rm.n_edges} edges); "
              "use --force to rebuild")
        return 0
    if planner.roadmap is not None and not planner.roadmap.complete:
        print(f"{args.store} holds a partial roadmap of {planner.roadmap.n_vertices} milestones; continuing it")
    if args.force:
        planner.roadmap = None
    update, done = _progress_bar(args.samples, "growing roadmap")
    t0 = time.perf_counter()
    with _StopOnSignals() as stop:  # SIGINT/SIGTERM: stop after the block in progress, keep what was built
        try:
            rm = planner.ensure_roadmap(ptc=stop, progress=update, executor=executor)
        finally:
            done()
    elapsed = time.perf_counter() - t0
    planner.save()
    if stop.signum is not None and not rm.complete:
        planner.close()
        print(f"ahmp: interrupted by {signal.Signals(stop.signum).name}: kept {rm.n_vertices} of {args.samples} "
              f"milestones ({rm.n_edges} edges) in {args.store}; run the same command to continue", file=sys.stderr)
        return 128 + stop.signum
    if args.export_ompl:
        atomic_write(args.export_ompl, lambda p: rm.export_planner_data_storage(ctx.si, p))
    summary = {
        "store": str(args.store),
        "milestones": rm.n_vertices,
        "edges": rm.n_edges,
        "components": rm.n_components,
        "complete": rm.complete,
        "roadmap_mode": planner.roadmap_mode,
        "build_time_s": elapsed,
        "seed": args.seed,
        "joint_names": list(ctx.robot.joint_names),
        "executor": kind,
        "workers": workers,
    }
    emit_json(args.json, summary)
    if args.json != "-":
        done_text = "" if rm.complete else f" (partial: {rm.n_vertices} of {args.samples}; run again to continue)"
        print(f"roadmap of {rm.n_vertices} milestones, {rm.n_edges} edges, {rm.n_components} component(s) "
              f"built in {elapsed:.1f} s and saved to {args.store}{done_text}")
    planner.close()
    return 0


class _StopOnSignals:
    """While entered, SIGINT and SIGTERM ask the build to stop (``stop()`` turns True, the build
    ends after the block in progress and is saved); a second one acts as usual (at once)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def __call__(self) -> bool:
        return self.signum is not None

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum
        self._restore()  # the next one stops at once
        print(f"\nahmp: {signal.Signals(signum).name}: stopping after the block in progress and keeping what was "
              "built (send it again to stop at once)", file=sys.stderr, flush=True)

    def _restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    def __enter__(self) -> _StopOnSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                if signal.getsignal(sig) is not signal.SIG_IGN:  # an ignored signal stays ignored (nohup, &)
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        self._restore()


def cmd_inspect(args: argparse.Namespace) -> int:
    """``ahmp inspect``: the store's content after a full integrity check (a damaged store
    raises :class:`StoreDamagedError`, exit 2 with one line naming the file and the damage)."""
    import numpy as np

    from ..belief import BayesianNetwork
    from ..jsonutil import jsonable
    from ..store import ExperienceStore

    path = Path(args.store)
    with ExperienceStore.open_existing(path) as store:
        checked = store.check()
        summary = store.summary()
        belief_data = store.load_belief()
        hms = store.load_hms()
    out: dict[str, Any] = dict(summary)
    out["check"] = checked
    bn = BayesianNetwork.from_dict(belief_data) if belief_data else BayesianNetwork()
    out["belief"] = {
        "learned_outcomes": bn.num_outcomes,
        "cpds": {node: np.asarray(bn.cpd(node)).tolist() for node in _bn_nodes()},
    }
    if hms:
        prims = hms["primitives"]
        out["primitives"] = [
            {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in p.items()
             if k not in ("waypoints", "vertex_ids")} | {"waypoints": len(p["waypoints"])}
            for p in prims
        ]
    emit_json(args.json, jsonable(out))
    if args.json == "-":
        return 0
    fpd = summary.get("fingerprint", {})
    print(f"store {path} ({summary.get('size_bytes', 0) / 1e6:.2f} MB)")
    print(f"  robot hash {str(fpd.get('robot_hash'))[:12]}..., joints {', '.join(fpd.get('joint_names', []))}")
    print(f"  roadmap: {_roadmap_line(summary, path)}")
    print(f"  integrity: ok ({checked['integrity']}, {checked['total_s'] * 1e3:.0f} ms)")
    print(f"  heuristic motion space: {summary.get('n_primitives')} primitives, "
          f"{summary.get('n_highway_nodes')} highway nodes")
    print(f"  Bayesian network: {bn.num_outcomes} outcomes learned; {summary.get('n_outcomes')} in the log")
    if args.cpds:
        for node in _bn_nodes():
            print(f"  P({node} | parents) =\n{np.array2string(np.asarray(bn.cpd(node)), precision=3)}")
    else:
        print(_success_table(bn))
    return 0


def _roadmap_line(summary: dict[str, Any], path: Path) -> str:
    """The roadmap line of ``ahmp inspect``: its size (and how far a partial one got), or that
    the store holds none (a build that never saved, e.g. stopped by a crash) and how to build one."""
    n, edges = summary.get("roadmap_vertices"), summary.get("roadmap_edges")
    if not summary.get("has_roadmap") or n is None:
        return f"none stored (build one with 'ahmp roadmap build --store {path}')"
    line = f"{n} milestones, {edges if edges is not None else 'unknown'} edges"
    if summary.get("roadmap_complete") in (True, None):
        return line
    target = summary.get("roadmap_max_samples")
    return line + (f" (partial {n} of {target})" if target is not None else " (partial)")


def _success_table(bn: Any) -> str:
    """P(Success = yes | TrackingError, Clearance, Length) as a small text table."""
    import numpy as np

    from ..belief import PARENTS, STATES

    cpd = np.asarray(bn.cpd("Success"))
    parents = PARENTS["Success"]
    yes = STATES["Success"].index("success")
    a, b, c = (STATES[p] for p in parents)
    lines = [f"  P(Success | {', '.join(parents)}); rows {parents[1]}, columns {parents[2]}:"]
    for i, te in enumerate(a):
        lines.append(f"    {parents[0]} = {te}:   " + "  ".join(f"{x:>8}" for x in c))
        for j, cl in enumerate(b):
            lines.append(f"      {cl:>10}      " + "  ".join(f"{cpd[i, j, k, yes]:8.3f}" for k in range(len(c))))
    return "\n".join(lines)


def cmd_record(args: argparse.Namespace) -> int:
    """``ahmp record``: check every outcome row and the store (read-only: a refused record
    changes nothing in it), then learn the outcomes in the store's network."""
    from ..evidence import READING_DEFAULTS, read_outcomes
    from ..store import ExperienceStore

    outcomes = read_outcomes(args.outcomes)
    with ExperienceStore.open_existing(args.store) as store:  # read-only; make_planner checks it whole
        state = store.load_hms()
    known = sorted(int(p["pid"]) for p in (state or {}).get("primitives", []))
    missing = sorted({o.primitive for o in outcomes} - set(known))
    if missing:
        shown = ", ".join(map(str, known[:20])) + (" ..." if len(known) > 20 else "")
        raise InputError(f"{args.outcomes}: primitives {missing} are not in {args.store} "
                         f"(it holds {len(known)}: {shown or 'none'})")
    problem = problem_from_args(args)
    planner = make_planner(problem, args)
    defaults = _reading_defaults(outcomes)
    if defaults:
        print(f"ahmp: note: {args.outcomes}: {defaults}", file=sys.stderr)
    try:
        before = planner.belief.num_outcomes
        touched: dict[int, list[float]] = {}
        for o in outcomes:
            prim = planner.hms.primitives[o.primitive]
            p0 = 1.0 - planner.primitive_uncertainty(prim, o.observation)
            planner.record_outcome(o.primitive, o.success, observation=o.observation, tracking_error=o.tracking_error)
            touched.setdefault(o.primitive, [p0, p0])[1] = 1.0 - planner.primitive_uncertainty(prim, o.observation)
        summary = {
            "store": str(args.store), "recorded": len(outcomes), "successes": sum(o.success for o in outcomes),
            "learned_outcomes_before": before, "learned_outcomes": planner.belief.num_outcomes,
            "primitives": {str(pid): {"p_success_before": a, "p_success_after": b} for pid, (a, b) in touched.items()},
            "defaulted_readings": {k: sum(k in o.defaulted for o in outcomes) for k in READING_DEFAULTS},
        }
    finally:
        planner.close()
    emit_json(args.json, summary)
    if args.json != "-":
        print(f"recorded {len(outcomes)} outcomes ({summary['successes']} successes) of {len(touched)} primitive(s) "
              f"in {args.store}; the network has learned {summary['learned_outcomes']} outcomes")
        for pid, (a, b) in touched.items():
            print(f"  primitive {pid}: P(success) under its last evidence {a:.3f} -> {b:.3f}")
    return 0


def _reading_defaults(outcomes: list[Outcome]) -> str:
    """A sentence naming the readings some outcome rows did not give and the value each took
    (``""`` when every row gave all three)."""
    from ..evidence import READING_DEFAULTS

    parts = []
    for key, value in READING_DEFAULTS.items():
        rows = sum(key in o.defaulted for o in outcomes)
        if rows:
            unit = {"current": " m/s", "skerr": " m"}.get(key, "")
            parts.append(f"{key} {value:g}{unit} in {rows} of {len(outcomes)} rows")
    if not parts:
        return ""
    return ("readings not given were recorded with their defaults (calm, clear water): " + ", ".join(parts)
            + " (add the columns current, visibility, skerr to record the conditions of each execution)")


def evidence_from_args(args: argparse.Namespace) -> Observation | None:
    """The evidence of ``ahmp plan``: ``--evidence`` or ``--evidence-file`` (with its window), or ``None``."""
    from ..belief import Observation
    from ..evidence import evidence_from_log

    if args.evidence and args.evidence_file:
        raise InputError("give either --evidence or --evidence-file, not both")
    if args.evidence_window is not None and not args.evidence_file:
        raise InputError("--evidence-window needs --evidence-file")
    if args.evidence_file:
        return evidence_from_log(args.evidence_file, args.evidence_window)
    return Observation.parse(args.evidence) if args.evidence else None


def _bn_nodes() -> tuple[str, ...]:
    from ..belief import NODES

    return tuple(NODES)


def plan_legs_ahmp(
    problem: Problem, start: np.ndarray, goals: list[np.ndarray], args: argparse.Namespace
) -> tuple[list[PlanResult], dict[str, Any]]:
    """Plan the goal sequence with AHMP, each leg with the full ``--time`` budget; returns the
    legs (stopping after the first unsolved one) and the run's extras for the JSON."""
    ctx = problem.context
    evidence = evidence_from_args(args)
    planner = make_planner(problem, args)
    try:
        if evidence is not None:
            planner.set_observation(evidence)
        build_s = None
        if planner.roadmap is None:
            update, done = _progress_bar(planner.options.max_samples, "growing roadmap")
            t_build = time.perf_counter()
            try:
                planner.ensure_roadmap(progress=update)
            finally:
                done()
            build_s = time.perf_counter() - t_build
        legs = []
        current = start
        for g in goals:
            leg = _ahmp_leg(planner, ctx, current, g, args.time)
            legs.append(leg)
            if not leg.solved:
                break
            current = g
        extras = {
            "store": args.store,
            "roadmap_milestones": planner.roadmap.n_vertices if planner.roadmap is not None else 0,
            "roadmap_build_s": build_s,
            "primitives": len(planner.hms),
            "evidence": None if evidence is None else {
                "current_speed": evidence.current_speed, "visibility": evidence.visibility,
                "station_keeping_error": evidence.station_keeping_error,
                "from": args.evidence_file or "--evidence"},
        }
    finally:
        planner.close()
    return legs, extras


def _ahmp_leg(planner: AHMP, ctx: Any, start: np.ndarray, goal: np.ndarray, time_limit: float) -> PlanResult:
    """One AHMP query as a :class:`PlanResult`, its path re-checked densely. A search that finds
    no path reads ``timeout``, as :meth:`AHMP.solve` reports it to OMPL."""
    from ..ompl_planners import PlanResult
    from ..results import Status

    deadline = time.perf_counter() + time_limit
    res = planner.query(start, goal, ptc=lambda: time.perf_counter() >= deadline)
    path = res.path
    status = Status(res.status) if res.status in AHMP_REPORTED else Status.TIMEOUT
    if path is not None and not ctx.path_is_valid(path):
        status, path = Status.INVALID_PATH, None
    return PlanResult(status, "AHMP", list(ctx.robot.joint_names), path, res.time_s,
                      extra={"source": res.source, "expansions": res.expansions, "primitive_id": res.primitive_id})


__all__ = ["add_ahmp_plan_args", "add_store_subcommands", "ahmp_options", "cmd_record", "evidence_from_args",
           "make_planner", "plan_legs_ahmp"]

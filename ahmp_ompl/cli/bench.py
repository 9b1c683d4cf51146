"""``ahmp bench``: the command-line side of :mod:`ahmp_ompl.bench` (arguments and their paths checked
before the run, progress, printing the headline numbers)."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import BenchTaskError, InputError, OptionsError
from .common import (
    JSON_OUT,
    MARKDOWN_SUFFIXES,
    PathArg,
    PathKind,
    ProgressLines,
    add_json_arg,
    atomic_write,
    check_path,
    emit_json,
)
from .config import register_config_keys
from .facts import BENCH_CONFIG_NAMES, BENCH_EXECUTORS, BENCH_RESULT_FILE, RAY_INSTALL_HINT

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    from ..bench import (
        BenchResult,
        EventCallback,
    )
    from ..bench.executors import (
        LocalExecutor,
        RayExecutor,
    )

#: The path arguments of ``bench`` (``--out`` is checked once its default is known).
BENCH_PATHS = (
    JSON_OUT,
    PathArg("doc", "--doc", PathKind.OUTPUT_FILE, suffixes=MARKDOWN_SUFFIXES),
)
#: ``--out`` as a folder to write into.
OUT_DIR = PathArg("out", "--out", PathKind.OUTPUT_DIR)
#: Written into ``--out`` when tasks failed: which, with their errors, and the command that resumes.
FAILED_TASKS = "failed_tasks.json"
#: Default ``--jobs`` of a local run: this machine's cores, at most 2.
DEFAULT_JOBS = max(1, min(2, os.cpu_count() or 1))


def add_bench_subcommand(sub: Any) -> None:
    """Register ``ahmp bench`` on the ``ahmp`` subparsers."""
    b = sub.add_parser(
        "bench",
        help="reproduce the paper's experiments against OMPL's planners (Fig. 6, Table I, disturbance)",
        description="Runs the paper's Fig. 6 protocol (OMPL PRM + A*, AHMP, OMPL RRT and RRTConnect over "
        "goal sequences at several roadmap sizes), Table I (trajectory differences PRM vs AHMP / RRT) and the "
        "disturbance experiment (AHMP with and without the Bayesian network vs PRM) in a process pool, and "
        "writes results.csv, OMPL benchmark logs (+ benchmark.db for Planner Arena), figures and summary.md.",
    )
    b.add_argument("--config", metavar="{" + ",".join(BENCH_CONFIG_NAMES) + "}|FILE.yaml", default="smoke",
                   help="a team's configuration file (its 'bench:' key names the protocol, default smoke; its "
                   "jobs, executor, seed, out... keys apply; the other commands' keys are ignored), or the protocol: "
                   "'paper' (the full protocol), 'smoke' (a small CI run), 'wholebody' (the paper's protocol in 8-D on the whole-body UVMS: vehicle x, y, heave, yaw + arm; 5k/10k/30k), 'wholebody-smoke' (its small run), 'bn' (does the Bayesian network "
                   "change outcomes: the gap scene at three currents, bn_legs.csv + bn_summary.json) or "
                   "'bn-smoke' (a small bn run), 'bn-mujoco' (the bn protocol executed in MuJoCo on held-out scenes; "
                   "needs pip install 'ahmp_ompl[sim]') or 'bn-mujoco-smoke'; default smoke")
    b.add_argument("--out", metavar="DIR", default=None, help="output folder (default: bench-<config>)")
    b.add_argument("--jobs", type=int, default=None, metavar="N",
                   help=f"tasks at once (default: min(2, cores) = {DEFAULT_JOBS} here; with --executor ray and "
                   "--ray-address: as many as the cluster's CPUs); results do not depend on it")
    b.add_argument("--executor", choices=BENCH_EXECUTORS, default="local",
                   help="where the tasks run: 'local' (a pool of fresh processes on this machine, default) or "
                   "'ray' (Ray tasks: a private local Ray instance, or the cluster named by --ray-address; "
                   f"{RAY_INSTALL_HINT}); results do not depend on it")
    b.add_argument("--ray-address", metavar="auto|local|HOST:PORT", default=None,
                   help="with --executor ray: join a running cluster ('auto': the one this machine joined with "
                   "'ray start'; HOST:PORT: the head's GCS address, as printed by 'ray start --head'; 'local': a "
                   "private instance even with RAY_ADDRESS set); default: the cluster named by RAY_ADDRESS if set, "
                   "else start a private local instance with --jobs CPUs, listening on 127.0.0.1 only")
    b.add_argument("--ray-retries", type=int, default=3, metavar="N",
                   help="with --executor ray: re-runs of a task whose worker process or node was lost (default 3)")
    b.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    add_json_arg(b, "the summary numbers")
    b.add_argument("--doc", metavar="RESULTS.md",
                   help="also write a results page (docs/results.md) with the figures copied next to it")
    b.add_argument("--rewrite", action="store_true",
                   help=f"do not run: re-write the outputs in --out from its {BENCH_RESULT_FILE} (plain JSON: safe to "
                   "open from anyone)")
    b.add_argument("--resume", action="store_true",
                   help=f"run only the tasks that did not finish in --out (listed in its {FAILED_TASKS} after a "
                   "run with failed tasks), with the same --config and --seed; the others come from its saved result")
    b.set_defaults(func=cmd_bench, paths=BENCH_PATHS)
    register_config_keys(b)


def _progress(total: int) -> tuple[EventCallback, Callable[[], None]]:
    """A rich progress bar on stderr naming the running tasks; without a TTY a line per finished
    task and every :data:`~.common.PROGRESS_INTERVAL_S` (percent, rate, ETA)."""
    if not sys.stderr.isatty():
        lines = ProgressLines("bench", total, sys.stderr, unit="tasks")

        def plain(kind: str, key: str, done: int, tot: int, running: list[str]) -> None:
            note = {"done": f"done {key}", "failed": f"FAILED {key}"}.get(kind, "")
            lines.update(done, tot, note=note)

        return plain, lambda: None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("bench"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        TextColumn("{task.description}"), console=Console(stderr=True), transient=True)
    task = progress.add_task("starting", total=total)
    progress.start()

    def update(kind: str, key: str, done: int, tot: int, running: list[str]) -> None:
        progress.update(task, completed=done, total=tot, description="running: " + ", ".join(running))
        if kind in ("done", "failed"):
            progress.console.print(f"{'done' if kind == 'done' else 'FAILED'} {key}")

    return update, progress.stop


def _load_saved(out: Path) -> BenchResult:
    """The result saved in ``out`` by an earlier run (JSON, no code run), or :class:`InputError`
    naming the file."""
    from ..bench import load_result

    return load_result(out)


def _bn_out_and_command(args: argparse.Namespace, name: str) -> tuple[Path, str]:
    """The output folder of a bn/bn-mujoco run (checked) and the command that reproduces it."""
    out = Path(args.out) if args.out else Path(f"bench-{name}")
    check_path(out, OUT_DIR)
    return out, f"ahmp bench --config {name} --out {out} --jobs {args.jobs} --seed {args.seed}"


def _print_done(name: str, n: int, total: int) -> None:
    """Progress of a bn/bn-mujoco run: one line per finished task on stderr."""
    print(f"[{n}/{total}] done {name}", file=sys.stderr, flush=True)


def _print_bn_levels(summary: dict[str, Any], planners: Sequence[str] | None, *, legs: bool, length: bool) -> None:
    """One line per level of a bn/bn-mujoco summary: every planner's success rate (``planners``, or
    the summary's own order) and ahmp_bn - prm_shortest with its CI (plus the legs and the length
    ratio where asked)."""
    for lv, e in summary["levels"].items():
        pair = e["paired"]["ahmp_bn-prm_shortest"]
        rates = ", ".join(f"{p} {100 * e['planners'][p]['success_rate']:.1f}%" for p in planners or e["planners"])
        where = f"{e['current_mps']:g} m/s, {e['legs']} legs" if legs else f"{e['current_mps']:g} m/s"
        tail = f", length x{pair['length_ratio_mean']:.3f}" if length else ""
        print(f"{lv} ({where}): {rates}; ahmp_bn - prm_shortest {pair['success_diff_pp']:+.1f} pp "
              f"[{pair['ci_low_pp']:+.1f}, {pair['ci_high_pp']:+.1f}]{tail}")


def cmd_bench_bn(args: argparse.Namespace) -> int:
    """``ahmp bench --config bn|bn-smoke``: the Bayesian-network experiment (:mod:`ahmp_ompl.bench.bn`)."""
    from ..bench.bn import BN_PLANNERS, get_bn_config, run_bn, summarize
    from ..bench.bn_report import write_bn_outputs
    from ..jsonutil import jsonable

    cfg = get_bn_config(args.config)
    if args.rewrite or args.doc:
        raise InputError(f"--rewrite and --doc apply to the paper/smoke configs, not {cfg.name!r} "
                         "(it writes bn_summary.md for the results page)")
    if args.executor != "local":
        raise InputError(f"--executor {args.executor} applies to the paper/smoke configs, not {cfg.name!r} "
                         "(it runs on a local process pool)")
    out, command = _bn_out_and_command(args, cfg.name)
    result = run_bn(cfg, seed=args.seed, jobs=args.jobs, command=command, on_done=_print_done)
    files = write_bn_outputs(result, out)
    summary = summarize(result)
    print(f"bench '{cfg.name}': {result.wall_time_s:.1f} s wall, {args.jobs} jobs")
    _print_bn_levels(summary, BN_PLANNERS, legs=False, length=True)
    print(f"wrote {', '.join(sorted(files))} to {out}/")
    if args.json:
        emit_json(args.json, jsonable(summary))
    return 0


def cmd_bench_bn_mujoco(args: argparse.Namespace) -> int:
    """``ahmp bench --config bn-mujoco|bn-mujoco-smoke`` (:mod:`ahmp_ompl.bench.bn_mujoco`)."""
    from ..bench.bn_mujoco import get_bn_mujoco_config, run_bn_mujoco
    from ..bench.bn_mujoco import summarize as summarize_mujoco
    from ..bench.bn_mujoco_report import write_bn_mujoco_outputs
    from ..jsonutil import jsonable
    from ..sim.mujoco_uvms import INSTALL_HINT, mujoco_available

    cfg = get_bn_mujoco_config(args.config)
    if args.rewrite or args.doc or args.executor != "local":
        raise InputError(f"--rewrite, --doc and --executor apply to the paper/smoke configs, not {cfg.name!r}")
    if not mujoco_available():
        raise InputError(f"--config {cfg.name} needs the mujoco package: {INSTALL_HINT}")
    out, command = _bn_out_and_command(args, cfg.name)
    result = run_bn_mujoco(cfg, seed=args.seed, jobs=args.jobs, command=command, on_done=_print_done)
    files = write_bn_mujoco_outputs(result, out)
    summary = summarize_mujoco(result)
    print(f"bench '{cfg.name}': {result.wall_time_s:.1f} s wall, {args.jobs} jobs, "
          f"{summary['executions_total']} MuJoCo executions")
    _print_bn_levels(summary, None, legs=True, length=False)
    print(f"wrote {', '.join(files)} to {out}/")
    if args.json:
        emit_json(args.json, jsonable(summary))
    return 0


def _executor(args: argparse.Namespace) -> LocalExecutor | RayExecutor:
    """The executor ``--executor``, ``--ray-address``, ``--ray-retries`` and ``--jobs`` ask for."""
    from ..bench.executors import LocalExecutor, RayExecutor, RayOptions

    if args.executor == "local":
        if args.ray_address is not None:
            raise InputError("--ray-address applies to --executor ray")
        return LocalExecutor(args.jobs or DEFAULT_JOBS)
    try:
        options = RayOptions(address=args.ray_address, max_retries=args.ray_retries)
    except OptionsError as exc:
        raise InputError(str(exc).replace("RayOptions.address", "--ray-address")
                         .replace("RayOptions.max_retries", "--ray-retries")) from exc
    joins = options.target().joins  # --ray-address, else RAY_ADDRESS (a malformed one exits 2 here)
    jobs = args.jobs if args.jobs is not None or joins else DEFAULT_JOBS
    return RayExecutor(replace(options, jobs=jobs))


def _write_partial(exc: BenchTaskError, out: Path, command: str) -> int:
    """Some tasks failed: write what the others gave (the saved result too, for ``--resume``)
    and :data:`FAILED_TASKS`, say so on stderr; exit code 1."""
    from ..bench import BenchResult, write_outputs

    result = exc.result
    if not isinstance(result, BenchResult):
        raise exc
    n_done, n_failed = len(result.task_times), len(result.failed)
    write_outputs(result, out)  # the tables and figures hold the finished tasks
    resume = f"{command} --resume"
    record = {"failed": result.failed, "finished": sorted(result.task_times), "resume": resume}
    atomic_write(out / FAILED_TASKS, lambda p: p.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8"))
    for key, error in result.failed.items():
        print(f"ahmp: bench task {key} failed: {error}", file=sys.stderr)
    print(f"ahmp: {n_failed} of {n_done + n_failed} bench tasks failed; the {n_done} that finished are saved in "
          f"{out}/, the failed ones listed in {out / FAILED_TASKS}; run them with: {resume}",
          file=sys.stderr)
    return 1


def _command(args: argparse.Namespace, cfg_name: str, out: Path) -> str:
    """The command line that reproduces this run (recorded in the outputs)."""
    parts = ["ahmp bench", f"--config {cfg_name}", f"--out {out}"]
    on_cluster = args.executor == "ray" and args.ray_address is not None
    if args.jobs is not None or not on_cluster:
        parts.append(f"--jobs {args.jobs or DEFAULT_JOBS}")
    parts.append(f"--seed {args.seed}")
    if args.executor != "local":
        parts.append(f"--executor {args.executor}")
    if args.ray_address is not None:
        parts.append(f"--ray-address {args.ray_address}")
    return " ".join(parts)


def cmd_bench(args: argparse.Namespace) -> int:
    """``ahmp bench``: run, write the outputs, print where they are and the headline numbers."""
    from ..bench import (
        ASTAR,
        CONFIGS,
        DIST_PLANNERS,
        DIST_TITLES,
        PAPER_RATIO_30K,
        disturbance_rows,
        fig6_rows,
        get_config,
        make_tasks,
        ratio_prm_ahmp,
        ratio_to_ahmp,
        run_bench,
        table1_rows,
        write_outputs,
        write_results_doc,
    )
    from ..bench.bn import BN_CONFIGS
    from ..bench.bn_mujoco import BN_MUJOCO_CONFIGS
    from ..bench.executors import RayExecutor
    from ..bench.report import leg_sources
    from ..jsonutil import jsonable

    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    if args.ray_retries < 0:
        raise InputError(f"--ray-retries must be >= 0, got {args.ray_retries}")
    if args.config not in CONFIGS and args.config not in BN_CONFIGS and args.config not in BN_MUJOCO_CONFIGS:
        raise InputError(f"unknown bench config {args.config!r}; available: "
                         f"{', '.join([*sorted(CONFIGS), *sorted(BN_CONFIGS), *sorted(BN_MUJOCO_CONFIGS)])}")
    if args.config in BN_CONFIGS:
        args.jobs = args.jobs or DEFAULT_JOBS
        return cmd_bench_bn(args)
    if args.config in BN_MUJOCO_CONFIGS:
        args.jobs = args.jobs or DEFAULT_JOBS
        return cmd_bench_bn_mujoco(args)
    cfg = get_config(args.config)
    out = Path(args.out) if args.out else Path(f"bench-{cfg.name}")
    check_path(out, OUT_DIR)
    command = _command(args, cfg.name, out)
    if args.rewrite and args.resume:
        raise InputError("--rewrite and --resume exclude each other (--rewrite runs nothing)")
    if args.rewrite:
        result = _load_saved(out)
        cfg = result.config
    else:
        earlier = _load_saved(out) if args.resume else None  # before any work: exit 2 if absent or unreadable
        executor = _executor(args)
        try:
            with contextlib.ExitStack() as stack:
                if isinstance(executor, RayExecutor):
                    stack.enter_context(executor)  # connects (exit 2 if ray is missing) before any work
                update, stop = _progress(len(make_tasks(cfg, args.seed)))
                stack.callback(stop)
                result = run_bench(cfg, seed=args.seed, on_event=update, command=command, executor=executor,
                                   resume=earlier)
        except OptionsError as exc:  # a saved result of another configuration or seed
            raise InputError(f"--resume {out}: {exc}") from exc
        except BenchTaskError as exc:
            return _write_partial(exc, out, command)
        (out / FAILED_TASKS).unlink(missing_ok=True)  # every task finished now
    files = write_outputs(result, out)
    if args.doc:
        files[Path(args.doc).name] = atomic_write(args.doc, lambda p: write_results_doc(result, out, p))
    rows = fig6_rows(result.fig6, cfg)
    r = ratio_prm_ahmp(rows, cfg.samples[-1], cfg.n_goals)
    abl = ratio_to_ahmp(rows, cfg.samples[-1], cfg.n_goals, ASTAR)
    where = getattr(result, "executor", "local")  # results pickled before executors existed: local
    print(f"bench '{cfg.name}': {len(result.task_times)} tasks, {result.jobs} jobs ({where}), "
          f"{result.wall_time_s:.1f} s wall")
    # the paper's comparison first: AHMP against its own ablation (the same planner and roadmap,
    # the HMS off); OMPL's PRM (Python validity callbacks, a roadmap grown during queries) second
    print(f"AHMP vs its ablation (PRM+A*, HMS off) at {cfg.samples[-1]:,} samples, {cfg.n_goals} goals: "
          f"{abl['ratio_of_means']:.2f}x (ratio of means; {leg_sources(result, cfg.samples[-1], cfg.n_goals)}; "
          f"paper's PRM+A* / AHMP at 30,000: {PAPER_RATIO_30K}x)")
    print(f"second baseline, OMPL's og.PRM / AHMP: {r['ratio_of_means']:.2f}x (ratio of means)")
    for t in result.table1:
        a, b = t.pairs["prm_vs_ahmp"], t.pairs["prm_vs_rrt"]
        print(f"Table I test {t.test + 1}: PRM vs AHMP {a['mean']:.3f} ± {a['std']:.3f} rad, PRM vs RRT "
              f"{b['mean']:.3f} ± {b['std']:.3f} rad")
    for d in result.disturbance:
        print(f"disturbance {d.level} ({d.current_speed:g} m/s): " + ", ".join(
            f"{DIST_TITLES[p]} {100 * d.success_rate(p):.1f}%" for p in DIST_PLANNERS))
    print(f"wrote {', '.join(sorted(files))} to {out}/")
    if args.json:
        emit_json(args.json, jsonable({"config": cfg.name, "wall_time_s": result.wall_time_s,
                                         "ratio_ablation": abl, "ratio": r, "out": str(out),
                                         "table1": table1_rows(result.table1),
                                         "disturbance": disturbance_rows(result.disturbance)}))
    return 0

#!/usr/bin/env python
"""Benchmark collision checking on the UVMS: per check for the three checkers side by side, through
OMPL, and OMPL PRM roadmap construction.

Everything is measured in one process, on the shipped UVMS (``urdf/uvms.urdf`` with its SRDF, the
default 5 mm obstacle and self margins) with the CLI's default motion resolution.

1. Per check, side by side: for each scene, the same seeded uniform configurations, split by
   verdict into free and colliding ones, each checked in turn by
   (a) coal (``CollisionChecker``, the default backend),
   (b) python-fcl with the broad phase (``CollisionChecker(backend="fcl")``,
       :class:`ahmp_ompl.collision.fcl_backend.FclBroadphase`),
   (c) python-fcl's per-pair loop (:class:`ahmp_ompl.collision.fcl_backend.FclPairLoop`, the previous
       fcl backend, kept as the reference), and
   (d) a lower bound on a backend built on fcl's ``DynamicAABBTreeCollisionManager`` (the only
       manager python-fcl binds): every robot object placed, the robot manager updated and
       collided with the obstacle manager; no self pairs, no margins, so it costs less than any
       complete manager-based check would.
   Each state is checked ``TIMING_REPEATS`` times by each checker in turn and the fastest call
   kept (``time.perf_counter_ns``; a call preempted by another process does not count); the
   tables give mean / median / p95 us over the states and the ratios of means and of medians.
   ``clearance()`` (distance to the obstacles) is timed the same way on free states, with (d)
   here fcl's own distance query: the obstacle manager's ``distance`` for every placed robot
   object. Free straight motions: ``segment_free`` of both backends, and the fcl broad phase
   state by state. Scenes: the tank (``urdf/scenes/tank.yaml``, 7 primitive obstacles) and a
   point-cloud map of it (``scripts/make_tank_cloud.py``'s sonar-like cloud of the tank's
   surfaces at its defaults, 2 cm octree cells, no primitives).

2. Validity checks per second through OMPL, for coal, python-fcl (broad phase) and a do-nothing
   Python callback on identical ``ob.SpaceInformation`` objects in the tank: ``si.isValid`` over
   ``--states`` pre-sampled states (the checkers in turns, ``REPEATS`` rounds, the fastest round
   of each block of ``RATE_BLOCK`` states kept) and ``og.PRM(si).growRoadmapPtc`` for
   ``--prm-time`` seconds in ``PRM_ROUNDS`` turns (checks made per second of growth), and a
   per-check cost breakdown of the coal callback.

3. OMPL PRM roadmap construction with the coal backend: one ``og.PRM(si)`` grown with
   ``growRoadmapPtc`` under ``ob.PlannerTerminationCondition(lambda: prm.milestoneCount() >= N)``
   for N = 1k, 5k, 10k, 30k milestones (``--quick``: 1k and 5k; ``--no-roadmap``: none;
   ``--checks-only``: section 1 alone).

Usage: python scripts/bench_collision.py [--quick | --no-roadmap | --checks-only] [--seed 0] [--per-check 2000]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision.fcl_backend import FclPairLoop
from ahmp_ompl.collision.rule import DEFAULT_MOTION_RESOLUTION
from ahmp_ompl.octomap import pose_from_xyz_quat
from ahmp_ompl.resources import data_dir
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext, seed_ompl
from ahmp_ompl.srdf import read_group_state

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_tank_cloud import DEFAULT_SENSOR, make_cloud  # noqa: E402

#: Rounds over the pre-sampled states for the ``isValid`` rates (per block of RATE_BLOCK states,
#: the fastest round is kept: least noise), and turns of the PRM-growth measurement.
REPEATS = 5
RATE_BLOCK = 1000
PRM_ROUNDS = 4
#: Fraction of the states the fcl backend checks in the ``isValid`` measurement.
FCL_STATE_FRACTION = 0.5
#: Milestone targets of the roadmap-construction table (full run and ``--quick``).
MILESTONES_FULL = (1_000, 5_000, 10_000, 30_000)
MILESTONES_QUICK = (1_000, 5_000)
#: Targets from issue 2.
TARGET_RATIO_NOOP = 0.10
TARGET_ABS_RATE = 60_000.0
TARGET_30K_S = 30.0
#: Per-check section: uniform draws per scene (split into free and colliding by coal's verdict),
#: and at most this many of each kind timed per checker (the map scene's fcl loop: fewer, its
#: octree distances cost milliseconds).
PER_CHECK_DRAWS = 6_000
MAP_LOOP_STATES = 50
#: Calls per state and checker; the fastest is kept (see ``_timed``).
TIMING_REPEATS = 3
#: Free states whose clearance is timed (per scene; the map's octree distances are slow).
CLEARANCE_STATES = {"tank": 500, "map": 30}
#: Motion rows: free straight motions from free states, joint steps ~ N(0, MOTION_SIGMA) rad,
#: checked at the CLI's default resolution (raised to the certified step).
MOTIONS = 200
MOTION_SIGMA = 0.1
MOTION_RESOLUTION = DEFAULT_MOTION_RESOLUTION
#: Map scene: octree cell size (m), as in scripts/make_tank_cloud.py's scene YAML.
MAP_RESOLUTION = 0.02


class ManagerLowerBound:
    """A lower bound on an fcl check built on ``DynamicAABBTreeCollisionManager``: every robot
    object placed (as fcl needs before its manager can answer), the robot manager updated and
    collided with the obstacle manager (first hit ends it). No self pairs and no margins."""

    def __init__(self, loop: FclPairLoop) -> None:
        import fcl

        self._fcl, self.loop = fcl, loop
        self.obstacles = fcl.DynamicAABBTreeCollisionManager()
        self.obstacles.octree_as_geometry_collide = True
        self.obstacles.registerObjects(loop.obst_objs)
        self.obstacles.setup()
        self.robot = fcl.DynamicAABBTreeCollisionManager()
        self.robot.octree_as_geometry_collide = True
        self.moving = [loop.robot_objs[i] for i in sorted({i for i, _ in loop.scene_pairs})]
        self.robot.registerObjects(self.moving)
        self.robot.setup()
        self.req = fcl.CollisionRequest()

    def _hit(self, a: object, b: object, data: list[bool]) -> bool:
        fcl = self._fcl
        if fcl.collide(a, b, self.req, fcl.CollisionResult()):
            data[0] = True
        return data[0]

    def in_collision(self, q: np.ndarray) -> bool:
        self.loop.place(q)
        self.robot.update()
        data = [False]
        self.robot.collide(self.obstacles, data, self._hit)
        return data[0]

    def clearance(self, q: np.ndarray) -> float:
        """The obstacle manager's distance query for every robot object (fcl's default
        distance callback), the minimum over them."""
        fcl = self._fcl
        self.loop.place(q)
        best = math.inf
        for obj in self.moving:
            data = fcl.DistanceData()
            self.obstacles.distance(obj, data, fcl.defaultDistanceCallback)
            best = min(best, float(data.result.min_distance))
        return best


def _map_scene(tank: Scene) -> Scene:
    """The tank as a sonar-like point cloud (make_tank_cloud.py defaults), octree cells only."""
    pts = make_cloud(tank, sensor=pose_from_xyz_quat(DEFAULT_SENSOR), seed=0)
    scene = Scene(name="tank_cloud")
    scene.add_map("cloud", pts, resolution=MAP_RESOLUTION)
    return scene


def _stats(us: Sequence[float]) -> tuple[float, float, float]:
    a = np.asarray(us, dtype=float)
    return float(a.mean()), float(np.median(a)), float(np.percentile(a, 95))


def _timed(fn: Callable[[np.ndarray], object], q: np.ndarray) -> float:
    """Best of TIMING_REPEATS calls on ``q`` (us): a call preempted by another process on the
    shared cores does not count."""
    best = math.inf
    for _ in range(TIMING_REPEATS):
        t0 = time.perf_counter_ns()
        fn(q)
        best = min(best, (time.perf_counter_ns() - t0) / 1e3)
    return best


def _per_check(robot: RobotModel, scene: Scene, home: np.ndarray, n: int, seed: int,
               loop_states: int | None, clearance_states: int) -> dict[str, object]:
    """Time the checkers on the same free and colliding states, in turns."""
    srdf = data_dir() / "uvms.srdf"
    coal_c = CollisionChecker(robot, scene, CollisionOptions(srdf=srdf), reference=home)
    fcl_c = CollisionChecker(robot, scene, CollisionOptions(backend="fcl", srdf=srdf), reference=home)
    loop = FclPairLoop(fcl_c)
    manager = ManagerLowerBound(loop)
    qs = np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(PER_CHECK_DRAWS, robot.dof))
    verdict = np.array([coal_c.in_collision(q) for q in qs])
    checkers: dict[str, Callable[[np.ndarray], object]] = {
        "coal": coal_c.in_collision,
        "fcl": fcl_c.in_collision,
        "loop": loop.in_collision,
        "manager": manager.in_collision,
    }
    for q in qs[:20]:  # warm-up
        for fn in checkers.values():
            fn(q)
    out: dict[str, object] = {"pairs": (len(coal_c.scene_pairs), len(coal_c.self_pairs)),
                              "collide_frac": float(verdict.mean())}
    agree = {"fcl": 0, "loop": 0}
    for kind, mask in (("free", ~verdict), ("colliding", verdict)):
        states = qs[mask][:n]
        times: dict[str, list[float]] = {k: [] for k in checkers}
        for k, q in enumerate(states):
            for name, fn in checkers.items():
                if name == "loop" and loop_states is not None and k >= loop_states:
                    continue
                times[name].append(_timed(fn, q))
            agree["fcl"] += fcl_c.in_collision(q) == (kind == "colliding")
            if loop_states is None or k < loop_states:
                agree["loop"] += loop.in_collision(q) == (kind == "colliding")
        out[kind] = {name: (_stats(t), len(t)) for name, t in times.items()}
        out[f"n_{kind}"] = len(states)
    out["agree"] = agree
    free = qs[~verdict][:clearance_states]
    clear: dict[str, list[float]] = {"coal": [], "fcl": [], "loop": [], "manager": []}
    fns: dict[str, Callable[[np.ndarray], object]] = {
        "coal": coal_c.clearance, "fcl": fcl_c.clearance, "loop": loop.clearance, "manager": manager.clearance}
    for q in free:
        for name, fn in fns.items():
            clear[name].append(_timed(fn, q))
    out["clearance"] = {name: (_stats(t), len(t)) for name, t in clear.items()}
    out["motions"] = _motions(coal_c, fcl_c, loop, qs[~verdict], seed, loop_states)
    return out


def _motions(coal_c: CollisionChecker, fcl_c: CollisionChecker, loop: FclPairLoop, free: np.ndarray, seed: int,
             loop_states: int | None) -> dict[str, object]:
    """Free straight motions (every state checked, so the order does not matter), per motion:
    ``segment_free`` of coal and of fcl (chunks through the box kernel), and fcl state by state
    (the broad-phase ``in_collision`` per state, and the per-pair loop)."""
    rng = np.random.default_rng(seed + 1)
    robot = coal_c.robot
    motions: list[tuple[np.ndarray, np.ndarray, int]] = []
    for a in free:
        b = np.clip(a + rng.normal(0.0, MOTION_SIGMA, robot.dof), robot.lower, robot.upper)
        n = coal_c.motion_rule(MOTION_RESOLUTION).count(float(np.linalg.norm(b - a)))
        if coal_c.segment_free(a, b, n):
            motions.append((a, b, n))
        if len(motions) >= MOTIONS:
            break
    fns: dict[str, Callable[[tuple[np.ndarray, np.ndarray, int]], object]] = {
        "coal": lambda m: coal_c.segment_free(m[0], m[1], m[2]),
        "fcl": lambda m: fcl_c.segment_free(m[0], m[1], m[2]),
        "fcl_states": lambda m: all(not fcl_c.in_collision(q) for q in _states(m)),
        "loop": lambda m: all(not loop.in_collision(q) for q in _states(m)),
    }
    times: dict[str, list[float]] = {k: [] for k in fns}
    for k, m in enumerate(motions):
        for name, fn in fns.items():
            if name == "loop" and loop_states is not None and k >= loop_states // 10:
                continue
            times[name].append(_timed(fn, m))  # type: ignore[arg-type]
    states = float(np.mean([m[2] for m in motions]))
    return {"states": states, **{name: (_stats(t), len(t)) for name, t in times.items()}}


def _states(m: tuple[np.ndarray, np.ndarray, int]) -> np.ndarray:
    a, b, n = m
    return a[None, :] + (b - a)[None, :] * (np.arange(1, n + 1, dtype=float) / n)[:, None]


def _print_per_check(label: str, res: dict[str, object]) -> None:
    pairs = res["pairs"]
    assert isinstance(pairs, tuple)
    print(f"**{label}**: {pairs[0]} robot-obstacle + {pairs[1]} self pairs, "
          f"{res['collide_frac']:.0%} of uniform states colliding (coal).\n")
    print("| states | checker | n | mean us | median us | p95 us | mean / coal | median / coal |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    names = {"coal": "(a) coal", "fcl": "(b) fcl broad phase", "loop": "(c) fcl per-pair loop",
             "manager": "(d) fcl manager, lower bound"}
    for kind in ("free", "colliding"):
        rows = res[kind]
        assert isinstance(rows, dict)
        (cm, cmed, _), _ = rows["coal"]
        for name in ("coal", "fcl", "loop", "manager"):
            (m, med, p95), cnt = rows[name]
            print(f"| {kind} | {names[name]} | {cnt:,} | {m:.1f} | {med:.1f} | {p95:.1f} | "
                  f"{m / cm:.1f}x | {med / cmed:.1f}x |")
    clear = res["clearance"]
    assert isinstance(clear, dict)
    (cm, cmed, _), _ = clear["coal"]
    cnames = {**names, "manager": "(d) fcl distance manager"}
    for name in ("coal", "fcl", "loop", "manager"):
        (m, med, p95), cnt = clear[name]
        print(f"| free, clearance() | {cnames[name]} | {cnt:,} | {m:.1f} | {med:.1f} | {p95:.1f} | "
              f"{m / cm:.1f}x | {med / cmed:.1f}x |")
    mot = res["motions"]
    assert isinstance(mot, dict)
    (cm, cmed, _), _ = mot["coal"]
    mnames = {**names, "fcl": "(b) fcl broad phase, segment_free", "fcl_states": "(b') fcl broad phase, state by state"}
    for name in ("coal", "fcl", "fcl_states", "loop"):
        (m, med, p95), cnt = mot[name]
        print(f"| free motion ({mot['states']:.0f} states) | {mnames[name]} | {cnt:,} | {m:.1f} | {med:.1f} | "
              f"{p95:.1f} | {m / cm:.1f}x | {med / cmed:.1f}x |")
    agree = res["agree"]
    assert isinstance(agree, dict)
    print(f"\nVerdicts equal to coal's: fcl broad phase {agree['fcl']:,}, loop {agree['loop']:,} "
          f"(of the states each checked).\n")
    for kind in ("free", "colliding"):
        rows = res[kind]
        assert isinstance(rows, dict)
        (fm, fmed, _), _ = rows["fcl"]
        (lm, lmed, _), _ = rows["loop"]
        (mm, mmed, _), _ = rows["manager"]
        print(f"- {kind}: loop / broad phase {lm / fm:.1f}x (means), {lmed / fmed:.1f}x (medians); "
              f"manager lower bound / broad phase {mm / fm:.1f}x (means), {mmed / fmed:.1f}x (medians)")
    print()


def _contexts() -> tuple[PlanningContext, PlanningContext, RobotModel, np.ndarray]:
    folder = data_dir()
    robot = RobotModel.from_urdf(folder / "uvms.urdf")
    home = read_group_state(folder / "uvms.srdf", "home", robot)
    assert home is not None
    ctxs = []
    for backend in ("coal", "fcl"):
        scene = Scene.from_yaml(folder / "scenes" / "tank.yaml")
        opts = CollisionOptions(backend=backend, srdf=folder / "uvms.srdf")
        ctxs.append(PlanningContext(robot, scene, collision=opts, reference=home))
    return ctxs[0], ctxs[1], robot, home


def _twin_si(ctx: PlanningContext, fn: Callable[[ob.State], bool]) -> ob.SpaceInformation:
    """A SpaceInformation on ``ctx``'s state space with the same resolution and another checker."""
    si = ob.SpaceInformation(ctx.space)
    si.setStateValidityChecker(fn)
    si.setStateValidityCheckingResolution(ctx.si.getStateValidityCheckingResolution())
    si.setup()
    return si


def _is_valid_rates(
    sis: dict[str, ob.SpaceInformation], states: dict[str, Sequence[ob.State]], rounds: int
) -> dict[str, float]:
    """isValid rates (checks/s) of several checkers measured in turns: blocks of
    ``RATE_BLOCK`` states, each block timed once per round for every checker, its fastest round
    kept (a block slowed by another process on the shared cores does not count)."""
    best: dict[str, list[float]] = {k: [] for k in sis}
    for k, st in states.items():
        best[k] = [math.inf] * math.ceil(len(st) / RATE_BLOCK)
    for _ in range(rounds):
        for name, si in sis.items():
            is_valid, st = si.isValid, states[name]
            for b in range(len(best[name])):
                block = st[b * RATE_BLOCK : (b + 1) * RATE_BLOCK]
                t0 = time.perf_counter()
                for s in block:
                    is_valid(s)
                best[name][b] = min(best[name][b], time.perf_counter() - t0)
    return {name: len(states[name]) / sum(best[name]) for name in sis}


def _prm_rates(
    sis: dict[str, ob.SpaceInformation], seconds: float, counts: dict[str, Callable[[], int]], rounds: int
) -> dict[str, tuple[float, int, int, int]]:
    """Grow one PRM per checker for ``seconds`` in total, in ``rounds`` turns of equal length;
    return (checks/s, checks, milestones, edges) per checker."""
    prms, checks, spent = {}, dict.fromkeys(sis, 0), dict.fromkeys(sis, 0.0)
    for name, si in sis.items():
        prm = og.PRM(si)
        prm.setProblemDefinition(ob.ProblemDefinition(si))
        prm.setup()
        prms[name] = prm
    for _ in range(rounds):
        for name, prm in prms.items():
            c0 = counts[name]()
            t0 = time.perf_counter()
            end = t0 + seconds / rounds
            prm.growRoadmapPtc(ob.PlannerTerminationCondition(lambda end=end: time.perf_counter() >= end))
            spent[name] += time.perf_counter() - t0
            checks[name] += counts[name]() - c0
    return {
        name: (checks[name] / spent[name], checks[name], prm.milestoneCount(), prm.edgeCount())
        for name, prm in prms.items()
    }


def _per_call_us(fn: Callable[[], object], n: int) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def _breakdown(
    ctx: PlanningContext, states: Sequence[ob.State], noop_si: ob.SpaceInformation
) -> list[tuple[str, float]]:
    """Cost (us) of each stage of one coal validity check, measured in isolation."""
    robot, checker, dof = ctx.robot, ctx.checker, ctx.dof
    qs = [ctx.array(s) for s in states]
    fulls = [robot.full_configuration(q) for q in qs]
    buf = np.zeros(dof)
    model, data = robot.model, robot.data
    bp, gm, gd = checker.coal_models
    n = len(states)

    def conv() -> None:
        for s in states:
            for i in range(dof):
                buf[i] = s[i]

    rows = [
        (
            "OMPL -> Python callback (do-nothing isValid)",
            _per_call_us(lambda: [noop_si.isValid(s) for s in states], n),
        ),
        ("state -> numpy (state[i] reads)", _per_call_us(conv, n)),
        (
            "RobotModel.full_configuration",
            _per_call_us(lambda: [robot.full_configuration(q) for q in qs], n),
        ),
        (
            "pin.computeCollisions, broad phase (in use)",
            _per_call_us(
                lambda: [pin.computeCollisions(model, data, bp, f, True) for f in fulls], n
            ),
        ),
        (
            "pin.computeCollisions, pair list (before)",
            _per_call_us(
                lambda: [pin.computeCollisions(model, data, gm, gd, f, True) for f in fulls], n
            ),
        ),
        (
            "CollisionChecker.in_collision (total)",
            _per_call_us(lambda: [checker.in_collision(q) for q in qs], n),
        ),
        (
            "si.isValid with the coal callback (total)",
            _per_call_us(lambda: [ctx.si.isValid(s) for s in states], n),
        ),
    ]
    return rows


def _roadmap_table(
    ctx: PlanningContext, targets: Sequence[int]
) -> list[tuple[int, float, int, int]]:
    si = ctx.si
    prm = og.PRM(si)
    prm.setProblemDefinition(ob.ProblemDefinition(si))
    prm.setup()
    rows = []
    c0 = ctx.checker.checks
    t0 = time.perf_counter()
    for target in targets:
        prm.growRoadmapPtc(
            ob.PlannerTerminationCondition(lambda n=target: prm.milestoneCount() >= n)
        )
        rows.append(
            (
                prm.milestoneCount(),
                time.perf_counter() - t0,
                prm.edgeCount(),
                ctx.checker.checks - c0,
            )
        )
        print(
            f"  ... {rows[-1][0]} milestones after {rows[-1][1]:.1f} s", file=sys.stderr, flush=True
        )
    return rows


def _machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}, OMPL {_ompl_version()}, pinocchio {pin.__version__}"


def _ompl_version() -> str:
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        return "?"


def _mark(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the tables (markdown)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="roadmaps of 1k and 5k milestones only")
    ap.add_argument("--checks-only", action="store_true", help="only the per-check tables (section 1)")
    ap.add_argument("--no-roadmap", action="store_true", help="sections 1 and 2 only (no roadmap table)")
    ap.add_argument("--per-check", type=int, default=2000,
                    help="free and colliding states timed per checker and scene (default 2000)")
    ap.add_argument(
        "--validator",
        choices=("batched", "ompl"),
        default="batched",
        help="motion validator for the roadmap table: the batched one AHMP grows its roadmaps with "
        "(default) or OMPL's DiscreteMotionValidator calling the Python checker per state",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of OMPL's RNG (default 0)")
    ap.add_argument(
        "--states", type=int, default=20_000, help="pre-sampled states for isValid (default 20000)"
    )
    ap.add_argument(
        "--prm-time", type=float, default=2.0, help="seconds of PRM growth per checker (default 2)"
    )
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:  # every table once, on a handful of states and motions
        global PER_CHECK_DRAWS, CLEARANCE_STATES, MOTIONS  # noqa: PLW0603
        args.checks_only, args.per_check = True, 20
        PER_CHECK_DRAWS, CLEARANCE_STATES, MOTIONS = 600, {"tank": 20, "map": 5}, 10
    ou.setLogLevel(ou.LOG_WARN)
    seed_ompl(args.seed)

    coal_ctx, fcl_ctx, robot, home = _contexts()
    tank = coal_ctx.scene
    t0 = time.perf_counter()
    map_scene = _map_scene(tank)
    per_check = {
        "tank": _per_check(robot, tank, home, args.per_check, args.seed, None, CLEARANCE_STATES["tank"]),
        "map": _per_check(robot, map_scene, home, args.per_check, args.seed, MAP_LOOP_STATES,
                          CLEARANCE_STATES["map"]),
    }
    cmd = "python scripts/bench_collision.py" + (" --checks-only" if args.checks_only else (
        " --no-roadmap" if args.no_roadmap else " --quick" if args.quick else "")) + f" --seed {args.seed}" + (
        f" --per-check {args.per_check}" if args.per_check != 2000 else "")
    print(f"Command: `{cmd}`  ")
    print(f"Machine: {_machine()}, load average {os.getloadavg()[0]:.1f}  ")
    print(f"Per-check section: {time.perf_counter() - t0:.0f} s\n")
    _print_per_check("Tank (7 primitive obstacles)", per_check["tank"])
    occupancy = map_scene["cloud"].occupancy
    _print_per_check(f"Tank as a point-cloud map ({occupancy.n_cells if occupancy else 0:,} cells of "
                     f"{MAP_RESOLUTION} m)", per_check["map"])
    if args.checks_only:
        sys.stdout.flush()
        return 0
    noop_si = _twin_si(coal_ctx, lambda s: True)
    calls = [0]

    def counting(_s: ob.State) -> bool:
        calls[0] += 1
        return True

    count_si = _twin_si(coal_ctx, counting)

    sampler = coal_ctx.si.allocStateSampler()
    states = []
    for _ in range(args.states):
        s = coal_ctx.si.allocState()
        sampler.sampleUniform(s)
        states.append(s)
    n_fcl = max(1, int(len(states) * FCL_STATE_FRACTION))
    valid_frac = sum(coal_ctx.si.isValid(s) for s in states) / len(states)

    sis = {"coal": coal_ctx.si, "fcl": fcl_ctx.si, "noop": noop_si}
    rate = _is_valid_rates(sis, {"coal": states, "fcl": states[:n_fcl], "noop": states}, REPEATS)
    prm = _prm_rates(
        {"coal": coal_ctx.si, "fcl": fcl_ctx.si, "noop": count_si}, args.prm_time,
        {"coal": lambda: coal_ctx.checker.checks, "fcl": lambda: fcl_ctx.checker.checks, "noop": lambda: calls[0]},
        PRM_ROUNDS,
    )
    breakdown = _breakdown(coal_ctx, states[:5000], noop_si)
    targets = () if args.no_roadmap else MILESTONES_QUICK if args.quick else MILESTONES_FULL
    if not targets:
        roadmap: list[tuple[int, float, int, int]] = []
    elif args.validator == "batched":
        with coal_ctx.batched_motion_validation():
            roadmap = _roadmap_table(coal_ctx, targets)
    else:
        roadmap = _roadmap_table(coal_ctx, targets)

    print(
        f"Robot: {robot.urdf_path.name} ({robot.dof} joints), scene tank ({len(coal_ctx.scene)} obstacles), "
        f"{len(coal_ctx.checker.scene_pairs)} robot-obstacle + {len(coal_ctx.checker.self_pairs)} self pairs, "
        f"motion resolution {coal_ctx.options.motion_resolution} rad; "
        f"{len(states)} uniform states, {valid_frac:.0%} valid\n"
    )
    print(
        "| checker | isValid checks/s | PRM-growth checks/s | PRM checks | PRM milestones / edges |"
    )
    print("|---|---:|---:|---:|---:|")
    label = {
        "coal": "(a) coal (default)",
        "fcl": "(b) python-fcl (broad phase)",
        "noop": "(c) do-nothing callback",
    }
    for key in ("coal", "fcl", "noop"):
        r, checks, m, e = prm[key]
        print(f"| {label[key]} | {rate[key]:,.0f} | {r:,.0f} | {checks:,} | {m:,} / {e:,} |")
    print()
    rn_iv, rn_prm = rate["coal"] / rate["noop"], prm["coal"][0] / prm["noop"][0]
    rf_iv, rf_prm = rate["coal"] / rate["fcl"], prm["coal"][0] / prm["fcl"][0]
    print("| ratio | isValid | PRM growth | target |")
    print("|---|---:|---:|---|")
    print(
        f"| coal / do-nothing | {rn_iv:.1%} | {rn_prm:.1%} | >= {TARGET_RATIO_NOOP:.0%}: "
        f"{_mark(min(rn_iv, rn_prm) >= TARGET_RATIO_NOOP)} |"
    )
    print(f"| coal / fcl | {rf_iv:.1f}x | {rf_prm:.1f}x | (a comparison, no target) |")
    print(
        f"| coal absolute | {rate['coal']:,.0f}/s | {prm['coal'][0]:,.0f}/s | >= {TARGET_ABS_RATE:,.0f}/s: "
        f"{_mark(min(rate['coal'], prm['coal'][0]) >= TARGET_ABS_RATE)} |"
    )
    print()
    print("| stage of one coal check | us |")
    print("|---|---:|")
    for name, us in breakdown:
        print(f"| {name} | {us:.2f} |")
    print()
    if not roadmap:
        sys.stdout.flush()
        return 0
    print(f"PRM roadmap construction, coal backend, {args.validator} motion validator:")
    print("| milestones | time (s) | edges | validity checks | checks/s |")
    print("|---:|---:|---:|---:|---:|")
    for m, t, e, c in roadmap:
        print(f"| {m:,} | {t:.2f} | {e:,} | {c:,} | {c / t:,.0f} |")
    last = roadmap[-1]
    if last[0] >= MILESTONES_FULL[-1]:
        print(
            f"\n30k milestones in {last[1]:.1f} s (target < {TARGET_30K_S:.0f} s): {_mark(last[1] < TARGET_30K_S)}"
        )
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # skip interpreter teardown: nanobind's leak report for OMPL objects is noise

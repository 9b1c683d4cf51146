"""``ahmp view``: the robot, the scene, a store's roadmap and highways and a planned trajectory in
the browser (:mod:`ahmp_ompl.viewer`, on viser), or as a headless screenshot.

``ahmp view [--robot URDF] [--scene YAML] [--store X] [--trajectory T.json] [--port N]
[--host 127.0.0.1] [--screenshot OUT.png]`` serves the view on ``http://127.0.0.1:8080/`` until
Ctrl-C; with ``--screenshot`` it renders the view once in headless Chromium, writes the PNG and
exits (0 written, 1 the browser failed or the image was blank, 2 bad input).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import TYPE_CHECKING, Any

from ..errors import InputError, ViewerError
from .common import (
    EXIT_SOLVED,
    ROBOT_PATHS,
    PathArg,
    PathKind,
    add_robot_args,
    atomic_write,
    floats,
    problem_from_args,
    quiet_third_party_logs,
)
from .config import add_config_arg
from .facts import VIEW_EDGE_CAP, VIEW_HOST, VIEW_PORT

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    pass

#: Path arguments of ``ahmp view``, checked before any work.
VIEW_PATHS = (
    *ROBOT_PATHS,
    PathArg("store", "--store", PathKind.FILE_INPUT, "store"),
    PathArg("trajectory", "--trajectory", PathKind.TEXT_INPUT, "trajectory"),
    PathArg("screenshot", "--screenshot", PathKind.OUTPUT_FILE, suffixes=(".png",)),
)
#: Seconds between checks for Ctrl-C while serving.
SERVE_POLL_S = 0.5


def add_view_subcommand(sub: Any) -> None:
    """Register ``ahmp view``."""
    p = sub.add_parser(
        "view",
        help="show the robot, scene, roadmap, highways and a trajectory in 3D (browser)",
        description="Serve a 3D view (viser) of the robot's collision primitives, the scene's obstacles, "
        "the roadmap edges and highways of an experience store (coloured by prior or by the Bayesian "
        "network's uncertainty) and a planned trajectory with a time slider, on 127.0.0.1 unless --host "
        "says otherwise; or, with --screenshot, render it in headless Chromium and write a PNG. Needs "
        "pip install 'ahmp_ompl[viewer]'. Exit 0 served/written, 1 rendering failed, 2 bad input.",
    )
    add_config_arg(p)
    add_robot_args(p)
    v = p.add_argument_group("view")
    v.add_argument("--store", metavar="FILE", help="experience store: draw its roadmap and highways")
    v.add_argument("--trajectory", metavar="T.json", help="JointTrajectory JSON (ahmp plan --trajectory) to animate")
    v.add_argument("--start", metavar="Q1,Q2,..",
                   help="configuration to draw the robot at, as for ahmp plan (default: home; a trajectory's first "
                   "point wins)")
    v.add_argument("--evidence", metavar="K=V,..", help="evidence for the highways' uncertainty, e.g. "
                   "current=0.4,visibility=0.8,skerr=0.05 (default calm, clear water)")
    v.add_argument("--edges", type=int, default=VIEW_EDGE_CAP, metavar="N",
                   help=f"roadmap edges drawn at most (default {VIEW_EDGE_CAP}): with --trajectory the ones nearest "
                   "to its end-effector path, else a seeded uniform subsample; 0 hides the roadmap")
    v.add_argument("--ee-link", metavar="LINK", help="link drawn for edges, highways and the trajectory (default tcp)")
    v.add_argument("--host", default=VIEW_HOST, help=f"address to serve on (default {VIEW_HOST}: this machine only)")
    v.add_argument("--port", type=int, default=None, metavar="N",
                   help=f"port (default {VIEW_PORT}; with --screenshot any free port)")
    v.add_argument("--screenshot", metavar="OUT.png", help="render headless (Chromium) and write a PNG, then exit")
    p.set_defaults(func=cmd_view, paths=VIEW_PATHS)


def _screenshot(viewer: Any, out: str) -> int:
    from ..viewer.screenshot import ScreenshotOptions, capture, draw_legend, is_blank, write_png

    opts = ScreenshotOptions()
    image = capture(viewer, opts)
    if is_blank(image):
        raise ViewerError("the headless browser rendered a blank image")
    image = draw_legend(image, viewer.graph.legend)
    atomic_write(out, lambda tmp: write_png(image, tmp))
    print(f"ahmp view: {viewer.graph.summary()}\nscreenshot {opts.width}x{opts.height} written to {out}")
    return EXIT_SOLVED


def _serve(viewer: Any) -> int:
    """Serve until Ctrl-C or SIGTERM (a service manager's stop), then close the server."""
    stop = threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"ahmp view: {viewer.graph.summary()}\nserving on {viewer.url} (Ctrl-C to stop)", flush=True)
    try:
        while not stop.wait(SERVE_POLL_S):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    print("ahmp view: stopped", file=sys.stderr)
    return EXIT_SOLVED


def cmd_view(args: argparse.Namespace) -> int:
    """``ahmp view``: every input checked, the scene graph built, then serve or screenshot."""
    from ..belief import Observation
    from ..viewer import Viewer, ViewerOptions, build_scene_graph, read_store
    from ..viewer.server import DEFAULT_PORT, check_bindable

    if args.edges < 0:
        raise InputError(f"--edges must be >= 0, got {args.edges}")
    port = args.port if args.port is not None else (0 if args.screenshot else DEFAULT_PORT)
    options = ViewerOptions(host=args.host, port=port)
    check_bindable(options.host, options.port)  # before the robot is loaded: a taken port fails at once
    observation = Observation.parse(args.evidence) if args.evidence else Observation()
    problem = problem_from_args(args)
    robot, scene = problem.context.robot, problem.context.scene
    q = robot.validate_configuration(floats(args.start, "--start"), "--start") if args.start else problem.home
    store = read_store(args.store, robot) if args.store else None
    with quiet_third_party_logs(args.verbose == 0):
        graph = build_scene_graph(robot, scene, q, store=store, trajectory=args.trajectory, observation=observation,
                                  edge_cap=args.edges, ee_link=args.ee_link)
    with Viewer(graph, robot, scene.robot_pose.matrix(), options) as viewer:
        if args.screenshot:
            return _screenshot(viewer, args.screenshot)
        return _serve(viewer)


__all__ = ["VIEW_PATHS", "add_view_subcommand", "cmd_view"]

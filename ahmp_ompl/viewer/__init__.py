"""The 3D viewer of ``ahmp view``: the robot, the scene, the roadmap, the highways and a planned
trajectory in the browser (viser), and headless screenshots (Chromium).

:func:`build_scene_graph` turns the inputs into a :class:`SceneGraph` of plain data (no viser
needed, so it is what tests inspect); :class:`Viewer` serves it with viser (the ``viewer`` extra);
:func:`capture` renders it in headless Chromium.
"""

from __future__ import annotations

from .build import StoreContent, build_scene_graph, read_store
from .nodes import OBSTACLE_DRAWERS, Lines, Points, RobotPoser, SceneGraph, Solid
from .screenshot import ScreenshotOptions, capture, find_browser, is_blank, write_png
from .server import DEFAULT_HOST, DEFAULT_PORT, Viewer, ViewerOptions

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "OBSTACLE_DRAWERS",
    "Lines",
    "Points",
    "RobotPoser",
    "SceneGraph",
    "ScreenshotOptions",
    "Solid",
    "StoreContent",
    "Viewer",
    "ViewerOptions",
    "build_scene_graph",
    "capture",
    "find_browser",
    "is_blank",
    "read_store",
    "write_png",
]

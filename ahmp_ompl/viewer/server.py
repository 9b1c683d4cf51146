"""Show a :class:`~.nodes.SceneGraph` in the browser with viser: every node, a GUI with one
checkbox per layer, the highway colouring (prior or uncertainty), and the trajectory animated with a
time slider and a play button.

viser serves the page and streams the scene over a WebSocket; it is bound to ``127.0.0.1`` unless
another host is given (the viewer has no authentication: anyone who reaches the port sees the
scene). Requires the ``viewer`` extra (``pip install 'ahmp_ompl[viewer]'``).
"""

from __future__ import annotations

import contextlib
import errno
import html
import io
import logging
import socket
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, ViewerError
from ..robot import RobotModel
from .nodes import LegendEntry, Lines, Node, Points, RobotPoser, SceneGraph, Solid

logger = logging.getLogger(__name__)

#: Default host: loopback only.
DEFAULT_HOST = "127.0.0.1"
#: Default port (viser's).
DEFAULT_PORT = 8080
#: Animation frame period of the play button (s): 30 frames per second.
FRAME_PERIOD_S = 1.0 / 30.0
#: Direction from the robot's centre to the initial camera: in front of the vehicle (+x, where
#: the arm works), to starboard and above; distance: this many robot sizes, at least the minimum (m).
CAMERA_DIRECTION = np.array([0.75, -0.6, 0.35])
CAMERA_DISTANCE_SIZES = 1.8
CAMERA_MIN_DISTANCE_M = 1.6
#: Light intensities (three.js units): ambient, key (from above), fill (from the side).
AMBIENT_INTENSITY = 0.9
KEY_INTENSITY = 1.6
FILL_INTENSITY = 0.6
#: Ground grid drawn when the scene is empty (m): extent and cell size.
GRID_SIZE_M = 4.0
GRID_CELL_M = 0.25
#: Highway colouring -> the line set that shows it.
HIGHWAY_COLOURINGS = {"prior": "/highways/prior", "uncertainty": "/highways/uncertainty"}
#: Capsule mesh resolution (segments around the axis).
CAPSULE_SEGMENTS = 16


def _css(c: tuple[int, int, int]) -> str:
    return f"rgb({c[0]},{c[1]},{c[2]})"


def legend_html(legend: Sequence[LegendEntry]) -> str:
    """The legend as HTML: a colour swatch (a gradient for a colour map) and the label per line."""
    rows = []
    for e in legend:
        fill = _css(e.color) if e.low is None else f"linear-gradient(90deg, {_css(e.low)}, {_css(e.color)})"
        rows.append(f'<div style="display:flex;align-items:center;gap:6px;margin:2px 0">'
                    f'<span style="display:inline-block;width:14px;height:14px;border-radius:3px;background:{fill}">'
                    f'</span><span style="font-size:12px">{html.escape(e.label)}</span></div>')
    return "".join(rows)


def _viser() -> Any:
    try:
        import viser
    except ImportError:
        raise ViewerError("the viewer needs viser: pip install 'ahmp_ompl[viewer]'") from None
    return viser


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Standard output swallowed (viser's banner and "Server stopped" are printed, not logged)."""
    with contextlib.redirect_stdout(io.StringIO()) as buf:
        yield
    for line in buf.getvalue().splitlines():
        if line.strip():
            logger.debug("viser: %s", line)


def _wxyz(pose: np.ndarray) -> np.ndarray:
    from viser import transforms as vtf

    return np.asarray(vtf.SO3.from_matrix(np.asarray(pose[:3, :3])).wxyz)


def check_bindable(host: str, port: int) -> None:
    """Raise :class:`InputError` unless ``host:port`` can be listened on now. (viser itself
    retries the next port when one fails, forever when the address is not this machine's.)"""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise InputError(f"viewer host {host!r} is not an address of this machine: {exc.strerror}") from None
    family, kind, proto, _, addr = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(addr)
        except OSError as exc:
            what = f"port {port} is in use (choose another --port, or 0 for any free one)" \
                if exc.errno == errno.EADDRINUSE else f"cannot listen on {host}:{port}: {exc.strerror or exc}"
            raise InputError(f"viewer: {what}") from None


@dataclass(frozen=True)
class ViewerOptions:
    """Where the viewer serves.

    Attributes:
        host: the address bound (``127.0.0.1``: this machine only).
        port: the TCP port (0: any free port).
    """

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    def __post_init__(self) -> None:
        if not self.host or any(c.isspace() for c in self.host):
            raise InputError(f"viewer host must be an address such as 127.0.0.1, got {self.host!r}")
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise InputError(f"viewer port must be in 0..65535, got {self.port!r}")


class Viewer:
    """A running viser server showing ``graph`` (stop it with :meth:`close` or ``with``).

    Args:
        graph: the scene graph.
        robot: the robot (its geometries follow the trajectory's configurations).
        base: 4x4 world pose of the robot's root.
        options: host and port.
    """

    def __init__(self, graph: SceneGraph, robot: RobotModel, base: np.ndarray, options: ViewerOptions) -> None:
        viser = _viser()
        check_bindable(options.host, options.port)
        self.graph = graph
        self._poser = RobotPoser(robot, base)
        try:
            with _quiet_stdout():  # viser prints a banner; the library never prints
                self.server = viser.ViserServer(host=options.host, port=options.port, verbose=False)
        except OSError as exc:
            raise InputError(f"viewer cannot listen on {options.host}:{options.port}: {exc.strerror or exc}") from exc
        try:
            self.server.scene.set_up_direction("+z")
            self._add_lights()
            if not graph.layer("scene"):
                self.server.scene.add_grid("/grid", width=GRID_SIZE_M, height=GRID_SIZE_M, cell_size=GRID_CELL_M)
            self.handles: dict[str, Any] = {}
            for node in graph.nodes.values():
                self.handles[node.name] = self._add(node)
            self._place_camera()
            self._stop = threading.Event()
            self._player: threading.Thread | None = None
            self._time_slider: Any = None
            self._highway_mode = "prior"
            self._layer_on: dict[str, bool] = {}
            self._add_gui()
        except BaseException:
            with contextlib.suppress(Exception), _quiet_stdout():
                self.server.stop()
            raise

    # ------------------------------------------------------------------ properties
    @property
    def port(self) -> int:
        """The port actually bound."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The page's address."""
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.port}/"

    # ------------------------------------------------------------------ nodes
    def _add(self, node: Node) -> Any:
        scene = self.server.scene
        if isinstance(node, Solid):
            return self._add_solid(node)
        if isinstance(node, Lines):
            return scene.add_line_segments(node.name, node.segments.astype(np.float32), node.colors,
                                           thickness=node.thickness, visible=node.visible)
        if isinstance(node, Points):
            shape = "square" if node.name.startswith("/scene/") else "circle"  # map cells are cubes
            return scene.add_point_cloud(node.name, node.points.astype(np.float32), node.colors,
                                         point_size=node.size, point_shape=shape, visible=node.visible)
        raise TypeError(f"unknown scene-graph node {node!r}")

    def _add_solid(self, s: Solid) -> Any:
        scene = self.server.scene
        common: dict[str, Any] = {"wxyz": _wxyz(s.pose), "position": np.asarray(s.pose[:3, 3]), "opacity": s.opacity}
        if s.opacity is not None:
            common["side"] = "double"
        if s.shape == "box":
            return scene.add_box(s.name, dimensions=s.size, color=s.color, **common)
        if s.shape == "sphere":
            return scene.add_icosphere(s.name, radius=s.size[0], color=s.color, **common)
        if s.shape == "cylinder":
            return scene.add_cylinder(s.name, radius=s.size[0], height=s.size[1], color=s.color, **common)
        if s.shape == "capsule":
            import trimesh

            cap = trimesh.creation.capsule(height=s.size[1], radius=s.size[0], count=[CAPSULE_SEGMENTS, CAPSULE_SEGMENTS])
            return scene.add_mesh_simple(s.name, np.asarray(cap.vertices, dtype=np.float32),
                                         np.asarray(cap.faces, dtype=np.uint32), color=s.color, **common)
        assert s.vertices is not None and s.faces is not None
        return scene.add_mesh_simple(s.name, s.vertices.astype(np.float32), s.faces.astype(np.uint32),
                                     color=s.color, **common)

    def _add_lights(self) -> None:
        """Ambient light plus a key light from above and a fill light from the side, so faces
        are shaded even before (or without) the environment map."""
        scene = self.server.scene
        scene.add_light_ambient("/lights/ambient", intensity=AMBIENT_INTENSITY)
        scene.add_light_directional("/lights/key", intensity=KEY_INTENSITY, position=(2.0, -1.0, 4.0))
        scene.add_light_directional("/lights/fill", intensity=FILL_INTENSITY, position=(-3.0, 2.0, 1.0))

    def _place_camera(self) -> None:
        lo, hi = self.graph.bounds(("robot",))
        centre = 0.5 * (lo + hi)
        distance = max(CAMERA_DISTANCE_SIZES * float(np.max(hi - lo)), CAMERA_MIN_DISTANCE_M)
        self.camera_look_at = centre
        self.camera_position = centre + CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION) * distance
        cam = self.server.initial_camera
        cam.look_at = tuple(self.camera_look_at)
        cam.position = tuple(self.camera_position)
        cam.up = (0.0, 0.0, 1.0)

    # ------------------------------------------------------------------ GUI
    def _add_gui(self) -> None:
        gui = self.server.gui
        gui.add_markdown(f"**AHMP viewer**: {self.graph.summary()}")
        if self.graph.legend:
            with gui.add_folder("Legend"):
                gui.add_html(legend_html(self.graph.legend))
        with gui.add_folder("Layers"):
            for layer in self.graph.layers:
                box = gui.add_checkbox(layer, initial_value=True)
                box.on_update(lambda ev, layer=layer: self.show_layer(layer, bool(ev.target.value)))
        if self.graph.layer("highways"):
            colouring = gui.add_dropdown("Highway colour", tuple(HIGHWAY_COLOURINGS), initial_value="prior")
            colouring.on_update(lambda ev: self.colour_highways(str(ev.target.value)))
        if self.graph.times is not None and self.graph.times[-1] > self.graph.times[0]:
            self._add_player()

    def _add_player(self) -> None:
        assert self.graph.times is not None
        gui = self.server.gui
        t0, t1 = float(self.graph.times[0]), float(self.graph.times[-1])
        with gui.add_folder("Trajectory"):
            self._time_slider = gui.add_slider("time (s)", min=t0, max=t1, step=max((t1 - t0) / 1000.0, 1e-3),
                                               initial_value=t0)
            self._playing = gui.add_checkbox("play", initial_value=False)
            self._speed = gui.add_number("speed", initial_value=1.0, min=0.1, max=10.0, step=0.1)
        self._time_slider.on_update(lambda ev: self.set_time(float(ev.target.value)))
        self._player = threading.Thread(target=self._play, name="ahmp-viewer-player", daemon=True)
        self._player.start()

    def _play(self) -> None:
        assert self.graph.times is not None and self._time_slider is not None
        t0, t1 = float(self.graph.times[0]), float(self.graph.times[-1])
        while not self._stop.wait(FRAME_PERIOD_S):
            if not self._playing.value:
                continue
            t = float(self._time_slider.value) + FRAME_PERIOD_S * float(self._speed.value)
            self._time_slider.value = t0 if t > t1 else t  # on_update moves the robot

    def _wanted(self, name: str) -> bool:
        """Whether node ``name`` shows while its layer is on."""
        if name in HIGHWAY_COLOURINGS.values():
            return name == HIGHWAY_COLOURINGS[self._highway_mode]
        return bool(getattr(self.graph.nodes[name], "visible", True))

    def show_layer(self, layer: str, visible: bool) -> None:
        """Show or hide the nodes of ``layer`` (nodes hidden by default stay hidden)."""
        self._layer_on[layer] = visible
        for name in self.graph.layer(layer):
            self.handles[name].visible = visible and self._wanted(name)

    def colour_highways(self, mode: str) -> None:
        """Colour the highways by ``"prior"`` or ``"uncertainty"``."""
        if mode not in HIGHWAY_COLOURINGS:
            raise InputError(f"highway colouring must be one of {', '.join(HIGHWAY_COLOURINGS)}, got {mode!r}")
        self._highway_mode = mode
        self.show_layer("highways", self._layer_on.get("highways", True))

    def set_time(self, t: float) -> np.ndarray:
        """Put the robot at the trajectory's configuration at time ``t`` (linear interpolation
        between samples); returns that configuration."""
        times, qs = self.graph.times, self.graph.configurations
        if times is None or qs is None:
            raise InputError("the view has no trajectory")
        q = np.array([np.interp(t, times, qs[:, j]) for j in range(qs.shape[1])])
        poses = self._poser.poses(q)
        for name, index in self.graph.robot_geometry:
            h = self.handles[name]
            h.position = poses[index][:3, 3]
            h.wxyz = _wxyz(poses[index])
        return q

    # ------------------------------------------------------------------ clients
    def wait_for_client(self, timeout_s: float) -> Any:
        """The first connected browser, waiting up to ``timeout_s``; ``None`` if none came."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            clients = self.server.get_clients()
            if clients:
                return next(iter(clients.values()))
            time.sleep(0.05)
        return None

    def render(self, client: Any, width: int, height: int, timeout_s: float) -> np.ndarray:
        """An (height, width, 3) RGB image of the scene rendered by ``client``'s browser from the
        initial camera, on a white background."""
        from viser import transforms as vtf

        look = np.asarray(self.camera_look_at, dtype=float)
        pos = np.asarray(self.camera_position, dtype=float)
        forward = (look - pos) / np.linalg.norm(look - pos)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rot = np.stack([right, down, forward], axis=1)  # OpenCV camera axes: x right, y down, z forward
        img = client.get_render(height, width, wxyz=vtf.SO3.from_matrix(rot).wxyz, position=pos,
                                fov=float(np.deg2rad(60.0)), transport_format="png", timeout=timeout_s)
        rgba = np.asarray(img, dtype=float)
        alpha = rgba[..., 3:4] / 255.0
        return (rgba[..., :3] * alpha + 255.0 * (1.0 - alpha)).round().astype(np.uint8)

    def close(self) -> None:
        """Stop the player and the server."""
        self._stop.set()
        if self._player is not None:
            self._player.join(timeout=1.0)
        with contextlib.suppress(Exception), _quiet_stdout():
            self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "Viewer", "ViewerOptions", "legend_html"]

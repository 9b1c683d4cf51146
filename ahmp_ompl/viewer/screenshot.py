"""A headless screenshot of a :class:`~.server.Viewer`: headless Chromium opens the page on the
loopback address, the viewer waits until it is connected (the page has loaded and taken the scene
over its WebSocket), asks that browser to render the scene from the initial camera, and writes
the image. Nothing leaves the machine: the browser is started with networking features off and
only ever talks to 127.0.0.1.

The browser is found as ``$AHMP_CHROMIUM`` or the first of :data:`BROWSERS` on ``PATH``
(Debian: ``apt-get install chromium``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ViewerError
from .nodes import LegendEntry
from .server import Viewer

logger = logging.getLogger(__name__)

#: Environment variable naming the browser executable.
BROWSER_ENV = "AHMP_CHROMIUM"
#: Browser executables tried in order on PATH.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
#: Flags of the headless browser: no sandbox (root in containers), software WebGL, and every
#: background network feature off (updates, sync, QUIC, first-run pings), and no throttling of
#: the (hidden) page's rendering.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # software WebGL without the deprecation fallback
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--mute-audio",
    # a headless page counts as hidden: without these, Chromium (150) throttles its animation
    # frames and timers, and the render requests go unanswered
    "--disable-renderer-backgrounding",
    "--disable-background-timer-throttling",
    "--disable-backgrounding-occluded-windows",
)
#: Seconds to wait for the page to connect (Chromium's cold start under load is a few seconds).
CONNECT_TIMEOUT_S = 60.0
#: Seconds to wait for one rendered frame (software WebGL of a full view took 60-85 s at load 13 on
#: 2 cores), and how many frames to ask for before giving up.
RENDER_TIMEOUT_S = 90.0
RENDER_ATTEMPTS = 3
#: Seconds between the page connecting and the render request (textures such as the
#: environment map load asynchronously; geometry messages are ordered before the request).
SETTLE_S = 1.0
#: A screenshot whose pixel standard deviation is below this (0..255) counts as blank.
BLANK_STD = 2.0


@dataclass(frozen=True)
class ScreenshotOptions:
    """Size of the image (pixels) and the waits (s)."""

    width: int = 1280
    height: int = 800
    connect_timeout_s: float = CONNECT_TIMEOUT_S
    render_timeout_s: float = RENDER_TIMEOUT_S

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 16 <= v <= 4096):
                raise InputError(f"screenshot {name} must be 16..4096 pixels, got {v!r}")
        for name in ("connect_timeout_s", "render_timeout_s"):
            if not getattr(self, name) > 0:
                raise InputError(f"screenshot {name} must be > 0 s, got {getattr(self, name)!r}")


def find_browser() -> str | None:
    """The headless browser's executable, or ``None`` when there is none."""
    env = os.environ.get(BROWSER_ENV)
    if env:
        return env if shutil.which(env) else None
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def is_blank(image: np.ndarray) -> bool:
    """Whether an RGB image is one flat colour (nothing was rendered)."""
    return float(np.asarray(image, dtype=float).std()) < BLANK_STD


@contextlib.contextmanager
def headless_browser(url: str, width: int, height: int) -> Iterator[subprocess.Popen[bytes]]:
    """Headless Chromium showing ``url`` (a loopback address) for the duration of the block."""
    if not url.startswith(("http://127.0.0.1:", "http://localhost:", "http://[::1]:")):
        raise ViewerError(f"headless screenshots only open loopback addresses, not {url}")
    exe = find_browser()
    if exe is None:
        raise ViewerError(f"no headless browser for --screenshot: install Chromium (Debian: apt-get install "
                          f"chromium) or set {BROWSER_ENV} to its executable")
    profile = tempfile.mkdtemp(prefix="ahmp-chromium-")
    try:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}", url]
        logger.info("starting %s", " ".join(cmd))
        # its own process group: Chromium's helpers (zygote, GPU, renderer) stop with it, and none
        # of them still writes to the profile when it is removed
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            yield proc
        finally:
            _stop_group(proc)
    finally:
        _remove_profile(profile)


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    """Terminate the browser and every process of its group (killed after 10 s)."""
    def signal_group(sig: int) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)

    signal_group(signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        signal_group(signal.SIGKILL)
        proc.wait(timeout=10)
    signal_group(signal.SIGKILL)  # helpers that outlived the main process


def _remove_profile(profile: str) -> None:
    """Remove the browser's temporary profile; a helper process that is still exiting may add a
    file while it is removed, so retry briefly before giving up with a warning."""
    for _ in range(10):
        try:
            shutil.rmtree(profile)
            return
        except FileNotFoundError:
            return
        except OSError:
            time.sleep(0.2)
    shutil.rmtree(profile, ignore_errors=True)
    if os.path.exists(profile):
        logger.warning("could not remove the browser's temporary profile %s", profile)


def capture(viewer: Viewer, options: ScreenshotOptions) -> np.ndarray:
    """Open the viewer's page in headless Chromium and return the rendered scene (H, W, 3).

    Raises:
        ViewerError: no browser, the page did not connect, or the frame did not come in time.
    """
    quiet = logging.getLogger("websockets")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # the browser's exit drops its socket: not an error here
    try:
        with headless_browser(viewer.url, options.width, options.height) as proc:
            client = viewer.wait_for_client(options.connect_timeout_s)
            if client is None:
                code = proc.poll()
                state = f"exited with code {code}" if code is not None else "is running"
                raise ViewerError(f"the browser did not open {viewer.url} within {options.connect_timeout_s:g} s "
                                  f"(it {state})")
            _wait_for_camera(client, options.connect_timeout_s)
            time.sleep(SETTLE_S)
            return _render(viewer, client, options)
    finally:
        quiet.setLevel(level)


def _wait_for_camera(client: object, timeout_s: float) -> None:
    """Wait until the page's 3D canvas reports its camera (it is mounted and rendering)."""
    deadline = time.monotonic() + timeout_s
    camera = getattr(client, "camera", None)
    while camera is not None and time.monotonic() < deadline:
        if float(getattr(camera, "update_timestamp", 1.0)) != 0.0:
            return
        time.sleep(0.05)
    logger.info("the page's camera did not report within %.0f s; rendering anyway", timeout_s)


def _render(viewer: Viewer, client: object, options: ScreenshotOptions) -> np.ndarray:
    """Ask the browser for a frame, up to :data:`RENDER_ATTEMPTS` times (a request sent while
    the canvas is still starting can go unanswered, and a first frame can come before the
    scene); the last error or a blank frame is reported."""
    image: np.ndarray | None = None
    error = ""
    for attempt in range(1, RENDER_ATTEMPTS + 1):
        try:
            image = viewer.render(client, options.width, options.height, options.render_timeout_s)
        except Exception as exc:  # viser raises TimeoutError / RuntimeError on a lost client
            error = f"{type(exc).__name__}: {exc}"
            logger.info("render attempt %d of %d failed: %s", attempt, RENDER_ATTEMPTS, error)
            continue
        if not is_blank(image):
            return image
        logger.info("render attempt %d of %d gave a blank frame", attempt, RENDER_ATTEMPTS)
        time.sleep(SETTLE_S)
    if image is not None:
        return image  # blank: the caller reports it
    raise ViewerError(f"the browser did not render the scene in {RENDER_ATTEMPTS} attempts: {error}")


#: Legend drawn on a screenshot: font size (px), margin and swatch size (px), panel opacity (0..255).
LEGEND_FONT_PX = 15
LEGEND_MARGIN_PX = 12
LEGEND_SWATCH_PX = 14
LEGEND_PANEL_ALPHA = 215


def draw_legend(image: np.ndarray, legend: Sequence[LegendEntry]) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) with the legend in a white panel in its top-left corner
    (a colour map's entry as a gradient swatch)."""
    from PIL import Image, ImageDraw, ImageFont

    if not legend:
        return np.array(image, copy=True)
    base = Image.fromarray(np.asarray(image, dtype=np.uint8), mode="RGB").convert("RGBA")
    font = ImageFont.load_default(size=LEGEND_FONT_PX)
    probe = ImageDraw.Draw(base)
    line = LEGEND_FONT_PX + 8
    widths = [probe.textlength(e.label, font=font) for e in legend]
    m, sw = LEGEND_MARGIN_PX, LEGEND_SWATCH_PX
    panel_w = int(m + sw + 8 + max(widths) + m)
    panel_h = int(m + line * len(legend) + m - 8)
    overlay = Image.new("RGBA", base.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    draw.rounded_rectangle((m, m, m + panel_w, m + panel_h), radius=6, fill=(255, 255, 255, LEGEND_PANEL_ALPHA),
                           outline=(160, 160, 160, 255))
    for k, e in enumerate(legend):
        x, y = 2 * m, 2 * m + k * line
        if e.low is None:
            draw.rectangle((x, y, x + sw, y + sw), fill=(*e.color, 255), outline=(90, 90, 90, 255))
        else:
            for i in range(sw + 1):
                f = i / sw
                c = tuple(round(lo + f * (hi - lo)) for lo, hi in zip(e.low, e.color, strict=True))
                draw.line((x + i, y, x + i, y + sw), fill=(*c, 255))
            draw.rectangle((x, y, x + sw, y + sw), outline=(90, 90, 90, 255))
        draw.text((x + sw + 8, y + sw / 2), e.label, fill=(30, 30, 30, 255), font=font, anchor="lm")
    return np.asarray(Image.alpha_composite(base, overlay).convert("RGB"))


def write_png(image: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an RGB image as PNG."""
    from PIL import Image

    out = Path(path)
    Image.fromarray(np.asarray(image, dtype=np.uint8), mode="RGB").save(out, format="PNG")
    return out


__all__ = ["BROWSERS", "ScreenshotOptions", "capture", "draw_legend", "find_browser", "headless_browser", "is_blank", "write_png"]

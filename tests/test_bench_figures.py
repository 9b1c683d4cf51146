"""The benchmark figures' shared helper: headless, written at its resolution, always closed."""

from __future__ import annotations

from pathlib import Path

import pytest

from ahmp_ompl.bench.figures import FIGURE_DPI, saved_figure


def test_saved_figure_writes_the_png_and_closes_it(tmp_path: Path) -> None:
    """The block's drawing is written as a PNG of figsize x FIGURE_DPI pixels, and the figure
    is closed afterwards."""
    import matplotlib.pyplot as plt

    out = tmp_path / "f.png"
    with saved_figure(out, (2.0, 1.5)) as (fig, ax):
        ax.plot([0, 1], [0, 1])
        number = fig.number
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = (int.from_bytes(out.read_bytes()[16 + 4 * i:20 + 4 * i], "big") for i in (0, 1))
    assert (width, height) == (2 * FIGURE_DPI, round(1.5 * FIGURE_DPI))
    assert not plt.fignum_exists(number)


def test_saved_figure_closes_without_writing_when_the_drawing_fails(tmp_path: Path) -> None:
    """An exception in the block propagates, nothing is written and the figure is closed."""
    import matplotlib.pyplot as plt

    out = tmp_path / "f.png"
    with pytest.raises(ZeroDivisionError), saved_figure(out, (2.0, 1.5)) as (fig, _):
        number = fig.number
        _ = 1 / 0
    assert not out.exists()
    assert not plt.fignum_exists(number)

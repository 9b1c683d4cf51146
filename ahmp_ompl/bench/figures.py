"""Headless matplotlib figures for the benchmark outputs: one figure with one axes on the Agg
backend, laid out, written and closed in one place."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Resolution (dots per inch) of the benchmark figures: 6.5 x 4.2 in becomes 780 x 504 px.
FIGURE_DPI = 120


@contextlib.contextmanager
def saved_figure(path: Path, figsize: tuple[float, float]) -> Iterator[tuple[Any, Any]]:
    """``(fig, ax)`` of a new figure on matplotlib's Agg backend (no display needed); when the
    block ends the figure is laid out and written to ``path`` at :data:`FIGURE_DPI`, and it is
    closed in any case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    try:
        yield fig, ax
        fig.tight_layout()
        fig.savefig(path, dpi=FIGURE_DPI)
    finally:
        plt.close(fig)

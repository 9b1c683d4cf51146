"""Joint-trajectory figures people read: positions, velocities and accelerations per joint over
time, with the joint limits drawn and the goals marked where the trajectory stops at them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ahmp_ompl.errors import TrajectoryError

from .model import Trajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Colour of the limit lines and of the shading beyond them.
_LIMIT_COLOUR = "tab:red"
#: Colour of the goal markers and of the vertical lines at the goals' times.
_GOAL_COLOUR = "black"
#: Fraction of a panel's range added above and below the data and limits.
_MARGIN = 0.08


@dataclass(frozen=True)
class PlotMarkers:
    """What is drawn on top of the curves of :func:`plot_trajectories` (all optional).

    Attributes:
        position_limits: (lower, upper) per joint, rad or m (±inf: not drawn).
        velocity_limits: per joint, rad/s or m/s, drawn at ±limit.
        acceleration_limits: per joint, rad/s² or m/s², drawn at ±limit.
        goals: (time in s, configuration) of each goal the trajectory reaches (stops at).
        units: position unit per joint (``"rad"`` or ``"m"``); default ``"rad"`` for every joint.
    """

    position_limits: tuple[ArrayLike, ArrayLike] | None = None
    velocity_limits: ArrayLike | None = None
    acceleration_limits: ArrayLike | float | None = None
    goals: Sequence[tuple[float, ArrayLike]] = field(default_factory=tuple)
    units: Sequence[str] | None = None


def _per_joint(value: ArrayLike | float | None, dof: int, what: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.broadcast_to(np.asarray(value, dtype=float).ravel(), (dof,)) if np.size(value) == 1 else np.asarray(value, dtype=float).ravel()
    if arr.size != dof:
        raise TrajectoryError(f"got {arr.size} {what} for {dof} joints")
    return np.asarray(arr)


def _draw_band(ax: object, lo: float, hi: float, label: str | None) -> None:
    """Dashed limit lines at ``lo`` and ``hi`` (finite ones only)."""
    for k, y in enumerate((lo, hi)):
        if np.isfinite(y):
            ax.axhline(y, color=_LIMIT_COLOUR, ls="--", lw=1.0, label=label if k == 0 else None)  # type: ignore[attr-defined]


def plot_trajectories(
    trajs: Mapping[str, Trajectory],
    path_png: str | Path,
    rate_hz: float = 100.0,
    units: Sequence[str] | None = None,
    markers: PlotMarkers | None = None,
) -> Path:
    """Write :func:`trajectory_figure` to ``path_png`` (format from the extension); returns it."""
    fig = trajectory_figure(trajs, rate_hz, units, markers)
    out = Path(path_png)
    fig.savefig(out, dpi=110)
    return out


def trajectory_figure(
    trajs: Mapping[str, Trajectory],
    rate_hz: float = 100.0,
    units: Sequence[str] | None = None,
    markers: PlotMarkers | None = None,
) -> Figure:
    """Positions, velocities and accelerations per joint over time, trajectories overlaid.

    One row per joint (like the joint-trajectory figure of the AHMP paper), three columns:
    position, velocity, acceleration. With ``markers`` the limits are drawn as dashed red lines
    (position limits, ±velocity and ±acceleration limits) and each goal as a black dot at its
    time and value, with a dotted vertical line at the time the trajectory stops there. Uses the
    Agg canvas directly (no pyplot, no global backend change). All trajectories must have the
    same joints. ``units`` (or ``markers.units``) gives each joint's position unit (default
    ``"rad"``; ``"m"`` for a prismatic joint).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    if not trajs:
        raise TrajectoryError("no trajectories to plot")
    first = next(iter(trajs.values()))
    names = first.joint_names
    for label, tr in trajs.items():
        if tr.joint_names != names:
            raise TrajectoryError(
                f"trajectory {label!r} has joints {', '.join(tr.joint_names)}; "
                f"expected {', '.join(names)}"
            )
    mk = markers or PlotMarkers()
    chosen = units if units is not None else mk.units
    unit_list = ["rad"] * len(names) if chosen is None else [str(u) for u in chosen]
    if len(unit_list) != len(names):
        raise TrajectoryError(f"got {len(unit_list)} units for {len(names)} joints")
    dof = len(names)
    vlim = _per_joint(mk.velocity_limits, dof, "velocity limits")
    alim = _per_joint(mk.acceleration_limits, dof, "acceleration limits")
    plim = None
    if mk.position_limits is not None:
        lo, hi = mk.position_limits
        plim = (_per_joint(lo, dof, "lower limits"), _per_joint(hi, dof, "upper limits"))

    height = 1.2 + 1.9 * dof
    fig = MplFigure(figsize=(13.0, height))  # fixed margins: a constrained layout doubles the drawing time
    fig.subplots_adjust(left=0.075, right=0.99, top=1.0 - 0.35 / height, bottom=0.55 / height, wspace=0.25, hspace=0.12)
    FigureCanvasAgg(fig)
    axes = fig.subplots(dof, 3, squeeze=False, sharex=True)
    for label, tr in trajs.items():
        times, pos, vel, acc = tr.sample_uniform(rate_hz)
        for j in range(dof):
            axes[j, 0].plot(times, pos[:, j], label=label)
            axes[j, 1].plot(times, vel[:, j], label=label)
            axes[j, 2].plot(times, acc[:, j], label=label)
    for j, name in enumerate(names):
        u = unit_list[j]
        axes[j, 0].set_ylabel(f"{name}\n[{u}]")
        axes[j, 1].set_ylabel(f"[{u}/s]")
        axes[j, 2].set_ylabel(f"[{u}/s²]")
        first_row = j == 0
        if plim is not None and plim[0] is not None and plim[1] is not None:
            _draw_band(axes[j, 0], float(plim[0][j]), float(plim[1][j]), "limit" if first_row else None)
        if vlim is not None:
            _draw_band(axes[j, 1], -float(vlim[j]), float(vlim[j]), "limit" if first_row else None)
        if alim is not None:
            _draw_band(axes[j, 2], -float(alim[j]), float(alim[j]), "limit" if first_row else None)
        for n, (t_goal, q_goal) in enumerate(mk.goals):
            q = np.asarray(q_goal, dtype=float).ravel()
            for ax in axes[j]:
                ax.axvline(float(t_goal), color=_GOAL_COLOUR, ls=":", lw=0.8)
            axes[j, 0].plot([float(t_goal)], [float(q[j])], "o", color=_GOAL_COLOUR, ms=5,
                            label="goal" if first_row and n == 0 else None)
            if first_row:
                axes[j, 0].annotate(f"g{n + 1}", (float(t_goal), float(q[j])), textcoords="offset points",
                                    xytext=(3, 4), fontsize="small")
        for ax in axes[j]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("Joint positions")
    axes[0, 1].set_title("Joint velocities")
    axes[0, 2].set_title("Joint accelerations")
    for k in range(3):
        axes[-1, k].set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize="small")
    return fig

"""Sweep figures: a metric over one axis (lines) or two (a heat map).

Axes beyond the plotted ones are reduced by their worst case (the maximum of
the metric), which the title says; invalid and unstable designs are blank.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, log_scale
from stagedecouple.figures.style import LEGEND_FONTSIZE, axis_label, legend_label
from stagedecouple.studies.sweep import Axis, Rows

_UNIT_LABELS = {
    "cutoff": axis_label("Cutoff", "Hz"), "lfx": axis_label("L_fx", "m"),
    "low": axis_label("Low height", "m"), "high": axis_label("High height", "m"),
    "payload_kg": axis_label("Payload", "kg"),
    "pole_hz": axis_label("Closed-loop poles", "Hz"),
}

_METRIC_LABELS = {
    "peak_theta_error_urad": axis_label("Peak |θ_y error|", "µrad"),
    "x_final_um": axis_label("Final x_m", "µm"),
    "x_overshoot_percent": axis_label("x overshoot", "%"),
    "settling_time_s": axis_label("Settling time (±2 %)", "s"),
    "peak_f_x1_n": axis_label("Peak f_x1", "N"),
    "peak_f_x2_n": axis_label("Peak f_x2", "N"),
    "peak_motor_force_n": axis_label("Peak motor force", "N"),
    "peak_torque_nm": axis_label("Peak τ_y", "N·m"),
    "peak_g21_rad_per_n": axis_label("Peak |g21|", "rad/N"),
}
"""The words and unit of each metric of :data:`stagedecouple.loop.batch.METRICS`."""


def _label(name: str) -> str:
    return _UNIT_LABELS.get(name, name)


def _words(name: str) -> str:
    """An axis's words without its unit, for a title: ``cutoff``, ``closed-loop poles``."""
    words = _label(name).split(" [")[0]
    return words[:1].lower() + words[1:]


def metric_label(metric: str) -> str:
    """The axis label of a sweep metric: its words and its unit in brackets.

    Parameters
    ----------
    metric : str
        A column of the sweep table, its unit in its name.

    Examples
    --------
    >>> print(metric_label("peak_theta_error_urad"))
    Peak |$\\theta_y$ error| [µrad]
    >>> metric_label("something_new")
    'something_new'
    """
    return _METRIC_LABELS.get(metric, metric)


def sweep_figure(
    rows: Rows, axes: Sequence[Axis], metric: str, plot_axes: Sequence[str] | None = None
) -> tuple[Figure, FigureData]:
    """``metric`` over one or two of the sweep's axes (the rest: their worst case).

    Parameters
    ----------
    rows : dict of str to ndarray
        The sweep table's columns (:data:`stagedecouple.studies.sweep.Rows`).
    axes : sequence of Axis
        The swept axes, in the table's grid order.
    metric : str
        The column to draw (its unit is in its name, e.g. ``_urad``).
    plot_axes : sequence of str, optional
        One or two axis names to draw over; by default the first two axes.

    Examples
    --------
    >>> from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk
    >>> spec = SweepSpec((parse_axis("cutoff=5:40:4"), parse_axis("pole_hz=15:25:3")))
    >>> fig, data = sweep_figure(run_chunk(spec, 0), spec.axes, "peak_theta_error_urad")
    >>> data.columns[:2]
    ('cutoff', 'pole_hz')
    """
    if metric not in rows:
        raise InputError(f"--plot {metric}: not a column of the sweep table "
                         f"({', '.join(sorted(rows))})")
    names = [a.name for a in axes]
    chosen = list(plot_axes) if plot_axes else names[:2]
    if not 1 <= len(chosen) <= 2 or any(c not in names for c in chosen):
        raise InputError(f"--plot-axes must name one or two of the swept axes ({', '.join(names)})")
    shape = tuple(a.count for a in axes)
    if rows["design"].size != int(np.prod(shape)):
        raise InputError("the sweep table does not hold the whole grid")
    value = np.full(shape, np.nan)
    ok = (rows["valid"] > 0) & (rows["stable"] > 0)
    value.reshape(-1)[rows["design"]] = np.where(ok, rows[metric], np.nan)
    keep = [names.index(c) for c in chosen]
    others = tuple(i for i in range(len(axes)) if i not in keep)
    with np.errstate(all="ignore"):
        reduced = np.nanmax(value, axis=others) if others else value
    if keep != sorted(keep):
        reduced = reduced.T
    words = metric_label(metric).split(" [")[0]
    title = f"{words} over {' and '.join(_words(c) for c in chosen)}"
    if others:
        title += f" (worst case over {', '.join(_words(names[i]) for i in others)})"
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    x = axes[keep[0]].values
    columns: dict[str, np.ndarray] = {}
    if len(keep) == 1:
        ax.plot(x, reduced, marker=".")
        ax.set_xlabel(_label(chosen[0]))
        ax.set_ylabel(metric_label(metric))
        ax.grid(True, alpha=0.4)
        columns = {chosen[0]: x, metric: reduced}
    else:
        y = axes[keep[1]].values
        mesh = ax.pcolormesh(x, y, reduced.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=metric_label(metric))
        ax.set_xlabel(_label(chosen[0]))
        ax.set_ylabel(_label(chosen[1]))
        gx, gy = np.meshgrid(x, y, indexing="ij")
        columns = {chosen[0]: gx.ravel(), chosen[1]: gy.ravel(), metric: reduced.ravel()}
        if np.isfinite(reduced).any():
            i, j = np.unravel_index(np.nanargmin(reduced), reduced.shape)
            ax.plot(x[i], y[j], marker="*", color="w", markersize=12, markeredgecolor="k",
                    label=legend_label(f"best {reduced[i, j]:.4g}"))
            ax.legend(loc="best", fontsize=LEGEND_FONTSIZE)
    for name, axis in zip(chosen, keep, strict=True):
        if axes[axis].log:
            log_scale(ax, "x" if name == chosen[0] else "y")
    ax.set_title(title, fontsize="medium")
    return fig, FigureData.from_columns(columns)

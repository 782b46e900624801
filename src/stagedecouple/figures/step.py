"""Time-domain figures: Fig. 10 (θ_y of the step test for each drive) and one step test in full.

Like :mod:`stagedecouple.figures.frequency`, each function takes results and returns a
matplotlib :class:`~matplotlib.figure.Figure` with the :class:`FigureData`
behind it; nothing here computes a response. Plots use µm, µrad, N and N·m;
the CSV keeps SI units.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, column_slug
from stagedecouple.figures.style import (
    LEGEND_FONTSIZE,
    axis_label,
    drive_styles,
    legend_label,
    outside_legend,
)
from stagedecouple.loop.timeresp import StepResponse


def figure10(
    responses: Sequence[StepResponse],
    *,
    title: str | None = None,
    t_max_s: float | None = 0.12,
) -> tuple[Figure, FigureData]:
    """Fig. 10: θ_y(t) of the x step test, one line per drive (each drive's own style).

    The time axis ends at ``t_max_s`` (0.12 s, where the action is over) unless
    ``None`` asks for the whole simulated window; the CSV always holds it all. The
    legend is under the axes, off the data.

    Parameters
    ----------
    responses : sequence of StepResponse
        The x step tests, one line per drive.
    title : str, optional
        The axes title; by default one naming the step size (µm).
    t_max_s : float or None, optional
        The end of the time axis, s (default 0.12); None for the full window.

    Examples
    --------
    >>> from stagedecouple.studies.paper import table2
    >>> from stagedecouple.model.parameters import StageParameters
    >>> fig, data = figure10(table2(StageParameters()).responses)
    >>> len(fig.legends[0].get_texts()), data.columns[0], float(fig.axes[0].get_xlim()[1])
    (6, 'time_s', 0.12)
    """
    if not responses:
        raise InputError("figure 10 needs at least one step response")
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    columns: dict[str, np.ndarray] = {"time_s": responses[0].time_s}
    styles = drive_styles([r.kind for r in responses], len(responses),
                          [r.label for r in responses])
    for r, style in zip(responses, styles, strict=True):
        ax.plot(r.time_s, r.signals["theta_y"] * 1e6, label=legend_label(r.label),
                **style)
        if r.time_s.shape == responses[0].time_s.shape:
            columns[f"theta_y_{column_slug(r.label)}_rad"] = r.signals["theta_y"]
    ax.axhline(0.0, color="0.6", lw=0.8)
    end = float(max(r.time_s[-1] for r in responses))
    if t_max_s is not None:
        end = min(end, float(t_max_s))
    ax.set_xlim(0.0, end)
    ax.set_xlabel(axis_label("Time", "s"))
    ax.set_ylabel(axis_label("θ_y", "µrad"))
    step_um = responses[0].step_m * 1e6
    ax.set_title(title or rf"$\theta_y$ during a {step_um:g} µm step in $x^*$ (Fig. 9 loop)")
    ax.grid(True, alpha=0.4)
    outside_legend(fig, ncols=2 if len(responses) > 3 else len(responses))
    return fig, FigureData.from_columns(columns)


def step_figure(response: StepResponse) -> tuple[Figure, FigureData]:
    """One step test: x_m, θ_y, the two motor forces and the torque over time.

    Parameters
    ----------
    response : StepResponse
        One step test (SI signals over time in s).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.loop.timeresp import loop_step_response
    >>> fig, data = step_figure(loop_step_response(closed_loop(StageParameters(), Hybrid())))
    >>> len(fig.axes)
    3
    """
    r = response
    t = r.time_s
    fig = Figure(figsize=(7.5, 7.0), layout="constrained")
    ax_x, ax_t, ax_f = fig.subplots(3, 1, sharex=True)
    ax_x.plot(t, r.signals["x_m"] * 1e6, label=r"$x_m$")
    ax_x.axhline(r.step_m * 1e6, color="0.5", ls=":", label=r"$x^*$")
    ax_x.set_ylabel(r"$x_m$ [µm]")
    ax_t.plot(t, r.signals["theta_y"] * 1e6, color="C3")
    ax_t.set_ylabel(r"$\theta_y$ [µrad]")
    ax_f.plot(t, r.signals["f_x1"], label=r"$f_{x1}$ [N]")
    ax_f.plot(t, r.signals["f_x2"], label=r"$f_{x2}$ [N]")
    ax_f.plot(t, r.signals["tau_y"], label=r"$\tau_y$ [N·m]")
    ax_f.set_ylabel("Force [N], torque [N·m]")
    ax_f.set_xlabel(axis_label("Time", "s"))
    for ax in (ax_x, ax_t, ax_f):
        ax.grid(True, alpha=0.4)
    ax_x.legend(fontsize=LEGEND_FONTSIZE)
    ax_f.legend(fontsize=LEGEND_FONTSIZE)
    m = r.metrics
    peak = "unstable" if m.peak_theta_error_urad is None else f"{m.peak_theta_error_urad:.1f} µrad"
    fig.suptitle(legend_label(f"Step test, {r.label}: peak |θ_y error| {peak}"))
    names, values = r.to_rows()
    return fig, FigureData(tuple(names), values)

"""Loop-analysis figures: sensitivities of the two SISO loops, and the x/θ_y interaction.

Like :mod:`stagedecouple.figures.frequency`, each function takes results (here
:class:`~stagedecouple.loop.analysis.LoopAnalysis` objects from
:func:`stagedecouple.loop.analysis.loop_analysis`) and returns a matplotlib
:class:`~matplotlib.figure.Figure` with the :class:`~stagedecouple.figures.base.FigureData`
behind it; nothing here computes a response. Magnitudes are in dB in the plots
(except the log-log interaction plot, which is linear on a log axis) and linear in
the CSV; frequencies are in Hz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DriveKind
from stagedecouple.errors import InputError
from stagedecouple.figures.base import (
    FigureData,
    decibels,
    log_scale,
    minor_log_grid,
    style_frequency_axis,
    unique_slugs,
)
from stagedecouple.figures.style import LEGEND_FONTSIZE, drive_styles, legend_label
from stagedecouple.loop.analysis import LoopAnalysis, SisoLoop
from stagedecouple.loop.margins import Margins

__all__ = ["interaction_figure", "sensitivity_figure"]

_LOOP_TITLES = {"x": r"$x$ loop, $L_x = g_{11} c_1$", "theta_y": r"$\theta_y$ loop, "
                r"$L_\theta = g_{22} c_2$"}
_DB_FLOOR = -60.0
"""Lowest magnitude shown on the |S|, |T| panels, dB (the interesting part is near 0 dB)."""


def _check(analyses: Sequence[LoopAnalysis], what: str) -> FloatArray:
    """The common frequency grid of the analyses (they must share one, for the CSV)."""
    if len(analyses) == 0:
        raise InputError(f"the {what} figure needs at least one loop analysis")
    f = analyses[0].frequency_hz
    for a in analyses[1:]:
        if a.frequency_hz.shape != f.shape or not np.array_equal(a.frequency_hz, f):
            raise InputError(
                f"the {what} figure needs every analysis on the same frequency grid; "
                f"{a.label!r} differs from {analyses[0].label!r}"
            )
    return f


def _margin_text(m: Margins) -> str:
    pm = "PM ∞" if math.isinf(m.phase_margin_deg) else f"PM {m.phase_margin_deg:.1f}°"
    return f"{pm}, MM {m.modulus_margin:.2f} (|S|max {20 * math.log10(m.peak_sensitivity):.1f} dB)"


def _coinciding(loops: Sequence[SisoLoop]) -> list[list[int]]:
    """Indices of the loops grouped by equal loop gain (to within 1e-9 relative) and equal
    margins as printed: the θ_y loop, for one, is the same for every drive (no split of
    ``f_x`` enters ``g22``)."""
    groups: list[list[int]] = []
    for i, loop in enumerate(loops):
        for group in groups:
            ref = loops[group[0]]
            if (_margin_text(ref.margins) == _margin_text(loop.margins)
                    and np.allclose(ref.loop_gain, loop.loop_gain, rtol=1e-9, atol=0.0)):
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def _style_log_y(ax: Axes) -> None:
    log_scale(ax, "y")
    minor_log_grid(ax, "y")


def sensitivity_figure(
    analyses: Sequence[LoopAnalysis], kinds: Sequence[DriveKind] | None = None
) -> tuple[Figure, FigureData]:
    r"""|S| and |T| of the x and θ_y loops of Fig. 9, one line style per drive.

    A 2×2 grid: columns the x loop (``L_x = g11 c1``) and the θ_y loop
    (``L_θ = g22 c2``), rows the sensitivity ``|S| = |1/(1 + L)|`` and the complementary
    sensitivity ``|T| = |L/(1 + L)|``, in dB over Hz (log axis), each loop with the other
    open. ``fig.axes`` is ``[|S_x|, |S_θ|, |T_x|, |T_θ|]``. Each |S| panel has a legend
    giving, per drive, that loop's phase margin (PM), modulus margin
    (MM ``= min |1 + L| = 1/‖S‖∞``) and the peak ``|S|`` in dB (all from the loop's state
    space, :attr:`LoopAnalysis.x` ``.margins``); the peak of ``|S|`` on the grid is marked
    with a dot. Drives whose loop is the same (the θ_y loop is the same for every drive,
    since no split of ``f_x`` touches ``g22``) are drawn as one dark grey line with one
    legend entry, "all drives (identical)". The panels show −60 dB and above.

    Parameters
    ----------
    analyses : sequence of LoopAnalysis
        One per drive, all on the same frequency grid.
    kinds : sequence of DriveKind, optional
        The kind of each drive, for the line styles (hybrids black, dashed); all
        styled as fixed heights if not given.

    Returns
    -------
    fig : matplotlib.figure.Figure
    data : FigureData
        ``frequency_hz``, then per drive (slug of its label) ``S_x_<slug>_mag``,
        ``T_x_<slug>_mag``, ``S_theta_y_<slug>_mag``, ``T_theta_y_<slug>_mag``: linear,
        dimensionless magnitudes.

    Raises
    ------
    InputError
        No analyses, or analyses on different grids.

    Examples
    --------
    >>> import numpy as np
    >>> from stagedecouple.loop.analysis import loop_analysis
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> from stagedecouple.model.parameters import StageParameters
    >>> f = np.logspace(-1, 3, 81)
    >>> a = [loop_analysis(StageParameters(), d, f) for d in (FixedHeight("cor"), Hybrid())]
    >>> fig, data = sensitivity_figure(a)
    >>> len(fig.axes), data.columns[:3]
    (4, ('frequency_hz', 'S_x_CoR_mag', 'T_x_CoR_mag'))
    >>> fig.axes[2].get_legend().get_texts()[0].get_text()   # under the column's |T|
    'CoR: PM 54.3°, MM 0.80 (|S|max 2.0 dB)'
    """
    f = _check(analyses, "sensitivity")
    labels = [a.label for a in analyses]
    slugs = unique_slugs(labels)
    styles = drive_styles(kinds, len(analyses), labels)
    fig = Figure(figsize=(12.0, 7.6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey="row")
    columns: dict[str, FloatArray] = {"frequency_hz": f}
    lowest = 0.0
    for k, name in enumerate(("x", "theta_y")):
        ax_s, ax_t = axes[0, k], axes[1, k]
        handles: list[Line2D] = []
        loops = [a.loops[k] for a in analyses]
        for group in _coinciding(loops):
            first = loops[group[0]]
            if len(group) == 1:
                style, who = styles[group[0]], legend_label(labels[group[0]])
            else:
                style = {"color": "0.15", "linestyle": "-", "linewidth": 1.5}
                who = ("all drives" if len(group) == len(loops)
                       else " = ".join(legend_label(labels[i]) for i in group)) + " (identical)"
            s_db = decibels(first.sensitivity)
            t_db = decibels(first.complementary_sensitivity)
            (line,) = ax_s.plot(f, s_db, label=f"{who}: {_margin_text(first.margins)}",
                                **style)
            ax_t.plot(f, t_db, label=who, **style)
            i = int(np.argmax(s_db))
            ax_s.plot(f[i], s_db[i], "o", color=line.get_color(), markersize=4)
            handles.append(line)
            lowest = min(lowest, float(np.nanmin(s_db)), float(np.nanmin(t_db)))
        for loop, slug in zip(loops, slugs, strict=True):
            columns[f"S_{name}_{slug}_mag"] = np.abs(loop.sensitivity)
            columns[f"T_{name}_{slug}_mag"] = np.abs(loop.complementary_sensitivity)
        ax_s.set_title(_LOOP_TITLES[name])
        # under the column, off the curves (inside, the margins' text covered |S|)
        ax_t.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                    fontsize=LEGEND_FONTSIZE, title="drive: margins of this loop",
                    title_fontsize=LEGEND_FONTSIZE)
        ax_s.set_ylabel(r"$|S| = |1/(1+L)|$ [dB]")
        ax_t.set_ylabel(r"$|T| = |L/(1+L)|$ [dB]")
        ax_t.set_xlabel("Frequency [Hz]")
        for ax in (ax_s, ax_t):
            style_frequency_axis(ax)
            ax.axhline(0.0, color="0.35", linewidth=0.9, zorder=1)
            ax.set_xlim(float(f[0]), float(f[-1]))
    bottom = max(_DB_FLOOR, 10.0 * math.floor(lowest / 10.0))
    for row in range(2):
        axes[row, 0].set_ylim(bottom=bottom, top=10.0)
    fig.suptitle("Sensitivity and complementary sensitivity of the Fig. 9 loops "
                 "(each loop with the other open)")
    return fig, FigureData.from_columns(columns)


def interaction_figure(
    analyses: Sequence[LoopAnalysis], kinds: Sequence[DriveKind] | None = None
) -> tuple[Figure, FigureData]:
    r"""The x/θ_y interaction over frequency, in two scale-free measures, log-log.

    Top panel: ``|λ11 − 1|`` (``= |λ12|``), the deviation of the relative gain of the x
    loop from 1 (0 for a decoupled plant). Bottom panel: the scaled Gershgorin ratio
    ``√(δ1 δ2) = √(|g21| |g12| / (|g11| |g22|))``, where ``δ1 = |g21|/|g11|`` (rad/m) and
    ``δ2 = |g12|/|g22|`` (m/rad) are the column dominance ratios. Each ``δ`` alone
    depends on the units of x and θ_y (in mm and µrad ``δ1`` is 10³ larger), their
    product does not; and for a 2×2 plant ``√(δ1 δ2)`` is the dominance ratio of both
    columns under the best diagonal scaling of the outputs, so the line at 1 means
    something: below it some choice of units makes the plant diagonally dominant at
    that frequency (both Gershgorin discs exclude the origin). Both measures are
    independent of units and of the diagonal controller. One line style per drive
    (by kind), one legend (top panel); ``fig.axes`` is ``[rga, dominance]``.

    Parameters
    ----------
    analyses : sequence of LoopAnalysis
        One per drive, all on the same frequency grid.
    kinds : sequence of DriveKind, optional
        The kind of each drive, for the line styles; all fixed heights if not given.

    Returns
    -------
    fig : matplotlib.figure.Figure
    data : FigureData
        ``frequency_hz``, then per drive ``rga11_minus_1_<slug>_abs``,
        ``scaled_dominance_<slug>`` (both dimensionless) and ``delta1_<slug>_rad_per_m``.

    Raises
    ------
    InputError
        No analyses, or analyses on different grids.

    Examples
    --------
    >>> import numpy as np
    >>> from stagedecouple.loop.analysis import loop_analysis
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.model.parameters import StageParameters
    >>> f = np.logspace(0, 3, 61)
    >>> a = [loop_analysis(StageParameters(), FixedHeight(h), f) for h in (0.0, -0.051)]
    >>> fig, data = interaction_figure(a)
    >>> len(fig.axes), data.columns[1:3]
    (2, ('rga11_minus_1_L_fx_0.0_mm_abs', 'scaled_dominance_L_fx_0.0_mm'))
    >>> [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    ['$L_{fx}$ = 0.0 mm', '$L_{fx}$ = −51.0 mm']
    """
    f = _check(analyses, "interaction")
    labels = [a.label for a in analyses]
    slugs = unique_slugs(labels)
    styles = drive_styles(kinds, len(analyses), labels)
    fig = Figure(figsize=(8.0, 7.4), layout="constrained")
    ax_rga, ax_dom = fig.subplots(2, 1, sharex=True)
    columns: dict[str, FloatArray] = {"frequency_hz": f}
    for a, slug, style in zip(analyses, slugs, styles, strict=True):
        deviation = np.abs(a.rga_11 - 1.0)
        scaled = scaled_dominance(a)
        ax_rga.plot(f, deviation, label=legend_label(a.label), **style)
        ax_dom.plot(f, scaled, label=legend_label(a.label), **style)
        columns[f"rga11_minus_1_{slug}_abs"] = deviation
        columns[f"scaled_dominance_{slug}"] = scaled
        columns[f"delta1_{slug}_rad_per_m"] = np.asarray(a.column_dominance[0], dtype=float)
    ax_dom.axhline(1.0, color="tab:red", linewidth=1.1, linestyle=":", zorder=1)
    ax_dom.annotate(r"$\sqrt{\delta_1\delta_2} = 1$: above it no choice of units makes the "
                    "plant diagonally dominant", xy=(0.01, 1.0),
                    xycoords=("axes fraction", "data"), xytext=(0, 3),
                    textcoords="offset points", fontsize="small", color="tab:red")
    ax_rga.set_title(r"Relative gain: $|\lambda_{11} - 1| = |\lambda_{12}|$, "
                     r"$\lambda_{11} = g_{11}g_{22}/(g_{11}g_{22} - g_{12}g_{21})$")
    ax_rga.set_ylabel(r"$|\lambda_{11} - 1|$ [–]")
    ax_dom.set_title(r"Scaled Gershgorin ratio $\sqrt{\delta_1\delta_2} = "
                     r"\sqrt{|g_{21}||g_{12}|\,/\,(|g_{11}||g_{22}|)}$ (unit free)")
    ax_dom.set_ylabel(r"$\sqrt{\delta_1\delta_2}$ [–]")
    ax_dom.set_xlabel("Frequency [Hz]")
    for ax in (ax_rga, ax_dom):
        style_frequency_axis(ax)
        _style_log_y(ax)
        ax.set_xlim(float(f[0]), float(f[-1]))
    ax_rga.tick_params(labelbottom=False)
    ax_rga.legend(loc="best", fontsize=LEGEND_FONTSIZE, framealpha=0.9)
    fig.suptitle(r"Interaction between the $x$ and $\theta_y$ loops")
    return fig, FigureData.from_columns(columns)


def scaled_dominance(analysis: LoopAnalysis) -> FloatArray:
    r"""``√(δ1 δ2)`` over frequency: the unit-free Gershgorin ratio of the 2×2 plant.

    ``δ1 δ2 = |g21 g12| / |g11 g22|`` does not change when x or θ_y (or f_x, τ_y) are
    measured in other units, and ``√(δ1 δ2)`` is what both column ratios become under
    the output scaling that makes them equal (the best diagonal scaling).

    Parameters
    ----------
    analysis : LoopAnalysis
        The loop analysis of one drive.

    Examples
    --------
    >>> import numpy as np
    >>> from stagedecouple.loop.analysis import loop_analysis
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.model.parameters import StageParameters
    >>> a = loop_analysis(StageParameters(), FixedHeight("cor"), [1.0, 10.0])
    >>> d = a.column_dominance
    >>> bool(np.allclose(scaled_dominance(a) ** 2, d[0] * d[1]))
    True
    """
    d = np.asarray(analysis.column_dominance, dtype=float)
    return np.asarray(np.sqrt(d[0] * d[1]), dtype=float)

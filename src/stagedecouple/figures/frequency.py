"""Matplotlib figures of the paper, and the data behind them as CSV.

Every function here takes results (or the parameters to compute them) and
returns a :class:`matplotlib.figure.Figure` together with a
:class:`~stagedecouple.figures.base.FigureData`, the numbers drawn, as named
columns (:func:`~stagedecouple.figures.base.save_figure` writes both). Figures are built
as plain ``Figure`` objects, never through :mod:`matplotlib.pyplot`, so no
global state is touched: they are safe in tests, threads and servers, and
nothing is ever shown on screen. PNG output goes through matplotlib's Agg
renderer.

Bode plots follow the paper: frequency in Hz on a log axis, magnitude in dB
(``20 log10 |g|`` relative to one SI unit of the transfer function, e.g.
"dB re 1 rad/N") and phase in degrees unwrapped along frequency, one branch a
curve starting in (−180°, 180°] at the low end, on every figure, model or measured
(:mod:`stagedecouple.figures.style` holds the shared conventions: one style a drive,
mathtext labels, legends, phase). The CSV files keep the *linear* magnitude in SI
units (so nothing is lost to rounding or logarithms) and the phase drawn, in
degrees. Measured FRFs get a coherence panel under each entry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import ENTRY_SIGNALS
from stagedecouple.figures.base import (
    FigureData,
    decibels,
    style_frequency_axis,
    unique_slugs,
)
from stagedecouple.figures.style import (
    LEGEND_FONTSIZE,
    MODEL_STYLE,
    drive_styles,
    legend_label,
    measured_styles,
    outside_legend,
    phase_axis,
    unwrapped_phase_deg,
)
from stagedecouple.loop.frequency import (
    INPUTS,
    OUTPUTS,
    UNITS,
    FrequencyResponse,
    as_frequencies,
    drive_frequency_response,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

FIGURE6_HEIGHTS = (0.021, 0.0, -0.033, -0.051, -0.078)
"""The virtual actuation heights L_fx of Fig. 6, in metres."""

FIGURE8_HEIGHTS = (0.0, -0.015, -0.033, -0.051)
"""The fixed virtual actuation heights L_fx of Fig. 8, in metres."""

FIGURE8_HYBRID = (0.0, -0.051)
"""The (low, high) heights of the hybrid drive of Fig. 8 for Table I, in metres; the
figures use the stage's own CoG (``L_g2``) as the high one."""

ENTRIES = ("g11", "g12", "g21", "g22")

_SIGNALS = {
    "g11": (r"x_m", r"f_x"),
    "g12": (r"x_m", r"\tau_y"),
    "g21": (r"\theta_y", r"f_x"),
    "g22": (r"\theta_y", r"\tau_y"),
}
_CSV_UNITS = {
    "g11": "m_per_N",
    "g12": "m_per_Nm",
    "g21": "rad_per_N",
    "g22": "rad_per_Nm",
}
_PANEL_LETTER = {"g11": "a", "g12": "b", "g21": "c", "g22": "d"}  # as in Fig. 8
_DEFAULT_FREQUENCIES = (1.0, 1000.0, 1000)  # Hz, Hz, points


def magnitude_column(entry: str, slug: str) -> str:
    """The CSV column of the linear magnitude of ``entry`` for the design ``slug``.

    Parameters
    ----------
    entry : str
        ``"g11"``, ``"g12"``, ``"g21"`` or ``"g22"``; the column's unit is that
        entry's SI unit.
    slug : str
        The design's :func:`~stagedecouple.figures.base.column_slug`.

    Examples
    --------
    >>> magnitude_column("g21", "L_fx_0_m")
    'g21_L_fx_0_m_mag_rad_per_N'
    """
    return f"{entry}_{slug}_mag_{_CSV_UNITS[entry]}"


def phase_column(entry: str, slug: str) -> str:
    """The CSV column of the (unwrapped) phase of ``entry`` for the design ``slug``.

    Parameters
    ----------
    entry : str
        ``"g11"``, ``"g12"``, ``"g21"`` or ``"g22"``.
    slug : str
        The design's :func:`~stagedecouple.figures.base.column_slug`.

    Examples
    --------
    >>> phase_column("g21", "L_fx_0_m")
    'g21_L_fx_0_m_phase_deg'
    """
    return f"{entry}_{slug}_phase_deg"


def _magnitude_label(entry: str) -> str:
    return f"Magnitude [dB re 1 {UNITS[entry]}]"


def _panel_title(entry: str, lettered: bool) -> str:
    out, inp = _SIGNALS[entry]
    name = f"$g_{{{entry[1:]}}} = {out}/{inp}$"
    return f"({_PANEL_LETTER[entry]}) {name}" if lettered else name


def bode_figure(
    response: FrequencyResponse,
    *,
    entries: Sequence[str] = ENTRIES,
    title: str | None = None,
    coherence: ArrayLike | None = None,
    measured: bool = False,
    phase_reference: FrequencyResponse | None = None,
) -> tuple[Figure, FigureData]:
    """Bode plots of some entries of a batched frequency response, one line per design.

    Each entry gets a magnitude panel (dB re 1 SI unit over Hz, log axis) with
    a phase panel below it (degrees, unwrapped along frequency: one branch a curve,
    starting in (−180°, 180°]; ticks on multiples of 90°), sharing the frequency
    axis, and with ``coherence`` a third panel, the coherence γ² in [0, 1]. One entry
    is drawn in one column; several are arranged two per row, in the given order
    (the default order ``g11, g12, g21, g22`` lays them out as the 2×2 matrix, like
    Fig. 8 (a)–(d)).
    ``fig.axes`` holds, for each entry in turn, its magnitude axes, its phase
    axes and (with coherence) its coherence axes. Lines are styled by the drive
    kind and label (:func:`~stagedecouple.figures.style.drive_styles`: one drive, one
    style in every figure), or as measurements with ``measured``.

    Parameters
    ----------
    response : FrequencyResponse
        The responses to draw (:func:`stagedecouple.loop.frequency.drive_frequency_response`).
    entries : sequence of str
        Which transfer functions: any of ``"g11"``, ``"g12"``, ``"g21"``, ``"g22"``.
    title : str, optional
        The figure title.
    coherence : array_like, shape (N, 2, 2, F), optional
        The coherence of each design's entries, drawn under each entry.
    measured : bool, optional
        Draw the lines as measurements (a colour each, open circles) rather than
        by drive kind.
    phase_reference : FrequencyResponse, optional
        The same designs at the same frequencies (the model of a measurement): each
        phase sample is drawn on the branch of this response's unwrapped phase.

    Returns
    -------
    fig : matplotlib.figure.Figure
    data : FigureData
        ``frequency_hz``, then for each entry and design the linear magnitude
        (SI units) and the phase drawn (degrees), and the coherence if given.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor"), FixedHeight("cog")],
    ...                        np.logspace(0, 3, 50))
    >>> fig, data = bode_figure(r, entries=["g21", "g22"], title="CoR vs CoG")
    >>> len(fig.axes), data.columns[:3]
    (4, ('frequency_hz', 'g21_CoR_mag_rad_per_N', 'g21_CoR_phase_deg'))
    >>> -180.0 < float(data.values[0, 2]) <= 180.0     # unwrapped from a start in (−180°, 180°]
    True
    """
    entries = tuple(entries)
    if not entries:
        raise InputError("give at least one transfer function to plot (g11, g12, g21, g22)")
    for name in entries:
        if name not in UNITS:
            raise InputError(f"unknown transfer function {name!r}; choose g11, g12, g21 or g22")
    f = response.frequency_hz
    labels = response.labels
    slugs = unique_slugs(labels)
    n = len(labels)
    styles = (measured_styles(n, labels=labels, kinds=response.kinds) if measured
              else drive_styles(response.kinds, n, labels))
    if measured:
        every = max(1, f.size // 25)
        for st in styles:
            st["markevery"] = every
    coh = None
    if coherence is not None:
        coh = np.asarray(coherence, dtype=float)
        if coh.shape != response.response.shape:
            raise InputError(f"coherence must be shaped {response.response.shape}, "
                             f"got {coh.shape}")

    n_cols = 1 if len(entries) == 1 else 2
    n_rows = math.ceil(len(entries) / n_cols)
    width = 7.0 if n_cols == 1 else 12.0
    panels = 3 if coh is not None else 2
    ratios = [3.0, 2.0, 1.1][:panels]
    fig = Figure(figsize=(width, (4.6 + 1.3 * (panels - 2)) * n_rows + 0.6),
                 layout="constrained")
    grid = fig.add_gridspec(panels * n_rows, n_cols, height_ratios=ratios * n_rows)

    columns: dict[str, FloatArray] = {"frequency_hz": f}
    handles: list[Line2D] = []
    lettered = len(entries) > 1
    for k, name in enumerate(entries):
        row, col = divmod(k, n_cols)
        ax_mag = fig.add_subplot(grid[panels * row, col])
        ax_ph = fig.add_subplot(grid[panels * row + 1, col], sharex=ax_mag)
        axes = [ax_mag, ax_ph]
        g = response.entry(name)
        phase = unwrapped_phase_deg(
            g, None if phase_reference is None
            else unwrapped_phase_deg(phase_reference.entry(name)))
        for i, label in enumerate(labels):
            (line,) = ax_mag.plot(f, decibels(g[i]), label=legend_label(label), **styles[i])
            ax_ph.plot(f, phase[i], label=legend_label(label), **styles[i])
            if k == 0:
                handles.append(line)
            columns[magnitude_column(name, slugs[i])] = np.abs(g[i])
            columns[phase_column(name, slugs[i])] = phase[i]
        if coh is not None:
            ax_coh = fig.add_subplot(grid[panels * row + 2, col], sharex=ax_mag)
            axes.append(ax_coh)
            out, inp = ENTRY_SIGNALS[name]
            r, c = OUTPUTS.index(out), INPUTS.index(inp)
            for i in range(n):
                thin: dict[str, Any] = {**styles[i], "marker": None, "linewidth": 0.9}
                ax_coh.plot(f, coh[i, r, c], **thin)
                columns[f"{name}_{slugs[i]}_coherence"] = coh[i, r, c]
            ax_coh.set_ylim(-0.05, 1.05)
            ax_coh.set_yticks([0.0, 0.5, 1.0])
            ax_coh.set_ylabel(r"$\gamma^2$")
        ax_mag.set_title(_panel_title(name, lettered))
        ax_mag.set_ylabel(_magnitude_label(name))
        ax_ph.set_ylabel("Phase [deg]")
        phase_axis(ax_ph, list(phase))
        axes[-1].set_xlabel("Frequency [Hz]")
        for ax in axes:
            style_frequency_axis(ax)
        for ax in axes[:-1]:
            ax.tick_params(labelbottom=False)
        ax_mag.set_xlim(float(f[0]), float(f[-1]))

    if len(entries) == 1:
        fig.axes[0].legend(handles=handles, loc="best", fontsize=LEGEND_FONTSIZE,
                           framealpha=0.9)
    else:
        outside_legend(fig, handles=handles, labels=[str(h.get_label()) for h in handles],
                       ncols=min(len(handles), 3 if measured else 5))
    if title:
        fig.suptitle(title)
    return fig, FigureData.from_columns(columns)


def _frequencies(frequency_hz: ArrayLike | None) -> FloatArray:
    if frequency_hz is None:
        lo, hi, n = _DEFAULT_FREQUENCIES
        return np.logspace(math.log10(lo), math.log10(hi), int(n))
    return as_frequencies(frequency_hz)


def figure6(
    params: StageParameters, frequency_hz: ArrayLike | None = None
) -> tuple[Figure, FigureData]:
    """Fig. 6 of the paper: g21 = θ_y/f_x of the model for five actuation heights.

    L_fx = 0.021, 0, −0.033, −0.051 and −0.078 m: the CoR drive (0) has the
    least coupling at low frequency and the CoG drive (L_g2 = −0.051 m for
    Table I) the least at high frequency, the trade-off the hybrid removes.
    The break frequency of g21 is marked with a dotted vertical line.

    Parameters
    ----------
    params : StageParameters
        The stage (Table I by default).
    frequency_hz : array_like, optional
        Frequencies in Hz; 1000 points log-spaced over 1–1000 Hz by default.

    Returns
    -------
    fig : matplotlib.figure.Figure
        A magnitude and a phase panel.
    data : FigureData
        See :func:`bode_figure`.

    Examples
    --------
    >>> fig, data = figure6(StageParameters())
    >>> len(fig.axes), data.n_rows
    (2, 1000)
    >>> [t.get_text() for t in fig.axes[0].get_legend().get_texts()][:2]
    ['$L_{fx}$ = 21.0 mm', '$L_{fx}$ = 0.0 mm']
    """
    f = _frequencies(frequency_hz)
    drives: list[Drive] = [FixedHeight(h) for h in FIGURE6_HEIGHTS]
    response = drive_frequency_response(params, drives, f)
    fig, data = bode_figure(
        response, entries=["g21"],
        title=(f"Fig. 6 (model): $g_{{21}}$ for five actuation heights, "
               f"$L_{{g2}}$ = {params.L_g2:g} m"),
    )
    _mark_break_frequency(fig, params, f)
    return fig, data


def _mark_break_frequency(fig: Figure, params: StageParameters, f: FloatArray) -> None:
    try:
        fb = break_frequency_hz(params)
    except InputError:
        return
    if not f[0] <= fb <= f[-1]:
        return
    for ax in fig.axes:
        ax.axvline(fb, color="0.35", linestyle=":", linewidth=1.0, zorder=1)
    ax = fig.axes[0]
    ax.annotate(f"break {fb:.3g} Hz", xy=(fb, 0.02), xycoords=("data", "axes fraction"),
                xytext=(4, 0), textcoords="offset points", fontsize="small", color="0.3")


def figure8_model(
    params: StageParameters,
    *,
    cutoff_hz: float | None = None,
    frequency_hz: ArrayLike | None = None,
) -> tuple[Figure, FigureData]:
    """The model counterpart of Fig. 8: all four g_ij for four heights and the hybrid.

    L_fx = 0, −0.015, −0.033 and −0.051 m, and the hybrid drive with the CoR
    (0 m) below the cutoff and the stage's CoG (L_g2, −0.051 m for Table I) above it
    (``Hybrid(low=0.0, high=params.L_g2, cutoff_hz=cutoff)``). Only g21 and g11
    depend on the drive: g12 and g22 are the τ_y column, which no split of
    f_x touches, so their lines lie on top of each other; g11 changes by
    less than 1 dB except near the pitch resonance (about 13–23 Hz, up to
    4 dB, where its anti-resonance moves with L_fx). Only g21 changes
    markedly, as the paper measured.

    Parameters
    ----------
    params : StageParameters
        The stage (Table I by default).
    cutoff_hz : float, optional
        The cutoff of the complementary filter, Hz; by default the break
        frequency of g21 (:func:`stagedecouple.model.plant.break_frequency_hz`).
        The paper's experiment used 16 Hz. The cutoff used is in the title.
    frequency_hz : array_like, optional
        Frequencies in Hz; 1000 points log-spaced over 1–1000 Hz by default.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Panels (a) g11, (b) g12, (c) g21, (d) g22, each a magnitude and a phase.
    data : FigureData
        See :func:`bode_figure`.

    Examples
    --------
    >>> fig, data = figure8_model(StageParameters(), cutoff_hz=16.0)
    >>> len(fig.axes), len(fig.legends[0].get_texts())
    (8, 5)
    >>> fig.legends[0].get_texts()[-1].get_text()
    'hybrid (0.0 mm, −51.0 mm, 16.00 Hz)'
    """
    f = _frequencies(frequency_hz)
    cutoff = break_frequency_hz(params) if cutoff_hz is None else float(cutoff_hz)
    drives: list[Drive] = [FixedHeight(h) for h in FIGURE8_HEIGHTS]
    drives.append(Hybrid(low=FIGURE8_HYBRID[0], high=params.L_g2, cutoff_hz=cutoff))
    response = drive_frequency_response(params, drives, f)
    source = "break frequency of $g_{21}$" if cutoff_hz is None else "given"
    title = (f"Fig. 8 (model): hybrid cutoff $f_c$ = {cutoff:.4g} Hz ({source}), "
             f"$L_{{g2}}$ = {params.L_g2:g} m")
    return bode_figure(response, entries=ENTRIES, title=title)


def figure8_measured(
    measured: FrequencyResponse,
    model: FrequencyResponse,
    *,
    title: str | None = None,
    coherence: ArrayLike | None = None,
) -> tuple[Figure, FigureData]:
    """Fig. 8 as measured: the virtual experiment's FRFs with the model drawn under them.

    ``measured`` and ``model`` hold the same designs at the same frequencies
    (the excited lines). Each measured drive is a coloured line with open
    circles; the model of the same measurement is a thin black dotted line
    under it (one legend entry, "model"), so the two differ in colour and in
    print. Phases are unwrapped like every Bode figure's, the model's from a start in
    (−180°, 180°] and each measured sample on the branch of its model (so one
    measurement is one trace, and noise cannot walk it off by turns); with
    ``coherence`` each entry gets a coherence panel below its phase.

    Parameters
    ----------
    measured : FrequencyResponse
        The measured FRFs, one design a drive.
    model : FrequencyResponse
        The model's responses, same designs and frequencies (Hz).
    title : str, optional
        The figure title; a default naming Fig. 8 if not given.
    coherence : array_like, shape (N, 2, 2, F), optional
        The measured coherence of each entry.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> f = np.logspace(0, 2, 20)
    >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], f)
    >>> fig, data = figure8_measured(r, r, coherence=np.ones((1, 2, 2, 20)))
    >>> len(fig.axes), data.columns[-1]
    (12, 'model_g22_CoR_phase_deg')
    >>> [t.get_text() for t in fig.legends[0].get_texts()]
    ['CoR (measured)', 'model of the measurement']
    """
    if measured.labels != model.labels or not np.array_equal(
        measured.frequency_hz, model.frequency_hz
    ):
        raise InputError("measured and model responses must hold the same designs and frequencies")
    fig, data = bode_figure(
        measured,
        title=title or "Fig. 8, measured in the virtual experiment (colour, circles) "
                       "with the model (black dotted)",
        coherence=coherence,
        measured=True,
        phase_reference=model,
    )
    panels = 3 if coherence is not None else 2
    columns = dict(zip(data.columns, data.values.T, strict=True))
    f = model.frequency_hz
    slugs = unique_slugs(model.labels)
    model_line: Line2D | None = None
    for k, name in enumerate(ENTRIES):
        ax_mag, ax_ph = fig.axes[panels * k], fig.axes[panels * k + 1]
        g_model = model.entry(name)
        phase = unwrapped_phase_deg(g_model)
        for i in range(len(model.labels)):
            (model_line,) = ax_mag.plot(f, decibels(g_model[i]), **MODEL_STYLE)
            ax_ph.plot(f, phase[i], **MODEL_STYLE)
            columns[f"model_{magnitude_column(name, slugs[i])}"] = np.abs(g_model[i])
            columns[f"model_{phase_column(name, slugs[i])}"] = phase[i]
    legend = fig.legends[0]
    handles: list[Artist] = [h for h in legend.legend_handles if h is not None]
    texts = [f"{t.get_text()} (measured)" for t in legend.get_texts()]
    legend.remove()
    if model_line is not None:
        handles.append(model_line)
        texts.append("model of the measurement")
    outside_legend(fig, handles=handles, labels=texts, ncols=min(len(handles), 3))
    return fig, FigureData.from_columns(columns)

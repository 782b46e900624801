"""The conventions every figure shares: drive styles, phase, units, legends, ticks, numbers.

One place decides how a figure looks, so the report's figures read alike:

* **One drive, one style** in every figure (:func:`drive_style`): a fixed height gets the
  colour of its height (:data:`HEIGHT_COLOURS`: the CoR, L_fx = 0, is blue wherever it
  appears, −51.0 mm and the CoG red…; other heights a colour of their own, solid); hybrids
  are black or dark grey, dashed or dash-dotted, the pair chosen by the label;
  the exact drive is dash-dotted olive. The style follows the drive's kind
  (:class:`~stagedecouple.drive.drives.DriveKind`) and its label, never its position in a
  figure; :func:`drive_styles` gives a figure's lines, two different drives never alike.
  The adaptive study's strategies have theirs (:data:`STRATEGY_STYLES`).
* **Measured against model**: a measurement is a coloured line with markers
  (:data:`MEASURED_MARKER`, every few points so lines stay readable), the model a thin
  black dotted line drawn *under* it (:data:`MODEL_STYLE`): distinguishable in colour
  and in black-and-white print.
* **Symbols in mathtext**, in legends, axis labels and titles alike: :func:`legend_label`
  turns a drive label (``L_fx = -33.0 mm``, from
  :func:`~stagedecouple.drive.drives.design_label`, the one formatter) into
  ``$L_{fx}$ = −33.0 mm``, and ``θ_y``, ``L_g2``, ``e_θ`` into their mathtext.
* **Units in brackets**: ``Time [s]``, ``Peak |θ_y error| [µrad]`` (:func:`axis_label`).
* **Phase unwrapped along frequency** on every Bode figure and in the explorer
  (:func:`unwrapped_phase_deg`): one branch per curve, chosen at the low end so the curve
  starts in (−180°, 180°]; a measurement drawn over its model takes the model's branch
  (``reference``), so noise cannot walk it off by turns. :func:`phase_axis` puts the
  ticks on multiples of 90° (180° on a long range).
* **Legends** at :data:`LEGEND_FONTSIZE` (at least 8 pt where the report shows a figure at
  its size, 96 px an inch), inside an axes only where they cover no data; otherwise
  outside it (:func:`outside_legend`).
* **Ticks**: moves on integer ticks (:func:`integer_ticks`); a log axis over less than
  two decades is labelled in plain decimals
  (:class:`~stagedecouple.figures.base.PlainLogFormatter`).
* **Numbers on bars** through one formatter, :func:`bar_text` (the report's
  :func:`~stagedecouple.io.tables.format_number` at 3 significant digits).
"""

from __future__ import annotations

import math
import re
import zlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DriveKind
from stagedecouple.io.tables import format_number

if TYPE_CHECKING:  # the explorer takes its phase and colours from here without matplotlib
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.legend import Legend

DPI = 150
"""Resolution of every PNG figure (:func:`stagedecouple.figures.base.save_figure`, the
report's :func:`~stagedecouple.report.sections.render_png`), dots per inch."""

PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
           "tab:brown", "tab:pink", "tab:gray", "tab:cyan", "tab:olive")
"""Colours of measured drives, in order; fixed heights take theirs by height."""

HEIGHT_COLOURS: dict[str, str] = {
    "0.0 mm": "tab:blue", "-15.0 mm": "tab:orange", "-33.0 mm": "tab:green",
    "-51.0 mm": "tab:red", "-78.0 mm": "tab:purple", "21.0 mm": "tab:brown",
    "CoR": "tab:blue", "CoG": "tab:red",
}
"""The colour of a fixed height (as :func:`~stagedecouple.drive.drives.format_height` writes
it) in every figure: the paper's heights of Fig. 6 and Fig. 8; the CoR is L_fx = 0 and the
CoG takes the colour of Table I's −51.0 mm."""

_OTHER_COLOURS = ("tab:pink", "tab:cyan", "tab:gray", "tab:olive", "#8c564b", "#17becf")
"""Colours of other heights, one chosen by the height's text."""

_HYBRID_STYLES: tuple[tuple[str, str], ...] = (("black", "--"), ("0.4", "-."), ("black", "-."),
                                               ("0.4", "--"))
"""Colour and dashes of hybrids, one pair chosen by the label (never dotted: that is the
model's); Table I's paper-rule hybrid (13.44 Hz) is black dashed, the paper's 16 Hz one
black dash-dotted."""

MEASURED_MARKER: dict[str, Any] = {"marker": "o", "markersize": 3.0, "markerfacecolor": "none"}
"""Marker keywords of a measured line (open circles)."""

MODEL_STYLE: dict[str, Any] = {"color": "black", "linestyle": ":", "linewidth": 1.0, "zorder": 1}
"""Line keywords of a model overlaid on a measurement (under it)."""

LEGEND_FONTSIZE = 9.0
"""Legend text, points: the report shows a figure at its size (96 CSS px an inch), so at
least 8 pt there on the widest figure (12 in, scaled to the page's 74rem by 0.96 at most)."""

STRATEGY_STYLES: dict[str, dict[str, Any]] = {
    "paper rule": {"color": "black", "linestyle": "--", "linewidth": 1.8},
    "robust": {"color": "0.4", "linestyle": "-.", "linewidth": 1.8},
    "exact": {"color": "tab:olive", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.6},
    "re-tuned": {"color": "tab:purple", "linestyle": "-", "linewidth": 1.4},
    "adaptive": {"color": "tab:red", "linestyle": "-", "linewidth": 2.2},
    "true-tuned": {"color": "tab:blue", "linestyle": "--", "linewidth": 1.2},
    "true-optimal": {"color": "tab:green", "linestyle": ":", "linewidth": 1.6},
}
"""One style a strategy of the adaptive study in every figure: the paper's rule is the
hybrid (black dashed, as in the Bode figures), the exact drive the exact drive's."""


_HEX = {"tab:blue": "#1f77b4", "tab:orange": "#ff7f0e", "tab:green": "#2ca02c",
        "tab:red": "#d62728", "tab:purple": "#9467bd", "tab:brown": "#8c564b",
        "tab:pink": "#e377c2", "tab:gray": "#7f7f7f", "tab:olive": "#bcbd22",
        "tab:cyan": "#17becf", "black": "#000000", "0.4": "#666666", "0.3": "#4d4d4d"}


def web_line(style: dict[str, Any]) -> dict[str, Any]:
    """A :func:`drive_style` as a web plot's (Bokeh's) ``line_color`` and ``line_dash``.

    The explorer draws each drive as the figures do, without matplotlib.

    Parameters
    ----------
    style : dict
        Line keywords of :func:`drive_style`.

    Examples
    --------
    >>> web_line(drive_style("CoR", None))
    {'line_color': '#1f77b4', 'line_dash': 'solid'}
    >>> web_line(drive_style("hybrid (0.0 mm, -51.0 mm, 13.44 Hz)", DriveKind.HYBRID))
    {'line_color': '#000000', 'line_dash': 'dashed'}
    """
    colour = str(style["color"])
    dash = style["linestyle"]
    named = {"-": "solid", "--": "dashed", "-.": "dashdot", ":": "dotted"}
    if isinstance(dash, str):
        web_dash: Any = named.get(dash, "solid")
    else:  # (offset, on-off pattern in line widths): in pixels
        web_dash = [max(1, round(float(v) * 2)) for v in dash[1]]
    return {"line_color": _HEX.get(colour, colour), "line_dash": web_dash}


def _fixed_colour(label: str) -> str:
    height = label.removeprefix("L_fx = ")
    colour = HEIGHT_COLOURS.get(height)
    if colour is not None:
        return colour
    return _OTHER_COLOURS[zlib.crc32(height.encode()) % len(_OTHER_COLOURS)]


def drive_style(label: str, kind: DriveKind | None) -> dict[str, Any]:
    """Line keywords of one drive, the same in every figure: by its kind and label.

    Parameters
    ----------
    label : str
        The drive's label (:func:`~stagedecouple.drive.drives.design_label`).
    kind : DriveKind or None
        Its kind; None (a result that does not carry it) reads it from the label:
        ``hybrid …`` a hybrid, ``exact …`` the exact drive, anything else a height.

    Examples
    --------
    >>> drive_style("L_fx = 0.0 mm", DriveKind.FIXED)["color"], drive_style("CoR", None)["color"]
    ('tab:blue', 'tab:blue')
    >>> drive_style("hybrid (0.0 mm, -51.0 mm, 13.44 Hz)", None)["color"]
    'black'
    """
    if kind is None:
        kind = drive_style_kind(label)
    if kind is DriveKind.HYBRID:
        colour, dash = _HYBRID_STYLES[zlib.crc32(label.encode()) % len(_HYBRID_STYLES)]
        return {"color": colour, "linestyle": dash, "linewidth": 1.8}
    if kind is DriveKind.EXACT:
        return {"color": "tab:olive", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.6}
    return {"color": _fixed_colour(label), "linestyle": "-", "linewidth": 1.3}


def drive_style_kind(label: str) -> DriveKind:
    """The kind :func:`drive_style` reads from a label when a result does not carry one.

    Parameters
    ----------
    label : str
        A drive's label.

    Examples
    --------
    >>> drive_style_kind("hybrid (CoR, CoG)"), drive_style_kind("CoG")
    (<DriveKind.HYBRID: 'hybrid'>, <DriveKind.FIXED: 'fixed'>)
    """
    return (DriveKind.HYBRID if label.startswith("hybrid") else
            DriveKind.EXACT if label.startswith("exact") else DriveKind.FIXED)


def _key(style: dict[str, Any]) -> tuple[str, str]:
    return str(style["color"]), str(style["linestyle"])


def drive_styles(
    kinds: Sequence[DriveKind | None] | None, n: int, labels: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """Line keywords for ``n`` drives: :func:`drive_style` each, no two drives alike.

    A drive keeps its style in every figure; only where two *different* drives of one
    figure would look alike does the later one change (a hybrid its dashes, then dark
    grey; a height another colour). The same label twice is the same drive, drawn alike.

    Parameters
    ----------
    kinds : sequence of DriveKind or None, or None
        The kind of each drive; None (or a None entry): read from its label
        (:func:`drive_style`), a fixed height without labels.
    n : int
        The number of drives.
    labels : sequence of str, optional
        Their labels; without them each line is told apart by its position only.

    Examples
    --------
    >>> hybrid = "hybrid (0.0 mm, -51.0 mm, 13.44 Hz)"
    >>> s = drive_styles([DriveKind.FIXED, DriveKind.HYBRID], 2, ["L_fx = -51.0 mm", hybrid])
    >>> [(x["color"], x["linestyle"]) for x in s]
    [('tab:red', '-'), ('black', '--')]
    >>> s = drive_styles([DriveKind.HYBRID] * 2, 2, ["hybrid (a)", "hybrid (b)"])
    >>> (s[0]["color"], s[0]["linestyle"]) != (s[1]["color"], s[1]["linestyle"])
    True
    """
    names = list(labels) if labels is not None else [f"L_fx = #{i}" for i in range(n)]
    out: list[dict[str, Any]] = []
    taken: dict[tuple[str, str], str] = {}
    for i in range(n):
        kind = kinds[i] if kinds is not None and i < len(kinds) else None
        label = names[i] if i < len(names) else f"#{i}"
        if labels is None and kind is None:
            kind = DriveKind.FIXED
        style = drive_style(label, kind)
        kind = kind or drive_style_kind(label)
        if labels is None and kind not in (DriveKind.HYBRID, DriveKind.EXACT):
            style["color"] = PALETTE[sum(1 for s in out if s["linestyle"] == "-") % len(PALETTE)]
        k = 0
        while taken.get(_key(style), label) != label and k < 2 * len(PALETTE):
            if kind is DriveKind.HYBRID and k < len(_HYBRID_STYLES):
                style["color"], style["linestyle"] = _HYBRID_STYLES[k]
            else:
                style["color"] = PALETTE[k % len(PALETTE)]
            k += 1
        taken[_key(style)] = label
        out.append(style)
    return out


def measured_styles(
    n: int, *, labels: Sequence[str] | None = None, kinds: Sequence[DriveKind | None] | None = None
) -> list[dict[str, Any]]:
    """Line keywords for ``n`` measured drives: a colour each, solid, with open circles.

    With labels, a fixed height takes its colour of every figure (:func:`drive_style`);
    a hybrid or exact measurement, whose own colour is the black of the model drawn
    under it, takes purple (then brown): a measurement never looks like a model.

    Parameters
    ----------
    n : int
        The number of drives.
    labels : sequence of str, optional
        Their labels; without them the colours go in :data:`PALETTE` order.
    kinds : sequence of DriveKind or None, optional
        Their kinds (None: read from the label).

    Examples
    --------
    >>> measured_styles(2)[1]["color"], measured_styles(2)[1]["marker"]
    ('tab:orange', 'o')
    >>> [s["color"] for s in measured_styles(2, labels=["L_fx = -51.0 mm", "hybrid (a)"])]
    ['tab:red', 'tab:purple']
    """
    if labels is None:
        colours = [PALETTE[i % len(PALETTE)] for i in range(n)]
    else:
        colours, others = [], iter(("tab:purple", "tab:brown", "tab:pink", "tab:cyan"))
        for s in drive_styles(kinds, n, labels):
            colours.append(s["color"] if s["linestyle"] == "-" else next(others, "tab:gray"))
    return [{"color": colour, "linestyle": "-", "linewidth": 1.1, **MEASURED_MARKER}
            for colour in colours]


_TEX = (
    (r"\bL_fx(\d?)\b", lambda m: rf"$L_{{fx{m.group(1)}}}$"),
    (r"\bL_g(\d)\b", lambda m: rf"$L_{{g{m.group(1)}}}$"),
    (r"\bf_x(\d)\b", lambda m: rf"$f_{{x{m.group(1)}}}$"),
    (r"\bx_m\b", lambda m: r"$x_m$"),
    (r"θ_y", lambda m: r"$\theta_y$"),
    (r"τ_y", lambda m: r"$\tau_y$"),
    (r"e_θ", lambda m: r"$e_\theta$"),
    (r"\be_x\b", lambda m: r"$e_x$"),
    (r"\bg(\d\d)\b", lambda m: rf"$g_{{{m.group(1)}}}$"),
)


def legend_label(label: str) -> str:
    """A label for a legend, axis or title: symbols in mathtext, minus signs as minus signs.

    The label is the one of :func:`~stagedecouple.drive.drives.design_label` (or a
    quantity's name); only its typography changes, so every text of a figure reads alike.

    Parameters
    ----------
    label : str
        A drive or signal label.

    Examples
    --------
    >>> legend_label("L_fx = -33.0 mm")
    '$L_{fx}$ = −33.0 mm'
    >>> legend_label("hybrid (0.0 mm, -51.0 mm, 16.00 Hz)")
    'hybrid (0.0 mm, −51.0 mm, 16.00 Hz)'
    >>> print(legend_label("true L_g2"), legend_label("peak |e_θ|"), sep=", ")
    true $L_{g2}$, peak |$e_\\theta$|
    """
    text = label.replace("$", r"\$")
    for pattern, repl in _TEX:
        text = re.sub(pattern, repl, text)
    return re.sub(r"(?<![\w$])-(?=\d)", "−", text)


def axis_label(quantity: str, unit: str | None = None) -> str:
    """An axis label: the quantity (symbols in mathtext), then its unit in brackets.

    Parameters
    ----------
    quantity : str
        What the axis shows, e.g. ``"Peak |θ_y error|"``.
    unit : str, optional
        Its unit, e.g. ``"µrad"``; none for a count or a ratio.

    Examples
    --------
    >>> axis_label("Time", "s"), axis_label("Move")
    ('Time [s]', 'Move')
    >>> axis_label("Height L_g2", "mm")
    'Height $L_{g2}$ [mm]'
    """
    text = legend_label(quantity)
    return f"{text} [{unit}]" if unit else text


def unwrapped_phase_deg(g: np.ndarray, reference: np.ndarray | None = None) -> FloatArray:
    """Phase in degrees unwrapped along frequency (the last axis), one branch per curve.

    The branch is chosen at the low end: each curve starts in (−180°, 180°] (at its first
    finite sample) and changes by less than 180° from one sample to the next. With
    ``reference`` (an unwrapped phase of the same shape, degrees: the model under a
    measurement) every sample instead takes the branch nearest the reference, so a noisy
    measurement stays on its model's branch.

    Parameters
    ----------
    g : ndarray
        Complex response, frequency along the last axis.
    reference : ndarray, optional
        A phase in degrees, broadcastable to ``g``, whose branch each sample takes.

    Examples
    --------
    >>> unwrapped_phase_deg(np.array([1j, -1, -1j, 1]))
    array([ 90., 180., 270., 360.])
    >>> unwrapped_phase_deg(np.exp(1j * np.radians([-170.0, 170.0, 150.0])))
    array([-170., -190., -210.])
    >>> unwrapped_phase_deg(np.exp(1j * np.radians([10.0, 200.0])), np.array([370.0, 370.0]))
    array([370., 200.])
    """
    wrapped = np.degrees(np.angle(np.asarray(g)))
    if reference is not None:
        ref = np.broadcast_to(np.asarray(reference, dtype=float), wrapped.shape)
        return np.asarray(ref + (wrapped - ref + 180.0) % 360.0 - 180.0, dtype=float)
    if wrapped.size == 0:
        return np.asarray(wrapped, dtype=float)
    if np.all(np.isfinite(wrapped)):
        out = np.unwrap(wrapped, period=360.0, axis=-1)
        first = out[..., :1]
    else:
        out = np.array(wrapped, dtype=float)
        rows = out.reshape(-1, out.shape[-1])
        for row in rows:
            ok = np.isfinite(row)
            if ok.any():
                row[ok] = np.unwrap(row[ok], period=360.0)
        first = np.array([r[np.isfinite(r)][0] if np.isfinite(r).any() else 0.0
                          for r in rows]).reshape(*out.shape[:-1], 1)
    turns = np.ceil((first - 180.0) / 360.0)  # the turn that puts the start in (−180, 180]
    return np.asarray(out - 360.0 * turns, dtype=float)


def phase_axis(ax: Axes, phases: Sequence[np.ndarray]) -> None:
    """Limits just around the phases drawn, ticks on multiples of 90° (180° on a long range).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The phase axes.
    phases : sequence of ndarray
        The phases drawn on it, degrees.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> phase_axis(ax, [np.array([-170.0, 10.0, 170.0])])
    >>> lo, hi = ax.get_ylim()
    >>> float(lo), float(hi), [float(t) for t in ax.get_yticks() if lo <= t <= hi]
    (-195.0, 195.0, [-180.0, -90.0, 0.0, 90.0, 180.0])
    """
    from matplotlib.ticker import MultipleLocator

    lo, hi, step = phase_range(phases)
    ax.yaxis.set_major_locator(MultipleLocator(step))
    ax.set_ylim(lo, hi)


def phase_range(phases: Sequence[np.ndarray]) -> tuple[float, float, float]:
    """The limits and tick step of a phase axis holding ``phases`` (degrees).

    The ends are the multiples of 90° around the data with 15° to spare (at least
    ±180° wide); ticks every 90°, every 180° beyond 450° and every 360° beyond 1080°.

    Parameters
    ----------
    phases : sequence of ndarray
        The phases drawn, degrees (NaN ignored).

    Examples
    --------
    >>> phase_range([np.array([170.0, -700.0])])
    (-735.0, 195.0, 180.0)
    """
    finite = [p[np.isfinite(p)] for p in (np.asarray(q, dtype=float) for q in phases)]
    finite = [p for p in finite if p.size]
    lo = min((float(p.min()) for p in finite), default=-180.0)
    hi = max((float(p.max()) for p in finite), default=180.0)
    lo, hi = 90.0 * math.floor(lo / 90.0 + 1e-9), 90.0 * math.ceil(hi / 90.0 - 1e-9)
    if hi - lo < 180.0:
        lo, hi = (lo - 45.0, hi + 45.0) if hi > lo else (lo - 90.0, hi + 90.0)
    step = 90.0 if hi - lo <= 450.0 else 180.0 if hi - lo <= 1080.0 else 360.0
    return lo - 15.0, hi + 15.0, step


def integer_ticks(ax: Axes, axis: str = "x") -> None:
    """Ticks on whole numbers only (moves, counts).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    axis : {"x", "y"}
        Which axis.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> ax.set_xlim(0, 19)
    (0.0, 19.0)
    >>> integer_ticks(ax)
    >>> all(float(t).is_integer() for t in ax.get_xticks())
    True
    """
    from matplotlib.ticker import MaxNLocator

    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))


_OUTSIDE: dict[str, Literal["outside lower center", "outside upper center",
                             "outside right upper"]] = {
    "lower center": "outside lower center", "upper center": "outside upper center",
    "right upper": "outside right upper"}


def outside_legend(
    fig: Figure,
    *,
    handles: Sequence[Artist] | None = None,
    labels: Sequence[str] | None = None,
    where: Literal["lower center", "upper center", "right upper"] = "lower center",
    ncols: int | None = None,
) -> Legend:
    """A figure legend outside every axes (the layout makes room), at :data:`LEGEND_FONTSIZE`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (constrained layout).
    handles : sequence of Artist, optional
        The lines; by default those with labels of every axes, each label once.
    labels : sequence of str, optional
        Their texts; by default the lines' labels.
    where : str
        The side: ``"lower center"`` (under the axes), ``"upper center"`` or
        ``"right upper"``.
    ncols : int, optional
        Columns; by default up to 4 under or over the axes, 1 beside them.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> fig = Figure(layout="constrained")
    >>> _ = fig.subplots().plot([0, 1], label="a")
    >>> outside_legend(fig).get_texts()[0].get_fontsize()
    9.0
    """
    if handles is None:
        seen: dict[str, Artist] = {}
        for ax in fig.axes:
            for h, t in zip(*ax.get_legend_handles_labels(), strict=True):
                seen.setdefault(t, h)
        handles, labels = list(seen.values()), list(seen)
    elif labels is None:
        labels = [str(h.get_label()) for h in handles]
    n = len(handles)
    cols = ncols or (1 if where.startswith("right") else max(1, min(n, 4)))
    return fig.legend(list(handles), list(labels or []), loc=_OUTSIDE[where], ncols=cols,
                      fontsize=LEGEND_FONTSIZE)


def bar_text(value: float) -> str:
    """The text on a bar: 3 significant digits, positional notation between 10⁻³ and 10⁶.

    Parameters
    ----------
    value : float
        The bar's value.

    Examples
    --------
    >>> [bar_text(v) for v in (3050.4, 3100.0, 856.2, 0.00139)]
    ['3050', '3100', '856', '0.00139']
    """
    return format_number(float(value), 3)

"""The conventions every figure shares: line styles by drive kind, legend text, phase, numbers.

One place decides how a figure looks, so the report's figures read alike:

* **Line styles by drive kind** (:class:`~stagedecouple.drive.drives.DriveKind`, never by
  the label's text): fixed heights take the colour cycle with solid lines; hybrids are
  black (then dark grey) with a dash pattern each; the exact drive is dash-dotted
  olive. :func:`drive_styles` gives the keywords.
* **Measured against model**: a measurement is a coloured line with markers
  (:data:`MEASURED_MARKER`, every few points so lines stay readable), the model a thin
  black dotted line drawn *under* it (:data:`MODEL_STYLE`): distinguishable in colour
  and in black-and-white print.
* **Legend text in mathtext**, like the titles: :func:`legend_label` turns a drive label
  (``L_fx = -33.0 mm``, from :attr:`Drive.label`, the one formatter) into
  ``$L_{fx}$ = −33.0 mm``.
* **Phase wrapped into (−180°, 180°]** on every Bode figure (:func:`wrapped_phase_deg`),
  the look of the paper and of MATLAB; :func:`phase_line` breaks the line at the wraps.
* **Numbers on bars** through one formatter, :func:`bar_text` (the report's
  :func:`~stagedecouple.io.tables.format_number` at 3 significant digits).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DriveKind
from stagedecouple.io.tables import format_number

DPI = 150
"""Resolution of every PNG figure (:func:`stagedecouple.figures.frequency.save_figure`, the
report's :func:`~stagedecouple.report.sections.render_png`), dots per inch."""

PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
           "tab:brown", "tab:pink", "tab:gray", "tab:cyan", "tab:olive")
"""Colours of fixed-height drives (and of measured drives), in order."""

_HYBRID_DASHES: tuple[object, ...] = ("--", "-.", (0, (5, 1.5, 1, 1.5, 1, 1.5)), ":")

MEASURED_MARKER: dict[str, Any] = {"marker": "o", "markersize": 3.0, "markerfacecolor": "none"}
"""Marker keywords of a measured line (open circles)."""

MODEL_STYLE: dict[str, Any] = {"color": "black", "linestyle": ":", "linewidth": 1.0, "zorder": 1}
"""Line keywords of a model overlaid on a measurement (under it)."""


def drive_styles(kinds: Sequence[DriveKind | None] | None, n: int) -> list[dict[str, Any]]:
    """Line keywords for ``n`` drives by kind: colours for fixed, black dashes for hybrids.

    Parameters
    ----------
    kinds : sequence of DriveKind or None, or None
        The kind of each drive; None (or a None entry) is styled as a fixed height.
    n : int
        The number of drives.

    Examples
    --------
    >>> s = drive_styles([DriveKind.FIXED, DriveKind.HYBRID, DriveKind.HYBRID], 3)
    >>> [x["color"] for x in s], [x["linestyle"] for x in s]
    (['tab:blue', 'black', 'black'], ['-', '--', '-.'])
    """
    out: list[dict[str, Any]] = []
    fixed = hybrid = 0
    for i in range(n):
        kind = kinds[i] if kinds is not None and i < len(kinds) else None
        if kind is DriveKind.HYBRID:
            out.append({"color": "black" if hybrid < 2 else "0.4",
                        "linestyle": _HYBRID_DASHES[hybrid % len(_HYBRID_DASHES)],
                        "linewidth": 1.8})
            hybrid += 1
        elif kind is DriveKind.EXACT:
            out.append({"color": "tab:olive", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.6})
        else:
            out.append({"color": PALETTE[fixed % len(PALETTE)], "linestyle": "-",
                        "linewidth": 1.3})
            fixed += 1
    return out


def measured_styles(n: int) -> list[dict[str, Any]]:
    """Line keywords for ``n`` measured drives: a colour each, solid, with open circles.

    Parameters
    ----------
    n : int
        The number of drives.

    Examples
    --------
    >>> measured_styles(2)[1]["color"], measured_styles(2)[1]["marker"]
    ('tab:orange', 'o')
    """
    return [{"color": PALETTE[i % len(PALETTE)], "linestyle": "-", "linewidth": 1.1,
             **MEASURED_MARKER} for i in range(n)]


_TEX = (
    (r"\bL_fx(\d?)\b", lambda m: rf"$L_{{fx{m.group(1)}}}$"),
    (r"\bf_x(\d)\b", lambda m: rf"$f_{{x{m.group(1)}}}$"),
    (r"θ_y", lambda m: r"$\theta_y$"),
    (r"τ_y", lambda m: r"$\tau_y$"),
    (r"\bg(\d\d)\b", lambda m: rf"$g_{{{m.group(1)}}}$"),
)


def legend_label(label: str) -> str:
    """A label for a legend: symbols in mathtext, minus signs as minus signs.

    The label is the one of :attr:`~stagedecouple.drive.drives.Drive.label`; only its
    typography changes, so legends read like the titles.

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
    """
    text = label.replace("$", r"\$")
    for pattern, repl in _TEX:
        text = re.sub(pattern, repl, text)
    return re.sub(r"(?<![\w$])-(?=\d)", "−", text)


def wrapped_phase_deg(g: np.ndarray) -> FloatArray:
    """Phase in degrees wrapped into (−180°, 180°].

    Parameters
    ----------
    g : ndarray
        Complex response.

    Examples
    --------
    >>> wrapped_phase_deg(np.array([1j, -1, -1j, 1]))
    array([ 90., 180., -90.,   0.])
    """
    phase = np.degrees(np.angle(g))
    return np.asarray(np.where(phase <= -180.0, phase + 360.0, phase), dtype=float)


def phase_line(phase_deg: FloatArray) -> FloatArray:
    """A wrapped phase with NaN inserted where it jumps by more than 180°, for plotting.

    The result has the same length (the sample after a jump becomes NaN), so a line
    drawn through it has no vertical strokes at the wraps.

    Parameters
    ----------
    phase_deg : ndarray
        Wrapped phase along the last axis, degrees.

    Examples
    --------
    >>> phase_line(np.array([170.0, 179.0, -179.0, -170.0]))
    array([ 170.,  179.,   nan, -170.])
    """
    out = np.array(phase_deg, dtype=float)
    jump = np.abs(np.diff(out, axis=-1)) > 180.0
    out[..., 1:][jump] = np.nan
    return out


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

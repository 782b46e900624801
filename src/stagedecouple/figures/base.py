"""What every figure module shares: the data behind a figure, its files, log axes, labels.

A figure function of :mod:`stagedecouple.figures` returns a
:class:`matplotlib.figure.Figure` together with a :class:`FigureData`, the numbers
drawn, as named columns whose names carry their units; :func:`save_figure` writes
both, ``name.png`` and ``name.csv``, each atomically (:func:`save_png` the PNG alone).
Design labels become CSV column names through :func:`column_slug` and
:func:`unique_slugs`. Log axes are labelled in
plain text (:class:`PlainLogFormatter`, :func:`log_scale`), with a light minor grid
drawn as one line collection (:func:`minor_log_grid`, :func:`style_frequency_axis`);
:func:`decibels` is the one conversion to dB. The drawing conventions (a style a
drive, legends, phase) are :mod:`stagedecouple.figures.style`'s.
"""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation, NullLocator
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.figures.style import DPI
from stagedecouple.io.atomic import write_atomic, write_text_atomic

__all__ = [
    "SHORT_LOG_RANGE",
    "FigureData",
    "PlainLogFormatter",
    "column_slug",
    "decibels",
    "log_scale",
    "minor_log_grid",
    "save_figure",
    "save_png",
    "style_frequency_axis",
    "unique_slugs",
]


@dataclass(frozen=True)
class FigureData:
    """The numbers behind a figure, as named columns of equal length.

    Column names carry their units (``frequency_hz``,
    ``g21_L_fx_0.0_mm_mag_rad_per_N``, ``g21_L_fx_0.0_mm_phase_deg``, ...), so a
    CSV file written by :meth:`to_csv` needs no separate legend.

    Attributes
    ----------
    columns : tuple of str
        The column names, unique, without commas or quotes.
    values : ndarray, shape (rows, len(columns))
        The data, read-only.

    Examples
    --------
    >>> d = FigureData.from_columns({"frequency_hz": [1.0, 10.0], "x_m": [0.5, 0.25]})
    >>> d.columns, d.column("x_m")
    (('frequency_hz', 'x_m'), array([0.5 , 0.25]))
    """

    columns: tuple[str, ...]
    values: FloatArray

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=float)  # a private copy
        if values.ndim != 2 or values.shape[1] != len(self.columns):
            raise InputError(
                f"figure data must be shaped (rows, {len(self.columns)}), got {values.shape}"
            )
        if len(set(self.columns)) != len(self.columns):
            dup = next(c for c in self.columns if self.columns.count(c) > 1)
            raise InputError(f"figure data column {dup!r} appears twice")
        for name in self.columns:
            if not name or re.search(r"[,\"'\s]", name):
                raise InputError(f"figure data column {name!r} must be a non-empty CSV-safe name")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @classmethod
    def from_columns(cls, columns: Mapping[str, ArrayLike]) -> FigureData:
        """Build from ``{name: 1-D array}``, in the mapping's order.

        Parameters
        ----------
        columns : mapping of str to array_like
            Column name to its values (all of one length), in SI units or the unit
            the name says (``_hz``, ``_deg``…).
        """
        names = tuple(columns)
        arrays = [np.asarray(columns[n], dtype=float).reshape(-1) for n in names]
        lengths = {a.size for a in arrays}
        if len(lengths) > 1:
            raise InputError(f"figure data columns differ in length: {sorted(lengths)}")
        data = np.column_stack(arrays) if arrays else np.zeros((0, 0))
        return cls(names, data)

    @property
    def n_rows(self) -> int:
        """The number of rows (usually frequencies)."""
        return int(self.values.shape[0])

    def column(self, name: str) -> FloatArray:
        """One column by name, read-only.

        Parameters
        ----------
        name : str
            The column's name.
        """
        try:
            index = self.columns.index(name)
        except ValueError:
            raise InputError(f"no figure data column {name!r}") from None
        return self.values[:, index]

    def to_dict(self) -> dict[str, list[float]]:
        """The columns as ``{name: list of floats}`` (for JSON)."""
        return {name: self.values[:, i].tolist() for i, name in enumerate(self.columns)}

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write a CSV file atomically (a temporary file, then a rename); return its path.

        One header row of column names, then one row per sample; numbers are
        written with the shortest representation that reads back exactly.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file to write; an existing file is replaced.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> d = FigureData.from_columns({"frequency_hz": [1.0, 10.0], "x_m": [0.5, 0.25]})
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     print(d.to_csv(pathlib.Path(tmp) / "d.csv").read_text(), end="")
        frequency_hz,x_m
        1.0,0.5
        10.0,0.25
        """
        return write_text_atomic(path, self.to_csv_text())

    def to_csv_text(self) -> str:
        """The CSV of :meth:`to_csv` as a string.

        Examples
        --------
        >>> FigureData.from_columns({"x_m": [0.5]}).to_csv_text()
        'x_m\\n0.5\\n'
        """
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(self.columns)
        # the values are floats, whose repr never needs quoting: the rows the csv
        # writer would write, joined directly (a third of the time)
        rows = self.values.tolist()
        if rows:
            buffer.write("\n".join([",".join(map(repr, row)) for row in rows]))
            buffer.write("\n")
        return buffer.getvalue()


def column_slug(label: str) -> str:
    """A design label made safe for a CSV column name.

    Parameters
    ----------
    label : str
        A design label such as ``"L_fx = -0.033 m"``.

    Examples
    --------
    >>> column_slug("L_fx = -33.0 mm")
    'L_fx_-33.0_mm'
    >>> column_slug("hybrid (0.0 mm, -51.0 mm, 16.00 Hz)")
    'hybrid_0.0_mm_-51.0_mm_16.00_Hz'
    """
    slug = re.sub(r"[^A-Za-z0-9.+\-]+", "_", label).strip("_")
    return slug or "design"


def unique_slugs(labels: Iterable[str]) -> list[str]:
    """:func:`column_slug` of each label, made unique with a numeric suffix.

    Parameters
    ----------
    labels : iterable of str
        Design labels, in order.

    Examples
    --------
    >>> unique_slugs(["CoR", "CoR", "L_fx = 0 m"])
    ['CoR', 'CoR_2', 'L_fx_0_m']
    """
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        slug = column_slug(label)
        seen[slug] = seen.get(slug, 0) + 1
        out.append(slug if seen[slug] == 1 else f"{slug}_{seen[slug]}")
    return out


def decibels(g: np.ndarray) -> FloatArray:
    """20 log10 |g| (−inf where g = 0).

    Parameters
    ----------
    g : ndarray
        Complex or real response, in its SI unit (the dB are re 1 of it).

    Examples
    --------
    >>> decibels(np.array([1.0, 10.0, 0.0]))
    array([  0.,  20., -inf])
    """
    with np.errstate(divide="ignore"):
        return np.asarray(20.0 * np.log10(np.abs(g)), dtype=float)


_MINOR_DECADES = 10.0 ** np.arange(-4, 8)
_MINOR_X = (_MINOR_DECADES[:, None] * np.arange(2, 10)[None, :]).ravel()
"""Where a log frequency axis gets a minor grid line: 2…9 × 10ⁿ, 10⁻⁴ to 10⁸ Hz."""
_MINOR_Y = ((10.0 ** np.arange(-20, 12))[:, None] * np.arange(2, 10)[None, :]).ravel()


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_MATHTEXT_LOG = re.compile(r"\$\\mathdefault\{(-?)(?:([^\\{}]+)\\times)?(\d+)\^\{(-?\d+)\}\}\$")


SHORT_LOG_RANGE = 100.0
"""A log axis whose ends differ by less than this factor is labelled in plain decimals."""


class PlainLogFormatter(LogFormatterSciNotation):
    """matplotlib's log-axis labels in plain text, ``10⁻³``, ``4×10¹``, not mathtext.

    matplotlib writes them as mathtext (``$\\mathdefault{10^{-3}}$``), and parsing a
    mathtext string costs about 30 ms the first time a process meets it: half of the
    mathtext ``reproduce`` parsed (0.6 of 1.3 s). The labels are
    :class:`~matplotlib.ticker.LogFormatterSciNotation`'s (which ticks get one, the
    coefficient and exponent), written with Unicode superscripts and the minus sign; a
    label of another form passes unchanged. On an axis over less than two decades
    (:data:`SHORT_LOG_RANGE`) the ticks labelled are written as plain decimals, ``6``,
    ``10``, ``40``, as a reader of a 6–40 µrad axis expects (between 10⁻³ and 10⁶).

    Examples
    --------
    >>> f = PlainLogFormatter()
    >>> f(1e-3), f(1e2), f(-1e4)
    ('10⁻³', '10²', '−10⁴')
    >>> PlainLogFormatter(labelOnlyBase=False)(40.0)
    '4×10¹'
    >>> ax = Figure().subplots()
    >>> log_scale(ax, "y")
    >>> _ = ax.set_ylim(6.0, 40.0)
    >>> ax.yaxis.get_major_formatter()(10.0), ax.yaxis.get_minor_formatter()(40.0)
    ('10', '40')
    """

    def __call__(self, x: float, pos: int | None = None) -> str:
        label = str(super().__call__(x, pos))
        if label and self._short() and 1e-3 <= abs(x) < 1e6:
            return f"{x:.6g}".replace("-", "−")
        match = _MATHTEXT_LOG.fullmatch(label)
        if match is None:
            return label
        sign, coefficient, base, exponent = match.groups()
        return (("−" if sign else "") + (f"{coefficient}×" if coefficient else "")
                + base + exponent.translate(_SUPERSCRIPT))

    def _short(self) -> bool:
        if self.axis is None:
            return False
        lo, hi = sorted(abs(float(v)) for v in self.axis.get_view_interval())
        return bool(lo > 0.0 and hi / lo < SHORT_LOG_RANGE)


def log_scale(ax: Axes, axis: str = "x") -> None:
    """Make an axis logarithmic, its labels plain text (:class:`PlainLogFormatter`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    axis : {"x", "y"}
        Which axis.

    Examples
    --------
    >>> ax = Figure().subplots()
    >>> log_scale(ax, "y")
    >>> ax.get_yscale(), ax.yaxis.get_major_formatter()(1e-6)
    ('log', '10⁻⁶')
    """
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_formatter(PlainLogFormatter())
    target.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))  # as LogScale does


def style_frequency_axis(ax: Axes) -> None:
    """A log frequency axis in Hz with a light major and minor grid.

    The minor grid (2…9 × 10ⁿ) is one line collection rather than two dozen minor
    ticks an axes: matplotlib lays out every tick of every axes several times per
    saved figure, and the minor ticks of the Bode panels were most of the time
    ``reproduce`` spent rendering.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose x axis is frequency in Hz.

    Examples
    --------
    >>> ax = Figure().subplots()
    >>> style_frequency_axis(ax)
    >>> ax.get_xscale(), len(ax.collections)
    ('log', 1)
    """
    log_scale(ax, "x")
    ax.grid(True, which="major", linewidth=0.8, alpha=0.6)
    minor_log_grid(ax, "x")


def minor_log_grid(ax: Axes, axis: str = "x") -> None:
    """A light minor grid at 2…9 × 10ⁿ on a log axis, as one line collection (no minor ticks).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    axis : {"x", "y"}
        Which axis is logarithmic.

    Examples
    --------
    >>> ax = Figure().subplots()
    >>> ax.set_yscale("log")
    >>> minor_log_grid(ax, "y")
    >>> len(ax.collections), len(ax.yaxis.get_minorticklocs())
    (1, 0)
    """
    if axis == "x":
        ax.xaxis.set_minor_locator(NullLocator())
        ends = np.stack([np.zeros_like(_MINOR_X), np.ones_like(_MINOR_X)], axis=1)
        segments = np.stack([np.repeat(_MINOR_X[:, None], 2, axis=1), ends], axis=2)
        transform = ax.get_xaxis_transform()
    else:
        ax.yaxis.set_minor_locator(NullLocator())
        ends = np.stack([np.zeros_like(_MINOR_Y), np.ones_like(_MINOR_Y)], axis=1)
        segments = np.stack([ends, np.repeat(_MINOR_Y[:, None], 2, axis=1)], axis=2)
        transform = ax.get_yaxis_transform()
    grid = LineCollection(list(segments), transform=transform, colors=rcParams["grid.color"],
                          linewidths=0.4, alpha=0.3, zorder=0.9)
    grid.set_label("_minor grid")
    ax.add_collection(grid, autolim=False)


def save_figure(
    fig: Figure, data: FigureData, out_dir: str | os.PathLike[str], name: str
) -> list[Path]:
    """Write ``name.png`` (150 dpi) and ``name.csv`` into ``out_dir``, each atomically.

    ``out_dir`` is created if needed. Each file is written to a temporary
    file in ``out_dir`` and renamed into place, so a reader never sees half a
    file.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, saved as PNG.
    data : FigureData
        Its data, saved as CSV.
    out_dir : str or os.PathLike
        The folder to write into (created if missing).
    name : str
        The file name without extension.

    Returns
    -------
    list of Path
        ``[out_dir/name.png, out_dir/name.csv]``.

    Examples
    --------
    >>> import tempfile
    >>> fig = Figure()
    >>> _ = fig.subplots().plot([1.0, 10.0], [0.5, 0.25])
    >>> data = FigureData.from_columns({"frequency_hz": [1.0, 10.0], "x_m": [0.5, 0.25]})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     [p.name for p in save_figure(fig, data, tmp, "fig6")]
    ['fig6.png', 'fig6.csv']
    """
    if not name or name in (".", "..") or re.search(r"[/\\\x00]", name):
        raise InputError(f"figure name must be a plain file name without a folder, got {name!r}")
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    return [save_png(fig, folder / f"{name}.png"), data.to_csv(folder / f"{name}.csv")]


def save_png(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write a figure as a PNG file atomically (a temporary file, then a rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        The ``.png`` file; an existing one is replaced.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_png(Figure(), pathlib.Path(d) / "a.png").name
    'a.png'
    """
    return write_atomic(path, lambda handle: fig.savefig(handle, format="png", dpi=DPI))

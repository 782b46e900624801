"""Figures of robustness: the peak θ_y error of each drive over an uncertainty set.

Like :mod:`stagedecouple.figures.frequency`, each function takes results
(:class:`~stagedecouple.studies.robust.DriveRobustness`, or a
:class:`~stagedecouple.studies.robust_design.DriveComparison`) and returns a matplotlib
:class:`~matplotlib.figure.Figure` with the :class:`~stagedecouple.figures.base.FigureData`
behind it; nothing here computes a response and :mod:`matplotlib.pyplot` is never
used. Plots use µrad; the CSV keeps SI units (rad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, unique_slugs
from stagedecouple.figures.style import LEGEND_FONTSIZE, axis_label, legend_label
from stagedecouple.studies.robust import DriveRobustness
from stagedecouple.studies.robust_design import DriveComparison

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def _spread(n: int, width: float = 0.28) -> FloatArray:
    """Deterministic horizontal offsets for a strip plot (a golden-ratio sequence)."""
    offsets: FloatArray = ((np.arange(n, dtype=np.float64) * _GOLDEN) % 1.0 - 0.5) * 2.0 * width
    return offsets


def robustness_figure(
    rows: Sequence[DriveRobustness],
    *,
    names: Sequence[str] | None = None,
    title: str | None = None,
) -> tuple[Figure, FigureData]:
    """The peak θ_y error of each drive: its Monte Carlo spread, nominal value and worst case.

    Left panel: one column a drive, every Monte Carlo stage as a dot (a box
    for the quartiles and whiskers at the 5th and 95th percentiles), the
    nominal stage as a black diamond and the worst case found as a red cross;
    an unstable loop is counted in the tick label. Right panel: bars of the
    nominal value, the Monte Carlo 95th percentile and the worst case.

    The data has one row per Monte Carlo stage, ``sample`` and, per drive,
    ``peak_theta_error_<drive>_mc_rad`` (inf where unstable), with the nominal
    and worst-case values as the constant columns ``..._nominal_rad`` and
    ``..._worst_rad`` (inf unstable); samples of unequal length are padded
    with NaN.

    Parameters
    ----------
    rows : sequence of DriveRobustness
    names : sequence of str, optional
        A name for each drive (default: their labels).
    title : str, optional

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.robust import evaluate_drive
    >>> from stagedecouple.studies.uncertainty import UncertaintySet
    >>> p, u = StageParameters(), UncertaintySet({"L_g2": 0.1})
    >>> rows = [evaluate_drive(d, p, u, n_samples=6) for d in (FixedHeight("cor"), Hybrid())]
    >>> fig, data = robustness_figure(rows, names=["CoR", "hybrid"])
    >>> len(fig.axes), data.n_rows, data.columns[1]
    (2, 6, 'peak_theta_error_CoR_mc_rad')
    """
    if not rows:
        raise InputError("the robustness figure needs at least one drive")
    labels = list(names) if names is not None else [r.label for r in rows]
    if len(labels) != len(rows):
        raise InputError(f"{len(labels)} names for {len(rows)} drives")
    slugs = unique_slugs(labels)
    n = max(r.theta_samples_urad.size for r in rows)
    fig = Figure(figsize=(11.0, 4.8), layout="constrained")
    ax_mc, ax_bar = fig.subplots(1, 2, width_ratios=(1.4, 1.0))
    columns: dict[str, FloatArray] = {"sample": np.arange(n, dtype=float)}
    ticks = []
    for i, (r, label, slug) in enumerate(zip(rows, labels, slugs, strict=True)):
        v = np.asarray(r.theta_samples_urad, dtype=float)
        finite = v[np.isfinite(v)]
        unstable = int(np.count_nonzero(np.isposinf(v)))
        if finite.size:
            ax_mc.boxplot([finite], positions=[i], widths=0.5, whis=(5, 95), showfliers=False,
                          medianprops={"color": "tab:blue"})
            ax_mc.plot(i + _spread(finite.size), finite, ".", color="0.45", ms=3, alpha=0.6,
                       zorder=1)
        if math.isfinite(r.nominal_peak_urad):
            ax_mc.plot(i, r.nominal_peak_urad, "D", color="black", ms=6, zorder=3,
                       label="nominal" if i == 0 else None)
        wc = r.worst.peak_theta_error_urad
        if math.isfinite(wc):
            ax_mc.plot(i, wc, "X", color="tab:red", ms=9, zorder=3,
                       label="worst case" if i == 0 else None)
        ticks.append(label if not unstable else f"{label}\n({unstable} unstable)")
        padded = np.full(n, np.nan)
        padded[:v.size] = v * 1e-6
        columns[f"peak_theta_error_{slug}_mc_rad"] = padded
        columns[f"peak_theta_error_{slug}_nominal_rad"] = np.full(n, r.nominal_peak_urad * 1e-6)
        columns[f"peak_theta_error_{slug}_worst_rad"] = np.full(n, wc * 1e-6)
    ax_mc.set_xticks(range(len(rows)), ticks, fontsize="small")
    ax_mc.set_xlim(-0.6, len(rows) - 0.4)
    ax_mc.set_ylim(bottom=0.0)
    ax_mc.set_ylabel(axis_label("Peak |θ_y error|", "µrad"))
    ax_mc.set_title(f"Monte Carlo ({n} stages), nominal and worst case")
    ax_mc.grid(True, axis="y", alpha=0.4)
    ax_mc.legend(fontsize=LEGEND_FONTSIZE, loc="upper right")

    x = np.arange(len(rows), dtype=float)
    width = 0.27
    bars = (("nominal", [r.nominal_peak_urad for r in rows], "0.2"),
            ("MC 95th percentile", [r.theta.p95 for r in rows], "tab:blue"),
            ("worst case", [r.worst.peak_theta_error_urad for r in rows], "tab:red"))
    for j, (what, values, colour) in enumerate(bars):
        heights = [v if math.isfinite(v) else 0.0 for v in values]
        ax_bar.bar(x + (j - 1) * width, heights, width, label=what, color=colour)
    ax_bar.set_xticks(x, labels, fontsize="small", rotation=20, ha="right")
    ax_bar.set_ylabel(axis_label("Peak |θ_y error|", "µrad"))
    ax_bar.set_title("Nominal vs worst case")
    ax_bar.grid(True, axis="y", alpha=0.4)
    ax_bar.legend(fontsize=LEGEND_FONTSIZE)
    fig.suptitle(legend_label(title or "Peak θ_y error of the step test on the uncertainty set "
                                       "(drives tuned on the nominal model)"))
    return fig, FigureData.from_columns(columns)


def comparison_figure(comparison: DriveComparison) -> tuple[Figure, FigureData]:
    """:func:`robustness_figure` of the five drives of a comparison.

    Parameters
    ----------
    comparison : DriveComparison
        The result of :func:`stagedecouple.studies.robust_design.compare_drives`.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.uncertainty import UncertaintySet
    >>> from stagedecouple.studies.robust_design import DesignSettings, compare_drives
    >>> cfg = DesignSettings(orders=(1,), cutoff_factors=(1.0,), refine_starts=0)
    >>> c = compare_drives(StageParameters(), UncertaintySet({"J_y": 0.1}), n_samples=4,
    ...                    settings=cfg)
    >>> fig, data = comparison_figure(c)
    >>> [t.get_text() for t in fig.axes[1].get_xticklabels()][-1]
    'exact'
    """
    d = comparison.design.drive
    title = (f"Peak θ_y error on the uncertainty set; robust hybrid: {d.cutoff_hz:.3g} Hz, "
             f"order {d.filter_order}")
    return robustness_figure(comparison.rows, names=comparison.names, title=title)

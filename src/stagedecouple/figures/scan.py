"""Figures of the scan test: the setpoint, the errors with their MA/MSD envelope, the metrics.

Like :mod:`stagedecouple.figures.frequency`, each function takes results
(:class:`~stagedecouple.studies.scan.ScanResult`) and returns a matplotlib
:class:`~matplotlib.figure.Figure` with the :class:`~stagedecouple.figures.base.FigureData`
behind it; nothing here computes a response and :mod:`matplotlib.pyplot` is never
used. Plots use mm, m/s², nm or µm, µrad and s; the CSV keeps SI units.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, log_scale, unique_slugs
from stagedecouple.figures.style import (
    LEGEND_FONTSIZE,
    bar_text,
    drive_styles,
    legend_label,
    outside_legend,
)
from stagedecouple.studies.scan import ScanResult


def _labels(results: Sequence[ScanResult]) -> list[str]:
    """Drive labels, with the feedforward mode when the results do not all share one."""
    modes = {r.feedforward for r in results}
    if len(modes) == 1:
        return [r.label for r in results]
    return [f"{r.label}, feedforward {r.feedforward}" for r in results]


def _check_same_setpoint(results: Sequence[ScanResult]) -> None:
    if not results:
        raise InputError("the scan figure needs at least one scan result")
    t0 = results[0].setpoint.t
    for r in results[1:]:
        if r.setpoint.t.shape != t0.shape or not np.array_equal(r.setpoint.x,
                                                                 results[0].setpoint.x):
            raise InputError(
                "the scan figure compares drives on one move: give results of the same "
                "profile and sample rate"
            )


def _x_error_scale(results: Sequence[ScanResult]) -> tuple[float, str]:
    """nm below 10 µm of peak error, µm above."""
    peak = max(float(np.max(np.abs(r.signals["e_x"]))) for r in results)
    return (1e9, "nm") if peak < 10e-6 else (1e6, "µm")


def _on_grid(r: ScanResult, trace: FloatArray) -> FloatArray:
    """An MA or MSD trace placed on the sample grid (NaN where no window is centred)."""
    fs = r.setpoint.sample_rate_hz
    out = np.full(r.setpoint.t.size, np.nan)
    # an even window's centre falls between two samples: put it on the earlier one
    start = int(np.floor(float(r.window_time_s[0]) * fs + 1e-6)) if r.window_time_s.size else 0
    out[start:start + trace.size] = trace
    return out


def _shade_scan(ax: Axes, r: ScanResult) -> None:
    ax.axvspan(r.setpoint.scan_start_s, r.setpoint.scan_end_s, color="0.85", alpha=0.6, lw=0,
               zorder=0)


def scan_figure(
    results: Sequence[ScanResult], title: str | None = None
) -> tuple[Figure, FigureData]:
    """The scan test for several drives: setpoint, x error and θ_y error over time.

    Top: the position setpoint (mm) and its acceleration (m/s², right axis).
    Middle and bottom: ``e_x`` (nm, or µm when an error exceeds 10 µm) and
    ``e_θ`` (µrad) of each result. The constant-velocity part is shaded grey;
    over it each error carries its exposure-window envelope ``MA ± MSD``
    (:func:`stagedecouple.studies.scan.moving_average_std`), drawn in the drive's colour.

    Parameters
    ----------
    results : sequence of ScanResult
        Results of one profile at one sample rate (different drives, feedforward modes).
    title : str, optional
        The figure title; a summary of the profile by default.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Three panels sharing the time axis.
    data : FigureData
        ``time_s``, ``x_ref_m``, ``a_ref_m_per_s2``, then per result
        ``e_x_<drive>_m``, ``e_theta_<drive>_rad`` and the MA/MSD traces
        ``ma_x_<drive>_m``, ``msd_x_<drive>_m``, ``ma_theta_<drive>_rad``,
        ``msd_theta_<drive>_rad`` (NaN where no exposure window is centred).

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.scan import scan_tests
    >>> rs = scan_tests(StageParameters(), [FixedHeight("cor"), Hybrid()])
    >>> fig, data = scan_figure(rs)
    >>> len(fig.axes), data.columns[:4]
    (4, ('time_s', 'x_ref_m', 'a_ref_m_per_s2', 'e_x_CoR_m'))
    """
    _check_same_setpoint(results)
    sp = results[0].setpoint
    t = sp.t
    labels = _labels(results)
    slugs = unique_slugs(labels)
    fig = Figure(figsize=(8.0, 8.5), layout="constrained")
    ax_sp, ax_x, ax_t = fig.subplots(3, 1, sharex=True)
    ax_a = ax_sp.twinx()

    ax_sp.plot(t, sp.x * 1e3, color="k", lw=1.4, label=r"$x^*$")
    ax_a.plot(t, sp.a, color="C7", lw=1.0, ls="--", label=r"$a^*$")
    ax_sp.set_ylabel(r"Position $x^*$ [mm]")
    ax_a.set_ylabel(r"Acceleration $a^*$ [m/s²]", color="C7")
    ax_a.tick_params(axis="y", colors="C7")
    handles = ax_sp.get_lines() + ax_a.get_lines()
    ax_sp.legend(handles=handles, labels=[h.get_label() for h in handles],
                 loc="lower right", fontsize=LEGEND_FONTSIZE)  # where x* and a* are not

    scale_x, unit_x = _x_error_scale(results)
    columns: dict[str, FloatArray] = {"time_s": t, "x_ref_m": sp.x, "a_ref_m_per_s2": sp.a}
    styles = drive_styles(None, len(results), labels)
    for r, label, slug, style in zip(results, labels, slugs, styles, strict=True):
        color = style["color"]
        for ax, signal, ma, msd, scale in (
            (ax_x, r.signals["e_x"], r.ma_x, r.msd_x, scale_x),
            (ax_t, r.signals["e_theta"], r.ma_theta, r.msd_theta, 1e6),
        ):
            ax.plot(t, signal * scale, color=color, ls=style["linestyle"], lw=1.0,
                    label=legend_label(label))
            tw = r.window_time_s
            ax.fill_between(tw, (ma - msd) * scale, (ma + msd) * scale, color=color,
                            alpha=0.25, lw=0)
            ax.plot(tw, ma * scale, color=color, lw=0.8, ls=":")
        columns[f"e_x_{slug}_m"] = r.signals["e_x"]
        columns[f"e_theta_{slug}_rad"] = r.signals["e_theta"]
        columns[f"ma_x_{slug}_m"] = _on_grid(r, r.ma_x)
        columns[f"msd_x_{slug}_m"] = _on_grid(r, r.msd_x)
        columns[f"ma_theta_{slug}_rad"] = _on_grid(r, r.ma_theta)
        columns[f"msd_theta_{slug}_rad"] = _on_grid(r, r.msd_theta)

    ax_x.set_ylabel(f"x error $e_x$ [{unit_x}]")
    ax_t.set_ylabel(r"$\theta_y$ error $e_\theta$ [µrad]")
    ax_t.set_xlabel("Time [s]")
    for ax in (ax_sp, ax_x, ax_t):
        _shade_scan(ax, results[0])
        ax.grid(True, alpha=0.4)
    for ax in (ax_x, ax_t):
        ax.axhline(0.0, color="0.5", lw=0.6)
    handles_t, labels_t = ax_t.get_legend_handles_labels()
    outside_legend(fig, handles=handles_t, labels=labels_t, ncols=min(len(labels_t), 4))
    ax_t.set_xlim(float(t[0]), float(t[-1]))
    window_ms = results[0].exposure_window_s * 1e3
    ax_x.set_title(f"constant-velocity part shaded; band: MA ± MSD over a {window_ms:g} ms "
                   f"exposure window, dotted: MA", fontsize="small")
    p = results[0].profile
    modes = {r.feedforward for r in results}
    ff = f", feedforward {next(iter(modes))}" if len(modes) == 1 else ""
    fig.suptitle(title or (
        f"Scan test: {p.distance_m * 1e3:g} mm at {p.velocity_m_s * 1e3:g} mm/s, "
        f"a ≤ {p.acceleration_m_s2:g} m/s², j ≤ {p.jerk_m_s3:g} m/s³{ff}"
    ))
    return fig, FigureData.from_columns(columns)


_METRICS = (
    ("ma_x_nm", "max |MA| of $e_x$ [nm]"),
    ("msd_x_nm", "max MSD of $e_x$ [nm]"),
    ("ma_theta_urad", r"max |MA| of $e_\theta$ [µrad]"),
    ("msd_theta_urad", r"max MSD of $e_\theta$ [µrad]"),
)


def scan_metrics_figure(
    results: Sequence[ScanResult], title: str | None = None
) -> tuple[Figure, FigureData]:
    """Bar charts of the scan metrics (max |MA| and max MSD of e_x and e_θ), one bar a result.

    The value axes are logarithmic when the bars span more than two decades
    (the exact drive's pitch error is a million times below the CoR drive's), with
    ticks at the decades only (each bar is labelled with its value).

    Parameters
    ----------
    results : sequence of ScanResult
        The scan tests to compare, one bar each.
    title : str, optional
        The figure title; a default if not given.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Four panels.
    data : FigureData
        One row; columns ``<metric>_<drive>``, e.g. ``ma_x_nm_CoR``.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.scan import scan_tests
    >>> rs = scan_tests(StageParameters(), [FixedHeight("cor"), Hybrid()])
    >>> fig, data = scan_metrics_figure(rs)
    >>> len(fig.axes), data.columns[0], data.n_rows
    (4, 'ma_x_nm_CoR', 1)
    """
    if not results:
        raise InputError("the scan metrics figure needs at least one scan result")
    labels = _labels(results)
    slugs = unique_slugs(labels)
    fig = Figure(figsize=(9.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    positions = np.arange(len(results))
    colors = [s["color"] for s in drive_styles(None, len(results), labels)]
    columns: dict[str, list[float]] = {}
    for ax, (key, ylabel) in zip(axes, _METRICS, strict=True):
        values = np.array([float(r.metrics.to_dict()[key]) for r in results])
        bars = ax.bar(positions, values, color=colors)
        ax.bar_label(bars, labels=[bar_text(v) for v in values], fontsize=8.0, padding=2)
        positive = values[values > 0]
        if positive.size and positive.max() > 100.0 * positive.min():
            log_scale(ax, "y")
            ax.yaxis.set_minor_locator(NullLocator())  # decades: each bar says its value
            ax.set_ylim(positive.min() / 3.0, positive.max() * 4.0)  # room for the labels
        elif positive.size:
            ax.set_ylim(0.0, positive.max() * 1.15)
        ax.set_ylabel(ylabel)
        ax.set_xticks(positions, labels, rotation=20, ha="right", fontsize="small")
        ax.grid(True, axis="y", alpha=0.4)
        for slug, value in zip(slugs, values, strict=True):
            columns[f"{key}_{slug}"] = [float(value)]
    window_ms = results[0].exposure_window_s * 1e3
    fig.suptitle(title or f"Scan metrics over a {window_ms:g} ms exposure window "
                          f"(constant-velocity part only)")
    return fig, FigureData.from_columns(columns)

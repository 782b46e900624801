"""The "beyond the paper" part of ``reproduce``: exact drive, filter orders, scan, robustness.

Four pieces, each a figure or a table the report embeds:

1. **What decoupling costs** (:func:`cost_table`): for CoR, CoG, the hybrid
   with complementary filters of order 1 to 4 and the exact drive, the 100 µm
   step test of the sampled 10 kHz loop (peak θ_y error, peak motor forces)
   and the peak |g21| over 1–1000 Hz; with :func:`g21_figure`, their g21.
2. **The scan test** (:func:`scan_results`, :func:`scan_table`): CoR, CoG,
   hybrid and exact on the default jerk-limited scan with model feedforward,
   MA and MSD over the 10 ms exposure window.
3. **Robustness** (:func:`robust_comparison`): the comparison of
   :func:`stagedecouple.studies.robust_design.compare_drives` on the issue's
   uncertainty set, ±10 % on every parameter and a payload that moves the
   CoG by ±20 %, with a smaller Monte Carlo sample than the CLI's default so
   that ``reproduce`` stays within a minute.
4. :func:`beyond_section`, the HTML of it all.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.filters import ComplementaryFilter
from stagedecouple.figures.frequency import FigureData, decibels, style_frequency_axis, unique_slugs
from stagedecouple.io.tables import Table, table_of
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.frequency import frequency_response
from stagedecouple.loop.timeresp import StepResponse, step_responses
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.robust import UncertaintySet, default_uncertainty
from stagedecouple.studies.robust_design import DesignSettings, DriveComparison, compare_drives
from stagedecouple.studies.scan import COMPARED_DRIVES, ScanResult, scan_tests

SAMPLE_RATE_HZ = 10e3
G21_BAND_HZ = (1.0, 1000.0)
REPORT_SAMPLES = 64
"""Monte Carlo draws of the report's robustness comparison (the CLI's default is 200)."""


def cost_drives() -> tuple[Drive, ...]:
    """CoR, CoG, the hybrid with filter orders 1–4 (break-frequency cutoff), exact.

    Examples
    --------
    >>> [d.label for d in cost_drives()][::6]
    ['CoR', 'exact']
    """
    hybrids = tuple(Hybrid(filter_order=n) for n in range(1, 5))
    return (FixedHeight("cor"), FixedHeight("cog"), *hybrids, ExactDecoupling())


def _drive_name(drive: Drive) -> str:
    if isinstance(drive, Hybrid):
        return f"hybrid, order {drive.filter_order}"
    return drive.label


@dataclass(frozen=True)
class DecouplingStudy:
    """g21 and the step test of :func:`cost_drives` on one stage (model = true stage).

    Parameters
    ----------
    drives : tuple of Drive
        The drives of :func:`cost_drives`.
    frequency_hz : ndarray
        Frequencies of ``g21``, Hz, shape ``(F,)``.
    g21 : ndarray
        θ_y/f_x of each drive, rad/N, complex, shape ``(drive, F)``.
    responses : tuple of StepResponse
        The step test of each drive on the sampled loop.
    """

    drives: tuple[Drive, ...]
    frequency_hz: FloatArray
    g21: ComplexArray  # [drive, frequency], rad/N
    responses: tuple[StepResponse, ...]


def decoupling_study(params: StageParameters) -> DecouplingStudy:
    """g21 from 0.1 Hz to 10 kHz and the 100 µm step test of the 10 kHz sampled loop.

    Parameters
    ----------
    params : StageParameters
        The stage, both model and true plant, SI units.

    Examples
    --------
    >>> s = decoupling_study(StageParameters())
    >>> s.g21.shape, len(s.responses)
    ((7, 600), 7)
    """
    drives = cost_drives()
    f = np.geomspace(0.1, 10e3, 600)
    g21 = frequency_response(params, list(drives), f).entry("g21").reshape(len(drives), -1)
    responses = step_responses([closed_loop(params, d, sample_rate_hz=SAMPLE_RATE_HZ)
                                for d in drives])
    return DecouplingStudy(drives, f, g21, tuple(responses))


def cost_table(study: DecouplingStudy) -> Table:
    """Step test and peak |g21| over :data:`G21_BAND_HZ` of each drive of the study.

    Parameters
    ----------
    study : DecouplingStudy
        The study of :func:`decoupling_study`.

    Examples
    --------
    >>> t = cost_table(decoupling_study(StageParameters()))
    >>> t.rows[2][0], round(float(t.rows[2][1]), 1)
    ('hybrid, order 1', 15.1)
    """
    lo, hi = G21_BAND_HZ
    band = (study.frequency_hz >= lo) & (study.frequency_hz <= hi)
    peak_g21 = np.max(np.abs(study.g21[:, band]), axis=1)
    rows = []
    for d, r, g in zip(study.drives, study.responses, peak_g21, strict=True):
        m = r.metrics
        force = m.peak_force_n or {}
        rows.append([_drive_name(d), m.peak_theta_error_urad, force.get("f_x1"),
                     force.get("f_x2"), m.peak_torque_nm, float(g) * 1e6,
                     float(g / peak_g21[0])])
    return table_of(
        [("drive", "drive"), ("peak_theta_error_urad", "peak θ_y error [µrad]"),
         ("peak_f_x1_n", "peak f_x1 [N]"), ("peak_f_x2_n", "peak f_x2 [N]"),
         ("peak_tau_y_n_m", "peak τ_y [N·m]"),
         ("peak_g21_urad_per_n", f"peak |g21|, {lo:g}–{hi:g} Hz [µrad/N]"),
         ("peak_g21_relative_to_cor", "relative to CoR")],
        rows,
    )


def decoupling_figure(study: DecouplingStudy) -> tuple[Figure, FigureData]:
    """|g21| over frequency (left) and the θ_y error of the step test (right), a line a drive.

    The exact drive's |g21| is round-off (about 1e-15 of the CoR drive's) and is
    left off the magnitude axis, with a note; its θ_y error is drawn.

    Parameters
    ----------
    study : DecouplingStudy
        The study of :func:`decoupling_study`.

    Examples
    --------
    >>> fig, data = decoupling_figure(decoupling_study(StageParameters()))
    >>> len(fig.axes), data.columns[:2]
    (2, ('frequency_hz', 'g21_CoR_db'))
    """
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax_g, ax_t = fig.subplots(1, 2)
    names = [_drive_name(d) for d in study.drives]
    columns: dict[str, FloatArray] = {"frequency_hz": study.frequency_hz}
    for name, slug, g, d in zip(names, unique_slugs(names), study.g21, study.drives,
                                strict=True):
        db = decibels(g)
        columns[f"g21_{slug}_db"] = db
        if not isinstance(d, ExactDecoupling):
            ax_g.plot(study.frequency_hz, db, label=name)
    style_frequency_axis(ax_g)
    ax_g.set_xlabel("Frequency [Hz]")
    ax_g.set_ylabel("|g21| [dB re 1 rad/N]")
    ax_g.set_title("g21 = θ_y / f_x (exact drive: round-off, off the scale)", fontsize=10)
    ax_g.legend(fontsize=8)
    for name, r in zip(names, study.responses, strict=True):
        ax_t.plot(r.time_s * 1e3, r.signals["e_theta"] * 1e6, label=name)
    ax_t.set_xlabel("Time [ms]")
    ax_t.set_ylabel("θ_y error [µrad]")
    ax_t.set_title("100 µm step in x*, sampled loop at 10 kHz", fontsize=10)
    ax_t.grid(True, alpha=0.4)
    ax_t.legend(fontsize=8)
    return fig, FigureData.from_columns(columns)


def scan_results(params: StageParameters) -> list[ScanResult]:
    """The default scan test for CoR, CoG, the hybrid (order 1) and the exact drive.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> [r.label for r in scan_results(StageParameters())]
    ['CoR', 'CoG', 'hybrid (CoR, CoG)', 'exact']
    """
    return scan_tests(params, COMPARED_DRIVES)


def scan_table(results: Sequence[ScanResult]) -> Table:
    """MA/MSD of e_x and e_θ while scanning, and the peaks during acceleration.

    Parameters
    ----------
    results : sequence of ScanResult
        The scan tests, one row each.

    Examples
    --------
    >>> t = scan_table(scan_results(StageParameters()))
    >>> t.rows[0][0], round(float(t.rows[0][3]))
    ('CoR', 158)
    """
    keys = [("ma_x_nm", "max |MA| e_x [nm]"), ("msd_x_nm", "max MSD e_x [nm]"),
            ("ma_theta_urad", "max |MA| e_θ [µrad]"), ("msd_theta_urad", "max MSD e_θ [µrad]"),
            ("peak_accel_x_error_nm", "peak e_x accelerating [nm]"),
            ("peak_accel_theta_error_urad", "peak e_θ accelerating [µrad]")]
    rows = []
    for r in results:
        d = r.metrics.to_dict()
        rows.append([r.label, *(d[k] for k, _ in keys), max(r.metrics.peak_force_n.values())])
    return table_of([("drive", "drive"), *keys, ("peak_force_n", "peak motor force [N]")], rows)


def robust_comparison(
    params: StageParameters,
    uncertainty: UncertaintySet | None = None,
    n_samples: int = REPORT_SAMPLES,
    progress: Callable[[str], None] | None = None,
) -> DriveComparison:
    """:func:`~stagedecouple.studies.robust_design.compare_drives` on the issue's uncertainty set.

    ``uncertainty`` defaults to :func:`~stagedecouple.studies.robust.default_uncertainty`
    (±10 % on every stage parameter, a payload moving the CoG by ±20 %); the
    Monte Carlo sample has ``n_samples`` stages, seed 0.

    Parameters
    ----------
    params : StageParameters
        The nominal stage, SI units.
    uncertainty : UncertaintySet, optional
        The true stages to test on; the issue's default set by default.
    n_samples : int, optional
        Number of Monte Carlo stages (default 64).
    progress : callable, optional
        Called with one line of progress text at each step; silent by default.

    Examples
    --------
    >>> c = robust_comparison(StageParameters(), UncertaintySet({"L_g2": 0.05}), n_samples=4)
    >>> c.names[2], c.row("hybrid (robust)").worst.peak_theta_error_urad <= \\
    ...     c.row("hybrid (paper rule)").worst.peak_theta_error_urad
    ('hybrid (paper rule)', True)
    """
    return compare_drives(params, uncertainty or default_uncertainty(params), n_samples=n_samples,
                          seed=0, settings=DesignSettings(), progress=progress)


def _peak(table: Table, drive: str, column: str) -> float:
    row = next(r for r in table.rows if r[0] == drive)
    value = row[table.columns.index(column)]
    return float("nan") if value is None or isinstance(value, str) else float(value)


def _filter_overshoot() -> str:
    """max(|L|, |H|) over frequency of each filter order, e.g. "1.00, 1.15, 1.30, 1.61"."""
    s = 2j * np.pi * np.geomspace(1e-3, 1e3, 6001)  # cutoff 1 Hz; the peak does not move
    peaks = [max(np.abs(f.lowpass(s)).max(), np.abs(f.highpass(s)).max())
             for f in (ComplementaryFilter(1.0, n) for n in range(1, 5))]
    return ", ".join(f"{p:.2f}" for p in peaks) + " for orders 1 to 4"


def _costs_finding(costs: Table) -> str:
    peaks = {str(r[0]): _peak(costs, str(r[0]), "peak_theta_error_urad") for r in costs.rows}
    hybrids = {k: v for k, v in peaks.items() if k.startswith("hybrid")}
    best = min(hybrids, key=lambda k: hybrids[k])
    listing = ", ".join(f"{k.split()[-1]}: {v:.1f}" for k, v in hybrids.items())
    text = f"Peak θ_y error of the hybrid by filter order [µrad] — {listing}; the best is "
    if best == "hybrid, order 1":
        text += ("order 1, the paper's. A higher order is not a better drive here. Two facts "
                 "bear on it: ")
    else:
        text += f"{html.escape(best)}. Two facts bear on the higher orders: "
    text += (f"near the crossover the higher-order pairs overshoot (the largest of |L| and |H| "
             f"is {_filter_overshoot()}), so the virtual height leaves the segment between CoR "
             f"and CoG just where g21 peaks; and the binomial split lets the high-pass rise "
             f"only as s^m below the cutoff, m = "
             f"{', '.join(str(ComplementaryFilter(1.0, n).split_power) for n in range(1, 5))}.")
    exact, hybrid = (max(_peak(costs, k, "peak_f_x1_n"), _peak(costs, k, "peak_f_x2_n"))
                     for k in ("exact", "hybrid, order 1"))
    text += (f" The exact drive's largest motor force is {exact:.2f} N, against {hybrid:.2f} N "
             f"for the order-1 hybrid.")
    return text


def _robust_finding(c: DriveComparison) -> str:
    worst = {n: r.worst.peak_theta_error_urad for n, r in zip(c.names, c.rows, strict=True)}
    nominal = {n: r.nominal_peak_urad for n, r in zip(c.names, c.rows, strict=True)}
    text = "Worst case found [µrad]: " + ", ".join(
        f"{html.escape(n)} {v:.1f}" for n, v in worst.items()) + ". "
    exact, robust = worst["exact"], worst["hybrid (robust)"]
    if exact >= 0.9 * robust:
        text += (f"The exact drive, {nominal['exact']:.3g} µrad on the nominal model, is no "
                 f"safer than the robust hybrid once the model is wrong ({exact:.1f} against "
                 f"{robust:.1f} µrad): its zero is placed on the nominal M_x2 L_g2, and a "
                 f"shifted CoG moves the true one.")
    else:
        text += (f"The exact drive keeps a clear margin under model error ({exact:.1f} against "
                 f"{robust:.1f} µrad for the robust hybrid).")
    return text


def _design_sentence(c: DriveComparison) -> str:
    d = c.design
    text = (f"The robust hybrid ({html.escape(d.drive.label)}, filter order "
            f"{d.drive.filter_order}) minimizes the worst-case peak θ_y error of the step test "
            f"within a motor force limit of {c.force_limit_n:g} N. ")
    if d.paper_rule_feasible:
        text += ("The paper's rule is one of its finalists, scored by the same worst-case "
                 "search, so by that search the robust design is never worse.")
    else:
        text += "The paper's rule exceeds the force limit and was no candidate."
    return text


def beyond_section(
    images: Callable[[str], str],
    costs: Table,
    scan: Table,
    comparison: DriveComparison,
) -> str:
    """The report's HTML section; ``images(name)`` embeds ``name.png``.

    Parameters
    ----------
    images : callable
        ``images(name)`` gives the HTML that embeds ``name.png``.
    costs : Table
        The table of :func:`cost_table`.
    scan : Table
        The table of :func:`scan_table`.
    comparison : DriveComparison
        The result of :func:`robust_comparison`.

    Examples
    --------
    >>> p = StageParameters()
    >>> c = robust_comparison(p, UncertaintySet({"J_y": 0.05}), n_samples=2)
    >>> text = beyond_section(lambda name: f"[{name}]", cost_table(decoupling_study(p)),
    ...                       scan_table(scan_results(p)), c)
    >>> text.count("<table>"), "[robustness]" in text
    (2, True)
    """
    return f"""
<h2>Beyond the paper</h2>
<h3>Exact decoupling and higher-order complementary filters</h3>
<p>The exact drive makes the virtual height follow
L_fx(s) = M_x2 L_g2 s² / ((M_x1 + M_x2) s² + C_x1 s + K_x1), the zero of g21 in eq. (4), so
g21 vanishes at every frequency on the model. The hybrid's complementary pair L + H = 1 can be
of order 1 to 4 (from the binomial expansion of (s + ω)ⁿ, the cutoff at the break frequency of
g21). The step test is of the sampled 10 kHz loop, the stage model being the true stage.</p>
{images("beyond_decoupling")}
{costs.to_html()}
<p>{_costs_finding(costs)}</p>
<h3>The scan test</h3>
<p>A jerk-limited 2 mm move at 20 mm/s (2 m/s², 400 m/s³) with model feedforward through the
drive; moving average (MA) and moving standard deviation (MSD) of the errors over a 10 ms
exposure window inside the constant-velocity part (shaded).</p>
{images("scan")}
{images("scan_metrics")}
{scan.to_html()}
<h3>Robustness to model error</h3>
<p>Every drive and both controllers are designed on the nominal model; the true stage is drawn
from the uncertainty set: {html.escape(_describe(comparison.uncertainty))}.
{comparison.n_samples} Monte Carlo stages (seed {comparison.seed}) and a worst-case search
(corners, then a local search; a lower bound on the true worst case).
{_design_sentence(comparison)}</p>
{images("robustness")}
<pre>{html.escape(comparison.to_markdown())}</pre>
<p>{_robust_finding(comparison)}</p>
"""


def _describe(u: UncertaintySet) -> str:
    """"±10 % on M_x1, C_x1, …; a payload of up to 1.1 kg at … m or …" in words."""
    by_tolerance: dict[float, list[str]] = {}
    for name, rel in u.relative.items():
        by_tolerance.setdefault(rel, []).append(name)
    parts = [f"±{100 * rel:g} % on {', '.join(names)}" for rel, names in by_tolerance.items()]
    if u.payload is not None:
        pr = u.payload
        parts.append(f"a payload of up to {pr.mass_up_kg:.3g} kg at {pr.height_up_m:+.3g} m or "
                     f"{pr.mass_down_kg:.3g} kg at {pr.height_down_m:+.3g} m (moving the CoG)")
    return "; ".join(parts) or "nothing (the nominal stage)"

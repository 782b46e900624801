"""The "beyond the paper" part of ``reproduce``: exact drive, filter orders, scan, robustness.

Four pieces, each a figure or a table the report embeds:

1. **What decoupling costs** (:func:`cost_table`): for CoR, CoG, the hybrid
   with complementary filters of order 1 to 4 and the exact drive, the 100 µm
   step test of the sampled 10 kHz loop (peak θ_y error, peak motor forces)
   and the peak |g21| on the robustness comparison's grid (:data:`G21_BAND`, 200
   log-spaced frequencies from 1 to 1000 Hz, so the two tables give one value for one
   drive); with :func:`decoupling_figure`, their g21.
2. **The scan test** (:func:`scan_results`, :func:`scan_table`): CoR, CoG,
   hybrid and exact on the default jerk-limited scan with model feedforward,
   MA and MSD over the 10 ms exposure window.
3. **Robustness** (:func:`robust_comparison`): the comparison of
   :func:`stagedecouple.studies.robust_design.compare_drives` on the issue's
   uncertainty set, ±10 % on every parameter and a payload that moves the
   CoG by ±20 %, with the Monte Carlo settings of ``stagedecouple optimize``
   and the README (200 stages, seed 0), so the same rows say the same numbers;
   :func:`comparison_table` is its table for the report.

Each has a data function (:func:`costs_section`, :func:`scan_section`,
:func:`robust_section`) for :class:`~stagedecouple.report.sections.Section`;
the HTML is in ``templates/sections/``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, DriveKind, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.filters import ComplementaryFilter
from stagedecouple.figures.base import FigureData, decibels, style_frequency_axis, unique_slugs
from stagedecouple.figures.robust import comparison_figure
from stagedecouple.figures.scan import scan_figure, scan_metrics_figure
from stagedecouple.figures.style import LEGEND_FONTSIZE, drive_styles, legend_label
from stagedecouple.io.tables import Cell, Table, table_of
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.timeresp import StepResponse, loop_step_responses
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.sections import SectionOutput, figure_file, table_files
from stagedecouple.studies.robust import EvaluationSettings
from stagedecouple.studies.robust_design import DesignSettings, DriveComparison, compare_drives
from stagedecouple.studies.scan import COMPARED_DRIVES, ScanResult, scan_tests
from stagedecouple.studies.uncertainty import UncertaintySet, default_uncertainty

STEP_WINDOW_S = 0.15
"""The time shown of the step tests in the decoupling figure (the CSV has all 0.4 s), s."""
G21_BAND = EvaluationSettings()
"""The grid of every peak |g21| the report prints: the robustness comparison's (its
``band_hz``, ``band_points`` log-spaced), so the cost table and the comparison agree."""
G21_BAND_HZ = G21_BAND.band_hz
REPORT_SAMPLES = 200
"""Monte Carlo draws of the report's robustness comparison: the CLI's default and the
README's, so the report and the README give the same rows."""

REPORT_SEED = 0
"""The seed of the report's Monte Carlo sample (the CLI's default)."""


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
    peak_g21 : ndarray
        Peak |g21| of each drive on the grid of :data:`G21_BAND`, rad/N, shape ``(drive,)``.
    """

    drives: tuple[Drive, ...]
    frequency_hz: FloatArray
    g21: ComplexArray  # [drive, frequency], rad/N
    responses: tuple[StepResponse, ...]
    peak_g21: FloatArray


def decoupling_study(params: StageParameters) -> DecouplingStudy:
    """g21 from 0.1 Hz to 10 kHz, its peak on :data:`G21_BAND`, the 10 kHz loop's step test.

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
    g21 = drive_frequency_response(params, list(drives), f).entry("g21").reshape(len(drives), -1)
    responses = loop_step_responses([closed_loop(params, d) for d in drives])
    band = drive_frequency_response(params, list(drives), G21_BAND.band()).entry("g21")
    peak = np.max(np.abs(band.reshape(len(drives), -1)), axis=1)
    return DecouplingStudy(drives, f, g21, tuple(responses), peak)


def cost_table(study: DecouplingStudy) -> Table:
    """Step test and peak |g21| (on :data:`G21_BAND`'s grid) of each drive of the study.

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
    peak_g21 = study.peak_g21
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
    styles = drive_styles([d.kind for d in study.drives], len(study.drives), names)
    for name, slug, g, d, style in zip(names, unique_slugs(names), study.g21, study.drives,
                                       styles, strict=True):
        db = decibels(g)
        columns[f"g21_{slug}_db"] = db
        if not isinstance(d, ExactDecoupling):
            ax_g.plot(study.frequency_hz, db, label=legend_label(name), **style)
    style_frequency_axis(ax_g)
    ax_g.set_xlabel("Frequency [Hz]")
    ax_g.set_ylabel(r"$|g_{21}|$ [dB re 1 rad/N]")
    ax_g.set_title(r"$g_{21} = \theta_y/f_x$ (exact drive: round-off, off the scale)",
                   fontsize=10)
    ax_g.legend(fontsize=LEGEND_FONTSIZE)
    for name, r, style in zip(names, study.responses, styles, strict=True):
        ax_t.plot(r.time_s * 1e3, r.signals["e_theta"] * 1e6, label=legend_label(name), **style)
    ax_t.set_xlim(0.0, min(STEP_WINDOW_S, float(study.responses[0].time_s[-1])) * 1e3)
    ax_t.set_xlabel("Time [ms]")
    ax_t.set_ylabel(r"$\theta_y$ error [µrad]")
    ax_t.set_title(rf"100 µm step in $x^*$, sampled loop at 10 kHz (first "
                   rf"{STEP_WINDOW_S * 1e3:g} ms)", fontsize=10)
    ax_t.grid(True, alpha=0.4)
    ax_t.legend(fontsize=LEGEND_FONTSIZE)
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
    ['CoR', 'CoG', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 'exact']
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
    *,
    uncertainty: UncertaintySet | None = None,
    n_samples: int = REPORT_SAMPLES,
    progress: Callable[[str], None] | None = None,
) -> DriveComparison:
    """:func:`~stagedecouple.studies.robust_design.compare_drives` on the issue's uncertainty set.

    ``uncertainty`` defaults to :func:`~stagedecouple.studies.uncertainty.default_uncertainty`
    (±10 % on every stage parameter, a payload moving the CoG by ±20 %); the
    Monte Carlo sample has ``n_samples`` stages, seed 0.

    Parameters
    ----------
    params : StageParameters
        The nominal stage, SI units.
    uncertainty : UncertaintySet, optional
        The true stages to test on; the issue's default set by default.
    n_samples : int, optional
        Number of Monte Carlo stages (default :data:`REPORT_SAMPLES`, 200).
    progress : callable, optional
        Called with one line of progress text at each step; silent by default.

    Examples
    --------
    >>> c = robust_comparison(StageParameters(), uncertainty=UncertaintySet({"L_g2": 0.05}),
    ...                       n_samples=4)
    >>> c.names[2], c.row("hybrid (robust)").worst.peak_theta_error_urad <= \\
    ...     c.row("hybrid (paper rule)").worst.peak_theta_error_urad
    ('hybrid (paper rule)', True)
    """
    return compare_drives(params, uncertainty or default_uncertainty(params), n_samples=n_samples,
                          seed=REPORT_SEED, settings=DesignSettings(), progress=progress)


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


def costs_finding(study: DecouplingStudy, costs: Table) -> str:
    """What the cost table says about filter orders and the exact drive, from its numbers.

    Parameters
    ----------
    study : DecouplingStudy
        The study the table was made of (its drives' kinds pick the hybrids).
    costs : Table
        :func:`cost_table` of it.

    Examples
    --------
    >>> s = decoupling_study(StageParameters())
    >>> costs_finding(s, cost_table(s))[:40]
    'Peak θ_y error of the hybrid by filter o'
    """
    names = [_drive_name(d) for d in study.drives]
    peaks = {n: _peak(costs, n, "peak_theta_error_urad") for n in names}
    hybrids = {n: peaks[n] for n, d in zip(names, study.drives, strict=True)
               if d.kind is DriveKind.HYBRID}
    best = min(hybrids, key=lambda k: hybrids[k])
    listing = ", ".join(f"{k.split()[-1]}: {v:.1f}" for k, v in hybrids.items())
    text = f"Peak θ_y error of the hybrid by filter order [µrad] — {listing}; the best is "
    if best == "hybrid, order 1":
        text += ("order 1, the paper's. A higher order is not a better drive here. Two facts "
                 "bear on it: ")
    else:
        text += f"{best}. Two facts bear on the higher orders: "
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


def robust_finding(c: DriveComparison) -> str:
    """The worst cases of the comparison and what they say about the exact drive.

    Parameters
    ----------
    c : DriveComparison
        The result of :func:`robust_comparison`.

    Examples
    --------
    >>> c = robust_comparison(StageParameters(), uncertainty=UncertaintySet({"J_y": 0.05}),
    ...                       n_samples=2)
    >>> robust_finding(c)[:26]
    'Worst case found [µrad]: C'
    """
    worst = {n: r.worst.peak_theta_error_urad for n, r in zip(c.names, c.rows, strict=True)}
    nominal = {n: r.nominal_peak_urad for n, r in zip(c.names, c.rows, strict=True)}
    text = "Worst case found [µrad]: " + ", ".join(
        f"{n} {v:.1f}" for n, v in worst.items()) + ". "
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


def design_sentence(c: DriveComparison) -> str:
    """How the robust hybrid was chosen, in one or two sentences.

    Parameters
    ----------
    c : DriveComparison
        The result of :func:`robust_comparison`.

    Examples
    --------
    >>> c = robust_comparison(StageParameters(), uncertainty=UncertaintySet({"J_y": 0.05}),
    ...                       n_samples=2)
    >>> design_sentence(c)[:17]
    'The robust hybrid'
    """
    d = c.design
    text = (f"The robust hybrid ({d.drive.label}, filter order "
            f"{d.drive.filter_order}) minimizes the worst-case peak θ_y error of the step test "
            f"within a motor force limit of {c.force_limit_n:g} N. ")
    if d.paper_rule_feasible:
        text += ("The paper's rule is one of its finalists, scored by the same worst-case "
                 "search, so by that search the robust design is never worse.")
    else:
        text += "The paper's rule exceeds the force limit and was no candidate."
    return text


def comparison_table(c: DriveComparison) -> Table:
    """The robustness comparison as a :class:`~stagedecouple.io.tables.Table` (µrad, N, µrad/N).

    The same numbers as :meth:`DriveComparison.to_csv`, with headers for people.

    Parameters
    ----------
    c : DriveComparison
        The result of :func:`robust_comparison`.

    Examples
    --------
    >>> c = robust_comparison(StageParameters(), uncertainty=UncertaintySet({"J_y": 0.05}),
    ...                       n_samples=2)
    >>> t = comparison_table(c)
    >>> t.headers[-1], t.rows[0][0]
    ('MC max peak |g21| [µrad/N]', 'CoR')
    """
    rows: list[list[Cell]] = []
    for name, r in zip(c.names, c.rows, strict=True):
        rows.append([name, r.label, r.nominal_peak_urad, r.theta.mean, r.theta.p95, r.theta.max,
                     r.worst.peak_theta_error_urad, r.nominal_force_n[0], r.nominal_force_n[1],
                     1e6 * r.nominal_g21_peak, 1e6 * r.g21.max])
    return table_of(
        [("drive", "drive"), ("label", "design"),
         ("nominal_peak_theta_urad", "nominal [µrad]"), ("mc_mean_urad", "MC mean [µrad]"),
         ("mc_p95_urad", "MC p95 [µrad]"), ("mc_max_urad", "MC max [µrad]"),
         ("worst_case_urad", "worst case [µrad]"), ("peak_f_x1_n", "peak f_x1 [N]"),
         ("peak_f_x2_n", "peak f_x2 [N]"), ("nominal_peak_g21_urad_per_n",
                                            "nominal peak |g21| [µrad/N]"),
         ("mc_max_peak_g21_urad_per_n", "MC max peak |g21| [µrad/N]")],
        rows,
    )


def costs_section(params: StageParameters) -> SectionOutput:
    """Exact decoupling and higher-order filters: figure, table and finding.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> costs_section  # doctest: +ELLIPSIS
    <function costs_section at ...>
    """
    study = decoupling_study(params)
    table = cost_table(study)
    return SectionOutput(
        context={"table": table, "finding": costs_finding(study, table),
         "g21_points": G21_BAND.band_points, "g21_band_hz": G21_BAND.band_hz},
        figures=(figure_file("beyond_decoupling", decoupling_figure(study)),),
        files=table_files("beyond_costs", table),
    )


def scan_section(params: StageParameters) -> SectionOutput:
    """The scan test of CoR, CoG, hybrid and exact: figures and table.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> scan_section  # doctest: +ELLIPSIS
    <function scan_section at ...>
    """
    results = scan_results(params)
    table = scan_table(results)
    return SectionOutput(
        context={"table": table},
        figures=(figure_file("scan", scan_figure(results)),
                 figure_file("scan_metrics", scan_metrics_figure(results))),
        files=table_files("scan_table", table),
    )


def robust_section(params: StageParameters) -> SectionOutput:
    """Robustness to model error: the comparison's figure, table and findings.

    Parameters
    ----------
    params : StageParameters
        The nominal stage, SI units.

    Examples
    --------
    >>> robust_section  # doctest: +ELLIPSIS
    <function robust_section at ...>
    """
    c = robust_comparison(params)
    d = c.design.drive
    return SectionOutput(
        context={"table": comparison_table(c), "uncertainty": _describe(c.uncertainty),
         "n_samples": c.n_samples, "seed": c.seed, "design": design_sentence(c),
         "finding": robust_finding(c), "robust_label": d.label,
         "robust_order": d.filter_order},
        figures=(figure_file("robustness", comparison_figure(c)),),
        files=table_files("robust_comparison", c),
    )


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

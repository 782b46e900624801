"""``reproduce``: every figure and table of the paper into one folder, with a report.html.

The folder is built beside its target and moved into place whole
(:func:`stagedecouple.io.atomic.building_folder`), so an interrupted run leaves
nothing half-written; a folder that holds something already is refused unless
``force``, and even then unless its manifest lists everything in it (the toolkit
wrote it). The report embeds its figures, so the one HTML file can be mailed.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.figure import Figure

from stagedecouple.drive.drives import Drive, Hybrid, ratio_for_height
from stagedecouple.figures.frequency import (
    FigureData,
    figure6,
    figure8_measured,
    figure8_model,
    save_figure,
)
from stagedecouple.figures.loop import interaction_figure, sensitivity_figure
from stagedecouple.figures.robust import comparison_figure
from stagedecouple.figures.scan import scan_figure, scan_metrics_figure
from stagedecouple.figures.step import figure10
from stagedecouple.io.atomic import building_folder, check_output_folder, write_text_atomic
from stagedecouple.io.manifest import MANIFEST_NAME
from stagedecouple.io.tables import Cell, Table, format_cell
from stagedecouple.loop.analysis import (
    InteractionRow,
    LoopAnalysis,
    Margins,
    interaction_table,
    loop_analysis,
)
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.report.beyond import (
    beyond_section,
    cost_table,
    decoupling_figure,
    decoupling_study,
    robust_comparison,
    scan_results,
    scan_table,
)
from stagedecouple.studies.paper import (
    PAPER_CUTOFF_HZ,
    Table2,
    measure_figure8,
    paper_drives,
    table2,
)
from stagedecouple.studies.robust_design import DriveComparison

Progress = Callable[[int, int, str], None]
"""``progress(step, total, what)``, called before each step of the work."""

LOOP_FREQUENCIES_HZ = (0.1, 1000.0, 801)
"""(lowest, highest, points) of the log grid of the loop analysis, Hz."""

LOOP_BAND_HZ = (1.0, 1000.0)
"""The band over which the loop-margins table takes the worst interaction, Hz."""

_UNITS = {
    "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
    "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m", "L_fx1": "m",
    "L_fx2": "m", "g": "m/s²",
}


@dataclass(frozen=True)
class ReproduceResult:
    """What ``reproduce`` wrote: the folder, its files, and the simulated Table II.

    Parameters
    ----------
    folder : pathlib.Path
        The results folder written.
    files : tuple of str
        The files written into it, relative to it.
    table2 : Table2
        The simulated Table II.
    """

    folder: Path
    files: tuple[str, ...]
    table2: Table2


def _silent(step: int, total: int, what: str) -> None:
    del step, total, what


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.stem)}">'


def _discussion(t: Table2) -> str:
    sim = {r.drive: r.simulated_urad for r in t.rows}
    fixed = [r for r in t.rows if not r.drive.startswith("hybrid")]
    worst_fixed = max((r.simulated_urad or 0.0) for r in fixed)
    best_fixed = min((r.simulated_urad or 0.0) for r in fixed)
    hybrid16 = t.rows[-1].simulated_urad or float("nan")
    ratio_sim = hybrid16 / (fixed[0].simulated_urad or float("nan"))
    ratio_exp = (t.rows[-1].experiment_urad or 0.0) / (fixed[0].experiment_urad or 1.0)
    del sim
    return f"""
<p>The simulation and the experiment agree on the paper's point: the hybrid drive has the
smallest peak pitch error. They do not agree on the numbers. The simulated fixed heights give
{best_fixed:.0f}–{worst_fixed:.0f} µrad against the measured 177–199 µrad, and the simulated
hybrid at 16 Hz is {ratio_sim:.2f} of the CoR drive's error where the experiment measured
{ratio_exp:.2f}. The ordering of the fixed heights also differs (the experiment has the CoR drive
best among them). Nothing has been tuned to close the gap. Likely reasons:</p>
<ul>
<li>the 2-DOF model leaves out the other four axes of the 6-DOF stage, the coarse stage,
cables and the real amplifier and sensor dynamics, which all add pitch error that no thrust
split removes: the measured floor of the hybrid (161 µrad) suggests a large share of such
error;</li>
<li>the paper gives only "poles at 20 Hz" for the controllers; the nominal models and the
controller structure used here are this toolkit's choice (see the assumptions);</li>
<li>the motor heights L_fx1, L_fx2 are not in the paper, and the CoG height is uncertain;
the hybrid's cancellation at high frequency depends on the CoG drive really acting at the CoG,
so an error in L_g2 leaves a residual coupling;</li>
<li>sample delay, quantization and sensor noise of the real controller are not modelled.</li>
</ul>"""


def _parameter_table(params: StageParameters) -> str:
    rows = "".join(
        f"<tr><td>{k}</td><td>{v:.6g}</td><td>{_UNITS[k]}</td></tr>"
        for k, v in params.to_dict().items()
    )
    derived = (
        f"<tr><td>a_cor</td><td>{ratio_for_height(params, 0.0):.4f}</td><td>–</td></tr>"
        f"<tr><td>a_cog</td><td>{ratio_for_height(params, params.L_g2):.4f}</td><td>–</td></tr>"
        f"<tr><td>break frequency of g21</td><td>{break_frequency_hz(params):.3f}</td>"
        f"<td>Hz</td></tr>"
        f"<tr><td>K_y − M_x2 g L_g2</td><td>{params.pitch_stiffness:.6g}</td><td>N·m/rad</td></tr>"
    )
    return f"<table><tr><th>parameter</th><th>value</th><th>unit</th></tr>{rows}{derived}</table>"


def _table2_html(t: Table2, rigid: Table2) -> str:
    def cell(value: float | None) -> str:
        return "unstable" if value is None else f"{value:.1f}"

    rows = "".join(
        "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>".format(
            html.escape(r.drive), cell(r.simulated_urad), cell(g.simulated_urad),
            "–" if r.experiment_urad is None else f"{r.experiment_urad:.0f}",
        )
        for r, g in zip(t.rows, rigid.rows, strict=True)
    )
    return (
        "<table><tr><th>drive</th><th>simulated, suspended axis models [µrad]</th>"
        "<th>simulated, rigid axis models [µrad]</th>"
        f"<th>measured, Table II [µrad]</th></tr>{rows}</table>" + _spread(t, rigid)
    )


def _spread(t: Table2, rigid: Table2) -> str:
    """One sentence on how much the nominal model of c1, c2 moves the simulated Table II."""
    pairs = [(r.drive, r.simulated_urad, g.simulated_urad)
             for r, g in zip(t.rows, rigid.rows, strict=True)
             if r.simulated_urad is not None and g.simulated_urad is not None]
    if not pairs:
        return ""
    name, a, b = max(pairs, key=lambda p: abs(p[1] - p[2]))
    lower = sum(g < r for _, r, g in pairs)
    return (
        f"<p>The paper says only that c1, c2 are designed by pole assignment at 20 Hz "
        f"without the coupling. Designing them on rigid-body models instead of the suspended "
        f"ones moves the simulated peaks by up to {abs(a - b):.1f} µrad ({name}: {a:.1f} "
        f"against {b:.1f}); the rigid design gives the smaller error for {lower} of "
        f"{len(pairs)} drives. Either way the ranking of the drives is "
        f"{'the same' if _ranking(t) == _ranking(rigid) else 'different'}.</p>"
    )


def _ranking(t: Table2) -> list[str]:
    return [r.drive for r in sorted(t.rows, key=lambda r: r.simulated_urad or math.inf)]


# --------------------------------------------------------------------------- loop analysis


@dataclass(frozen=True)
class _LoopRow:
    """One row of ``loop_margins.csv``: a drive's margins of both loops and its interaction."""

    drive: str
    x: Margins
    theta: Margins
    interaction: InteractionRow


_MARGIN_FIELDS = (
    ("phase_margin_deg", "phase margin [deg]"),
    ("gain_crossover_hz", "gain crossover [Hz]"),
    ("gain_margin", "gain margin"),
    ("modulus_margin", "modulus margin"),
    ("peak_sensitivity", "peak |S|"),
)


def _loop_drives() -> list[Drive]:
    """The drives of Table II: four fixed heights, the hybrid at the break frequency and at
    the paper's 16 Hz."""
    return [*paper_drives(None), paper_drives(PAPER_CUTOFF_HZ)[-1]]


def _loop_analyses(params: StageParameters) -> tuple[LoopAnalysis, ...]:
    lo, hi, n = LOOP_FREQUENCIES_HZ
    f = np.logspace(math.log10(lo), math.log10(hi), int(n))
    f_break = break_frequency_hz(params)
    out = []
    for drive in _loop_drives():
        a = loop_analysis(params, drive, f)
        if isinstance(drive, Hybrid) and drive.cutoff_hz is None:
            a = dataclasses.replace(a, label=f"{a.label} at {f_break:.2f} Hz")
        out.append(a)
    return tuple(out)


def _loop_rows(params: StageParameters, analyses: Sequence[LoopAnalysis]) -> list[_LoopRow]:
    f = analyses[0].frequency_hz
    lo, hi = LOOP_BAND_HZ
    band = f[(f >= lo * (1.0 - 1e-12)) & (f <= hi * (1.0 + 1e-12))]
    interaction = interaction_table(params, _loop_drives(), band)
    return [_LoopRow(a.label, a.x.margins, a.theta.margins, row)
            for a, row in zip(analyses, interaction, strict=True)]


_LOOP_COLUMNS = tuple(
    ["drive"]
    + [f"{loop}_{name}" for loop in ("x", "theta_y") for name, _ in _MARGIN_FIELDS]
    + ["max_column1_dominance_rad_per_m", "column1_dominance_hz",
       "max_rga11_deviation", "rga11_deviation_hz"]
)


def _loop_table(rows: Sequence[_LoopRow]) -> Table:
    def cells(row: _LoopRow) -> list[Cell]:
        out: list[Cell] = [row.drive]
        for m in (row.x, row.theta):
            out += [float(getattr(m, name)) for name, _ in _MARGIN_FIELDS]
        i = row.interaction
        return [*out, i.max_column1_dominance, i.column1_dominance_hz,
                i.max_rga_deviation, i.rga_deviation_hz]

    return Table(_LOOP_COLUMNS, tuple(_loop_headers()), tuple(tuple(cells(r)) for r in rows))


def _loop_headers() -> list[str]:
    lo, hi = LOOP_BAND_HZ
    band = f"{lo:g}–{hi:g} Hz"
    return (
        ["drive"]
        + [f"{loop}: {text}" for loop in ("x", "θ_y") for _, text in _MARGIN_FIELDS]
        + [f"max δ₁ [rad/m], {band}", "at [Hz]", f"max |λ11 − 1|, {band}", "at [Hz]"]
    )


def _loop_markdown(rows: Sequence[_LoopRow]) -> str:
    note = ("\nMargins from each loop's state space (the other loop open); gain margin as a "
            "ratio, modulus margin = min \\|1 + L\\| = 1/peak \\|S\\|; "
            "δ₁ = \\|g21\\|/\\|g11\\| (the Gershgorin column-1 ratio, < 1 means dominant) "
            "and \\|λ11 − 1\\| over the band.\n")
    return _loop_table(rows).to_markdown(digits=3) + note


def _intervals(f: np.ndarray, above: np.ndarray) -> str:
    """The frequency ranges where ``above`` holds, as text ("14.6–19.1 Hz, ...")."""
    parts = []
    i = 0
    n = len(f)
    while i < n:
        if above[i]:
            j = i
            while j + 1 < n and above[j + 1]:
                j += 1
            parts.append(f"{f[i]:.3g}–{f[j]:.3g} Hz")
            i = j + 1
        else:
            i += 1
    return ", ".join(parts)


def _loop_discussion(analyses: Sequence[LoopAnalysis], rows: Sequence[_LoopRow]) -> str:
    lo, hi = LOOP_BAND_HZ
    band = f"{lo:g}–{hi:g} Hz"
    dom = [r.interaction.max_column1_dominance for r in rows]
    best, worst = int(np.argmin(dom)), int(np.argmax(dom))
    f = analyses[0].frequency_hz
    in_band = (f >= lo * (1.0 - 1e-12)) & (f <= hi * (1.0 + 1e-12))
    dominant = [r.drive for r, d in zip(rows, dom, strict=True) if d < 1.0]
    if not dominant:
        where = _intervals(f[in_band], analyses[best].column_dominance[0][in_band] > 1.0)
        verdict = (f"No drive keeps δ₁ below 1 over the whole {band} band; even for that "
                   f"best drive it exceeds 1 over {where}.")
    elif len(dominant) == len(rows):
        verdict = f"Every drive keeps δ₁ below 1 over the whole {band} band."
    else:
        verdict = ("Only " + ", ".join(html.escape(d) for d in dominant)
                   + f" keep{'s' if len(dominant) == 1 else ''} δ₁ below 1 over the whole "
                   f"{band} band.")
    rga = [r.interaction.max_rga_deviation for r in rows]
    low, high = int(np.argmin(rga)), int(np.argmax(rga))
    sentences = [
        f"The most diagonally dominant drive is {html.escape(rows[best].drive)}: its column-1 "
        f"ratio δ₁ = |g21|/|g11| peaks at {dom[best]:.2f} rad/m "
        f"({rows[best].interaction.column1_dominance_hz:.3g} Hz), against "
        f"{dom[worst]:.1f} rad/m for {html.escape(rows[worst].drive)}. The peak of "
        f"|λ11 − 1| ranges from {rga[low]:.3f} ({html.escape(rows[low].drive)}) to "
        f"{rga[high]:.3f} ({html.escape(rows[high].drive)}).",
        verdict,
    ]
    pm_x = [r.x.phase_margin_deg for r in rows]
    mm_x = [r.x.modulus_margin for r in rows]
    margins = (f"The x-loop phase margins lie between {min(pm_x):.1f}° and {max(pm_x):.1f}° "
               f"and its modulus margins between {min(mm_x):.2f} and {max(mm_x):.2f}")
    theta = {(format_cell(r.theta.phase_margin_deg, 3), format_cell(r.theta.modulus_margin, 3))
             for r in rows}
    if len(theta) == 1:
        pm_t, mm_t = next(iter(theta))
        margins += (f"; the θ_y loop is the same for every drive (PM {pm_t}°, "
                    f"MM {mm_t}), since the split of f_x does not enter g22")
    else:
        pms = [r.theta.phase_margin_deg for r in rows]
        mms = [r.theta.modulus_margin for r in rows]
        margins += (f"; those of the θ_y loop between {min(pms):.1f}° and {max(pms):.1f}° "
                    f"and between {min(mms):.2f} and {max(mms):.2f}")
    gm = [g for r in rows for g in (r.x.gain_margin, r.theta.gain_margin)]
    if all(math.isinf(g) for g in gm):
        margins += "; no loop gain crosses the negative real axis (infinite gain margins)."
    else:
        margins += f"; the smallest gain margin is {min(gm):.3g}."
    sentences.append(margins)
    return (
        "<p>" + " ".join(sentences) + "</p>\n"
        '<p class="small">δ₁ is in rad/m, so its threshold 1 belongs to the SI scaling of '
        "the outputs (m, rad); the relative gain λ11 does not depend on units. Each loop is "
        "analysed with the other open, as the controllers were designed.</p>"
    )


def _loop_section(
    folder: Path, analyses: Sequence[LoopAnalysis], rows: Sequence[_LoopRow]
) -> str:
    lo, hi, n = LOOP_FREQUENCIES_HZ
    return f"""
<h2>Loop analysis</h2>
<p>The two SISO loops of Fig. 9, L_x = g11 c1 and L_θ = g22 c2, for the drives of Table II,
on {int(n)} log-spaced frequencies from {lo:g} to {hi:g} Hz: sensitivity |S| and complementary
sensitivity |T| with the margins, and the interaction between the loops.</p>
{_img(folder / "loop_sensitivity.png")}
{_img(folder / "loop_interaction.png")}
{_loop_table(rows).to_html(digits=3)}
{_loop_discussion(analyses, rows)}
"""


_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 60rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5rem 0; }
table { border-collapse: collapse; margin: 1rem 0; }
td, th { border: 1px solid #ccc; padding: 0.25rem 0.6rem; text-align: right; }
td:first-child, th:first-child { text-align: left; }
h1 { font-size: 1.6rem; } h2 { margin-top: 2.2rem; border-bottom: 1px solid #ddd; }
.small { color: #666; font-size: 0.9rem; }
"""


def _html(params: StageParameters, t: Table2, rigid: Table2, folder: Path,
          sections: list[str]) -> str:
    figs = {
        name: _img(folder / f"{name}.png") for name in ("fig6", "fig8", "fig8_measured", "fig10")
    }
    body = f"""
<h1>stagedecouple: CoR/CoG hybrid drive, reproduced in simulation</h1>
<p class="small">Ohnishi, Fujimoto, Sakata, Suzuki, Saiki, "Decoupling Control by the Center of
Rotation and Gravity Hybrid-Driven Method for High-Precision Scan Stage with Multiple Actuators".
Generated {time.strftime("%Y-%m-%d %H:%M:%S")}; every number below comes from the model of the
stage parameters shown, none from the paper except the column marked "measured".</p>
<h2>Stage parameters</h2>
{_parameter_table(params)}
<h2>Fig. 6: g21 over the actuation height</h2>
{figs["fig6"]}
<h2>Fig. 8 (model): all four transfer functions</h2>
<p>Fixed heights 0, −0.015, −0.033, −0.051 m and the hybrid (0, −0.051) at the model's break
frequency of g21 ({t.break_frequency_hz:.2f} Hz; the paper used {PAPER_CUTOFF_HZ:g} Hz).</p>
{figs["fig8"]}
<h2>Fig. 8 measured: the virtual experiment</h2>
<p>Each drive measured in closed loop (Fig. 9 loops, sampled at 10 kHz), a random-phase multisine
of 1–1000 Hz at 1 Hz resolution added to f_x* and then to τ_y*, 4 periods averaged after one
discarded, sensor noise 1 nm RMS on x_m and 0.1 µrad RMS on θ_y; the plant FRF from the
indirect estimator G = Y U⁻¹. The hybrid is at the paper's 16 Hz. Black: the model of the same
sampled measurement. Where the coupling g21 falls below the noise floor (about −150 dB re
1 rad/N here) the measurement shows the floor, as a real one would.</p>
{figs["fig8_measured"]}
<h2>Fig. 10 and Table II: the 100 µm step test</h2>
{figs["fig10"]}
{_table2_html(t, rigid)}
{_discussion(t)}
{"".join(sections)}
<h2>Assumptions</h2>
<ul>
<li>Linear 2-DOF x / θ_y model of Fig. 5 (eqs. 3–7), SI units, Table I values unless a stage
file was given.</li>
<li>Motor heights L_fx1 = {params.L_fx1:g} m and L_fx2 = {params.L_fx2:g} m (not in the paper:
the two ends of the Fig. 6 sweep).</li>
<li>Controllers c1, c2: PID with a derivative filter, (b2 s² + b1 s + b0)/(s (s + a1)), all four
poles at 20 Hz on nominal second-order models of each axis without the coupling: the total mass
on the x suspension, and the pitch with its high-frequency inertia J_y + M_x1 M_x2/(M_x1 + M_x2)
L_g2².</li>
<li>Sampled loop at 10 kHz: controllers and complementary filter by Tustin, plant by zero-order
hold, no computation delay.</li>
<li>Complementary filter of the hybrid: first order, f_h(s) = s/(s + 2π f_c).</li>
</ul>
"""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<title>stagedecouple report</title>"
        f"<style>{_STYLE}</style></head><body>{body}</body></html>\n"
    )


class _Tabular(Protocol):
    def to_csv(self) -> str: ...
    def to_markdown(self) -> str: ...


def _write_table(folder: Path, name: str, table: _Tabular) -> None:
    """``name.csv`` and ``name.md`` of one table, each written atomically."""
    write_text_atomic(folder / f"{name}.csv", table.to_csv())
    write_text_atomic(folder / f"{name}.md", table.to_markdown())


def reproduce(
    params: StageParameters,
    out_dir: str | Path,
    force: bool = False,
    progress: Progress = _silent,
) -> ReproduceResult:
    """Write every figure and table of the paper, and report.html, into ``out_dir``.

    Files: ``fig6.png``, ``fig8.png``, ``fig10.png`` (each with its CSV),
    ``table2.csv`` (``drive, simulated_urad, experiment_urad``), ``table2.md``,
    ``table2_rigid.csv`` and ``.md`` (controllers designed on rigid-body axis models),
    the loop analysis of the Table II drives (:func:`stagedecouple.loop.analysis.loop_analysis`
    on :data:`LOOP_FREQUENCIES_HZ`): ``loop_sensitivity.png``, ``loop_interaction.png``
    (each with its CSV), ``loop_margins.csv`` and ``loop_margins.md`` (per drive both loops'
    phase margin, gain crossover, gain margin, modulus margin and peak |S|, and the worst
    column-1 dominance and |λ11 − 1| over :data:`LOOP_BAND_HZ`); beyond the paper
    (:mod:`stagedecouple.report.beyond`): ``beyond_decoupling.png``, ``beyond_costs.csv/.md``,
    ``scan.png``, ``scan_metrics.png``, ``scan_table.csv/.md``, ``robustness.png``,
    ``robust_comparison.csv/.md``; ``stage.toml`` (the parameters used) and ``report.html``.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    out_dir : str or pathlib.Path
        The results folder (created; replaced whole only with ``force``).
    force : bool, optional
        Whether a non-empty folder the toolkit wrote may be replaced (default no).
    progress : callable, optional
        ``progress(step, total, what)``, called before each step; silent by
        default.

    Raises
    ------
    InputError
        ``out_dir`` is a file, or a non-empty folder and ``force`` is False, or a
        folder holding a file its manifest does not list (with or without ``force``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     r = reproduce(StageParameters(), pathlib.Path(d) / "results")
    ...     "report.html" in r.files
    True
    """
    target = check_output_folder(out_dir, force)  # refused now, not after the work
    steps: list[tuple[str, Callable[[Path], None]]] = []
    state: dict[str, Table2] = {}
    loops: dict[str, tuple[LoopAnalysis, ...]] = {}
    loop_rows: list[_LoopRow] = []
    beyond: dict[str, Table] = {}
    comparison: dict[str, DriveComparison] = {}

    def save(folder: Path, name: str, pair: tuple[Figure, FigureData]) -> None:
        save_figure(pair[0], pair[1], folder, name)

    def run_table2(folder: Path) -> None:
        t = table2(params)
        state["t"] = t
        _write_table(folder, "table2", t)
        state["rigid"] = rigid = table2(params, nominal_model="rigid")
        _write_table(folder, "table2_rigid", rigid)

    def run_loop_analysis(folder: Path) -> None:
        del folder
        loops["analyses"] = _loop_analyses(params)

    def run_loop_margins(folder: Path) -> None:
        loop_rows[:] = _loop_rows(params, loops["analyses"])
        write_text_atomic(folder / "loop_margins.csv", _loop_table(loop_rows).to_csv())
        write_text_atomic(folder / "loop_margins.md", _loop_markdown(loop_rows))

    def run_costs(folder: Path) -> None:
        study = decoupling_study(params)
        save(folder, "beyond_decoupling", decoupling_figure(study))
        beyond["costs"] = t = cost_table(study)
        _write_table(folder, "beyond_costs", t)

    def run_scan(folder: Path) -> None:
        results = scan_results(params)
        save(folder, "scan", scan_figure(results))
        save(folder, "scan_metrics", scan_metrics_figure(results))
        beyond["scan"] = t = scan_table(results)
        _write_table(folder, "scan_table", t)

    def run_robust(folder: Path) -> None:
        comparison["c"] = c = robust_comparison(params)
        save(folder, "robustness", comparison_figure(c))
        _write_table(folder, "robust_comparison", c)

    steps += [
        ("Fig. 6 (g21 over the actuation height)", lambda f: save(f, "fig6", figure6(params))),
        ("Fig. 8 (model, all g_ij)", lambda f: save(f, "fig8", figure8_model(params))),
        ("Fig. 8 measured (virtual experiment, five drives)",
         lambda f: save(f, "fig8_measured", figure8_measured(*measure_figure8(params)))),
        ("Table II (step tests)", run_table2),
        ("Fig. 10 (θ_y of the step tests)",
         lambda f: save(f, "fig10", figure10(state["t"].responses))),
        ("loop analysis (margins, S, T, interaction)", run_loop_analysis),
        ("loop sensitivity figure (|S|, |T|)",
         lambda f: save(f, "loop_sensitivity", sensitivity_figure(loops["analyses"]))),
        ("loop interaction figure (RGA, dominance)",
         lambda f: save(f, "loop_interaction", interaction_figure(loops["analyses"]))),
        ("loop margins table", run_loop_margins),
        ("beyond: exact drive and filter orders 1-4 (g21, step tests)", run_costs),
        ("beyond: scan test (CoR, CoG, hybrid, exact)", run_scan),
        ("beyond: robust design and comparison (Monte Carlo, worst case)", run_robust),
        ("stage parameters", lambda f: save_stage(params, f / "stage.toml")),
    ]
    total = len(steps) + 1
    with building_folder(target, force) as folder:
        for i, (what, run) in enumerate(steps, start=1):
            progress(i, total, what)
            run(folder)
        progress(total, total, "report.html")
        sections = [
            _loop_section(folder, loops["analyses"], loop_rows),
            beyond_section(lambda name: _img(folder / f"{name}.png"), beyond["costs"],
                           beyond["scan"], comparison["c"]),
        ]
        page = _html(params, state["t"], state["rigid"], folder, sections)
        write_text_atomic(folder / "report.html", page)
        files = tuple(sorted([*(p.name for p in folder.iterdir()), MANIFEST_NAME]))
    return ReproduceResult(target, files, state["t"])

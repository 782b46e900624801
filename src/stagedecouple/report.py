"""``reproduce``: every figure and table of the paper into one folder, with a report.html.

The folder is built beside its target and moved into place whole
(:func:`stagedecouple.files.building_folder`), so an interrupted run leaves
nothing half-written; a folder that holds something already is refused unless
``force``. The report embeds its figures, so the one HTML file can be mailed.
"""

from __future__ import annotations

import base64
import html
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from stagedecouple.drives import ratio_for_height
from stagedecouple.figures import FigureData, figure6, figure8_model, save_figure
from stagedecouple.figures_step import figure10
from stagedecouple.files import building_folder, check_output_folder, write_text_atomic
from stagedecouple.paper import PAPER_CUTOFF_HZ, Table2, table2
from stagedecouple.parameters import StageParameters, save_stage
from stagedecouple.plant import break_frequency_hz

Progress = Callable[[int, int, str], None]
"""``progress(step, total, what)``, called before each step of the work."""

_UNITS = {
    "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
    "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m", "L_fx1": "m",
    "L_fx2": "m", "g": "m/s²",
}


@dataclass(frozen=True)
class ReproduceResult:
    """What ``reproduce`` wrote: the folder, its files, and the simulated Table II."""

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


def _table2_html(t: Table2) -> str:
    rows = "".join(
        "<tr><td>{}</td><td>{}</td><td>{}</td></tr>".format(
            html.escape(r.drive),
            "unstable" if r.simulated_urad is None else f"{r.simulated_urad:.1f}",
            "–" if r.experiment_urad is None else f"{r.experiment_urad:.0f}",
        )
        for r in t.rows
    )
    return (
        "<table><tr><th>drive</th><th>simulated peak θ_y error [µrad]</th>"
        f"<th>measured, Table II [µrad]</th></tr>{rows}</table>"
    )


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


def _html(params: StageParameters, t: Table2, folder: Path, sections: list[str]) -> str:
    figs = {name: _img(folder / f"{name}.png") for name in ("fig6", "fig8", "fig10")}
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
<h2>Fig. 10 and Table II: the 100 µm step test</h2>
{figs["fig10"]}
{_table2_html(t)}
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


def reproduce(
    params: StageParameters,
    out_dir: str | Path,
    force: bool = False,
    progress: Progress = _silent,
) -> ReproduceResult:
    """Write every figure and table of the paper, and report.html, into ``out_dir``.

    Files: ``fig6.png``, ``fig8.png``, ``fig10.png`` (each with its CSV),
    ``table2.csv`` (``drive, simulated_urad, experiment_urad``), ``table2.md``,
    ``stage.toml`` (the parameters used) and ``report.html``.

    Raises
    ------
    InputError
        ``out_dir`` is a file, or a non-empty folder and ``force`` is False.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     r = reproduce(StageParameters(), pathlib.Path(d) / "results")
    ...     "report.html" in r.files
    True
    """
    target = check_output_folder(out_dir, force)
    steps: list[tuple[str, Callable[[Path], None]]] = []
    state: dict[str, Table2] = {}

    def save(folder: Path, name: str, pair: tuple[Figure, FigureData]) -> None:
        save_figure(pair[0], pair[1], folder, name)

    def run_table2(folder: Path) -> None:
        t = table2(params)
        state["t"] = t
        write_text_atomic(folder / "table2.csv", t.to_csv())
        write_text_atomic(folder / "table2.md", t.to_markdown())

    steps += [
        ("Fig. 6 (g21 over the actuation height)", lambda f: save(f, "fig6", figure6(params))),
        ("Fig. 8 (model, all g_ij)", lambda f: save(f, "fig8", figure8_model(params))),
        ("Table II (step tests)", run_table2),
        ("Fig. 10 (θ_y of the step tests)",
         lambda f: save(f, "fig10", figure10(state["t"].responses))),
        ("stage parameters", lambda f: save_stage(params, f / "stage.toml")),
    ]
    total = len(steps) + 1
    with building_folder(target) as folder:
        for i, (what, run) in enumerate(steps, start=1):
            progress(i, total, what)
            run(folder)
        progress(total, total, "report.html")
        write_text_atomic(folder / "report.html", _html(params, state["t"], folder, []))
        files = tuple(sorted(p.name for p in folder.iterdir()))
    return ReproduceResult(target, files, state["t"])

"""The report's section on the adaptive hybrid (issue 14): the scenario and the strategies' table.

The data come from :func:`stagedecouple.figures.adaptive.adaptive_scenario` (the
scenario on the demonstration plant: the model's CoG 7 mm off, a payload put on
mid-run) and :func:`~stagedecouple.figures.adaptive.adaptive_table` (the strategies
over the uncertainty set of ``optimize``). To keep ``reproduce`` within seconds the
table takes :data:`ADAPTIVE_SAMPLES` Monte Carlo stages adapting over
:data:`ADAPTIVE_TABLE_MOVES` moves and no worst-case search, and says so: its worst
column is the largest of the draws (``MC max``). The README's table is this one for
Table I (tests/test_readme_adaptive.py computes it again). Every sentence with a number
is made here from the numbers (:func:`table_finding`), not written into the template.
"""

from __future__ import annotations

from collections.abc import Sequence

from stagedecouple.figures.adaptive import adaptive_scenario, adaptive_table
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.sections import SectionOutput, figure_file, merged, table_files
from stagedecouple.studies.adaptive_scenario import ScenarioSettings
from stagedecouple.studies.adaptive_uncertainty import StrategyRow

ADAPTIVE_SAMPLES = 32
"""Monte Carlo stages of the report's adaptive-hybrid table (seed 0)."""

ADAPTIVE_TABLE_MOVES = 10
"""Moves each stage of the report's table adapts over (the scenario's default is 20, the
demonstration's too; 10 moves take a third less time). The table and its text say 10."""


def adaptive_report_section(params: StageParameters) -> SectionOutput:
    """The adaptive hybrid: the scenario's figures, the strategies' table, the goals.

    :func:`adaptive_scenario_part` and :func:`adaptive_table_part` merged
    (:func:`~stagedecouple.report.sections.merged`); ``reproduce`` runs the two side by side.

    Parameters
    ----------
    params : StageParameters
        The model the controller and every drive are designed on, SI units.

    Examples
    --------
    >>> adaptive_report_section  # doctest: +ELLIPSIS
    <function adaptive_report_section at ...>
    """
    return merged([adaptive_scenario_part(params), adaptive_table_part(params)])


def adaptive_scenario_part(params: StageParameters) -> SectionOutput:
    """The scenario on the demonstration plant: its two figures and what the text says of it.

    Parameters
    ----------
    params : StageParameters
        The model the controller and every drive are designed on, SI units.

    Examples
    --------
    >>> adaptive_scenario_part  # doctest: +ELLIPSIS
    <function adaptive_scenario_part at ...>
    """
    run, figures = adaptive_scenario(nominal=params, retune=False)
    moves = run.settings.moves
    converged = run.converged_after_moves
    estimate, truth = float(run.L_g2_estimate_m[-1]), float(run.true_L_g2_m[-1])
    payloads = [f"{c.mass_kg:g} kg at {1e3 * c.height_m:g} mm above the CoR goes on before "
                f"move {c.move}" for c in run.settings.payloads]
    return SectionOutput(
        context={"moves": moves, "plant": _differences(params, run.plant),
         "payloads": "; ".join(payloads), "converged": converged,
         "final_label": run.final_drive.label, "estimate_mm": 1e3 * estimate,
         "truth_mm": 1e3 * truth, "estimate_error": abs(estimate - truth) / abs(truth)},
        figures=tuple(figure_file(name, (fig, data)) for name, fig, data in figures),
    )


def adaptive_table_part(params: StageParameters) -> SectionOutput:
    """The strategies' table on :data:`ADAPTIVE_SAMPLES` stages, its figure and the goals.

    Parameters
    ----------
    params : StageParameters
        The model the controller and every drive are designed on, SI units.

    Examples
    --------
    >>> adaptive_table_part  # doctest: +ELLIPSIS
    <function adaptive_table_part at ...>
    """
    rows, table, _, (name, fig, data) = adaptive_table(
        nominal=params, scenario=ScenarioSettings(moves=ADAPTIVE_TABLE_MOVES),
        n_samples=ADAPTIVE_SAMPLES,
        retune_samples=0, worst_search=False)
    return SectionOutput(
        context={"table": table, "n_samples": ADAPTIVE_SAMPLES, "table_moves": ADAPTIVE_TABLE_MOVES,
         "finding": table_finding(rows, ADAPTIVE_TABLE_MOVES)},
        figures=(figure_file(name, (fig, data)),),
        files=table_files("adaptive_comparison", table),
    )


def table_finding(rows: Sequence[StrategyRow], moves: int) -> str:
    """What the strategies' table says of the adaptive hybrid, from its numbers.

    The adaptive hybrid's worst (the largest of the draws, or the worst case a search
    found) against the CoR drive's nominal error and the worst of the two references tuned
    on each true stage; the hybrid optimal on each true stage is optimal for the
    adaptation's criterion (step and scan), not for the step test of the table, and the
    sentence says where that shows.

    Parameters
    ----------
    rows : sequence of StrategyRow
        The table (its ``CoR``, ``adaptive``, ``true-tuned`` and ``true-optimal`` rows).
    moves : int
        The moves each adaptive stage ran.

    Examples
    --------
    >>> rows = [StrategyRow("CoR", 111.5, 111.2, 130.0, 136.3, False, 0, 32),
    ...         StrategyRow("adaptive", 6.8, 7.2, 9.4, 11.3, False, 10.0, 32),
    ...         StrategyRow("true-tuned", 15.1, 15.5, 19.2, 21.9, False, None, 32),
    ...         StrategyRow("true-optimal", 6.8, 7.3, 9.4, 11.1, False, None, 32)]
    >>> print(table_finding(rows, 10).split(": ")[1][:40])
    0.10× the CoR drive's nominal error, 0.5
    """
    by = {r.name: r for r in rows}
    a, cor = by["adaptive"], by["CoR"]
    tuned, optimal = by["true-tuned"], by["true-optimal"]
    what = ("worst case found" if a.searched else
            f"largest peak θ_y error over the {a.n_samples} stages")
    text = (f"After {moves} moves the adaptive hybrid's {what} is "
            f"{a.worst_urad:.1f} µrad: {a.worst_urad / cor.nominal_urad:.2f}× the CoR "
            f"drive's nominal error, {a.worst_urad / tuned.worst_urad:.2f}× that of the "
            f"paper's rule tuned on each true stage ({tuned.worst_urad:.1f} µrad) and "
            f"{a.worst_urad / optimal.worst_urad:.2f}× that of the hybrid optimal on each "
            f"true stage ({optimal.worst_urad:.1f} µrad).")
    if a.searched or optimal.searched:
        text += (" Both are lower bounds, each from a search of its own, so their ratio is "
                 "a rough one.")
    text += (" That hybrid is optimal for the adaptation's criterion, the sum of the step's "
             "and the scan's peak error, not for the step test alone")
    if a.mean_urad < optimal.mean_urad:
        text += (f": on the step test the adaptive hybrid's Monte Carlo mean, "
                 f"{a.mean_urad:.2f} µrad, is below its {optimal.mean_urad:.2f}.")
    else:
        text += "."
    return text


def _differences(model: StageParameters, true: StageParameters) -> str:
    """How the true stage differs from the model, in words: ``L_g2 -58.0 mm (model -51.0)``."""
    words = []
    for name, value in true.to_dict().items():
        was = getattr(model, name)
        if value != was:
            unit, scale = ("mm", 1e3) if name.startswith("L_") else ("", 1.0)
            words.append(f"{name} {scale * value:g} {unit} (model {scale * was:g})".replace(
                "  ", " "))
    return ", ".join(words) or "none"

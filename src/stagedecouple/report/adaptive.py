"""The report's section on the adaptive hybrid (issue 14): the scenario and the goals' table.

The data come from :func:`stagedecouple.figures.adaptive.adaptive_section`: the
scenario on the demonstration plant (the model's CoG 7 mm off, a payload put on
mid-run) and the strategies over the uncertainty set of ``optimize``. To keep
``reproduce`` within seconds the report's table takes :data:`ADAPTIVE_SAMPLES`
Monte Carlo stages adapting over :data:`ADAPTIVE_TABLE_MOVES` moves and no worst-case
search (its "worst" column is the Monte
Carlo maximum, and says so); ``stagedecouple adapt`` and the closing figures of
issue 14 run the full set.
"""

from __future__ import annotations

from stagedecouple.figures.adaptive import adaptive_scenario, adaptive_table
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.sections import SectionOutput, figure_file, merged, table_files
from stagedecouple.studies.adaptive_scenario import ScenarioSettings

ADAPTIVE_SAMPLES = 32
"""Monte Carlo stages of the report's adaptive-hybrid table (seed 0)."""

ADAPTIVE_TABLE_MOVES = 10
"""Moves each stage of the report's table adapts over (the scenario's default is 20; on the
32 stages the table's numbers after 8, 10 and 20 moves agree to 0.01 µrad, and 10 moves take
a third less time)."""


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
    run, figures = adaptive_scenario(params, retune=False)
    moves = run.settings.moves
    converged = run.converged_after_moves
    estimate, truth = float(run.L_g2_estimate_m[-1]), float(run.true_L_g2_m[-1])
    payloads = [f"{c.mass_kg:g} kg at {1e3 * c.height_m:g} mm above the CoR goes on before "
                f"move {c.move}" for c in run.settings.payloads]
    return SectionOutput(
        {"moves": moves, "plant": _differences(params, run.plant),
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
    _, table, goals, (name, fig, data) = adaptive_table(
        params, ScenarioSettings(moves=ADAPTIVE_TABLE_MOVES), n_samples=ADAPTIVE_SAMPLES,
        retune_samples=0, worst_search=False)
    return SectionOutput(
        {"table": table, "n_samples": ADAPTIVE_SAMPLES, "table_moves": ADAPTIVE_TABLE_MOVES,
         "worst_over_cor": goals["worst_over_cor_nominal"],
         "worst_over_optimal": goals["worst_over_true_optimal"]},
        figures=(figure_file(name, (fig, data)),),
        files=table_files("adaptive_comparison", table),
    )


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

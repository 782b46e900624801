"""The report's sections on the paper itself: Table I, Fig. 6, Fig. 8 (model and measured),
Fig. 10 with Table II, and the assumptions.

Each ``*_section(params)`` is a data function of
:class:`~stagedecouple.report.sections.Section`: it computes, renders its figures
to bytes and returns what its template (``templates/sections/<key>.html.j2``)
reads. Every sentence that compares numbers is computed from them here
(:func:`table2_findings`), not written into the template.

Both Fig. 8s use the paper's cutoff, 16 Hz (:data:`FIG8_CUTOFF_HZ`), so the
model and the measured figure show the same hybrid; Table II and Fig. 10 show
the hybrid at the model's break frequency as well, labelled with its cutoff.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from stagedecouple.drive.drives import DriveKind, format_cutoff, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.experiment.measurement import MeasurementSettings
from stagedecouple.figures.frequency import figure6, figure8_measured, figure8_model
from stagedecouple.figures.step import figure10
from stagedecouple.io.tables import Table, table_of
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.report.sections import PrintedTable, SectionOutput, figure_file, table_files
from stagedecouple.studies.paper import (
    PAPER_CUTOFF_HZ,
    PAPER_TABLE2_URAD,
    Table2,
    measure_figure8,
    table2,
)

FIG8_CUTOFF_HZ = PAPER_CUTOFF_HZ
"""The hybrid cutoff of both Fig. 8s in the report: the paper's 16 Hz."""

UNITS = {
    "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
    "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m", "L_fx1": "m",
    "L_fx2": "m", "g": "m/s²",
}
"""The unit of each stage parameter."""


def parameter_table(params: StageParameters) -> Table:
    """Table I as used (every parameter with its unit) and the numbers derived from it.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> t = parameter_table(StageParameters())
    >>> t.rows[0], t.rows[-2][0], round(float(t.rows[-2][1]), 2)
    (('M_x1', 0.077, 'kg'), 'break frequency of g21', 13.44)
    """
    rows: list[list[Any]] = [[k, v, UNITS[k]] for k, v in params.to_dict().items()]
    rows += [["a_cor (f_x1 share, CoR drive)", ratio_for_height(params, 0.0), "–"],
             ["a_cog (f_x1 share, CoG drive)", ratio_for_height(params, params.L_g2), "–"]]
    try:
        rows.append(["break frequency of g21", break_frequency_hz(params), "Hz"])
    except InputError:  # a stage without one says so in the table
        rows.append(["break frequency of g21", "none", "Hz"])
    rows.append(["K_y − M_x2 g L_g2", params.pitch_stiffness, "N·m/rad"])
    return table_of([("parameter", "parameter"), ("value", "value"), ("unit", "unit")], rows)


def stage_section(params: StageParameters) -> SectionOutput:
    """The stage parameters used (``stage.toml`` is written by ``reproduce`` itself).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> stage_section(StageParameters()).context["parameters"].rows[3]
    ('M_x2', 5.3, 'kg')
    """
    return SectionOutput(context={"parameters": parameter_table(params)})


def fig6_section(params: StageParameters) -> SectionOutput:
    """Fig. 6: g21 for five actuation heights.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> [f.name for f in fig6_section(StageParameters()).figures]
    ['fig6']
    """
    return SectionOutput(figures=(figure_file(
        "fig6", figure6(params),
        "Model; the dotted line is the break frequency of g21, where the CoR and the CoG "
        "drives give equal |g21|."),))


def fig8_section(params: StageParameters) -> SectionOutput:
    """Fig. 8 of the model: all four g_ij, the hybrid at the paper's 16 Hz.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> fig8_section  # doctest: +ELLIPSIS
    <function fig8_section at ...>
    """
    return SectionOutput(
        context={"cutoff_hz": FIG8_CUTOFF_HZ, "break_hz": _break_or_nan(params),
                 "L_g2": params.L_g2},
        figures=(figure_file("fig8", figure8_model(params, cutoff_hz=FIG8_CUTOFF_HZ)),),
    )


def fig8_measured_section(params: StageParameters) -> SectionOutput:
    """Fig. 8 measured in the virtual experiment, with coherence, the model under it.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> fig8_measured_section  # doctest: +ELLIPSIS
    <function fig8_measured_section at ...>
    """
    m = measure_figure8(params)
    cfg = MeasurementSettings()
    return SectionOutput(  # the settings as plain values: the parent need not import them
        context={"settings": dataclasses.asdict(cfg), "cutoff_hz": FIG8_CUTOFF_HZ,
         "min_coherence": float(m.coherence.min())},
        figures=(figure_file("fig8_measured",
                             figure8_measured(m.measured, m.model, coherence=m.coherence)),),
    )


def table2_findings(t: Table2) -> list[str]:
    """Sentences comparing the simulated Table II with the measured one, from the numbers.

    Parameters
    ----------
    t : Table2
        The simulated Table II (with the paper's measurements in it).

    Examples
    --------
    >>> table2_findings(table2(StageParameters()))[0]  # doctest: +ELLIPSIS
    'In simulation the hybrid has the smallest peak error: ...'
    """
    fixed = [r for r in t.rows if r.kind is DriveKind.FIXED and r.simulated_urad is not None]
    hybrid = [r for r in t.rows if r.kind is DriveKind.HYBRID and r.simulated_urad is not None]
    out = []
    if fixed and hybrid:
        best_h = min(hybrid, key=lambda r: r.simulated_urad or math.inf)
        best_f = min(fixed, key=lambda r: r.simulated_urad or math.inf)
        worst_f = max(fixed, key=lambda r: r.simulated_urad or 0.0)
        sh, sf = best_h.simulated_urad or math.nan, best_f.simulated_urad or math.nan
        if sh < sf:
            text = (f"In simulation the hybrid has the smallest peak error: {sh:.1f} µrad "
                    f"({best_h.drive}) against {sf:.1f} µrad for the best fixed height "
                    f"({best_f.drive}), {sh / sf:.2f} of it.")
        else:
            text = (f"In simulation the hybrid does not have the smallest peak error: its best, "
                    f"{sh:.1f} µrad ({best_h.drive}), against {sf:.1f} µrad for "
                    f"{best_f.drive}.")
        measured_h = [r for r in hybrid if r.experiment_urad is not None]
        measured_f = [r for r in fixed if r.experiment_urad is not None]
        if measured_h and measured_f:
            eh = min(r.experiment_urad or math.inf for r in measured_h)
            ef = min(r.experiment_urad or math.inf for r in measured_f)
            text += (" The experiment " + ("agrees" if (eh < ef) == (sh < sf) else "disagrees")
                     + f": {eh:.0f} µrad for the hybrid against {ef:.0f} µrad for the best "
                     f"fixed height, {eh / ef:.2f} of it.")
        out.append(text)
        out.append(
            f"The sizes differ: the simulated fixed heights give "
            f"{best_f.simulated_urad:.0f}–{worst_f.simulated_urad:.0f} µrad, the measured "
            f"{min(r.experiment_urad or math.inf for r in fixed):.0f}–"
            f"{max(r.experiment_urad or 0.0 for r in fixed):.0f} µrad.")
        measured_fixed = [r for r in fixed if r.experiment_urad is not None]
        sim_order = [r.drive for r in sorted(measured_fixed, key=lambda r: r.simulated_urad or 0)]
        exp_order = [r.drive for r in sorted(measured_fixed,
                                             key=lambda r: r.experiment_urad or 0)]
        if sim_order == exp_order:
            out.append("The fixed heights rank in the same order in simulation and in the "
                       "experiment (best first: " + ", ".join(sim_order) + ").")
        else:
            out.append("The fixed heights rank differently (best first): simulation "
                       + ", ".join(sim_order) + "; experiment " + ", ".join(exp_order) + ".")
    return out


def ranking(t: Table2) -> list[str]:
    """The drives of a Table II, best (smallest simulated peak) first.

    Parameters
    ----------
    t : Table2
        A simulated Table II.

    Examples
    --------
    >>> ranking(table2(StageParameters()))[0]
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    return [r.drive for r in sorted(t.rows, key=lambda r: r.simulated_urad or math.inf)]


def nominal_model_finding(t: Table2, rigid: Table2) -> str:
    """How much designing c1, c2 on rigid-body models moves the simulated Table II.

    Parameters
    ----------
    t, rigid : Table2
        Table II with the controllers designed on the suspended and the rigid models.

    Examples
    --------
    >>> from stagedecouple.loop.settings import LoopSettings
    >>> p = StageParameters()
    >>> rigid = table2(p, loop=LoopSettings(nominal_model="rigid"))
    >>> nominal_model_finding(table2(p), rigid)  # doctest: +ELLIPSIS
    'Designing them on rigid-body models instead moves the simulated peaks by up to ...'
    """
    pairs = [(r.drive, r.simulated_urad, g.simulated_urad)
             for r, g in zip(t.rows, rigid.rows, strict=True)
             if r.simulated_urad is not None and g.simulated_urad is not None]
    if not pairs:
        return ""
    name, a, b = max(pairs, key=lambda p: abs(p[1] - p[2]))
    lower = sum(g < r for _, r, g in pairs)
    same = "the same" if ranking(t) == ranking(rigid) else "different"
    return (f"Designing them on rigid-body models instead moves the simulated peaks by up to "
            f"{abs(a - b):.1f} µrad ({name}: {a:.1f} against {b:.1f}); the rigid design gives "
            f"the smaller error for {lower} of {len(pairs)} drives, and the ranking of the "
            f"drives is {same}.")


def table2_table(t: Table2, rigid: Table2) -> Table:
    """Table II: simulated (both nominal models) beside measured, µrad.

    Parameters
    ----------
    t, rigid : Table2
        Table II with the controllers designed on the suspended and the rigid models.

    Examples
    --------
    >>> p = StageParameters()
    >>> table2_table(table2(p), table2(p, loop=LoopSettings(nominal_model="rigid"))).rows[-1][3]
    161.0
    """
    rows = [[r.drive, r.simulated_urad, g.simulated_urad, r.experiment_urad]
            for r, g in zip(t.rows, rigid.rows, strict=True)]
    return table_of([("drive", "drive"),
                     ("simulated_urad", "simulated, suspended axis models [µrad]"),
                     ("simulated_rigid_urad", "simulated, rigid axis models [µrad]"),
                     ("experiment_urad", "measured, Table II [µrad]")], rows)


def table2_section(params: StageParameters) -> SectionOutput:
    """Fig. 10 and Table II: the 100 µm step test of the sampled loop, beside the paper.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> table2_section  # doctest: +ELLIPSIS
    <function table2_section at ...>
    """
    t = table2(params)
    rigid = table2(params, loop=LoopSettings(nominal_model="rigid"))
    return SectionOutput(
        context={"table": table2_table(t, rigid), "findings": table2_findings(t),
         "nominal_model": nominal_model_finding(t, rigid),
         "hybrid_floor_urad": PAPER_TABLE2_URAD["hybrid"],
         "break_cutoff": format_cutoff(t.break_frequency_hz),
         "table2": PrintedTable(t.to_markdown(), t.to_dict()),
         "is_table1": params == StageParameters()},
        figures=(figure_file(
            "fig10", figure10(t.responses),
            "The first 0.12 s of the 0.4 s simulated (fig10.csv holds all of it)."),),
        files=(*table_files("table2", t), *table_files("table2_rigid", rigid)),
    )


def assumptions_section(params: StageParameters) -> SectionOutput:
    """The modelling assumptions (the stage's motor heights among them).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> assumptions_section(StageParameters()).context["L_fx1"]
    0.021
    """
    return SectionOutput(context={"L_fx1": params.L_fx1, "L_fx2": params.L_fx2})


def _break_or_nan(params: StageParameters) -> float:
    try:
        return break_frequency_hz(params)
    except InputError:
        return math.nan


__all__: Sequence[str] = (
    "FIG8_CUTOFF_HZ", "assumptions_section", "fig6_section", "fig8_measured_section",
    "fig8_section", "nominal_model_finding", "parameter_table", "ranking", "stage_section",
    "table2_findings", "table2_section", "table2_table",
)

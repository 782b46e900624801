"""The report's "whole stage (6-DOF)" section: the example stage, its coupling map, a table.

The stage is :func:`~stagedecouple.model.rigid_file.example_stage` (the stage of
``params --six-dof``, written beside the report as ``six_dof_stage.toml``), whatever 2-DOF
stage the report was given: the 6-DOF model is not derived from Table I's two axes. The
section shows the coupling map of the CoR, CoG, combined-CoG, hybrid and exact drives
(:func:`~stagedecouple.figures.coupling.coupling_figure`), a table of each drive's
force→rotation coupling at each force axis's break frequency
(:func:`~stagedecouple.figures.coupling.crossover_couplings`, :func:`crossover_table`) and
the findings computed from that table (:func:`six_dof_findings`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DriveKind
from stagedecouple.drive.virtual_point import (
    PointDrive,
    PointDriveLike,
    break_frequencies_hz,
)
from stagedecouple.figures.coupling import (
    coupling_drives,
    coupling_figure,
    crossover_couplings,
    crossover_responses,
    drive_kind,
)
from stagedecouple.io.tables import Cell, Table, format_number, table_of
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import example_stage, example_stage_text
from stagedecouple.report.sections import OutputFile, SectionOutput, figure_file, table_files

__all__ = [
    "EXACT_BOUND",
    "crossover_rotation_rad_per_n",
    "crossover_table",
    "six_dof_findings",
    "six_dof_section",
    "stage_table",
]

EXACT_BOUND = 1e-12
"""The exact drive's force→rotation couplings must stay below this (issue 23's acceptance)."""

_FORCES = ("f_x", "f_y", "f_z")


def _mm(v: FloatArray) -> str:
    return "(" + ", ".join(format_number(1e3 * float(x), 3) for x in v) + ")"


def stage_table(stage: RigidStage) -> Table:
    """The stage in a few rows: body, carrier, rotation, control point, actuators, sensors.

    Parameters
    ----------
    stage : RigidStage
        The stage.

    Examples
    --------
    >>> stage_table(example_stage()).rows[1]
    ('CoG from the CoR', '(3, −2, −51)', 'mm')
    """
    j = stage.inertia_kg_m2
    rows = [
        ("stage mass m₂", format_number(stage.mass_kg, 4), "kg"),
        ("CoG from the CoR", _mm(stage.cog_m).replace("-", "−"), "mm"),
        ("inertia about the CoG (diagonal; largest off-diagonal)",
         f"{', '.join(format_number(float(x), 3) for x in np.diag(j))}; "
         f"{format_number(float(np.abs(j - np.diag(np.diag(j))).max()), 2)}", "kg·m²"),
        ("carrier masses m₁ (x, y, z)",
         ", ".join(format_number(float(x), 3) for x in stage.carrier_mass_kg), "kg"),
        ("carrier stiffness K₁ (x, y, z)",
         ", ".join(format_number(float(x), 3) for x in stage.carrier_stiffness_n_per_m), "N/m"),
        ("rotational stiffness K_θ (diagonal)",
         ", ".join(format_number(float(x), 4)
                   for x in np.diag(stage.rotation_stiffness_nm_per_rad)), "N·m/rad"),
        ("control point", _mm(stage.control_point_m).replace("-", "−"), "mm"),
        ("actuators", f"{len(stage.actuators)}: "
         + ", ".join(a.name for a in stage.actuators), ""),
        ("sensors", f"{len(stage.sensors)}: " + ", ".join(s.name for s in stage.sensors), ""),
        ("break frequencies (f_x, f_y, f_z)",
         ", ".join(format_number(float(f), 4) for f in break_frequencies_hz(stage)), "Hz"),
    ]
    return table_of([("quantity", "quantity"), ("value", "value"), ("unit", "unit")], rows)


def crossover_rotation_rad_per_n(stage: RigidStage,
                                 drives: Sequence[PointDriveLike]) -> FloatArray:
    """Each drive's ``‖θ / f_j‖`` (over the three rotations) at axis j's break frequency, rad/N.

    The CoR and CoG drives' are equal there: that is where their couplings cross
    (:func:`~stagedecouple.drive.virtual_point.break_frequencies_hz`).

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The drives.

    Returns
    -------
    ndarray, shape (len(drives), 3)
        Per drive and force axis f_x, f_y, f_z, rad/N.

    Examples
    --------
    >>> g = crossover_rotation_rad_per_n(example_stage(), [PointDrive("cor"), PointDrive("cog")])
    >>> bool(np.allclose(g[0], g[1], rtol=1e-9))
    True
    """
    out = np.zeros((len(drives), 3))
    for d, response in enumerate(crossover_responses(stage, drives)):
        out[d] = [np.linalg.norm(response.response[3:, j, j]) for j in range(3)]
    return out


def crossover_table(stage: RigidStage, drives: Sequence[PointDriveLike],
                    couplings: FloatArray, rotation_rad_per_n: FloatArray | None = None
                    ) -> Table:
    """Each drive's force→rotation coupling at each force axis's break frequency.

    The relative coupling of the coupling map (``max_k |θ_k/f_j| / √(|x_j/f_j|
    |θ_k/τ_k|)``) and, if given, the magnitude ``‖θ / f_j‖`` in µrad/N, which is the same
    for the CoR and the CoG drives there (the relative one differs by each drive's own
    ``x_j/f_j``).

    Parameters
    ----------
    stage : RigidStage
        The stage (its break frequencies head the columns).
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The drives, one row each.
    couplings : ndarray, shape (len(drives), 3)
        :func:`~stagedecouple.figures.coupling.crossover_couplings` of them.
    rotation_rad_per_n : ndarray, shape (len(drives), 3), optional
        :func:`crossover_rotation_rad_per_n` of them (columns in µrad/N).

    Examples
    --------
    >>> st, d = example_stage(), coupling_drives()
    >>> t = crossover_table(st, d, crossover_couplings(st, d))
    >>> t.columns[1], t.rows[0][0], round(float(t.rows[0][1]), 3)
    ('rotation_per_f_x', 'CoR', 0.497)
    """
    breaks = [format_number(float(f), 4) for f in break_frequencies_hz(stage)]
    columns = [("drive", "drive")] + [
        (f"rotation_per_{force}", f"{force} → rotation, relative ({f} Hz)")
        for force, f in zip(_FORCES, breaks, strict=True)]
    values = np.asarray(couplings, dtype=float)
    if rotation_rad_per_n is not None:
        columns += [(f"rotation_urad_per_n_{force}", f"‖θ/{force}‖ [µrad/N]")
                    for force in _FORCES]
        values = np.hstack([values, 1e6 * np.asarray(rotation_rad_per_n, dtype=float)])
    rows: list[list[Cell]] = [[d.label, *(float(v) for v in c)]
                              for d, c in zip(drives, values, strict=True)]
    return table_of(columns, rows)


def _row(drives: Sequence[PointDriveLike], point: str) -> int | None:
    return next((i for i, d in enumerate(drives)
                 if isinstance(d, PointDrive) and d.point == point), None)


def six_dof_findings(drives: Sequence[PointDriveLike], couplings: FloatArray) -> list[str]:
    """What the crossover table says, computed from its numbers: the hybrid, the exact drive.

    Parameters
    ----------
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The table's drives (the CoR and CoG ones, hybrids and the exact drive are read).
    couplings : ndarray, shape (len(drives), 3)
        Their force→rotation couplings at each force axis's break frequency.

    Examples
    --------
    >>> st, d = example_stage(), coupling_drives()
    >>> six_dof_findings(d, crossover_couplings(st, d))[0][:52]
    "The hybrid's force→rotation coupling is below both t"
    """
    c = np.asarray(couplings, dtype=float)
    out = []
    cor, cog = _row(drives, "cor"), _row(drives, "cog")
    for h, drive in enumerate(drives):
        if drive_kind(drive) is not DriveKind.HYBRID or cor is None or cog is None:
            continue
        name = "hybrid's" if drive.label == "hybrid (CoR, CoG)" else f"{drive.label}'s"
        fixed = np.minimum(c[cor], c[cog])
        below = c[h] < fixed
        listing = "; ".join(
            f"{force}: {format_number(c[h, j], 2)} against {format_number(c[cor, j], 2)} and "
            f"{format_number(c[cog, j], 2)}" for j, force in enumerate(_FORCES))
        if below.all():
            out.append(f"The {name} force→rotation coupling is below both the CoR's and the "
                       f"CoG's at the crossover on every force axis ({listing}), at most "
                       f"{format_number(float((c[h] / fixed).max()), 2)} of the smaller.")
        else:
            axes = ", ".join(f for f, b in zip(_FORCES, below, strict=True) if not b)
            out.append(f"The {name} force→rotation coupling is not below both the CoR's and "
                       f"the CoG's at the crossover on {axes} ({listing}).")
    for e, drive in enumerate(drives):
        if drive_kind(drive) is not DriveKind.EXACT:
            continue
        worst = float(c[e].max())
        verdict = (f"≤ {format_number(EXACT_BOUND)} relative on every force axis (round-off)"
                   if worst <= EXACT_BOUND else f"above {format_number(EXACT_BOUND)} relative")
        out.append(f"The exact drive's is {format_number(worst, 2)} at most, {verdict}.")
    return out


def six_dof_section(params: StageParameters) -> SectionOutput:
    """The whole stage (6-DOF): the example stage, its coupling map, the crossover table.

    Parameters
    ----------
    params : StageParameters
        The report's 2-DOF stage (not used: the section shows the example 6-DOF stage).

    Examples
    --------
    >>> out = six_dof_section(StageParameters())
    >>> [f.name for f in out.all_files()]  # doctest: +NORMALIZE_WHITESPACE
    ['six_dof_coupling.png', 'six_dof_coupling.csv', 'six_dof_crossover.csv',
     'six_dof_crossover.md', 'six_dof_stage.toml']
    """
    del params
    stage, drives = example_stage(), coupling_drives()
    couplings = crossover_couplings(stage, drives)
    table = crossover_table(stage, drives, couplings,
                            crossover_rotation_rad_per_n(stage, drives))
    return SectionOutput(
        context={"stage": stage_table(stage), "table": table,
                 "findings": six_dof_findings(drives, couplings),
                 "breaks_hz": [float(f) for f in break_frequencies_hz(stage)]},
        figures=(figure_file("six_dof_coupling", coupling_figure(stage, drives=drives)),),
        files=(*table_files("six_dof_crossover", table),
               OutputFile("six_dof_stage.toml", example_stage_text().encode("utf-8"))),
    )

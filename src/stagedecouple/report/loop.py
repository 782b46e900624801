"""The report's loop-analysis section: margins of the sampled loop, S and T, interaction.

The step tests of the report run the loop sampled at 10 kHz (controllers and
split by Tustin, the plant by zero-order hold), so the margins in its table are
those of that loop, from the kernel's own
:func:`stagedecouple.loop.margins.sampled_margins` (the loop gains ``L_x(z)``,
``L_θ(z)`` of the parts the step test is assembled from, ``step --json``'s
``margins_sampled``). The hold's
half-sample delay gives the sampled loops a finite gain margin where the
continuous ones have none. No computation delay is modelled (the step tests
have none either).

The |S|, |T| and interaction figures stay those of the continuous loop on
0.1–1000 Hz (far below the 5 kHz Nyquist frequency they are the same to the
eye); the interaction measures are unit free (:func:`scaled_dominance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive
from stagedecouple.figures.loop import interaction_figure, scaled_dominance, sensitivity_figure
from stagedecouple.io.tables import Table, table_of
from stagedecouple.loop.analysis import LoopAnalysis, loop_analysis
from stagedecouple.loop.margins import Margins, sampled_margins
from stagedecouple.loop.settings import DEFAULT_RATE_HZ, LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.sections import SectionOutput, figure_file, table_files
from stagedecouple.studies.paper import PAPER_CUTOFF_HZ, paper_drives

LOOP_FREQUENCIES_HZ = (0.1, 1000.0, 801)
"""(lowest, highest, points) of the log grid of the figures, Hz."""

LOOP_BAND_HZ = (1.0, 1000.0)
"""The band over which the table takes the worst interaction, Hz."""

SAMPLE_RATE_HZ = DEFAULT_RATE_HZ
"""The sample rate of the loop whose margins the table gives (that of the step tests), Hz."""

def loop_drives(params: StageParameters) -> list[Drive]:
    """The drives of Table II: four fixed heights, the hybrid at the break frequency and at 16 Hz.

    Parameters
    ----------
    params : StageParameters
        The stage (its CoG is the hybrid's high height).

    Examples
    --------
    >>> [d.label for d in loop_drives(StageParameters())][-1]
    'hybrid (0.0 mm, -51.0 mm, 16.00 Hz)'
    """
    return [*paper_drives(cutoff_hz=None, params=params), paper_drives(cutoff_hz=PAPER_CUTOFF_HZ,
                                                                       params=params)[-1]]


@dataclass(frozen=True)
class LoopRow:
    """One drive's row: the sampled margins of both loops and the worst interaction.

    Parameters
    ----------
    drive : str
        The drive's label.
    x, theta : Margins
        The sampled x and θ_y loops' margins.
    scaled_dominance : float
        ``max √(δ1 δ2)`` over :data:`LOOP_BAND_HZ` (unit free).
    scaled_dominance_hz : float
        Where, Hz.
    rga_deviation : float
        ``max |λ11 − 1|`` over the band.
    rga_deviation_hz : float
        Where, Hz.
    column1_dominance : float
        ``max δ1 = |g21|/|g11|`` over the band, rad/m (in the CSV only: it has units).
    """

    drive: str
    x: Margins
    theta: Margins
    scaled_dominance: float
    scaled_dominance_hz: float
    rga_deviation: float
    rga_deviation_hz: float
    column1_dominance: float


def _peak(f: FloatArray, values: FloatArray) -> tuple[float, float]:
    i = int(np.nanargmax(values))
    return float(values[i]), float(f[i])


def loop_rows(
    params: StageParameters, drives: Sequence[Drive], analyses: Sequence[LoopAnalysis]
) -> list[LoopRow]:
    """The table's rows: sampled margins and the worst interaction over the band.

    Parameters
    ----------
    params : StageParameters
        The stage.
    drives : sequence of Drive
        The drives, in the order of ``analyses``.
    analyses : sequence of LoopAnalysis
        Their (continuous) loop analyses on a grid covering :data:`LOOP_BAND_HZ`.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> p, d = StageParameters(), [FixedHeight("cor")]
    >>> row = loop_rows(p, d, [loop_analysis(p, d[0], np.logspace(0, 3, 61))])[0]
    >>> row.drive, round(row.rga_deviation, 3) > 0
    ('CoR', True)
    """
    lo, hi = LOOP_BAND_HZ
    rows = []
    for drive, a in zip(drives, analyses, strict=True):
        f = a.frequency_hz
        band = (f >= lo * (1.0 - 1e-12)) & (f <= hi * (1.0 + 1e-12))
        x, theta = sampled_margins(params, drive,
                                   loop=LoopSettings(sample_rate_hz=SAMPLE_RATE_HZ))
        sd, sd_hz = _peak(f[band], scaled_dominance(a)[band])
        rga, rga_hz = _peak(f[band], np.abs(a.rga_11 - 1.0)[band])
        d1 = float(np.max(a.column_dominance[0][band]))
        rows.append(LoopRow(a.label, x, theta, sd, sd_hz, rga, rga_hz, d1))
    return rows


_MARGINS = (
    ("phase_margin_deg", "PM [deg]"),
    ("gain_crossover_hz", "crossover [Hz]"),
    ("gain_margin_db", "GM [dB]"),
    ("phase_crossover_hz", "GM at [Hz]"),
    ("modulus_margin", "modulus margin"),
)


def loop_table(rows: Sequence[LoopRow]) -> Table:
    """The loop-margins table (sampled loop) with the worst interaction of each drive.

    Parameters
    ----------
    rows : sequence of LoopRow
        From :func:`loop_rows`.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> p, d = StageParameters(), [FixedHeight("cor")]
    >>> t = loop_table(loop_rows(p, d, [loop_analysis(p, d[0], np.logspace(0, 3, 61))]))
    >>> t.columns[:3]
    ('drive', 'x_phase_margin_deg', 'x_gain_crossover_hz')
    """
    lo, hi = LOOP_BAND_HZ
    band = f"{lo:g}–{hi:g} Hz"
    columns = [("drive", "drive")]
    for loop, name in (("x", "x"), ("theta_y", "θ_y")):
        columns += [(f"{loop}_{key}", f"{name}: {text}") for key, text in _MARGINS]
    columns += [("max_scaled_dominance", f"max √(δ₁δ₂), {band}"),
                ("scaled_dominance_hz", "at [Hz]"),
                ("max_rga11_deviation", f"max |λ₁₁ − 1|, {band}"),
                ("rga11_deviation_hz", "at [Hz]"),
                ("max_column1_dominance_rad_per_m", f"max δ₁ [rad/m], {band}")]
    cells = []
    for r in rows:
        row: list[str | float | None] = [r.drive]
        for m in (r.x, r.theta):
            row += [float(getattr(m, key)) for key, _ in _MARGINS]
        row += [r.scaled_dominance, r.scaled_dominance_hz, r.rga_deviation, r.rga_deviation_hz,
                r.column1_dominance]
        cells.append(row)
    return table_of(columns, cells)


def loop_findings(rows: Sequence[LoopRow]) -> list[str]:
    """Sentences on the margins and the interaction, computed from the rows.

    Parameters
    ----------
    rows : sequence of LoopRow
        From :func:`loop_rows`.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> p, d = StageParameters(), [FixedHeight("cor"), FixedHeight("cog")]
    >>> a = [loop_analysis(p, x, np.logspace(0, 3, 61)) for x in d]
    >>> loop_findings(loop_rows(p, d, a))[0]  # doctest: +ELLIPSIS
    'The least interacting drive is ...'
    """
    lo, hi = LOOP_BAND_HZ
    band = f"{lo:g}–{hi:g} Hz"
    sd = [r.scaled_dominance for r in rows]
    best, worst = int(np.argmin(sd)), int(np.argmax(sd))
    rga = [r.rga_deviation for r in rows]
    out = [
        f"The least interacting drive is {rows[best].drive}: its scaled "
        f"Gershgorin ratio √(δ₁δ₂) peaks at {sd[best]:.2f} ({rows[best].scaled_dominance_hz:.3g}"
        f" Hz), against {sd[worst]:.2f} for {rows[worst].drive}; max |λ₁₁ − 1| "
        f"ranges from {min(rga):.3f} to {max(rga):.3f}.",
    ]
    dominant = [r.drive for r in rows if r.scaled_dominance < 1.0]
    if not dominant:
        out.append(f"No drive keeps √(δ₁δ₂) below 1 over the whole {band} band: near the "
                   f"pitch resonance no choice of units makes the plant diagonally dominant.")
    elif len(dominant) == len(rows):
        out.append(f"Every drive keeps √(δ₁δ₂) below 1 over the whole {band} band.")
    else:
        out.append("Only " + ", ".join(d for d in dominant)
                   + f" keep{'s' if len(dominant) == 1 else ''} √(δ₁δ₂) below 1 over the "
                   f"whole {band} band.")
    pm = [r.x.phase_margin_deg for r in rows]
    gm = [r.x.gain_margin_db for r in rows]
    text = (f"Sampled at {SAMPLE_RATE_HZ / 1e3:g} kHz, the x loop has phase margins of "
            f"{min(pm):.1f}°–{max(pm):.1f}° and gain margins of {min(gm):.1f}–{max(gm):.1f} dB")
    theta = {(round(r.theta.phase_margin_deg, 1), round(r.theta.gain_margin_db, 1))
             for r in rows}
    if len(theta) == 1:
        t_pm, t_gm = next(iter(theta))
        text += (f"; the θ_y loop is the same for every drive ({t_pm:.1f}°, {t_gm:.1f} dB), "
                 f"since no split of f_x enters g22.")
    else:
        text += "."
    if not all(math.isfinite(g) for g in gm):
        text += " A loop without a phase crossover below the Nyquist frequency has GM ∞."
    out.append(text)
    return out


def loop_section(params: StageParameters) -> SectionOutput:
    """The loop analysis of the Table II drives: figures, margins table, findings.

    Parameters
    ----------
    params : StageParameters
        The stage.

    Examples
    --------
    >>> loop_section  # doctest: +ELLIPSIS
    <function loop_section at ...>
    """
    lo, hi, n = LOOP_FREQUENCIES_HZ
    f = np.logspace(math.log10(lo), math.log10(hi), int(n))
    drives = loop_drives(params)
    analyses = [loop_analysis(params, d, f) for d in drives]  # labels: design_label
    kinds = [d.kind for d in drives]
    rows = loop_rows(params, drives, analyses)
    table = loop_table(rows)
    return SectionOutput(
        context={"table": table, "findings": loop_findings(rows),
                 "frequencies": LOOP_FREQUENCIES_HZ,
         "sample_rate_hz": SAMPLE_RATE_HZ},
        figures=(
            figure_file("loop_sensitivity", sensitivity_figure(analyses, kinds),
                        "Continuous loops; the legend's margins are those of the continuous "
                        "loop, the table's those of the sampled one."),
            figure_file("loop_interaction", interaction_figure(analyses, kinds),
                        "Both measures are unit free and independent of the controllers."),
        ),
        files=table_files("loop_margins", table),
    )

"""The paper's experiments: Fig. 8 measured, and the step test of Table II, in simulation.

Table II of the paper gives the peak θ_y error of the 100 µm x step
(Fig. 9, Fig. 10) measured on the real stage for four fixed heights and the
hybrid drive (0, −0.051) with a 16 Hz cutoff. :func:`table2` simulates the same
test on the model, with the hybrid both at the model's break frequency of
g21 and at the paper's 16 Hz, and puts the measurements beside it. Nothing is
tuned to make the two agree.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Any

import numpy as np

from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid
from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, sampled_model_frf
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import NominalModel
from stagedecouple.loop.frequency import FrequencyResponse
from stagedecouple.loop.timeresp import StepResponse, step_responses
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

PAPER_CUTOFF_HZ = 16.0
"""The hybrid cutoff of the paper's experiments (Fig. 8 caption)."""

PAPER_HEIGHTS_M = (0.0, -0.015, -0.033, -0.051)
"""The fixed virtual heights of the experiments (Sec. V)."""

PAPER_TABLE2_URAD = {0.0: 177.0, -0.015: 195.0, -0.033: 195.0, -0.051: 199.0, "hybrid": 161.0}
"""Table II: measured peak θ_y error, µrad (hybrid: (0, −0.051) at 16 Hz)."""


def paper_drives(cutoff_hz: float | None = None) -> list[Drive]:
    """The drives of Fig. 10 / Table II: four fixed heights and the hybrid (0, −0.051).

    ``cutoff_hz=None`` puts the hybrid at the stage's break frequency of g21.

    Parameters
    ----------
    cutoff_hz : float, optional
        Cutoff frequency of the hybrid's complementary filter, Hz; by default the
        stage's break frequency of g21.

    Examples
    --------
    >>> [d.label for d in paper_drives(16.0)][::4]
    ['L_fx = 0.0 mm', 'hybrid (0.0 mm, -51.0 mm, 16.00 Hz)']
    """
    drives: list[Drive] = [FixedHeight(h) for h in PAPER_HEIGHTS_M]
    drives.append(Hybrid(low=PAPER_HEIGHTS_M[0], high=PAPER_HEIGHTS_M[-1], cutoff_hz=cutoff_hz))
    return drives


@dataclass(frozen=True)
class Table2Row:
    """One row of the simulated Table II (µrad; ``experiment_urad`` None where not measured).

    Parameters
    ----------
    drive : str
        The drive's label.
    simulated_urad : float or None
        Simulated peak |θ_y error| of the step test, µrad (None if unstable).
    experiment_urad : float or None
        The paper's measured value, µrad (None where not measured).
    """

    drive: str
    simulated_urad: float | None
    experiment_urad: float | None


@dataclass(frozen=True)
class Table2:
    """The simulated Table II beside the paper's measurements, and the responses behind it.

    Parameters
    ----------
    rows : tuple of Table2Row
        One row per drive.
    responses : tuple of StepResponse
        The step responses behind the rows, in their order.
    break_frequency_hz : float
        The model's break frequency of g21 used for the hybrid, Hz.
    nominal_model : {"suspended", "rigid"}
        The axis models the controllers were designed on.
    """

    rows: tuple[Table2Row, ...]
    responses: tuple[StepResponse, ...]
    break_frequency_hz: float
    nominal_model: NominalModel = "suspended"

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the rows and the break frequency used."""
        return {
            "break_frequency_hz": self.break_frequency_hz,
            "nominal_model": self.nominal_model,
            "rows": [vars(r) for r in self.rows],
        }

    def to_csv(self) -> str:
        """``drive,simulated_urad,experiment_urad`` (an empty cell where there is no value)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["drive", "simulated_urad", "experiment_urad"])
        for r in self.rows:
            sim = "" if r.simulated_urad is None else f"{r.simulated_urad:.2f}"
            exp = "" if r.experiment_urad is None else f"{r.experiment_urad:.0f}"
            writer.writerow([r.drive, sim, exp])
        return buffer.getvalue()

    def to_markdown(self) -> str:
        """The table in Markdown, for the README and the report."""
        lines = [
            "| drive | simulated peak θ_y error [µrad] | measured (Table II) [µrad] |",
            "|---|---:|---:|",
        ]
        for r in self.rows:
            sim = "unstable" if r.simulated_urad is None else f"{r.simulated_urad:.1f}"
            exp = "–" if r.experiment_urad is None else f"{r.experiment_urad:.0f}"
            lines.append(f"| {r.drive} | {sim} | {exp} |")
        return "\n".join(lines) + "\n"


def table2(
    params: StageParameters,
    sample_rate_hz: float | None = 10e3,
    step_m: float = 100e-6,
    duration_s: float = 0.4,
    pole_hz: float = 20.0,
    *,
    nominal_model: NominalModel = "suspended",
) -> Table2:
    """Simulate the step test of Table II for the paper's drives.

    Rows: the four fixed heights, the hybrid (0, −0.051) at the model's break
    frequency of g21, and the hybrid at the paper's 16 Hz (the measured 161 µrad
    belongs to that row).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    sample_rate_hz : float or None, optional
        Controller sample rate, Hz (default 10 kHz); None for the continuous loop.
    step_m : float, optional
        Size of the x reference step, m (default 100 µm).
    duration_s : float, optional
        Simulated time, s (default 0.4).
    pole_hz : float, optional
        Closed-loop pole frequency of the controllers, Hz (default 20).
    nominal_model : {"suspended", "rigid"}
        The axis models the controllers are designed on
        (:func:`~stagedecouple.loop.design.nominal_axis_coefficients`).

    Examples
    --------
    >>> t = table2(StageParameters())
    >>> [r.drive for r in t.rows][-2:]
    ['hybrid (0.0 mm, -51.0 mm) at 13.44 Hz', 'hybrid (0.0 mm, -51.0 mm, 16.00 Hz)']
    """
    f_break = break_frequency_hz(params)
    drives = [*paper_drives(None), paper_drives(PAPER_CUTOFF_HZ)[-1]]
    loops = [closed_loop(params, d, pole_hz=pole_hz, sample_rate_hz=sample_rate_hz,
                         nominal_model=nominal_model) for d in drives]
    responses = step_responses(loops, step_m=step_m, duration_s=duration_s)
    measured: list[float | None] = [PAPER_TABLE2_URAD[h] for h in PAPER_HEIGHTS_M]
    measured += [None, PAPER_TABLE2_URAD["hybrid"]]
    labels = [d.label for d in drives]
    labels[-2] = f"{labels[-2]} at {f_break:.2f} Hz"
    rows = tuple(
        Table2Row(label, r.metrics.peak_theta_error_urad, m)
        for label, r, m in zip(labels, responses, measured, strict=True)
    )
    return Table2(rows, tuple(responses), f_break, nominal_model)


def measure_figure8(
    params: StageParameters, settings: MeasurementSettings | None = None
) -> tuple[FrequencyResponse, FrequencyResponse]:
    """Fig. 8 as the paper made it: FRFs measured for the four heights and the 16 Hz hybrid.

    Each drive is measured in the virtual experiment
    (:func:`stagedecouple.experiment.measurement.measure_frf`, default noise and seed);
    the second result is the model of the same sampled measurement at the
    same lines (:func:`stagedecouple.experiment.measurement.sampled_model_frf`).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    settings : MeasurementSettings, optional
        Excitation, noise and sample rate of the virtual experiment; the defaults
        by default.

    Examples
    --------
    >>> from stagedecouple.experiment.measurement import MeasurementSettings
    >>> quick = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=1)
    >>> measured, model = measure_figure8(StageParameters(), quick)
    >>> measured.response.shape
    (5, 2, 2, 10)
    """
    cfg = settings or MeasurementSettings()
    drives = paper_drives(PAPER_CUTOFF_HZ)
    frfs = [measure_frf(params, d, cfg) for d in drives]
    f = frfs[0].frequency_hz
    labels = tuple(d.label for d in drives)
    measured = FrequencyResponse(f, np.stack([m.response for m in frfs]), labels)
    model = np.stack([sampled_model_frf(params, d, f, cfg.sample_rate_hz) for d in drives])
    return measured, FrequencyResponse(f, model, labels)

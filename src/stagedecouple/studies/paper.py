"""The paper's experiments: Fig. 8 measured, and the step test of Table II, in simulation.

Table II of the paper gives the peak θ_y error of the 100 µm x step
(Fig. 9, Fig. 10) measured on the real stage for four fixed heights and the
hybrid drive (0, −0.051) with a 16 Hz cutoff. :func:`table2` simulates the same
test on the model, with the hybrid both at the model's break frequency of
g21 and at the paper's 16 Hz, and puts the measurements beside it. Nothing is
tuned to make the two agree.

The hybrid always blends the CoR and *this stage's* CoG (``L_g2``; −0.051 m for
Table I): the break frequency is where the CoR and the CoG drives of the stage
give equal |g21|, so a stage with another CoG gets its own pair of heights and
its own cutoff, never the paper's −0.051 m beside another stage's break
frequency. The four fixed heights stay the experiment's.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from dataclasses import dataclass
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, DriveKind, FixedHeight, Hybrid, design_label
from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, sampled_model_frf
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import NominalModel
from stagedecouple.loop.frequency import FrequencyResponse
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import StepResponse, loop_step_responses
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

PAPER_CUTOFF_HZ = 16.0
"""The hybrid cutoff of the paper's experiments (Fig. 8 caption)."""

PAPER_HEIGHTS_M = (0.0, -0.015, -0.033, -0.051)
"""The fixed virtual heights of the experiments (Sec. V)."""

PAPER_TABLE2_URAD = {0.0: 177.0, -0.015: 195.0, -0.033: 195.0, -0.051: 199.0, "hybrid": 161.0}
"""Table II: measured peak θ_y error, µrad (hybrid: (0, −0.051) at 16 Hz)."""


def paper_drives(
    *,
    cutoff_hz: float | None = None, params: StageParameters | None = None
) -> list[Drive]:
    """The drives of Fig. 10 / Table II: four fixed heights and the CoR/CoG hybrid.

    ``cutoff_hz=None`` puts the hybrid at the stage's break frequency of g21.
    The hybrid's heights are (0, L_g2) of ``params``: (0, −0.051) for Table I,
    the paper's.

    Parameters
    ----------
    cutoff_hz : float, optional
        Cutoff frequency of the hybrid's complementary filter, Hz; by default the
        stage's break frequency of g21.
    params : StageParameters, optional
        The stage whose CoG the hybrid uses above the cutoff; Table I by default.

    Examples
    --------
    >>> [d.label for d in paper_drives(cutoff_hz=16.0)][::4]
    ['L_fx = 0.0 mm', 'hybrid (0.0 mm, -51.0 mm, 16.00 Hz)']
    >>> paper_drives(cutoff_hz=None, params=StageParameters(L_g2=-0.06))[-1].label
    'hybrid (0.0 mm, -60.0 mm)'
    """
    high = (params or StageParameters()).L_g2
    drives: list[Drive] = [FixedHeight(h) for h in PAPER_HEIGHTS_M]
    drives.append(Hybrid(low=PAPER_HEIGHTS_M[0], high=high, cutoff_hz=cutoff_hz))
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
    kind : DriveKind, optional
        The drive's kind.
    """

    drive: str
    simulated_urad: float | None
    experiment_urad: float | None
    kind: DriveKind | None = None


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
            "rows": [{"drive": r.drive, "simulated_urad": r.simulated_urad,
                      "experiment_urad": r.experiment_urad,
                      "kind": None if r.kind is None else r.kind.value} for r in self.rows],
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
    *,
    loop: LoopSettings = LoopSettings(),
    test: StepTest = StepTest(),
) -> Table2:
    """Simulate the step test of Table II for the paper's drives.

    Rows: the four fixed heights, the hybrid (0, −0.051) at the model's break
    frequency of g21, and the hybrid at the paper's 16 Hz (the measured 161 µrad
    belongs to that row).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    loop : LoopSettings
        The loop: the controllers' pole frequency (Hz) and the axis models they are
        designed on (:func:`~stagedecouple.loop.design.nominal_axis_coefficients`),
        the sample rate (Hz; by default 10 kHz; ``None`` for the continuous loop),
        the computation delay (samples).
    test : StepTest
        The step in x* (m; default 100 µm) and the simulated time (s; default 0.4).

    Examples
    --------
    >>> t = table2(StageParameters())
    >>> [r.drive for r in t.rows][-2:]
    ['hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 'hybrid (0.0 mm, -51.0 mm, 16.00 Hz)']
    """
    f_break = break_frequency_hz(params)
    drives = [*paper_drives(cutoff_hz=None, params=params), paper_drives(cutoff_hz=PAPER_CUTOFF_HZ,
                                                                         params=params)[-1]]
    loops = [closed_loop(params, d, loop=loop) for d in drives]
    responses = loop_step_responses(loops, test=test)
    measured: list[float | None] = [PAPER_TABLE2_URAD[h] for h in PAPER_HEIGHTS_M]
    measured += [None, PAPER_TABLE2_URAD["hybrid"]]
    labels = [design_label(d, params) for d in drives]
    responses = [dataclasses.replace(r, label=label)
                 for r, label in zip(responses, labels, strict=True)]
    rows = tuple(
        Table2Row(label, r.metrics.peak_theta_error_urad, m, d.kind)
        for label, r, m, d in zip(labels, responses, measured, drives, strict=True)
    )
    return Table2(rows, tuple(responses), f_break, loop.nominal_model)


@dataclass(frozen=True)
class Figure8Measurement:
    """Fig. 8 measured: the FRFs, the model of the same measurement, and the coherence.

    Parameters
    ----------
    measured : FrequencyResponse
        The measured FRFs, one design a drive.
    model : FrequencyResponse
        The model of the same sampled measurement at the same lines.
    coherence : ndarray, shape (N, 2, 2, F)
        The coherence of each measured entry.
    """

    measured: FrequencyResponse
    model: FrequencyResponse
    coherence: FloatArray


def measure_figure8(
    params: StageParameters, settings: MeasurementSettings | None = None
) -> Figure8Measurement:
    """Fig. 8 as the paper made it: FRFs measured for the four heights and the 16 Hz hybrid.

    Each drive is measured in the virtual experiment
    (:func:`stagedecouple.experiment.measurement.measure_frf`, default noise and seed);
    the model is that of the same sampled measurement at the same lines
    (:func:`stagedecouple.experiment.measurement.sampled_model_frf`). The hybrid is
    (0, L_g2) at the paper's 16 Hz.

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
    >>> m = measure_figure8(StageParameters(), quick)
    >>> m.measured.response.shape, m.coherence.shape
    ((5, 2, 2, 10), (5, 2, 2, 10))
    """
    cfg = settings or MeasurementSettings()
    drives = paper_drives(cutoff_hz=PAPER_CUTOFF_HZ, params=params)
    frfs = [measure_frf(params, d, settings=cfg) for d in drives]
    f = frfs[0].frequency_hz
    labels = tuple(design_label(d, params) for d in drives)
    kinds = tuple(d.kind for d in drives)
    measured = FrequencyResponse(f, np.stack([m.response for m in frfs]), labels, kinds=kinds)
    model = np.stack([sampled_model_frf(params, d, f, cfg.sample_rate_hz) for d in drives])
    coherence = np.stack([np.ones(m.response.shape) if m.coherence is None else m.coherence
                          for m in frfs])
    return Figure8Measurement(measured, FrequencyResponse(f, model, labels, kinds=kinds), coherence)

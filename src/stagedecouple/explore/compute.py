"""What the explorer shows, as one pure function of its controls (no web library here).

:func:`explore` takes a stage, a drive, a payload and the loop settings and
returns an :class:`Exploration`: the stage with the payload
(:func:`~stagedecouple.model.parameters.with_payload`), the four g_ij of the
drive beside the CoR and CoG drives
(:func:`~stagedecouple.loop.frequency.drive_frequency_response`), and the step test
of Fig. 9/10 through the closed loop
(:func:`~stagedecouple.loop.closed.closed_loop`,
:func:`~stagedecouple.loop.timeresp.loop_step_response`) run exactly as
``stagedecouple step`` runs it by default: a 100 µm step, 0.4 s, the sampled
loop at the design's rate (10 kHz unless the stage file's ``[loop]`` says
otherwise). The browser only draws the arrays; no physics is written twice.

:func:`drive_of` turns the controls as a person sets them (a drive kind,
heights in mm or ``cor`` / ``cog``, a cutoff in Hz or none for the break
frequency) into a :class:`~stagedecouple.drive.drives.Drive` through the one
parser, :func:`~stagedecouple.drive.drives.parse_drive`, with messages naming
the controls.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stagedecouple._checks import finite, non_negative
from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import (
    Drive,
    ExactDecoupling,
    FixedHeight,
    Height,
    Hybrid,
    design_label,
    parse_drive,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import Stability, closed_loop
from stagedecouple.loop.frequency import FrequencyResponse, drive_frequency_response
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import StepResponse, loop_step_response
from stagedecouple.model.parameters import StageParameters, with_payload
from stagedecouple.model.plant import break_frequency_hz

__all__ = [
    "DRIVE_KINDS",
    "FREQUENCY_HZ",
    "STEP_DURATION_S",
    "STEP_M",
    "Exploration",
    "controls_of",
    "drive_of",
    "explore",
    "height_of",
    "shown",
]

DRIVE_KINDS = ("cor", "cog", "fixed", "hybrid", "exact")
"""The drive control's choices: the two named heights, any fixed height, the hybrid, exact."""

FREQUENCY_HZ: FloatArray = np.geomspace(1.0, 1000.0, 400)
"""The Bode plots' frequencies, Hz (the span of the paper's Fig. 6 and Fig. 8)."""
FREQUENCY_HZ.setflags(write=False)

STEP_M = 100.0 * 1e-6
"""The step in x*, m: ``stagedecouple step``'s default ``--step-um 100``, converted as it
converts it (``100.0 * 1e-6`` is one ulp below ``100e-6``: the same floats, not nearly)."""

STEP_DURATION_S = StepTest().duration_s
"""The step test's length, s: ``stagedecouple step``'s default ``--duration``."""

CONTROL_NAMES = {"name": "drive", "height": "L_fx", "low": "low height", "high": "high height",
                 "cutoff_hz": "cutoff", "filter_order": "filter order", "form": "form"}
"""How :func:`drive_of`'s messages name the controls (as the page labels them)."""


def shown(value: float | None) -> str:
    """A number as the explorer and ``stagedecouple step``'s table show it: 4 significant digits.

    Parameters
    ----------
    value : float or None
        The number; None (an unstable loop, a time that never comes) is a dash.

    Examples
    --------
    >>> shown(15.0356488), shown(None)
    ('15.04', '–')
    """
    return "–" if value is None else f"{value:.4g}"


def height_of(control: str, text: str) -> Height:
    """A height control's text: ``cor``, ``cog`` or millimetres above the CoR, as metres.

    Parameters
    ----------
    control : str
        The control's name, for the message.
    text : str
        What the person typed: ``cor``, ``cog`` (any case) or a number in mm.

    Examples
    --------
    >>> height_of("low height", "CoR"), height_of("high height", "-51")
    ('cor', -0.051)
    >>> height_of("low height", "middle")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: low height must be cor, cog or a height in mm, got 'middle'
    """
    word = text.strip().lower()
    if word in ("cor", "cog"):
        return "cor" if word == "cor" else "cog"
    try:
        mm = float(word)
    except ValueError:
        raise InputError(f"{control} must be cor, cog or a height in mm, got {text!r}") from None
    return finite(f"{control} (mm)", mm) / 1e3


def drive_of(
    kind: str,
    *,
    lfx: str = "0",
    low: str = "cor",
    high: str = "cog",
    cutoff_hz: float | None = None,
    filter_order: int = 1,
    form: str = "d",
) -> Drive:
    """The drive the controls set, through the one parser of every front end.

    Parameters
    ----------
    kind : str
        One of :data:`DRIVE_KINDS`.
    lfx : str
        A fixed drive's height: ``cor``, ``cog`` or mm above the CoR.
    low, high : str
        The hybrid's heights below and above the cutoff, the same way.
    cutoff_hz : float or None
        The hybrid's cutoff, Hz; None: the break frequency of g21.
    filter_order : int
        The hybrid's complementary filter order, 1-4.
    form : {"d", "c"}
        The hybrid's block diagram, Fig. 7(d) or 7(c).

    Examples
    --------
    >>> drive_of("hybrid", cutoff_hz=16.0, high="-51").label
    'hybrid (CoR, -51.0 mm, 16.00 Hz)'
    >>> drive_of("fixed", lfx="-33").to_dict()
    {'kind': 'fixed', 'lfx_m': -0.033}
    """
    if kind not in DRIVE_KINDS:
        raise InputError(f"drive must be one of {', '.join(DRIVE_KINDS)}, got {kind!r}")
    if kind == "fixed":
        height = height_of(CONTROL_NAMES["height"], lfx)
        return FixedHeight(height) if isinstance(height, str) else parse_drive(
            height=height, options=CONTROL_NAMES)
    if kind != "hybrid":
        return parse_drive(name=kind, options=CONTROL_NAMES)
    return parse_drive(name="hybrid", low=height_of(CONTROL_NAMES["low"], low),
                       high=height_of(CONTROL_NAMES["high"], high), cutoff_hz=cutoff_hz,
                       filter_order=filter_order, form=form, options=CONTROL_NAMES)


def _height_text(height: Height) -> str:
    """A height for a text field: mm to 0.1 µm (a fitted L_g2 as −50.9987, not 12 digits)."""
    return height if isinstance(height, str) else f"{round(height * 1e3, 4) + 0.0:g}"


def controls_of(drive: Drive) -> dict[str, Any]:
    """The controls that set ``drive`` (a stage file's ``[drive]``): :func:`drive_of` inverted.

    Parameters
    ----------
    drive : Drive
        Any drive.

    Returns
    -------
    dict
        ``kind``, and for a fixed height ``lfx``, for a hybrid ``low``, ``high``
        (texts, mm or ``cor`` / ``cog``), ``cutoff_hz`` (None: the break
        frequency), ``filter_order`` and ``form``.

    Examples
    --------
    >>> controls_of(Hybrid(high=-0.051, cutoff_hz=16.0))["high"]
    '-51'
    >>> controls_of(Hybrid(high=-0.0509987375523))["high"]   # a fitted CoG: mm to 0.1 µm
    '-50.9987'
    >>> d = drive_of(**controls_of(Hybrid(low=0.0123, cutoff_hz=16.0, filter_order=2)))
    >>> d == Hybrid(low=0.0123, cutoff_hz=16.0, filter_order=2)
    True
    """
    if isinstance(drive, FixedHeight):
        if drive.height in ("cor", "cog"):
            return {"kind": drive.height}
        return {"kind": "fixed", "lfx": _height_text(drive.height)}
    if isinstance(drive, Hybrid):
        return {"kind": "hybrid", "low": _height_text(drive.low), "high": _height_text(drive.high),
                "cutoff_hz": drive.cutoff_hz, "filter_order": drive.filter_order,
                "form": drive.form}
    if isinstance(drive, ExactDecoupling):
        return {"kind": "exact"}
    raise InputError(f"the explorer has no controls for the drive {drive.label!r}")


@dataclass(frozen=True)
class Exploration:
    """Everything the explorer shows for one setting of its controls.

    Parameters
    ----------
    stage : StageParameters
        The stage the design runs on (the payload included).
    drive : Drive
        The drive as the controls set it (``"cog"`` and a default cutoff by name).
    loop : LoopSettings
        How the loop is closed (pole frequency, sample rate, nominal model).
    break_frequency_hz : float or None
        The break frequency of g21 of the stage, Hz (None where it has none).
    frequency : FrequencyResponse
        g11, g12, g21, g22 of the drive, then of CoR and CoG, ``[3, 2, 2, F]``.
    step : StepResponse
        The step test (signals in SI units, metrics as ``stagedecouple step`` prints them).
    stability : Stability
        The closed-loop poles and whether they are stable.
    notes : tuple of str
        Plain-language notes on the split (motors pushing against each other).
    """

    stage: StageParameters
    drive: Drive
    loop: LoopSettings
    break_frequency_hz: float | None
    frequency: FrequencyResponse
    step: StepResponse
    stability: Stability
    notes: tuple[str, ...]

    @property
    def resolved(self) -> Drive:
        """The drive resolved against :attr:`stage` (heights and cutoff as numbers)."""
        return self.drive.resolved(self.stage)

    @property
    def cutoff_hz(self) -> float | None:
        """The hybrid's cutoff, Hz (None for the other drives)."""
        value = self.resolved.to_dict().get("cutoff_hz")
        return None if value is None else float(value)

    def to_dict(self) -> dict[str, Any]:
        """The design and its step metrics, in the keys of ``stagedecouple step --json``."""
        return {
            "drive": self.resolved.to_dict(),
            "drive_label": design_label(self.drive, self.stage),
            "nominal_model": self.loop.nominal_model,
            "pole_hz": self.loop.pole_hz,
            "sampled": self.loop.sample_rate_hz is not None,
            "sample_rate_hz": self.loop.sample_rate_hz,
            "loop": self.stability.describe(),
            **self.step.metrics.to_dict(),
        }


def explore(
    params: StageParameters,
    drive: Drive,
    *,
    payload_mass_kg: float = 0.0,
    payload_height_m: float = 0.0,
    loop: LoopSettings = LoopSettings(),
    frequency_hz: FloatArray = FREQUENCY_HZ,
) -> Exploration:
    """The frequency responses and the step test of one design, by the package's kernel.

    Parameters
    ----------
    params : StageParameters
        The stage without the payload.
    drive : Drive
        The drive (``"cog"`` and a default cutoff are those of the stage with the payload).
    payload_mass_kg : float
        A rigid point payload's mass, kg (0: none; the stage is used as it is).
    payload_height_m : float
        Its CoG height above the CoR, m.
    loop : LoopSettings
        Pole frequency, sample rate, nominal model and delay; by default those of
        ``stagedecouple step`` (20 Hz, sampled at 10 kHz, suspended).
    frequency_hz : ndarray
        The frequencies of the Bode plots, Hz.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> e = explore(StageParameters(), Hybrid(cutoff_hz=16.0))
    >>> shown(e.step.metrics.peak_theta_error_urad), e.frequency.labels[1:]
    ('19.46', ('CoR', 'CoG'))
    """
    settings = loop
    mass = non_negative("payload mass (kg)", payload_mass_kg)
    height = finite("payload height (m)", payload_height_m)
    # no payload: the stage itself (with_payload's arithmetic may move L_g2 by an ulp)
    p = with_payload(params, mass, height) if mass > 0.0 else params
    try:
        fb: float | None = break_frequency_hz(p)
    except InputError:
        fb = None
    response = drive_frequency_response(p, [drive, FixedHeight("cor"), FixedHeight("cog")],
                                  frequency_hz)
    closed = closed_loop(p, drive, loop=settings)
    rate = settings.sample_rate_hz or StepTest().output_rate_hz
    step = loop_step_response(closed, test=StepTest(step_m=STEP_M, duration_s=STEP_DURATION_S,
                                                    output_rate_hz=rate))
    return Exploration(p, drive, settings, fb, response, step, closed.stability(),
                       tuple(drive.split_notes(p)))

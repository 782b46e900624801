"""The two values every loop computation takes: how the loop is closed, and the step test.

:class:`LoopSettings` is the one description of the loop of Fig. 9 beside the stage and
the drive: where the controllers' poles are, sampled (and at what rate) or continuous,
the axis models the controllers are designed on, and the computation delay. Its default
is the loop of the paper's experiment and of every command: poles at 20 Hz, sampled at
10 kHz, suspended axis models, no delay. A design file's ``[loop]`` table is exactly it
(:mod:`stagedecouple.loop.design_file`).

:class:`StepTest` is the one description of the step test of Fig. 10: the step in x*
and the length of the record.

Examples
--------
>>> LoopSettings().dt, CONTINUOUS.dt
(0.0001, None)
>>> StepTest().step_m, StepTest().duration_s
(0.0001, 0.4)
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, replace
from typing import Any

from stagedecouple._checks import finite, integer, positive
from stagedecouple.errors import InputError
from stagedecouple.loop.design import NOMINAL_MODELS, NominalModel

__all__ = ["CONTINUOUS", "DEFAULT_RATE_HZ", "MAX_DELAY_SAMPLES", "MAX_DURATION_S",
           "SAMPLE_RATES_HZ", "LoopSettings", "StepTest", "delay_samples", "sample_rate"]

DEFAULT_RATE_HZ = 10e3
"""The sample rate of the paper's experiment, Hz: the loop's, the measurement's and the
step record's unless told."""

MAX_DURATION_S = 1e4
"""The longest step test accepted, s (the memory check bounds it further)."""


SAMPLE_RATES_HZ = (1.0, 1e8)
"""The sample rates a loop may run at, Hz (below, ZOH matrices of a second overflow)."""


def sample_rate(value: float, name: str = "sample_rate_hz") -> float:
    """A sample rate in :data:`SAMPLE_RATES_HZ`, or an :class:`InputError` naming ``name``.

    Parameters
    ----------
    value : float
        The sample rate, Hz.
    name : str
        What the user calls it (``"--sample-rate"`` on the command line).

    Examples
    --------
    >>> sample_rate(10e3)
    10000.0
    """
    return positive(name, value, smallest=SAMPLE_RATES_HZ[0], largest=SAMPLE_RATES_HZ[1])


MAX_DELAY_SAMPLES = 1000
"""The longest computation delay accepted, samples."""


def delay_samples(value: int, name: str = "delay_samples") -> int:
    """A computation delay in whole samples, 0 to :data:`MAX_DELAY_SAMPLES`, or an InputError.

    Parameters
    ----------
    value : int
        The delay, samples (dimensionless).
    name : str
        What the user calls it (``"--delay-samples"`` on the command line).

    Examples
    --------
    >>> delay_samples(1)
    1
    """
    return integer(name, value, low=0, high=MAX_DELAY_SAMPLES)


@dataclass(frozen=True)
class LoopSettings:
    """How the loop of Fig. 9 is closed: the controllers' poles, sampled or not, their model.

    Parameters
    ----------
    pole_hz : float
        The four closed-loop poles of each axis, Hz.
    sample_rate_hz : float or None
        The sampled implementation's rate, Hz; ``None`` for the continuous loop.
    nominal_model : {"suspended", "rigid"}
        The axis models c1 and c2 are designed on.
    delay_samples : int
        The computation delay of the sampled loop, samples (0 for a continuous loop).

    Raises
    ------
    InputError
        For a pole frequency that is not positive, a sample rate out of range, an
        unknown nominal model, or a delay in a continuous loop.

    Examples
    --------
    >>> LoopSettings(delay_samples=1).sampled
    True
    >>> LoopSettings(sample_rate_hz=None, delay_samples=1)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: delay_samples needs a sampled loop (a sample rate)
    """

    _: KW_ONLY
    pole_hz: float = 20.0
    sample_rate_hz: float | None = DEFAULT_RATE_HZ
    nominal_model: NominalModel = "suspended"
    delay_samples: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "pole_hz", positive("pole_hz", self.pole_hz))
        if self.sample_rate_hz is not None:
            object.__setattr__(self, "sample_rate_hz", sample_rate(self.sample_rate_hz))
        if self.nominal_model not in NOMINAL_MODELS:
            raise InputError(f"nominal_model must be one of {', '.join(NOMINAL_MODELS)}, "
                             f"got {self.nominal_model!r}")
        object.__setattr__(self, "delay_samples", delay_samples(self.delay_samples))
        if self.sample_rate_hz is None and self.delay_samples:
            raise InputError("delay_samples needs a sampled loop (a sample rate)")

    @property
    def sampled(self) -> bool:
        """True for the sampled implementation.

        Examples
        --------
        >>> CONTINUOUS.sampled
        False
        """
        return self.sample_rate_hz is not None

    @property
    def dt(self) -> float | None:
        """The sample time, s; ``None`` for the continuous loop.

        Examples
        --------
        >>> LoopSettings(sample_rate_hz=5e3).dt
        0.0002
        """
        return None if self.sample_rate_hz is None else 1.0 / self.sample_rate_hz

    def with_(self, **changes: Any) -> LoopSettings:
        """A copy with some fields changed (:func:`dataclasses.replace`, checked again).

        Parameters
        ----------
        **changes
            Field names and their new values.

        Examples
        --------
        >>> LoopSettings().with_(pole_hz=30.0).pole_hz
        30.0
        """
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The ``[loop]`` table (``continuous = true`` for a continuous loop).

        ``delay_samples`` is written only when it is not 0.

        Examples
        --------
        >>> LoopSettings(delay_samples=1).to_dict()["delay_samples"]
        1
        """
        out: dict[str, Any] = {"pole_hz": self.pole_hz, "nominal_model": self.nominal_model}
        if self.sample_rate_hz is None:
            out["continuous"] = True
        else:
            out["sample_rate_hz"] = self.sample_rate_hz
        if self.delay_samples:
            out["delay_samples"] = self.delay_samples
        return out


CONTINUOUS = LoopSettings(sample_rate_hz=None)
"""The continuous-time loop (poles at 20 Hz, suspended axis models)."""


@dataclass(frozen=True)
class StepTest:
    """The step test of Fig. 10: a step in x* (θ_y* stays 0), recorded for a while.

    Parameters
    ----------
    step_m : float
        The step in x*, m (not 0).
    duration_s : float
        The length of the record, s (at most :data:`MAX_DURATION_S`).
    output_rate_hz : float
        The sample rate of the record of a continuous loop, Hz; a sampled loop is
        recorded at its own rate.

    Examples
    --------
    >>> StepTest(step_m=50e-6).step_m
    5e-05
    >>> StepTest(step_m=0.0)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: step_m must be a non-zero distance in m, got 0.0
    """

    _: KW_ONLY
    step_m: float = 100e-6
    duration_s: float = 0.4
    output_rate_hz: float = DEFAULT_RATE_HZ

    def __post_init__(self) -> None:
        step = finite("step_m", self.step_m)
        if step == 0.0:
            raise InputError("step_m must be a non-zero distance in m, got 0.0")
        object.__setattr__(self, "step_m", step)
        object.__setattr__(self, "duration_s",
                           positive("duration_s", self.duration_s, largest=MAX_DURATION_S))
        object.__setattr__(self, "output_rate_hz",
                           positive("output_rate_hz", self.output_rate_hz))

"""Excitation signals for FRF measurements: periodic multisines and swept sines.

A multisine of period ``N = f_s / Δf`` samples puts equal amplitudes on
chosen DFT lines ``k Δf`` in a band and nothing elsewhere:

    r[n] = Σ_k A cos(2π k n / N + φ_k).

The phases set the crest factor ``max |r| / rms(r)`` (the peak a target must
deliver for a given RMS, i.e. for a given power on each line): random phases
(seeded) give about 3.8 on 1000 lines, Schroeder phases ``φ_i = −π i (i − 1) / K``
(line i of K) about 1.7, and the default, ``"low-crest"``, starts from Schroeder's
and runs the clipping iteration of Van der Ouderaa, Schoukens and Renneboog
("Peak factor minimization using a time-frequency domain swapping algorithm",
IEEE Trans. Instrum. Meas. 37(1), 1988): clip the period at a level below its
peak, keep the phases of the clipped signal's spectrum at the excited lines and
restore their equal amplitudes, with the clip level rising from 0.9 to 0.99 of the
peak over the iterations; the phases with the lowest crest factor met are kept
(about 1.43 on 1000 lines). Deterministic: the same settings give the same signal.

Measured over whole periods in steady state a multisine has no leakage, so the
response at each excited line is exact up to noise. Quasi-logarithmic spacing keeps
about ``lines_per_decade`` lines a decade, which puts more power on each
low-frequency line. The line set ``"odd"`` excites only odd lines and ``"odd-odd"``
only the lines ``k = 4m + 1``; the lines of the band left free (the even ones, and
for odd-odd the ``4m + 3``) then show the nonlinear distortion a log holds: even-order
nonlinearities put power on the even lines, odd-order ones on the free odd lines
(Pintelon and Schoukens, *System Identification: A Frequency Domain Approach*, 2nd
ed., Wiley 2012, sec. 3.4; "Detection of nonlinear distortions with multisine
excitations").
"""

from __future__ import annotations

import functools
import math
from dataclasses import KW_ONLY, dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from stagedecouple._checks import positive
from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.settings import DEFAULT_RATE_HZ

IntArray = NDArray[np.int64]


MAX_PERIOD_SAMPLES = 10**7
"""The most samples one period of a multisine may have (1000 s at 10 kHz)."""

Phases = Literal["low-crest", "random", "schroeder"]
"""The phases of a multisine: crest factor minimized (default), random, or Schroeder's."""
LineSet = Literal["all", "odd", "odd-odd"]
"""The lines a multisine excites: every line, the odd ones, or the ``4m + 1`` ones."""
PHASES: tuple[Phases, ...] = ("low-crest", "random", "schroeder")
LINE_SETS: tuple[LineSet, ...] = ("all", "odd", "odd-odd")
_LINE_GRID = {"all": (1, 0), "odd": (2, 1), "odd-odd": (4, 1)}
"""(step, offset) of each line set: the allowed lines are ``k = step m + offset``."""

CREST_ITERATIONS = 100
"""Clipping iterations of the ``"low-crest"`` phases (fewer for long periods: at most
:data:`CREST_WORK` samples in all, at least 10)."""
CREST_WORK = 3 * 10**7
"""The samples (period length times iterations) the crest-factor iteration may spend."""


@dataclass(frozen=True)
class Multisine:
    """A periodic multisine: band, resolution, phases, spacing, RMS amplitude.

    Parameters
    ----------
    f_min_hz, f_max_hz : float
        The excited band, Hz (default 1–1000 Hz).
    resolution_hz : float
        Line spacing Δf, Hz; the period is 1/Δf s and must be a whole number
        of samples.
    sample_rate_hz : float
        Sample rate, Hz (default 10 kHz).
    rms : float
        RMS of the signal in its unit (N for a force, N·m for a torque).
    phases : {"low-crest", "random", "schroeder"}
        Crest factor minimized from Schroeder's phases (default), random (seeded), or
        Schroeder's.
    spacing : {"linear", "log"}
        Every allowed line in the band, or about ``lines_per_decade`` lines a decade.
    lines_per_decade : int
    seed : int
        Seed of the random phases.
    line_set : {"all", "odd", "odd-odd"}
        The allowed lines: every DFT line (default), the odd ones, or ``k = 4m + 1``
        (the others are detection lines for nonlinear distortion).

    Examples
    --------
    >>> m = Multisine(f_min_hz=1.0, f_max_hz=10.0, resolution_hz=1.0, sample_rate_hz=100.0)
    >>> m.samples_per_period, m.frequencies_hz
    (100, array([ 1.,  2.,  3.,  4.,  5.,  6.,  7.,  8.,  9., 10.]))
    >>> round(float(np.sqrt(np.mean(m.period() ** 2))), 12)
    1.0
    >>> Multisine(f_max_hz=20.0, sample_rate_hz=100.0, line_set="odd-odd").lines
    array([ 1,  5,  9, 13, 17])
    """

    _: KW_ONLY
    f_min_hz: float = 1.0
    f_max_hz: float = 1000.0
    resolution_hz: float = 1.0
    sample_rate_hz: float = DEFAULT_RATE_HZ
    rms: float = 1.0
    phases: Phases = "low-crest"
    spacing: Literal["linear", "log"] = "linear"
    lines_per_decade: int = 50
    seed: int = 0
    line_set: LineSet = "all"

    def __post_init__(self) -> None:
        for name in ("f_min_hz", "f_max_hz", "resolution_hz", "sample_rate_hz", "rms"):
            positive(name, getattr(self, name))
        if self.f_min_hz >= self.f_max_hz:
            raise InputError(
                f"f_min_hz ({self.f_min_hz}) must be below f_max_hz ({self.f_max_hz})"
            )
        if self.f_max_hz >= self.sample_rate_hz / 2:
            raise InputError(
                f"f_max_hz ({self.f_max_hz} Hz) must be below the Nyquist frequency "
                f"({self.sample_rate_hz / 2:g} Hz)"
            )
        n = self.sample_rate_hz / self.resolution_hz
        if n > MAX_PERIOD_SAMPLES:  # checked before any array of lines or samples is made
            raise InputError(
                f"resolution_hz ({self.resolution_hz:g}) at sample_rate_hz "
                f"({self.sample_rate_hz:g}) gives {n:.3g} samples a period; at most "
                f"{MAX_PERIOD_SAMPLES:.0e}"
            )
        if abs(n - round(n)) > 1e-9 * n:
            raise InputError(
                f"resolution_hz ({self.resolution_hz}) must divide the sample rate "
                f"({self.sample_rate_hz} Hz) into a whole number of samples a period"
            )
        if self.phases not in PHASES:
            raise InputError(f"phases must be one of {', '.join(PHASES)}, got {self.phases!r}")
        if self.spacing not in ("linear", "log"):
            raise InputError(f"spacing must be 'linear' or 'log', got {self.spacing!r}")
        if self.line_set not in LINE_SETS:
            raise InputError(f"line_set must be one of {', '.join(LINE_SETS)}, "
                             f"got {self.line_set!r}")
        if self.lines.size == 0:
            which = "" if self.line_set == "all" else f" ({self.line_set})"
            raise InputError(
                f"no frequency line{which} of {self.resolution_hz} Hz falls in "
                f"{self.f_min_hz}–{self.f_max_hz} Hz"
            )

    @property
    def samples_per_period(self) -> int:
        """N, the samples in one period."""
        return round(self.sample_rate_hz / self.resolution_hz)

    def _band_lines(self) -> IntArray:
        """Every DFT bin k ≥ 1 in the band."""
        k_min = math.ceil(self.f_min_hz / self.resolution_hz - 1e-9)
        k_max = math.floor(self.f_max_hz / self.resolution_hz + 1e-9)
        return np.arange(max(k_min, 1), k_max + 1, dtype=np.int64)

    @property
    def lines(self) -> IntArray:
        """The excited DFT bins k (frequency k Δf).

        The allowed lines of the band (:attr:`line_set`); with log spacing, a
        geometric grid between the first and the last of them, each point taken to
        the nearest allowed line.
        """
        step, offset = _LINE_GRID[self.line_set]
        k = self._band_lines()
        k = k[k % step == offset]
        if self.spacing == "log" and k.size > 1:
            decades = math.log10(k[-1] / k[0])
            count = max(2, round(decades * self.lines_per_decade) + 1)
            grid = np.geomspace(k[0], k[-1], count)
            k = np.unique(np.round((grid - offset) / step).astype(np.int64) * step + offset)
        return k.astype(np.int64)

    @property
    def detection_lines(self) -> IntArray:
        """The DFT bins of the band, from the first excited line to the last, not excited.

        With ``line_set`` "odd" or "odd-odd" these are the detection lines: nonlinear
        distortion puts power on them, a linear system none. Empty for every line of
        a linear grid.

        Examples
        --------
        >>> Multisine(f_max_hz=10.0, sample_rate_hz=100.0, line_set="odd-odd").detection_lines
        array([2, 3, 4, 6, 7, 8])
        """
        k = self._band_lines()
        lines = self.lines
        k = k[(k >= lines[0]) & (k <= lines[-1])]
        return np.setdiff1d(k, lines).astype(np.int64)

    @property
    def frequencies_hz(self) -> FloatArray:
        """The excited frequencies, Hz."""
        return np.asarray(self.lines * self.resolution_hz, dtype=np.float64)

    @property
    def crest_iterations(self) -> int:
        """Clipping iterations of the ``"low-crest"`` phases for this period length."""
        return max(10, min(CREST_ITERATIONS, CREST_WORK // self.samples_per_period))

    def phase_angles(self) -> FloatArray:
        """φ_k of each line, rad."""
        count = self.lines.size
        if self.phases == "random":
            return np.random.default_rng(self.seed).uniform(0.0, 2.0 * np.pi, count)
        idx = np.arange(1, count + 1)
        schroeder = np.asarray(-np.pi * idx * (idx - 1) / count, dtype=np.float64)
        if self.phases == "schroeder":
            return schroeder
        # the same for every RMS and seed: computed once for them all
        return _low_crest_phases(replace(self, rms=1.0, seed=0)).copy()

    def period(self) -> FloatArray:
        """One period of the signal, ``N`` samples, scaled to the requested RMS."""
        x = _synthesize(self.samples_per_period, self.lines, self.phase_angles())
        return np.asarray(x * (self.rms / np.sqrt(np.mean(x**2))), dtype=float)

    @property
    def crest_factor(self) -> float:
        """``max |r| / rms(r)`` over the samples of a period (the same for every RMS).

        Examples
        --------
        >>> m = Multisine(f_max_hz=100.0, sample_rate_hz=1000.0)
        >>> round(replace(m, phases="schroeder").crest_factor, 2), round(m.crest_factor, 2)
        (1.66, 1.45)
        """
        x = self.period()
        return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))

    def signal(self, periods: int) -> FloatArray:
        """``periods`` periods back to back.

        Parameters
        ----------
        periods : int
            Number of periods, at least 1.

        Examples
        --------
        >>> Multisine(sample_rate_hz=100.0, f_max_hz=10.0).signal(3).shape
        (300,)
        """
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
            raise InputError(f"periods must be a whole number >= 1, got {periods!r}")
        return np.tile(self.period(), periods)


def _synthesize(n: int, lines: IntArray, phases: FloatArray) -> FloatArray:
    """One period of N samples with unit amplitude on each line (``irfft``)."""
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[lines] = np.exp(1j * phases)
    return np.asarray(np.fft.irfft(spectrum, n), dtype=np.float64)


def _crest(x: FloatArray) -> float:
    return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))


@functools.lru_cache(maxsize=16)
def _low_crest_phases(multisine: Multisine) -> FloatArray:
    """The phases of the lowest crest factor the clipping iteration meets (read only).

    Van der Ouderaa, Schoukens and Renneboog's time–frequency swapping from
    Schroeder's phases: clip the period at ``c · max |r|`` with ``c`` rising from 0.9
    to 0.99, take the phases of the clipped signal's spectrum at the lines, restore
    unit amplitudes; keep the best phases met.
    """
    n, lines = multisine.samples_per_period, multisine.lines
    phases = replace(multisine, phases="schroeder").phase_angles()
    x = _synthesize(n, lines, phases)
    best, best_phases = _crest(x), phases
    for level in np.linspace(0.9, 0.99, multisine.crest_iterations):
        top = level * float(np.max(np.abs(x)))
        phases = np.angle(np.fft.rfft(np.clip(x, -top, top))[lines])
        x = _synthesize(n, lines, phases)
        crest = _crest(x)
        if crest < best:
            best, best_phases = crest, phases
    best_phases = np.asarray(best_phases, dtype=np.float64)
    best_phases.flags.writeable = False
    return best_phases


@dataclass(frozen=True)
class SweptSine:
    """A logarithmic swept sine from ``f_start_hz`` to ``f_stop_hz`` over ``duration_s``.

    Not periodic: FRFs from a sweep are estimated from cross spectra
    (:func:`stagedecouple.experiment.measurement.measure_frf` takes multisines; a sweep is
    offered for users who drive their own stage with it).

    Parameters
    ----------
    f_start_hz, f_stop_hz : float
        Start and stop frequencies of the sweep, Hz (``f_stop_hz`` below the
        Nyquist frequency).
    duration_s : float
        Length of the sweep, s.
    sample_rate_hz : float
        Sample rate, Hz (default 10 kHz).
    amplitude : float
        Peak amplitude in the signal's unit (N for a force, N·m for a torque).

    Examples
    --------
    >>> s = SweptSine(f_start_hz=1.0, f_stop_hz=100.0, duration_s=1.0, sample_rate_hz=1000.0)
    >>> s.signal().shape
    (1000,)
    """

    _: KW_ONLY
    f_start_hz: float = 1.0
    f_stop_hz: float = 1000.0
    duration_s: float = 10.0
    sample_rate_hz: float = DEFAULT_RATE_HZ
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        for name in ("f_start_hz", "f_stop_hz", "duration_s", "sample_rate_hz", "amplitude"):
            positive(name, getattr(self, name))
        if self.f_start_hz >= self.f_stop_hz:
            raise InputError("f_start_hz must be below f_stop_hz")
        if self.f_stop_hz >= self.sample_rate_hz / 2:
            raise InputError("f_stop_hz must be below the Nyquist frequency")

    def signal(self) -> FloatArray:
        """The sweep, ``duration_s · sample_rate_hz`` samples."""
        from scipy import signal as sps  # here: scipy.signal costs 0.7 s to import, for chirps only

        t = np.arange(round(self.duration_s * self.sample_rate_hz)) / self.sample_rate_hz
        sweep = sps.chirp(t, self.f_start_hz, self.duration_s, self.f_stop_hz,
                          method="logarithmic", phi=-90.0)
        return np.asarray(self.amplitude * sweep, dtype=float)

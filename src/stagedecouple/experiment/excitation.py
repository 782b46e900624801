"""Excitation signals for FRF measurements: periodic multisines and swept sines.

A multisine of period ``N = f_s / Δf`` samples puts equal amplitudes on
chosen DFT lines ``k Δf`` in a band and nothing elsewhere:

    r[n] = Σ_k A cos(2π k n / N + φ_k),

with random phases (seeded) or Schroeder phases ``φ_k = −π k (k − 1) / K``,
both of which keep the crest factor low. Measured over whole periods in
steady state it has no leakage, so the response at each excited line is
exact up to noise. Quasi-logarithmic spacing keeps about ``lines_per_decade``
lines a decade, which puts more power on each low-frequency line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from stagedecouple._checks import positive
from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError

IntArray = NDArray[np.int64]


MAX_PERIOD_SAMPLES = 10**7
"""The most samples one period of a multisine may have (1000 s at 10 kHz)."""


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
    phases : {"random", "schroeder"}
    spacing : {"linear", "log"}
        Every line in the band, or about ``lines_per_decade`` lines a decade.
    lines_per_decade : int
    seed : int
        Seed of the random phases.

    Examples
    --------
    >>> m = Multisine(f_min_hz=1.0, f_max_hz=10.0, resolution_hz=1.0, sample_rate_hz=100.0)
    >>> m.samples_per_period, m.frequencies_hz
    (100, array([ 1.,  2.,  3.,  4.,  5.,  6.,  7.,  8.,  9., 10.]))
    >>> round(float(np.sqrt(np.mean(m.period() ** 2))), 12)
    1.0
    """

    f_min_hz: float = 1.0
    f_max_hz: float = 1000.0
    resolution_hz: float = 1.0
    sample_rate_hz: float = 10e3
    rms: float = 1.0
    phases: Literal["random", "schroeder"] = "random"
    spacing: Literal["linear", "log"] = "linear"
    lines_per_decade: int = 50
    seed: int = 0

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
        if self.phases not in ("random", "schroeder"):
            raise InputError(f"phases must be 'random' or 'schroeder', got {self.phases!r}")
        if self.spacing not in ("linear", "log"):
            raise InputError(f"spacing must be 'linear' or 'log', got {self.spacing!r}")
        if self.lines.size == 0:
            raise InputError(
                f"no frequency line of {self.resolution_hz} Hz falls in "
                f"{self.f_min_hz}–{self.f_max_hz} Hz"
            )

    @property
    def samples_per_period(self) -> int:
        """N, the samples in one period."""
        return round(self.sample_rate_hz / self.resolution_hz)

    @property
    def lines(self) -> IntArray:
        """The excited DFT bins k (frequency k Δf)."""
        k_min = math.ceil(self.f_min_hz / self.resolution_hz - 1e-9)
        k_max = math.floor(self.f_max_hz / self.resolution_hz + 1e-9)
        k = np.arange(max(k_min, 1), k_max + 1)
        if self.spacing == "log" and k.size > 1:
            decades = math.log10(k[-1] / k[0])
            count = max(2, round(decades * self.lines_per_decade) + 1)
            k = np.unique(np.round(np.geomspace(k[0], k[-1], count)).astype(np.int64))
        return k.astype(np.int64)

    @property
    def frequencies_hz(self) -> FloatArray:
        """The excited frequencies, Hz."""
        return np.asarray(self.lines * self.resolution_hz, dtype=np.float64)

    def phase_angles(self) -> FloatArray:
        """φ_k of each line, rad."""
        count = self.lines.size
        if self.phases == "schroeder":
            idx = np.arange(1, count + 1)
            return -np.pi * idx * (idx - 1) / count
        return np.random.default_rng(self.seed).uniform(0.0, 2.0 * np.pi, count)

    def period(self) -> FloatArray:
        """One period of the signal, ``N`` samples, scaled to the requested RMS."""
        n = self.samples_per_period
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[self.lines] = np.exp(1j * self.phase_angles())
        x = np.fft.irfft(spectrum, n)
        return np.asarray(x * (self.rms / np.sqrt(np.mean(x**2))), dtype=float)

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
    >>> s = SweptSine(1.0, 100.0, duration_s=1.0, sample_rate_hz=1000.0)
    >>> s.signal().shape
    (1000,)
    """

    f_start_hz: float = 1.0
    f_stop_hz: float = 1000.0
    duration_s: float = 10.0
    sample_rate_hz: float = 10e3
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

r"""The plant FRF from the two experiments' records: the indirect closed-loop estimator.

In experiment j a periodic excitation enters the loop (j = 1 on f_x*, 2 on τ_y*).
Over each whole period p after the skipped ones, the DFT at the excited lines
gives ``Y_jp`` of the measured outputs (x_m, θ_y) and ``U_jp`` of the plant
inputs (f_x, τ_y) = (f_x1 + f_x2, τ_y). Both are linear in the excitation, the
sensor noise is uncorrelated with it, so with ``Y_j``, ``U_j`` the means over
periods

    G = [Y_1 Y_2] [U_1 U_2]⁻¹

is unbiased under feedback (a plain H1 from u to y is not: u carries noise fed
back by the controllers), and it holds as well for open-loop records. The
coherence of output i in experiment j, ``|mean_p Y_ijp|² / mean_p |Y_ijp|²``, is
reported as coh_ij. :func:`stagedecouple.experiment.measurement.measure_frf` is this
estimator run on the virtual experiment's records.

The excited lines are found from the excitation itself: the DFT bins of the
averaged period of ``r_fx`` (experiment 1) and ``r_tau`` (experiment 2) whose
power exceeds :data:`LINE_THRESHOLD` of the largest, DC and Nyquist excluded; both
experiments must excite the same lines.

Reference: R. Pintelon and J. Schoukens, *System Identification: A Frequency
Domain Approach*, 2nd ed., Wiley 2012, ch. 2 (periodic excitations) and the
indirect method of closed-loop FRF measurement.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF
from stagedecouple.experiment.logs import (
    EXCITED,
    EXPERIMENT_NAMES,
    LOG_SIGNALS,
    ExperimentLog,
    check_signals,
)

IntArray = NDArray[np.int64]

LINE_THRESHOLD = 1e-8
"""A bin is excited when its power exceeds this share of the largest bin's (−80 dB)."""
PERIODIC_TOLERANCE = 1e-3
"""An excitation must repeat every period to this share of its peak."""
SINGULAR = 1e12
"""Condition number of ``[U_1 U_2]`` above which a line is refused."""


def period_spectra(x: FloatArray, period_samples: int, lines: IntArray) -> ComplexArray:
    """``[channel, period, line]``: the DFT of each whole period of ``x [channel, sample]``.

    Parameters
    ----------
    x : ndarray
        Signals ``[channel, sample]``, a whole number of periods long.
    period_samples : int
        Samples a period.
    lines : ndarray of int
        The DFT bins to keep.

    Examples
    --------
    >>> x = np.cos(2 * np.pi * np.arange(8) / 4)[None, :]
    >>> period_spectra(x, 4, np.array([1])).round(12)
    array([[[2.+0.j],
            [2.+0.j]]])
    """
    periods = x.shape[1] // period_samples
    spectra = np.fft.rfft(x.reshape(x.shape[0], periods, period_samples), axis=-1)
    return np.asarray(spectra[:, :, lines], dtype=complex)


def excited_lines(reference: FloatArray, period_samples: int) -> IntArray:
    """The DFT bins a periodic excitation puts power on (DC and Nyquist excluded).

    Parameters
    ----------
    reference : ndarray
        The excitation, a whole number of periods.
    period_samples : int
        Samples a period.

    Examples
    --------
    >>> n = np.arange(100)
    >>> excited_lines(np.cos(2 * np.pi * 3 * n / 50) + np.sin(2 * np.pi * 7 * n / 50), 50)
    array([3, 7])
    """
    periods = reference.size // period_samples
    mean = reference[: periods * period_samples].reshape(periods, period_samples).mean(axis=0)
    power = np.abs(np.fft.rfft(mean)) ** 2
    power[0] = 0.0
    if period_samples % 2 == 0:
        power[-1] = 0.0
    peak = float(power.max())
    if peak <= 0.0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(power > LINE_THRESHOLD * peak).astype(np.int64)


def indirect_frf(
    y_spectra: Sequence[ComplexArray], u_spectra: Sequence[ComplexArray]
) -> tuple[ComplexArray, FloatArray]:
    """``G = [Y_1 Y_2] [U_1 U_2]⁻¹`` at every line, and the coherence of each output.

    Parameters
    ----------
    y_spectra : sequence of two ndarrays
        Per experiment, the output spectra ``[output, period, line]``.
    u_spectra : sequence of two ndarrays
        Per experiment, the input spectra ``[input, period, line]``.

    Returns
    -------
    response : ndarray
        ``[output, input, line]``.
    coherence : ndarray
        ``[output, experiment, line]``, in [0, 1].

    Examples
    --------
    >>> u = [np.array([[[1.0]], [[0.0]]]), np.array([[[0.0]], [[2.0]]])]
    >>> y = [np.array([[[3.0]], [[1.0]]]), np.array([[[4.0]], [[2.0]]])]
    >>> g, coh = indirect_frf(y, u)
    >>> g[:, :, 0].real
    array([[3., 2.],
           [1., 1.]])
    """
    y_mean = np.stack([y.mean(axis=1) for y in y_spectra], axis=1)  # [out, exp, line]
    power = np.stack([np.mean(np.abs(y) ** 2, axis=1) for y in y_spectra], axis=1)
    u_mean = np.stack([u.mean(axis=1) for u in u_spectra], axis=1)  # [in, exp, line]
    coherence = np.where(power > 0, np.abs(y_mean) ** 2 / np.where(power > 0, power, 1.0), 0.0)
    y_lines = np.moveaxis(y_mean, -1, 0)  # [line, out, exp]
    u_lines = np.moveaxis(u_mean, -1, 0)  # [line, in, exp]
    g = np.moveaxis(y_lines @ np.linalg.inv(u_lines), 0, -1)
    return np.asarray(g, dtype=complex), np.asarray(np.clip(coherence, 0.0, 1.0), dtype=float)


def _check_periodic(log: ExperimentLog, experiment: int, skip: int) -> None:
    name = EXCITED[experiment]
    n = log.period_samples
    r = log.signal(experiment, name)[skip * n:].reshape(-1, n)
    peak = float(np.max(np.abs(r)))
    deviation = np.max(np.abs(r - r[0]), axis=1)
    if np.any(deviation > PERIODIC_TOLERANCE * peak):
        p = int(np.argmax(deviation > PERIODIC_TOLERANCE * peak))
        raise InputError(
            f"{log.source}: column {name} of {EXPERIMENT_NAMES[experiment]} does not repeat "
            f"every period_samples = {n} samples (period {skip + p + 1} differs from period "
            f"{skip + 1} by {100.0 * float(deviation[p]) / peak:.3g} % of its peak); is "
            f"period_samples right, and the excitation periodic?")


def estimate_frf(
    log: ExperimentLog,
    skip_periods: int = 1,
    lines: IntArray | None = None,
    comments: Sequence[str] | None = None,
) -> FRF:
    """Estimate the 2×2 plant FRF from the records of the two experiments.

    Parameters
    ----------
    log : ExperimentLog
        The records (closed loop or open loop).
    skip_periods : int
        Whole periods discarded at the start of each experiment (the loop's
        transient); default 1, the transient period of the virtual experiment.
    lines : ndarray of int, optional
        The excited DFT bins; by default found from ``r_fx`` and ``r_tau``.
    comments : sequence of str, optional
        Comments of the FRF; by default where it was estimated from, and the log's own.

    Returns
    -------
    FRF
        At the excited lines, with coherence, the log's ``L_fx`` and sample rate.

    Raises
    ------
    InputError
        No period left after the skipped ones, an excitation that is not periodic
        or excites no line, experiments exciting different lines or not independent
        directions, signals constant or clipped (:func:`~stagedecouple.experiment.logs.check_signals`).

    Examples
    --------
    An open-loop record of a first-order lag ``y[k+1] = 0.5 y[k] + u[k]`` on both channels:

    >>> n = 64
    >>> u = np.tile(np.cos(2 * np.pi * 3 * np.arange(n) / n), 3)
    >>> def lag(u):
    ...     y = np.zeros_like(u)
    ...     for k in range(u.size - 1):
    ...         y[k + 1] = 0.5 * y[k] + u[k]
    ...     return y
    >>> z = np.zeros_like(u)
    >>> log = ExperimentLog(64.0, n, (np.vstack([u, z, u, z, z, lag(u), z + lag(u) / 2]),
    ...                               np.vstack([z, u, z, z, u, z + lag(u) / 4, lag(u)])))
    >>> frf = estimate_frf(log, skip_periods=1)
    >>> z3 = np.exp(2j * np.pi * 3 / n)
    >>> bool(np.allclose(frf.response[:, :, 0], [[1, 0.25], [0.5, 1]] / (z3 - 0.5)))
    True
    """  # noqa: E501
    if isinstance(skip_periods, bool) or not isinstance(skip_periods, int) or skip_periods < 0:
        raise InputError(f"skip_periods must be a whole number >= 0, got {skip_periods!r}")
    n = log.period_samples
    for j in (1, 2):
        if skip_periods >= log.periods(j):
            raise InputError(
                f"{log.source}: skipping {skip_periods} periods leaves none of "
                f"{EXPERIMENT_NAMES[j]}, which has {log.periods(j)}")
    check_signals(log)
    if lines is None:
        found = []
        for j in (1, 2):
            _check_periodic(log, j, skip_periods)
            k = excited_lines(log.signal(j, EXCITED[j])[skip_periods * n:], n)
            found.append(k)
        if not np.array_equal(found[0], found[1]):
            only = np.setdiff1d(found[0], found[1])
            other = np.setdiff1d(found[1], found[0])
            first = (f"{float(only[0]) * log.sample_rate_hz / n:g} Hz is excited only in "
                     f"experiment 1" if only.size else
                     f"{float(other[0]) * log.sample_rate_hz / n:g} Hz is excited only in "
                     f"experiment 2")
            raise InputError(
                f"{log.source}: r_fx (experiment 1) excites {found[0].size} lines, r_tau "
                f"(experiment 2) {found[1].size}, not the same ones ({first}); the estimator "
                f"needs both experiments at every line")
        lines = found[0]
    lines = np.asarray(lines, dtype=np.int64)
    if lines.size == 0:
        raise InputError(f"{log.source}: the excitation puts power on no frequency line")
    y_spectra, u_spectra = [], []
    for j in (1, 2):
        record = log.records[j - 1][:, skip_periods * n:]
        signal = dict(zip(LOG_SIGNALS, record, strict=True))
        measured = np.vstack([signal["x_m"], signal["theta_y"]])
        plant_in = np.vstack([signal["f_x1"] + signal["f_x2"], signal["tau_y"]])
        y_spectra.append(period_spectra(measured, n, lines))
        u_spectra.append(period_spectra(plant_in, n, lines))
    u_matrix = np.moveaxis(np.stack([u.mean(axis=1) for u in u_spectra], axis=1), -1, 0)
    with np.errstate(all="ignore"):
        condition = np.linalg.cond(u_matrix)
    bad = ~(condition < SINGULAR)
    if np.any(bad):
        worst = int(np.argmax(bad))
        raise InputError(
            f"{log.source}: at {float(lines[worst]) * log.sample_rate_hz / n:g} Hz the plant "
            f"inputs of the two experiments are not independent ([U_1 U_2] has condition number "
            f"{float(condition[worst]):.3g}); experiment 1 must excite f_x and experiment 2 tau_y")
    g, coherence = indirect_frf(y_spectra, u_spectra)
    if comments is None:
        used = [log.periods(j) - skip_periods for j in (1, 2)]
        comments = (f"estimated from {log.source}: {used[0]} and {used[1]} periods averaged "
                    f"after {skip_periods} skipped, {lines.size} lines", *log.comments)
    return FRF(
        frequency_hz=lines * (log.sample_rate_hz / n),
        response=g,
        coherence=coherence,
        L_fx=log.L_fx,
        sample_rate_hz=log.sample_rate_hz,
        comments=tuple(comments),
    )

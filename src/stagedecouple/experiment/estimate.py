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

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.experiment.fit_checks import RATIO_TOLERANCE
from stagedecouple.experiment.frf import FRF, INPUTS, OUTPUT_UNITS, OUTPUTS
from stagedecouple.experiment.logs import (
    EXCITED,
    EXPERIMENT_NAMES,
    LOG_SIGNALS,
    ExperimentLog,
    check_signals,
)

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

LINE_THRESHOLD = 1e-8
"""A bin is excited when its power exceeds this share of the largest bin's (−80 dB)."""
PERIODIC_TOLERANCE = 1e-3
"""An excitation must repeat every period to this share of its peak."""
SINGULAR = 1e12
"""Condition number of ``[U_1 U_2]`` above which a line is refused."""
DISTORTION_FACTOR = 4.0
"""Periodic power at the non-excited lines above this many times its noise share is
nonlinear distortion (under noise alone the ratio is 1 with a spread of a few per cent over
hundreds of lines)."""
DISTORTION_FLOOR = 1e-10
"""... and above this share of the excited lines' mean power (−100 dB: rounding, leakage)."""
QUANTIZATION_SNR = 100.0
"""A line whose power is within this factor (20 dB) of a quantizer's white noise is at risk."""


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
    return np.asarray(all_period_spectra(x, period_samples)[:, :, lines], dtype=complex)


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
    *,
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
    full_y, full_u, shares = [], [], []
    for j in (1, 2):
        record = log.records[j - 1][:, skip_periods * n:]
        signal = dict(zip(LOG_SIGNALS, record, strict=True))
        measured = np.vstack([signal[name] for name in OUTPUTS])
        wrench = {"f_x": signal["f_x1"] + signal["f_x2"], "tau_y": signal["tau_y"]}
        plant_in = np.vstack([wrench[name] for name in INPUTS])
        full_y.append(all_period_spectra(measured, n))
        full_u.append(all_period_spectra(plant_in, n))
        if j == 1:
            shares.append(all_period_spectra(signal["f_x1"][None, :], n)[0])
    y_spectra = [y[:, :, lines] for y in full_y]
    u_spectra = [u[:, :, lines] for u in full_u]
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
    std = indirect_std(y_spectra, u_spectra, g)
    ratio, spread = thrust_share(shares[0][:, lines], u_spectra[0][INPUTS.index("f_x")])
    notes = [*distortion_warnings(full_y, lines, log.source),
             *quantization_warnings(log, skip_periods, y_spectra)]
    if math.isfinite(spread) and spread > RATIO_TOLERANCE:
        notes.append(f"the share f_x1 / (f_x1 + f_x2) of experiment 1 varies with frequency "
                     f"(by {spread:.3g} over the lines): a hybrid or exact drive was running, "
                     f"so this FRF is not at one fixed height and cannot be identified")
    if comments is None:
        used = [log.periods(j) - skip_periods for j in (1, 2)]
        comments = (f"estimated from {log.source}: {used[0]} and {used[1]} periods averaged "
                    f"after {skip_periods} skipped, {lines.size} lines", *log.comments)
    periods = min(log.periods(j) for j in (1, 2)) - skip_periods
    return FRF(
        frequency_hz=lines * (log.sample_rate_hz / n),
        response=g,
        coherence=coherence,
        L_fx=log.L_fx,
        sample_rate_hz=log.loop_rate,
        comments=tuple(comments),
        std=std,
        periods_averaged=periods if std is not None else None,
        delay_samples=log.delay_samples,
        thrust_ratio=ratio if math.isfinite(ratio) else None,
        thrust_ratio_spread=spread if math.isfinite(spread) else None,
        warnings=tuple(notes),
    )


def all_period_spectra(x: FloatArray, period_samples: int) -> ComplexArray:
    """``[channel, period, bin]``: the DFT of each whole period, every bin.

    Parameters
    ----------
    x : ndarray
        Signals ``[channel, sample]``, a whole number of periods long.
    period_samples : int
        Samples a period.

    Examples
    --------
    >>> all_period_spectra(np.ones((1, 8)), 4).shape
    (1, 2, 3)
    """
    periods = x.shape[1] // period_samples
    return np.asarray(np.fft.rfft(x.reshape(x.shape[0], periods, period_samples), axis=-1),
                      dtype=complex)


def indirect_std(
    y_spectra: Sequence[ComplexArray], u_spectra: Sequence[ComplexArray], g: ComplexArray
) -> FloatArray | None:
    r"""The standard deviation of each entry of ``G = [Y_1 Y_2] [U_1 U_2]⁻¹`` from the periods.

    With the residuals of each period ``R_kp = Y_kp − G U_kp`` (experiment k), the error of
    the estimate is ``N̄ Ū⁻¹`` with ``N̄_k`` the mean residual of experiment k; its variance
    per entry is ``Σ_k var(N̄_ik) |Ū⁻¹_kj|²``, ``var(N̄_ik) = Σ_p |R_ikp|² / (P_k (P_k − 1))``
    (Pintelon and Schoukens, sec. 2.5: the sample variance over periods, divided by their
    number). Noise on the plant inputs is in ``R`` too, so this holds in closed loop. None
    when an experiment has fewer than two periods.

    Parameters
    ----------
    y_spectra, u_spectra : sequence of two ndarrays
        Per experiment, ``[output, period, line]`` and ``[input, period, line]``.
    g : ndarray
        The estimate ``[output, input, line]``.

    Examples
    --------
    >>> u = [np.array([[[1.0], [1.0]], [[0.0], [0.0]]]), np.array([[[0.0], [0.0]], [[1.0], [1.0]]])]
    >>> y = [np.array([[[1.1], [0.9]], [[0.0], [0.0]]]), np.array([[[0.0], [0.0]], [[1.0], [1.0]]])]
    >>> g, _ = indirect_frf(y, u)
    >>> indirect_std(y, u, g)[:, :, 0].round(6)
    array([[0.1, 0. ],
           [0. , 0. ]])
    """
    if min(y.shape[1] for y in y_spectra) < 2:
        return None
    u_mean = np.stack([u.mean(axis=1) for u in u_spectra], axis=1)  # [in, exp, line]
    u_inv = np.linalg.inv(np.moveaxis(u_mean, -1, 0))  # [line, exp, in]
    var = np.zeros(g.shape)
    for k, (y, u) in enumerate(zip(y_spectra, u_spectra, strict=True)):
        periods = y.shape[1]
        residual = y - np.einsum("iml,mpl->ipl", g, u)  # [out, period, line]
        noise = np.sum(np.abs(residual) ** 2, axis=1) / (periods * (periods - 1))  # [out, line]
        var += noise[:, None, :] * np.abs(u_inv[:, k, :].T)[None, :, :] ** 2
    return np.asarray(np.sqrt(var), dtype=float)


def thrust_share(f1: ComplexArray, fx: ComplexArray) -> tuple[float, float]:
    """The share ``f_x1 / (f_x1 + f_x2)`` of experiment 1, and how far it varies over the lines.

    Per period and line ``F_1 / F_x`` (the DFTs of f_x1 and of f_x1 + f_x2), averaged over
    the periods; lines carrying less than 1e-3 of the largest force are left out. A fixed
    height gives one real number at every line; a running hybrid a share that changes with
    frequency (the spread: the largest distance of a line's share from the median, real and
    imaginary parts).

    Parameters
    ----------
    f1, fx : ndarray
        ``[period, line]`` DFTs of f_x1 and of f_x1 + f_x2.

    Examples
    --------
    >>> fx = np.array([[1.0, 2.0j]])
    >>> thrust_share(0.25 * fx, fx)
    (0.25, 0.0)
    """
    power = np.abs(fx)
    strong = power > 1e-3 * float(power.max()) if power.size and power.max() > 0 else power > 0
    if not np.any(strong):
        return math.nan, math.nan
    share = f1[strong] / fx[strong]
    median = complex(float(np.median(share.real)), float(np.median(share.imag)))
    spread = float(np.max(np.abs(share - median)))
    return float(median.real), spread


def distortion_warnings(
    full_y: Sequence[ComplexArray], lines: IntArray, source: str
) -> list[str]:
    """Warnings for periodic power at the lines the excitation leaves out: nonlinear distortion.

    A linear loop driven by a periodic excitation answers only at the excited lines; noise
    answers everywhere but is not periodic. At every non-excited bin from the lowest excited
    line to three times the highest (below Nyquist), the power of the mean over periods is
    compared with its noise share (the sample variance over periods, divided by their number):
    a sum above :data:`DISTORTION_FACTOR` times the noise, and above
    :data:`DISTORTION_FLOOR` of the excited lines' power, is distortion — clipping, a
    quantized sensor, friction, backlash (Pintelon and Schoukens, sec. 4.3: detection lines).
    The same distortion sits on the excited lines, where the spread over periods cannot show
    it. Nothing is said with fewer than two periods or no free bin.

    Parameters
    ----------
    full_y : sequence of two ndarrays
        Per experiment, ``[output, period, bin]`` of x_m and θ_y, every bin.
    lines : ndarray of int
        The excited bins.
    source : str
        The log's name, for the message.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> y = rng.standard_normal((2, 4, 64)) + 0j
    >>> y[:, :, 5] += 100.0
    >>> distortion_warnings([y, y], np.array([5]), "log")
    []
    >>> y[:, :, 10] += 10.0
    >>> distortion_warnings([y, y], np.array([5]), "log")[0][:40]
    'log: x_m of experiment 1 (excitation on '
    """
    out: list[str] = []
    names = OUTPUTS
    for j, y in zip((1, 2), full_y, strict=True):
        periods, bins = y.shape[1], y.shape[2]
        if periods < 2 or lines.size == 0:
            continue
        top = min(bins - 1, 3 * int(lines.max()) + 1)
        free = np.zeros(bins, dtype=bool)
        free[int(lines.min()): top] = True
        free[lines] = False
        if not np.any(free):
            continue
        mean = y.mean(axis=1)  # [out, bin]
        noise = np.sum(np.abs(y - mean[:, None, :]) ** 2, axis=1) / (periods * (periods - 1))
        for i, name in enumerate(names):
            periodic = float(np.sum(np.abs(mean[i, free]) ** 2))
            share = float(np.sum(noise[i, free]))
            signal = float(np.mean(np.abs(mean[i, lines]) ** 2))
            level = periodic / free.sum() / signal if signal > 0 else 0.0
            if periodic > DISTORTION_FACTOR * share and level > DISTORTION_FLOOR:
                above = 10 * math.log10(periodic / share) if share > 0 else math.inf
                out.append(
                    f"{source}: {name} of {EXPERIMENT_NAMES[j]} holds periodic power at the "
                    f"{int(free.sum())} non-excited lines, {above:.0f} dB above its noise and "
                    f"{-10 * math.log10(level):.0f} dB below the excited lines: nonlinear "
                    f"distortion (a clipping amplifier, a quantized sensor, friction?); the "
                    f"FRF carries it at the excited lines too")
    return out


def quantization_step(x: FloatArray) -> float | None:
    """The step of a signal whose every value lies on a grid ``x₀ + k q``, else None.

    Parameters
    ----------
    x : ndarray
        The samples.

    Examples
    --------
    >>> quantization_step(np.array([0.0, 3e-9, -2e-9, 1e-9]))
    1e-09
    >>> quantization_step(np.array([0.0, 6e-9, -4e-9, 2e-9, 9e-9]))
    1e-09
    >>> quantization_step(np.array([0.0, 0.3, 0.7071])) is None
    True
    """
    levels = np.unique(x)
    if levels.size < 3:
        return None
    smallest = float(np.diff(levels).min())
    if smallest <= 0.0 or not math.isfinite(smallest):
        return None
    for divisor in range(1, 11):  # the smallest gap seen may be a few steps
        q = smallest / divisor
        k = (levels - levels[0]) / q
        if float(np.max(np.abs(k - np.round(k)))) < 1e-3:
            return float(f"{q:.6g}")  # the step as a person would state it
    return None


def quantization_warnings(
    log: ExperimentLog, skip_periods: int, y_spectra: Sequence[ComplexArray]
) -> list[str]:
    """Warnings for sensors on a grid that no noise dithers.

    A sensor quantized in steps of q adds an error of about q/√12 a sample; with noise of
    its own above q the error is random and averages out over the periods, but without it
    the error is a function of the loop's periodic motion, repeats every period (so the
    spread over periods does not show it) and biases the FRF. A signal on a grid whose
    period-to-period spread is below q is named with its step and its number of levels,
    and with the lines whose response is within :data:`QUANTIZATION_SNR` of the
    quantization error (the per-line power of white noise of variance q²/12).

    Parameters
    ----------
    log : ExperimentLog
        The log.
    skip_periods : int
        The periods left out at the start.
    y_spectra : sequence of two ndarrays
        Per experiment, ``[output, period, line]`` of x_m and θ_y.

    Examples
    --------
    >>> t = np.arange(64)
    >>> y = np.round(1e-7 * np.sin(2 * np.pi * 3 * t / 32) / 1e-9) * 1e-9
    >>> r = np.vstack([np.sin(t), np.zeros(64), np.sin(t), np.zeros(64), np.zeros(64), y, y])
    >>> log = ExperimentLog(64.0, 32, (r, r))
    >>> spectra = [np.fft.rfft(np.vstack([y, y]).reshape(2, 2, 32))[:, :, [3]]] * 2
    >>> quantization_warnings(log, 0, spectra)[0]
    'log: x_m is quantized in steps of 1e-09 m (201 levels) with no noise to dither it: the quantization error repeats with the excitation and biases the FRF'
    """  # noqa: E501
    out: list[str] = []
    n = log.period_samples
    units = dict(zip(OUTPUTS, OUTPUT_UNITS, strict=True))
    for i, name in enumerate(OUTPUTS):
        steps, levels, at_risk = [], 0, 0
        for j in (1, 2):
            x = log.signal(j, name)[skip_periods * n:]
            q = quantization_step(x)
            if q is None:
                break
            periods = x.size // n
            if periods >= 2:
                spread = float(np.sqrt(np.mean(np.var(x.reshape(periods, n), axis=0))))
                if spread > q:  # noise dithers the quantizer
                    break
            steps.append(q)
            levels = max(levels, round((float(x.max()) - float(x.min())) / q) + 1)
            noise_power = n * q * q / 12.0
            line_power = np.abs(y_spectra[j - 1][i].mean(axis=0)) ** 2
            at_risk = max(at_risk, int(np.count_nonzero(line_power < QUANTIZATION_SNR
                                                        * noise_power)))
        else:
            lines = (f"; at {at_risk} lines its response is within 20 dB of that error"
                     if at_risk else "")
            out.append(
                f"{log.source}: {name} is quantized in steps of {max(steps):g} {units[name]} "
                f"({levels} levels) with no noise to dither it: the quantization error "
                f"repeats with the excitation and biases the FRF{lines}")
    return out

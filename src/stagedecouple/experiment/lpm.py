r"""The Local Polynomial Method: the plant FRF from non-periodic records (swept sine, noise).

A multisine measured over whole periods has no leakage; a sweep or a noise record
does, and its transient smears over every bin. The Local Polynomial Method
(Pintelon and Schoukens) models, in a window of ``2n + 1`` DFT bins around bin k,

    X(k + r) = Σ_{s=0}^{R} g_s r^s · Ref(k + r) + Σ_{s=0}^{R} t_s r^s,    r = −n … n,

for every recorded signal X against the experiment's reference ``Ref`` (the
excitation added): the response to the reference is locally a polynomial of
degree R, and so is the transient (leakage) term, which the fit removes. The
estimate at bin k is ``g_0``. Done for the measured outputs and the plant inputs
of both experiments, the indirect closed-loop estimate follows as for multisines,
``G = [G_y1 G_y2] [G_u1 G_u2]⁻¹`` (:mod:`stagedecouple.experiment.estimate`).

Defaults: degree R = 2, half width n = R + 2 (9 bins, 3 degrees of freedom left). The
bias is of order (Δf / B)^(R+1) for a resonance of half-power bandwidth B and a
record of resolution Δf = 1 / T: a record must be long compared with the slowest
mode's decay time.

Reference: R. Pintelon and J. Schoukens, *System Identification: A Frequency
Domain Approach*, 2nd ed., Wiley 2012, sec. 7.2 (the local polynomial method), and
R. Pintelon, J. Schoukens, G. Vandersteen, K. Barbé, "Estimation of nonparametric
noise and FRF models for multivariable systems", Mech. Syst. Signal Process. 24 (2010).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF, INPUTS, OUTPUTS
from stagedecouple.experiment.logs import EXCITED, LOG_SIGNALS, ExperimentLog

IntArray = NDArray[np.int64]

LPM_ORDER = 2
"""Degree R of the local polynomials (of the response and of the transient)."""


def local_polynomial(
    reference: ComplexArray, signals: ComplexArray, bins: IntArray, *, order: int = LPM_ORDER,
    half_width: int | None = None,
) -> ComplexArray:
    """``g_0`` of the local polynomial model of each signal against the reference, per bin.

    Parameters
    ----------
    reference : ndarray, shape (K,)
        DFT of the reference.
    signals : ndarray, shape (C, K)
        DFTs of the signals.
    bins : ndarray of int
        The bins to estimate at; each needs ``half_width`` bins on either side.
    order : int
        Degree R of the polynomials.
    half_width : int, optional
        n, bins on either side; default ``order + 2``.

    Returns
    -------
    ndarray, shape (C, bins)
        The transfer from the reference to each signal.

    Examples
    --------
    A response 2·Ref plus a smooth transient is 2 at every bin:

    >>> k = np.arange(64)
    >>> ref = np.exp(1j * k ** 1.5)
    >>> x = 2 * ref + (1 + 0.1 * k + 0.01 * k ** 2)
    >>> local_polynomial(ref, x[None, :], np.array([10, 30])).round(9)
    array([[2.+0.j, 2.+0.j]])
    """
    n = order + 2 if half_width is None else half_width
    if 2 * n + 1 <= 2 * (order + 1):
        raise InputError(f"a window of {2 * n + 1} bins cannot fit two polynomials of degree "
                         f"{order}")
    bins = np.asarray(bins, dtype=np.int64)
    if bins.size and (bins.min() < n or bins.max() > reference.size - 1 - n):
        raise InputError(f"local polynomial: bins must lie {n} bins inside the spectrum")
    r = np.arange(-n, n + 1)
    index = bins[:, None] + r[None, :]  # [B, W]
    ref = reference[index]
    scale = np.sqrt(np.mean(np.abs(ref) ** 2, axis=1))
    scale = np.where(scale > 0.0, scale, 1.0)
    powers = (r[:, None] / n) ** np.arange(order + 1)[None, :]  # [W, R+1]
    regressors = np.concatenate([
        (ref / scale[:, None])[:, :, None] * powers[None, :, :],
        np.broadcast_to(powers, (bins.size, *powers.shape)).astype(complex),
    ], axis=-1)  # [B, W, 2(R+1)]
    values = np.moveaxis(signals[:, index], 0, -1)  # [B, W, C]
    theta = np.linalg.pinv(regressors) @ values  # [B, 2(R+1), C]
    return np.asarray((theta[:, 0, :] / scale[:, None]).T, dtype=complex)


def lpm_frf(
    log: ExperimentLog, f_min_hz: float, f_max_hz: float, *, order: int = LPM_ORDER,
    half_width: int | None = None,
) -> FRF:
    """The 2×2 plant FRF of two non-periodic experiments by the Local Polynomial Method.

    Each experiment's whole record is one DFT (resolution ``1 / T``); every bin of
    ``[f_min_hz, f_max_hz]`` is estimated (those with room for the window).

    Parameters
    ----------
    log : ExperimentLog
        The records (``period_samples`` is not used); both experiments of one length.
    f_min_hz, f_max_hz : float
        The band to estimate, Hz: where the excitation has power.
    order : int
        Degree R of the local polynomials (default 2).
    half_width : int, optional
        Bins on either side of the window; default ``order + 2``.

    Returns
    -------
    FRF
        At the DFT bins of the band, without coherence, with the log's ``L_fx``
        and sample rate.

    Examples
    --------
    An open-loop record of the lag ``y[k+1] = 0.5 y[k] + u[k]`` driven by noise:

    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=512)
    >>> y = np.zeros_like(u)
    >>> for k in range(u.size - 1):
    ...     y[k + 1] = 0.5 * y[k] + u[k]
    >>> z = np.zeros_like(u)
    >>> log = ExperimentLog(512.0, 512, (np.vstack([u, z, u, z, z, y, 0.5 * y]),
    ...                                  np.vstack([z, u, z, z, u, 0.25 * y, y])))
    >>> frf = lpm_frf(log, 10.0, 100.0)
    >>> want = 1 / (np.exp(2j * np.pi * frf.frequency_hz / 512) - 0.5)
    >>> bool(np.max(np.abs(frf.entry("g21") / want - 0.5)) < 1e-3)
    True
    """
    sizes = {record.shape[1] for record in log.records}
    if len(sizes) != 1:
        raise InputError(f"{log.source}: the local polynomial method needs both experiments "
                         f"of one length, got {sorted(sizes)} samples")
    samples = sizes.pop()
    resolution = log.sample_rate_hz / samples
    n = order + 2 if half_width is None else half_width
    k_all = np.arange(samples // 2 + 1)
    inside = (k_all * resolution >= f_min_hz) & (k_all * resolution <= f_max_hz)
    inside &= (k_all >= max(n, 1)) & (k_all <= samples // 2 - n)
    bins = k_all[inside].astype(np.int64)
    if bins.size == 0:
        raise InputError(f"{log.source}: no DFT bin of {resolution:g} Hz with room for the "
                         f"window lies in {f_min_hz:g}-{f_max_hz:g} Hz")
    g_y, g_u = [], []
    for j in (1, 2):
        record = dict(zip(LOG_SIGNALS, log.records[j - 1], strict=True))
        record["f_x"] = record["f_x1"] + record["f_x2"]
        spectra = np.fft.rfft(np.vstack([record[EXCITED[j]], *(record[name] for name in OUTPUTS),
                                         *(record[name] for name in INPUTS)]), axis=-1)
        g = local_polynomial(spectra[0], spectra[1:], bins, order=order,
                             half_width=n)  # [outputs, inputs; B]
        g_y.append(g[:len(OUTPUTS)])
        g_u.append(g[len(OUTPUTS):])
    y = np.moveaxis(np.stack(g_y, axis=1), -1, 0)  # [B, out, exp]
    u = np.moveaxis(np.stack(g_u, axis=1), -1, 0)  # [B, in, exp]
    response = np.moveaxis(y @ np.linalg.inv(u), 0, -1)
    return FRF(bins * resolution, response, L_fx=log.L_fx, sample_rate_hz=log.sample_rate_hz,
               comments=(f"local polynomial method (degree {order}, {2 * n + 1} bins) on "
                         f"{log.source}: {samples} samples an experiment",))

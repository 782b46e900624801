r"""Checks of a measured FRF against itself and against the stage, before and after a fit.

A fit that converges is not yet a fit to trust. These are the checks
:func:`stagedecouple.experiment.identify.identify` runs around the optimizer, each a
pure function of the FRF, the stage and (after the fit) the weighted residuals:

* :func:`check_height`: the logged forces' share ``a = f_x1 / (f_x1 + f_x2)``
  (:attr:`FRF.thrust_ratio`) puts the virtual point at ``a L_fx1 + (1 − a) L_fx2``
  (eq. 2): it must be the ``L_fx`` the fit is told, and it must not change with
  frequency (a hybrid left running). A wrong ``# L_fx`` is otherwise absorbed by
  L_g2 and L_m with a small residual.
* :func:`check_units`: an output logged in mm, µm or nm (mrad, µrad) makes its rows
  of the FRF 10³, 10⁶ or 10⁹ times what the stage can do.
* :func:`verdict`: the cost per line against what the FRF's standard deviations
  explain (:class:`~stagedecouple.experiment.identify.FitVerdict`).
* :func:`misfit_band`: where the excess cost sits, when most of it sits on a narrow
  band (a resonance the model lacks).

Reference: R. Pintelon and J. Schoukens, *System Identification: A Frequency Domain
Approach*, 2nd ed., Wiley 2012, sec. 8.3 (the cost function as a model test: its
expected value and spread under the noise model).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF, OUTPUTS
from stagedecouple.model.parameters import StageParameters

__all__ = ["HEIGHT_TOLERANCE_M", "RATIO_TOLERANCE", "check_height", "check_units",
           "expected_cost", "misfit_band"]

HEIGHT_TOLERANCE_M = 5e-4
"""How far the logged forces' virtual point may lie from the ``L_fx`` given, m."""
RATIO_TOLERANCE = 1e-3
"""How far the share ``f_x1 / (f_x1 + f_x2)`` may vary over the lines of a fixed height."""
_UNITS = {"x_m": {3: "mm", 6: "µm", 9: "nm"}, "theta_y": {3: "mrad", 6: "µrad", 9: "nrad"}}
_SI = {"x_m": "m", "theta_y": "rad"}


def check_height(frf: FRF, params: StageParameters, height: float, where: str) -> None:
    """Refuse an FRF whose logged forces contradict the height it is said to be measured at.

    Parameters
    ----------
    frf : FRF
        The measurement (its ``thrust_ratio`` and ``thrust_ratio_spread``; an FRF
        without them is not checked).
    params : StageParameters
        The stage, for its motor heights ``L_fx1``, ``L_fx2``.
    height : float
        The virtual height the fit is told, m.
    where : str
        The FRF's file name, for the message.

    Raises
    ------
    InputError
        The share varies over the lines (a hybrid or exact drive was running), or it
        puts the virtual point more than :data:`HEIGHT_TOLERANCE_M` from ``height``.

    Examples
    --------
    >>> f = np.array([1.0, 2.0])
    >>> frf = FRF(f, np.ones((2, 2, 2)), thrust_ratio=0.5, thrust_ratio_spread=0.0)
    >>> check_height(frf, StageParameters(), -0.0285, "frf.csv")
    >>> check_height(frf, StageParameters(), 0.0, "frf.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: frf.csv: the logged forces put the virtual point at L_fx = -28.5 mm ...
    """  # noqa: E501
    spread = frf.thrust_ratio_spread
    if spread is not None and spread > RATIO_TOLERANCE:
        raise InputError(
            f"{where}: the share f_x1 / (f_x1 + f_x2) varied with frequency while measuring "
            f"(by {spread:.3g} over the lines): a hybrid (or exact) drive was running, so the "
            f"FRF is not at one fixed height; measure again with a fixed height (--lfx)")
    if frf.thrust_ratio is None:
        return
    a = frf.thrust_ratio
    implied = a * params.L_fx1 + (1.0 - a) * params.L_fx2
    if abs(implied - height) > HEIGHT_TOLERANCE_M:
        raise InputError(
            f"{where}: the logged forces put the virtual point at L_fx = {1e3 * implied:.1f} mm "
            f"(f_x1 share {a:.4g} with the stage's motor heights L_fx1 = "
            f"{1e3 * params.L_fx1:.1f} mm, L_fx2 = {1e3 * params.L_fx2:.1f} mm), but the fit is "
            f"told L_fx = {1e3 * height:.1f} mm; is '# L_fx' right (--lfx ... --force-lfx), "
            f"or the stage file's L_fx1, L_fx2?")


def check_units(measured: ComplexArray, model: ComplexArray, usable: NDArray[np.bool_],
                where: str) -> None:
    """Refuse an FRF whose output rows are a power of 10³ off the stage's (a wrong unit).

    The median of ``|G_meas / G_model|`` over each output's entries and lines, against
    the model at the start of the fit: a stage file that is only roughly right moves it
    by a factor of a few, a unit by 10³ or more (within half a decade of it).

    Parameters
    ----------
    measured, model : ndarray
        ``[output, input, line]``.
    usable : ndarray of bool
        Where the measurement has a value.
    where : str
        The FRF's file name, for the message.

    Examples
    --------
    >>> g = np.ones((2, 2, 3), dtype=complex)
    >>> ok = np.ones((2, 2, 3), dtype=bool)
    >>> check_units(g, g, ok, "frf.csv")
    >>> check_units(g * np.array([1e6, 1.0])[:, None, None], g, ok, "frf.csv")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: frf.csv: x_m is 1e+06 times what the stage model gives (the median over its entries and lines): logged in µm rather than m? Log SI units, or scale the column by 1e-06
    """  # noqa: E501
    for i, name in enumerate(OUTPUTS):
        keep = usable[i]
        if not np.any(keep):
            continue
        with np.errstate(all="ignore"):
            ratio = np.abs(measured[i][keep] / model[i][keep])
        ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
        if ratio.size == 0:
            continue
        decades = math.log10(float(np.median(ratio)))
        power = 3 * round(decades / 3)
        if power != 0 and abs(decades - power) < 0.5:
            unit = _UNITS[name].get(power)
            guess = (f"logged in {unit} rather than {_SI[name]}?" if unit else
                     "logged in another unit?")
            raise InputError(
                f"{where}: {name} is {10.0 ** power:g} times what the stage model gives (the "
                f"median over its entries and lines): {guess} Log SI units, or scale the "
                f"column by {10.0 ** -power:g}")


def expected_cost(usable_residuals: int, parameters: int, periods: int | None) -> float:
    """The expected sum of ``|G_model − G_meas|² / σ̂²`` when only noise is left.

    Each of the m usable (entry, line) residuals, divided by the variance of the mean
    estimated from P periods, is F(2, 2(P − 1)) distributed, of mean (P − 1)/(P − 2); the
    n fitted parameters take about ``n/2`` of the m complex residuals. Exact variances
    (``periods`` None) give one a residual.

    Parameters
    ----------
    usable_residuals : int
        m, the complex residuals.
    parameters : int
        n, the fitted parameters.
    periods : int or None
        P, the periods behind the variances (at least 3), or None.

    Examples
    --------
    >>> expected_cost(4000, 8, 4)
    5994.0
    """
    inflation = 1.0 if periods is None else (periods - 1) / (periods - 2)
    return (usable_residuals - parameters / 2.0) * inflation


def misfit_band(frequency_hz: FloatArray, line_cost: FloatArray, expected_per_line: float
                ) -> tuple[float, float, float] | None:
    """The narrow band that holds most of a fit's excess cost, if one does.

    The excess of each line over its expected cost, and the run of a tenth of the lines
    (at least 3) that holds the most of it; returned as ``(f_low, f_high, share)`` when
    that run holds more than half of the excess.

    Parameters
    ----------
    frequency_hz : ndarray
        The lines, Hz.
    line_cost : ndarray
        The weighted squared residual of each line, summed over the entries.
    expected_per_line : float
        What noise alone gives a line.

    Examples
    --------
    >>> f = np.arange(1.0, 101.0)
    >>> cost = np.ones(100)
    >>> cost[40:44] = 500.0
    >>> misfit_band(f, cost, 1.0)
    (35.0, 44.0, 1.0)
    """
    excess = np.maximum(np.asarray(line_cost, dtype=float) - expected_per_line, 0.0)
    total = float(excess.sum())
    if total <= 0.0 or excess.size < 10:
        return None
    width = max(3, excess.size // 10)
    sums = np.convolve(excess, np.ones(width), mode="valid")
    start = int(np.argmax(sums))
    share = float(sums[start]) / total
    if share <= 0.5:
        return None
    return float(frequency_hz[start]), float(frequency_hz[start + width - 1]), share

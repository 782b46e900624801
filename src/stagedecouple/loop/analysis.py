r"""Loop analysis of the closed loop of Fig. 9: margins, sensitivities, interaction measures.

Fig. 9 closes two single-input single-output loops on the 2×2 plant

    G(s) = [[g11, g12],      outputs (x_m, θ_y), inputs (f_x, τ_y),
            [g21, g22]]

where ``f_x`` is the total x-force *before* the drive splits it between the two motors, so
``g11`` and ``g21`` depend on the drive (for the hybrid drive through the frequency-dependent
virtual height ``L_fx(s)``), while ``g12`` and ``g22`` do not. With ``e = r − y``,
``f_x = c1 e_x`` and ``τ_y = c2 e_θ`` the two SISO loop gains (each with the other loop
open, as the controllers were designed) are

    L_x(s) = g11(s) c1(s),        L_θ(s) = g22(s) c2(s),

their sensitivities ``S = 1/(1 + L)`` and complementary sensitivities ``T = L/(1 + L)``.
The coupling between the loops is measured on ``G`` and on the compensated system
``Q = G diag(c1, c2)``: the relative gain array and the Gershgorin (Direct Nyquist Array)
dominance ratios.

Everything is vectorized over frequency; frequencies are in Hz at the interface (rad/s
only inside), magnitudes in SI units (m/N, rad/(N·m), ...).

Contents
--------
:func:`loop_analysis`
    The whole analysis of one drive on a frequency grid, as a :class:`LoopAnalysis`.
:func:`loop_systems`
    ``L_x`` and ``L_θ`` as :mod:`control` state-space systems (plant, split, controllers).
:func:`margins_from_system`, :func:`margins_from_response`
    Gain, phase and modulus margins, from a system (polynomial method of
    :func:`control.stability_margins`) or from a sampled frequency response (interpolation).
:func:`sampled_loop_systems`, :func:`margins_from_sampled`, :func:`sampled_margins`
    The loop gains of the *sampled* loop as the target runs it (Tustin controller and
    split, ZOH plant, the computation delay ``z^-N``) and their margins up to Nyquist.
:func:`loop_margins`
    Of a :class:`~stagedecouple.loop.closed.ClosedLoop`: the continuous margins and,
    for a sampled loop, the sampled ones beside them (what ``step --json`` prints).
:func:`relative_gain_array`, :func:`column_dominance`, :func:`row_dominance`
    Interaction measures of a 2×2 frequency response.
:func:`interaction_table`
    Per drive, the worst column-1 dominance and RGA deviation over a band.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, design_label
from stagedecouple.errors import InputError
from stagedecouple.io.tables import json_float
from stagedecouple.loop.closed import (
    ClosedLoop,
    ControllerLike,
    controller_system,
    sampled_parts,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import as_frequencies, drive_frequency_response
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

__all__ = [
    "InteractionRow",
    "LoopAnalysis",
    "Margins",
    "SisoLoop",
    "column_dominance",
    "interaction_table",
    "loop_analysis",
    "loop_margins",
    "loop_systems",
    "margins_from_response",
    "margins_from_sampled",
    "margins_from_state_space",
    "margins_from_system",
    "relative_gain_array",
    "row_dominance",
    "sampled_loop_systems",
    "sampled_margins",
]

_CROSSING_BRACKET = 1e-4
"""Relative half-width of the bracket in which a phase crossover of the polynomial method
must show a sign change of Im L (else it is a rounding artefact and is dropped)."""


# --------------------------------------------------------------------------- helpers


def _complex_json(z: ComplexArray) -> dict[str, list[float]]:
    return {"magnitude": np.abs(z).tolist(), "phase_deg": np.degrees(np.angle(z)).tolist()}


def _controller_response(c: ControllerLike, frequency_hz: FloatArray) -> ComplexArray:
    numerator, denominator = getattr(c, "numerator", None), getattr(c, "denominator", None)
    if isinstance(numerator, np.ndarray | list | tuple) and denominator is not None:
        s = 2j * np.pi * frequency_hz
        num = np.polyval(np.asarray(numerator, dtype=float), s)
        den = np.polyval(np.asarray(denominator, dtype=float), s)
        return np.asarray(num / den, dtype=complex)
    system = controller_system(c, name="controller", dt=None)  # the analysis is continuous
    return np.asarray(system.frequency_response(frequency_hz)[0, 0], dtype=complex)


def _controller_system(c: ControllerLike) -> Any:
    return controller_system(c, name="controller", dt=None).to_control()


def _as_2x2(response: ArrayLike, name: str) -> ComplexArray:
    g = np.asarray(response, dtype=complex)
    if g.ndim < 3 or g.shape[-3:-1] != (2, 2):
        raise InputError(
            f"{name} must be laid out [..., output, input, frequency] with a 2×2 "
            f"plant, got shape {g.shape}"
        )
    return g


def _diagonal(controllers: ArrayLike | None, g: ComplexArray) -> ComplexArray:
    """The controller responses ``(c1, c2)`` broadcast to ``[..., 2, F]`` (ones if None)."""
    if controllers is None:
        return np.ones((*g.shape[:-3], 2, g.shape[-1]), dtype=complex)
    c = np.asarray(controllers, dtype=complex)
    if c.ndim < 2 or c.shape[-2] != 2 or c.shape[-1] != g.shape[-1]:
        raise InputError(
            f"controller responses must be shaped [2, {g.shape[-1]}] (c1, c2 at each "
            f"frequency), got {c.shape}"
        )
    return c


# --------------------------------------------------------------------------- margins


@dataclass(frozen=True)
class Margins:
    """Stability margins of a SISO loop gain ``L`` under negative feedback.

    The reported (scalar) margins follow :func:`control.stability_margins`: of all the
    phase crossovers (``L(jω)`` on the negative real axis) the gain margin
    ``1/|L|`` nearest to 1 on a log scale; of all the gain crossovers (``|L(jω)| = 1``)
    the phase margin ``∠L + 180°`` (wrapped to [−180°, 180°)) smallest in magnitude.
    The modulus margin is ``min_ω |1 + L(jω)| = 1/‖S‖∞``.

    Attributes
    ----------
    gain_margin : float
        Ratio (not dB); ``inf`` when ``L`` never crosses the negative real axis.
    phase_crossover_hz : float
        Frequency of that crossing, Hz (``nan`` if none).
    phase_margin_deg : float
        Degrees; ``inf`` when ``|L|`` never crosses 1.
    gain_crossover_hz : float
        Frequency of that crossing, Hz (``nan`` if none).
    modulus_margin : float
        ``min |1 + L|``, the distance of the Nyquist plot from −1.
    modulus_margin_hz : float
        Where it is attained, Hz (``inf`` if only approached as ω → ∞).
    gain_margins, phase_crossovers_hz : tuple of float
        All phase crossovers, ascending, and their gain margins.
    phase_margins_deg, gain_crossovers_hz : tuple of float
        All gain crossovers, ascending, and their phase margins.
    method : str
        ``"system"`` (:func:`margins_from_system`), ``"grid"`` (:func:`margins_from_response`),
        ``"sampled"`` (:func:`margins_from_sampled`) or ``"state_space"``
        (:func:`margins_from_state_space`).
    """

    gain_margin: float
    phase_crossover_hz: float
    phase_margin_deg: float
    gain_crossover_hz: float
    modulus_margin: float
    modulus_margin_hz: float
    gain_margins: tuple[float, ...]
    phase_crossovers_hz: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    gain_crossovers_hz: tuple[float, ...]
    method: str

    @property
    def gain_margin_db(self) -> float:
        """``20 log10(gain_margin)``, dB (``inf`` when there is no phase crossover)."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    @property
    def peak_sensitivity(self) -> float:
        """``‖S‖∞ = 1/modulus_margin``."""
        return 1.0 / self.modulus_margin if self.modulus_margin > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """Plain floats and lists for JSON; non-finite values become ``None``.

        Examples
        --------
        >>> import control
        >>> m = margins_from_system(control.tf([8.0], [1.0, 3.0, 2.0, 0.0]))
        >>> d = m.to_dict()
        >>> d["method"], round(d["gain_margin"], 6), d["gain_margins"] == [d["gain_margin"]]
        ('system', 0.75, True)
        """
        return {
            "gain_margin": json_float(self.gain_margin),
            "gain_margin_db": json_float(self.gain_margin_db),
            "phase_crossover_hz": json_float(self.phase_crossover_hz),
            "phase_margin_deg": json_float(self.phase_margin_deg),
            "gain_crossover_hz": json_float(self.gain_crossover_hz),
            "modulus_margin": json_float(self.modulus_margin),
            "modulus_margin_hz": json_float(self.modulus_margin_hz),
            "peak_sensitivity": json_float(self.peak_sensitivity),
            "gain_margins": [json_float(x) for x in self.gain_margins],
            "phase_crossovers_hz": [json_float(x) for x in self.phase_crossovers_hz],
            "phase_margins_deg": [json_float(x) for x in self.phase_margins_deg],
            "gain_crossovers_hz": [json_float(x) for x in self.gain_crossovers_hz],
            "method": self.method,
        }


def _phase_margin(loop_value: ComplexArray) -> FloatArray:
    """``remainder(∠L, 360°) − 180°``: the phase margin convention of python-control."""
    return np.asarray(np.remainder(np.angle(loop_value, deg=True), 360.0) - 180.0, dtype=float)


def _assemble(
    gm: FloatArray, w180_hz: FloatArray, pm: FloatArray, wc_hz: FloatArray,
    sm: float, sm_hz: float, method: str,
) -> Margins:
    order = np.argsort(w180_hz)
    gm, w180_hz = gm[order], w180_hz[order]
    order = np.argsort(wc_hz)
    pm, wc_hz = pm[order], wc_hz[order]
    if gm.size and not np.all(np.isinf(gm)):
        with np.errstate(divide="ignore"):
            i = int(np.argmin(np.abs(np.log(gm))))
        gain_margin, phase_crossover = float(gm[i]), float(w180_hz[i])
    else:
        gain_margin, phase_crossover = math.inf, math.nan
    if pm.size:
        k = int(np.argmin(np.abs(pm)))
        phase_margin, gain_crossover = float(pm[k]), float(wc_hz[k])
    else:
        phase_margin, gain_crossover = math.inf, math.nan
    return Margins(
        gain_margin, phase_crossover, phase_margin, gain_crossover, float(sm), float(sm_hz),
        tuple(float(x) for x in gm), tuple(float(x) for x in w180_hz),
        tuple(float(x) for x in pm), tuple(float(x) for x in wc_hz), method,
    )


def margins_from_system(system: Any) -> Margins:
    r"""Margins of a continuous-time SISO loop gain given as a :mod:`control` system.

    The crossover frequencies are the roots found by the polynomial method of
    :func:`control.stability_margins` (``returnall=True``), computed on the system with
    time scaled by ``ω0`` (``L(ω0 σ)``, ``ω0`` the geometric mean of the non-zero pole
    magnitudes) so that the polynomials in ``ω`` are well conditioned; the margins are
    then evaluated exactly from the state space, ``L(jω) = C (jωI − A)⁻¹ B + D``. A
    phase crossover at which ``Im L(jω)`` does not change sign within ±0.01 % of ``ω``
    is dropped: for a loop of relative degree 2 the phase tends to −180° as ω → ∞, and
    rounding can make the polynomial method report a spurious crossing there.

    Parameters
    ----------
    system : control.LTI
        The loop gain ``L``, SISO, continuous time (state space or transfer function).

    Returns
    -------
    Margins
        With ``method = "system"``; frequencies in Hz.

    Examples
    --------
    ``L = 8/(s (s + 1)(s + 2))`` crosses −180° at ``ω = √2`` where ``|L| = 4/3``:

    >>> import control
    >>> m = margins_from_system(control.tf([8.0], [1.0, 3.0, 2.0, 0.0]))
    >>> round(m.gain_margin, 6), round(m.phase_crossover_hz * 2 * np.pi, 6)
    (0.75, 1.414214)
    """
    import control

    ss = control.ss(system)
    if ss.ninputs != 1 or ss.noutputs != 1:
        raise InputError(f"margins need a SISO loop gain, got {ss.noutputs}×{ss.ninputs}")
    if not ss.isctime():
        raise InputError("margins_from_system handles continuous-time loops only")
    a, b, c, d = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    exact = StateSpace(a, b, c, d)

    def loop_at(w: FloatArray) -> ComplexArray:
        if w.size == 0:
            return np.zeros(0, dtype=complex)
        return np.asarray(exact.evaluate(1j * w)[0, 0], dtype=complex)

    mags = np.abs(np.linalg.eigvals(a)) if a.size else np.zeros(0)
    mags = mags[mags > 1e-12 * max(1.0, float(mags.max(initial=0.0)))]
    w0 = float(np.exp(np.mean(np.log(mags)))) if mags.size else 1.0
    scaled = control.tf(control.ss(a / w0, b / w0, c, d))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "den = 0" and conversion chatter of the poly method
        _, _, _, w180, wc, wstab = control.stability_margins(scaled, returnall=True)
    w180 = np.asarray(w180, dtype=float).ravel() * w0
    wc = np.asarray(wc, dtype=float).ravel() * w0
    wstab = np.asarray(wstab, dtype=float).ravel() * w0

    lo = loop_at(w180 * (1.0 - _CROSSING_BRACKET))
    hi = loop_at(w180 * (1.0 + _CROSSING_BRACKET))
    at = loop_at(w180)
    real_crossing = (np.sign(lo.imag) != np.sign(hi.imag)) & (at.real < 0.0)
    w180, at = w180[real_crossing], at[real_crossing]
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(at)
    pm = _phase_margin(loop_at(wc))

    distance = np.abs(1.0 + loop_at(wstab))
    at_infinity = abs(1.0 + complex(d[0, 0]))
    if distance.size and float(distance.min()) <= at_infinity:
        i = int(np.argmin(distance))
        sm, sm_hz = float(distance[i]), float(wstab[i] / (2.0 * np.pi))
    else:
        sm, sm_hz = at_infinity, math.inf
    two_pi = 2.0 * np.pi
    return _assemble(gm, w180 / two_pi, pm, wc / two_pi, sm, sm_hz, "system")


def margins_from_response(frequency_hz: ArrayLike, loop_gain: ArrayLike) -> Margins:
    r"""Margins from a loop gain sampled on an ascending frequency grid.

    Crossings are located between neighbouring grid points and interpolated linearly
    in ``log f``:

    * gain crossover: ``log|L|`` changes sign; the phase (unwrapped along the grid) is
      interpolated at the crossing, ``PM = remainder(∠L, 360°) − 180°``;
    * phase crossover: ``∠(−L)`` changes sign with ``Re L < 0`` at both points (the
      Nyquist plot crosses the negative real axis); ``log|L|`` is interpolated there
      and ``GM = 1/|L|``;
    * modulus margin: ``min |1 + L|`` over the grid (no interpolation).

    Only crossings inside the grid are found, so the grid must span them and be dense
    enough to resolve every resonance.

    Parameters
    ----------
    frequency_hz : array_like, shape (F,)
        Positive, strictly increasing frequencies, Hz.
    loop_gain : array_like, shape (F,)
        ``L(j 2π f)``.

    Returns
    -------
    Margins
        With ``method = "grid"``.

    Examples
    --------
    >>> f = np.logspace(-2, 1, 3001)
    >>> s = 2j * np.pi * f
    >>> m = margins_from_response(f, 8.0 / (s * (s + 1) * (s + 2)))
    >>> round(m.gain_margin, 4), round(m.phase_crossover_hz * 2 * np.pi, 4)
    (0.75, 1.4142)
    """
    f = as_frequencies(frequency_hz)
    if f.size < 2 or np.any(np.diff(f) <= 0.0):
        raise InputError("frequency_hz must hold at least two strictly increasing frequencies")
    loop = np.asarray(loop_gain, dtype=complex)
    if loop.shape != f.shape:
        raise InputError(f"loop_gain must be shaped like frequency_hz {f.shape}, got {loop.shape}")
    logf = np.log(f)
    with np.errstate(divide="ignore"):
        logmag = np.log(np.abs(loop))
    phase = np.unwrap(np.angle(loop))

    i = np.flatnonzero(np.sign(logmag[:-1]) * np.sign(logmag[1:]) < 0.0)
    t = logmag[i] / (logmag[i] - logmag[i + 1])
    wc_hz = np.exp(logf[i] + t * (logf[i + 1] - logf[i]))
    phi = phase[i] + t * (phase[i + 1] - phase[i])
    pm = np.remainder(np.degrees(phi), 360.0) - 180.0

    psi = np.angle(-loop)
    negative = (loop.real[:-1] < 0.0) & (loop.real[1:] < 0.0)
    j = np.flatnonzero(negative & (np.sign(psi[:-1]) * np.sign(psi[1:]) < 0.0))
    u = psi[j] / (psi[j] - psi[j + 1])
    w180_hz = np.exp(logf[j] + u * (logf[j + 1] - logf[j]))
    gm = np.exp(-(logmag[j] + u * (logmag[j + 1] - logmag[j])))

    distance = np.abs(1.0 + loop)
    k = int(np.argmin(distance))
    return _assemble(gm, w180_hz, pm, wc_hz, float(distance[k]), float(f[k]), "grid")


_SAMPLED_GRID_POINTS = 4000
"""Log-spaced frequencies of the grid of :func:`margins_from_sampled` (and the continuous
:func:`margins_from_state_space`); it only brackets the crossings, which are then refined."""

_SAMPLED_GRID_DECADES = 7
"""The grid of :func:`margins_from_sampled` spans this many decades below Nyquist."""


def margins_from_sampled(system: StateSpace) -> Margins:
    r"""Margins of a sampled SISO loop gain ``L(z)``, on the unit circle up to Nyquist.

    ``L(e^{jωT})`` is evaluated exactly (:meth:`StateSpace.evaluate`) on a
    log grid of :data:`_SAMPLED_GRID_POINTS` frequencies from ``10⁻⁷ f_N`` to the
    Nyquist frequency ``f_N = 1/(2T)``; every crossing the grid brackets is then
    located by bisection (to the last bit) on the exact response (``log|L| = 0`` for a gain
    crossover, ``Im L = 0`` with ``Re L < 0`` for a phase crossover), so the
    frequencies and margins do not depend on the grid. ``L(−1)`` is real: if it
    is negative, Nyquist itself is a phase crossover. The modulus margin
    ``min |1 + L|`` is refined by golden-section search around the grid's minimum.
    Conventions as :func:`margins_from_system`.

    Parameters
    ----------
    system : StateSpace
        The loop gain, SISO, sampled (``dt`` in s).

    Returns
    -------
    Margins
        With ``method = "sampled"``; frequencies in Hz.

    Examples
    --------
    A pure delay ``z^-1`` times the gain 0.5 never reaches 1; ``0.5 z^-1`` crosses
    −1/2 at Nyquist (gain margin 2):

    >>> half = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), 0.5 * np.ones((1, 1)),
    ...                   np.zeros((1, 1)), dt=1e-3)
    >>> m = margins_from_sampled(half)
    >>> round(m.gain_margin, 9), m.phase_crossover_hz, m.phase_margin_deg
    (2.0, 500.0, inf)
    """
    if system.dt is None:
        raise InputError("margins_from_sampled needs a sampled loop gain (dt)")
    if system.batch_shape or system.D.shape[-2:] != (1, 1):
        raise InputError("margins need one SISO loop gain")
    dt = float(system.dt)
    nyquist = 0.5 / dt

    def loop_at(f: FloatArray) -> ComplexArray:
        if f.size == 0:
            return np.zeros(0, dtype=complex)
        return np.asarray(system.evaluate(np.exp(2j * np.pi * f * dt))[0, 0], dtype=complex)

    f = nyquist * np.logspace(-_SAMPLED_GRID_DECADES, 0.0, _SAMPLED_GRID_POINTS)
    f[-1] = nyquist
    return _searched_margins(loop_at, f, True, math.inf, "sampled")


def _searched_margins(
    loop_at: Any, f: FloatArray, nyquist_end: bool, at_infinity: float, method: str
) -> Margins:
    """Margins of ``loop_at(f)`` (Hz) from a grid: every bracketed crossing refined by
    bisection on the exact response; with ``nyquist_end`` the last point is Nyquist, where a
    sampled ``L`` is real; ``at_infinity`` is ``|1 + L(∞)|`` of a continuous loop."""
    loop = loop_at(f)
    with np.errstate(divide="ignore"):
        logmag = np.log(np.abs(loop))
    gain_brackets = np.flatnonzero(np.sign(logmag[:-1]) * np.sign(logmag[1:]) < 0.0)
    wc_hz = _bisect(lambda x: np.log(np.abs(loop_at(x))), f[gain_brackets],
                    f[gain_brackets + 1])
    pm = _phase_margin(loop_at(wc_hz))

    negative = (loop.real[:-1] < 0.0) & (loop.real[1:] < 0.0)
    phase_brackets = np.flatnonzero(negative & (np.sign(loop.imag[:-1])
                                                * np.sign(loop.imag[1:]) < 0.0))
    at_nyquist = nyquist_end and loop[-1].real < 0.0
    if at_nyquist:  # L(−1) is real: Nyquist itself is the crossing, not a bracket before it
        phase_brackets = phase_brackets[phase_brackets + 1 < f.size - 1]
    w180_hz = _bisect(lambda x: loop_at(x).imag, f[phase_brackets], f[phase_brackets + 1])
    if at_nyquist:
        w180_hz = np.append(w180_hz, f[-1])
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(loop_at(w180_hz))

    distance = np.abs(1.0 + loop)
    k = int(np.argmin(distance))
    lo, hi = f[max(k - 1, 0)], f[min(k + 1, f.size - 1)]
    sm_hz = _golden_minimum(lambda x: np.abs(1.0 + loop_at(x)), float(lo), float(hi))
    sm = float(np.abs(1.0 + loop_at(np.array([sm_hz])))[0])
    if sm > distance[k]:
        sm, sm_hz = float(distance[k]), float(f[k])
    if at_infinity < sm:
        sm, sm_hz = at_infinity, math.inf
    return _assemble(gm, w180_hz, pm, wc_hz, sm, sm_hz, method)


def _bisect(g: Any, lo: FloatArray, hi: FloatArray, steps: int = 100) -> FloatArray:
    """Roots of ``g`` in the brackets ``[lo, hi]`` (a sign change in each), all at once.

    The Illinois variant of regula falsi in ``log f`` (superlinear, and the root stays
    bracketed), one vectorized call of ``g`` a step, until every bracket is a few
    ulps wide or its ``g`` is zero.
    """
    a, b = np.log(np.asarray(lo, dtype=float)), np.log(np.asarray(hi, dtype=float))
    if a.size == 0:
        return np.zeros(0)
    ga, gb = g(np.exp(a)), g(np.exp(b))
    side = np.zeros(a.shape, dtype=int)
    x = 0.5 * (a + b)
    for _ in range(steps):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(gb != ga, (a * gb - b * ga) / (gb - ga), 0.5 * (a + b))
        x = np.where((x > np.minimum(a, b)) & (x < np.maximum(a, b)), x, 0.5 * (a + b))
        gx = g(np.exp(x))
        left = np.sign(gx) == np.sign(ga)            # the root is in [x, b]
        a, ga, b, gb = (np.where(left, x, a), np.where(left, gx, ga),
                        np.where(left, b, x), np.where(left, gb, gx))
        # Illinois: halve the value at an end that stays twice in a row
        ga = np.where(~left & (side == -1), 0.5 * ga, ga)
        gb = np.where(left & (side == 1), 0.5 * gb, gb)
        side = np.where(left, 1, -1)
        if np.all((np.abs(b - a) <= 4e-16 * np.maximum(np.abs(a), 1.0)) | (gx == 0.0)):
            break
    return np.asarray(np.exp(x), dtype=float)


def _golden_minimum(g: Any, lo: float, hi: float, steps: int = 30) -> float:
    """The minimum of a unimodal ``g`` on ``[lo, hi]`` by golden-section search in ``log f``
    (30 steps shrink a grid cell 1e6 times: the value, flat at its minimum, to ~1e-12)."""
    a, b = math.log(lo), math.log(hi)
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    gc, gd = (float(v) for v in g(np.exp(np.array([c, d]))))
    for _ in range(steps):
        if gc < gd:
            b, d, gd = d, c, gc
            c = b - r * (b - a)
            gc = float(g(np.exp(np.array([c])))[0])
        else:
            a, c, gc = c, d, gd
            d = a + r * (b - a)
            gd = float(g(np.exp(np.array([d])))[0])
    return math.exp(0.5 * (a + b))


def margins_from_state_space(system: StateSpace) -> Margins:
    r"""Margins of a continuous SISO loop gain given as a :class:`StateSpace`, without control.

    The method of :func:`margins_from_sampled` on ``L(j2πf)``: a log grid of
    :data:`_SAMPLED_GRID_POINTS` frequencies spanning three decades beyond the
    smallest and the largest non-zero pole magnitude, each bracketed crossing
    refined by bisection on the exact response (the grid decides only which
    crossings exist). The same numbers as :func:`margins_from_system` (checked in
    the tests) without importing :mod:`control`, so ``step`` starts fast.

    Parameters
    ----------
    system : StateSpace
        The loop gain, SISO, continuous (``dt`` None).

    Returns
    -------
    Margins
        With ``method = "state_space"``; frequencies in Hz.

    Examples
    --------
    ``L = 8/(s (s + 1)(s + 2))`` crosses −180° at ``ω = √2`` where ``|L| = 4/3``:

    >>> from stagedecouple.model.lti import realize
    >>> m = margins_from_state_space(realize([8.0], [1.0, 3.0, 2.0, 0.0]))
    >>> round(m.gain_margin, 9), round(m.phase_crossover_hz * 2 * np.pi, 9)
    (0.75, 1.414213562)
    """
    if system.dt is not None:
        raise InputError("margins_from_state_space handles continuous-time loops only")
    if system.batch_shape or system.D.shape[-2:] != (1, 1):
        raise InputError("margins need one SISO loop gain")
    mags = np.abs(system.poles()) / (2.0 * np.pi)
    mags = mags[mags > 1e-12 * max(1.0, float(mags.max(initial=0.0)))]
    lo, hi = (float(mags.min()), float(mags.max())) if mags.size else (1.0, 1.0)
    f = np.geomspace(lo * 1e-3, hi * 1e3, _SAMPLED_GRID_POINTS)

    def loop_at(x: FloatArray) -> ComplexArray:
        if x.size == 0:
            return np.zeros(0, dtype=complex)
        return np.asarray(system.evaluate(2j * np.pi * x)[0, 0], dtype=complex)

    return _searched_margins(loop_at, f, False, abs(1.0 + float(system.D[0, 0])), "state_space")


def _series(plant: StateSpace, k: StateSpace) -> StateSpace:
    """``plant · k`` of two sampled systems (plant strictly proper): ``y = P K e``."""
    n_p, nk = plant.n_states, k.n_states
    a = np.zeros((n_p + nk, n_p + nk))
    a[:n_p, :n_p] = plant.A
    a[:n_p, n_p:] = plant.B @ k.C
    a[n_p:, n_p:] = k.A
    b = np.concatenate([plant.B @ k.D, k.B], axis=0)
    c = np.concatenate([plant.C, np.zeros((plant.C.shape[0], nk))], axis=1)
    return StateSpace(a, b, c, np.zeros((plant.C.shape[0], k.B.shape[1])), dt=plant.dt)


def sampled_loop_systems(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    *,
    loop: LoopSettings = LoopSettings(),
    effects: PlantEffects | None = None,
) -> tuple[StateSpace, StateSpace]:
    r"""The loop gains of the sampled loop, ``L_x(z)`` and ``L_θ(z)``, as the target runs them.

    The kernel's parts, as :func:`stagedecouple.loop.closed.assemble_loop` joins them:
    the controller block ``K`` of :func:`~stagedecouple.loop.closed.sampled_parts`
    (c1, c2 and the split by Tustin, part by part, then ``z^-N``), the plant by
    zero-order hold; ``L_x = [P_zoh K]_{x_m ← e_x}`` (the split, both motors, each
    loop with the other open) and ``L_θ = [P_zoh K]_{θ_y ← e_θ}``.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant).
    drive : Drive
        The thrust distribution.
    controllers : (c1, c2), optional
        By default designed on ``params`` at the loop's ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The sample rate (Hz; a sampled loop), the computation delay (samples) and the
        default design.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Returns
    -------
    (StateSpace, StateSpace)
        ``L_x`` and ``L_θ``, SISO, sampled.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.settings import LoopSettings
    >>> lx, lt = sampled_loop_systems(StageParameters(), Hybrid(),
    ...                               loop=LoopSettings(delay_samples=1))
    >>> lx.n_states, lt.n_states, lx.dt     # plant 4 + PIDs 2 + 2 + filter 1 + delay 3
    (12, 12, 0.0001)
    """
    if loop.sample_rate_hz is None:
        raise InputError("the sampled loop gains need a sampled loop (a sample rate)")
    if controllers is None:
        controllers = design_axis_controllers(params, pole_hz=loop.pole_hz,
                                              nominal_model=loop.nominal_model)
    return _loop_gains(params, drive, controllers, loop.sample_rate_hz, loop.delay_samples,
                       effects)


def _loop_gains(
    params: StageParameters, drive: Drive,
    controllers: tuple[ControllerLike, ControllerLike],
    sample_rate_hz: float | None, delay_samples: int, effects: PlantEffects | None = None,
) -> tuple[StateSpace, StateSpace]:
    """``L_x``, ``L_θ`` from the kernel's parts, sampled (ZOH plant) or continuous (None).

    With ``effects``, the true plant's (continuous: without its sensor delay, which
    exists only sampled)."""
    c1, c2 = _controllers(params, controllers, LoopSettings())  # checks the pair
    k = sampled_parts(controller_system(c1), controller_system(c2), drive.split(params),
                      sample_rate_hz, delay_samples)
    if effects is not None and not effects.none:
        from stagedecouple.model.effects import effects_plant, sampled_effects_plant

        stage = params.to_dict()
        open_loop = _series(effects_plant(stage, effects) if k.dt is None
                            else sampled_effects_plant(stage, effects, k.dt), k)
        return _row_col(open_loop, 0, 0), _row_col(open_loop, 1, 1)
    plant = plant_state_space(params)
    open_loop = _series(plant if k.dt is None else zoh(plant, k.dt), k)
    return _row_col(open_loop, 0, 0), _row_col(open_loop, 1, 1)


def _row_col(system: StateSpace, row: int, col: int) -> StateSpace:
    return StateSpace(system.A, system.B[:, col:col + 1], system.C[row:row + 1],
                      system.D[row:row + 1, col:col + 1], dt=system.dt)


def sampled_margins(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    *,
    loop: LoopSettings = LoopSettings(),
    effects: PlantEffects | None = None,
) -> tuple[Margins, Margins]:
    r"""Margins of the sampled loops ``L_x(z)``, ``L_θ(z)`` (:func:`sampled_loop_systems`).

    A delay of ``N`` samples leaves ``|L|`` and so the gain crossover ``f_c`` as
    they are and lowers the phase margin by ``360 f_c N / f_s`` degrees.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant).
    drive : Drive
        The thrust distribution.
    controllers : (c1, c2), optional
        By default designed on ``params`` at the loop's ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The sample rate (Hz; a sampled loop), the computation delay (samples) and the
        default design.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Returns
    -------
    (Margins, Margins)
        Of the x loop and of the θ_y loop (:func:`margins_from_sampled`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.settings import LoopSettings
    >>> x0, _ = sampled_margins(StageParameters(), Hybrid())
    >>> x1, _ = sampled_margins(StageParameters(), Hybrid(), loop=LoopSettings(delay_samples=1))
    >>> round(x0.phase_margin_deg - x1.phase_margin_deg, 6) == round(
    ...     360 * x0.gain_crossover_hz / 10e3, 6)
    True
    """
    lx, lt = sampled_loop_systems(params, drive, controllers, loop=loop, effects=effects)
    return margins_from_sampled(lx), margins_from_sampled(lt)


def loop_margins(loop: ClosedLoop) -> dict[str, Any]:
    """The margins of a closed loop's two SISO loops, continuous and (if sampled) sampled.

    ``"margins"``: of the continuous loop gains (the kernel's parts,
    :func:`margins_from_state_space`: the numbers of :func:`loop_systems` and
    :func:`margins_from_system`, without importing :mod:`control`);
    ``"margins_sampled"``: of the loop as the target runs it, with its computation delay
    (:func:`sampled_margins`), or ``None`` for a continuous loop. Each is
    ``{"x": …, "theta_y": …}`` of :meth:`Margins.to_dict`. The true stage, the drive and
    the controllers are the loop's own.

    Parameters
    ----------
    loop : ClosedLoop
        The loop (``params`` the true stage, ``c1``, ``c2`` its controllers).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.closed import closed_loop
    >>> m = loop_margins(closed_loop(StageParameters(), Hybrid()))
    >>> round(m["margins"]["x"]["phase_margin_deg"], 1), m["delay_samples"]
    (57.2, 0)
    """
    controllers = (loop.c1, loop.c2)
    lx, lt = _loop_gains(loop.params, loop.drive, controllers, None, 0, loop.effects)
    out: dict[str, Any] = {
        "margins": {"x": margins_from_state_space(lx).to_dict(),
                    "theta_y": margins_from_state_space(lt).to_dict()},
        "margins_sampled": None,
        "delay_samples": loop.delay_samples,
    }
    dt = loop.system.dt
    if dt is not None:
        mx, mt = sampled_margins(loop.params, loop.drive, controllers,
                                 loop=LoopSettings(sample_rate_hz=1.0 / dt,
                                                   delay_samples=loop.delay_samples),
                                 effects=loop.effects)
        out["margins_sampled"] = {"x": mx.to_dict(), "theta_y": mt.to_dict()}
    return out


# --------------------------------------------------------------------------- interaction


def relative_gain_array(response: ArrayLike) -> ComplexArray:
    r"""The relative gain array ``Λ = G ∘ (G⁻¹)ᵀ`` of a 2×2 frequency response.

    For a 2×2 ``G`` with the interaction quotient ``κ = g12 g21 / (g11 g22)``,

    .. math::

        λ_{11} = λ_{22} = \frac{g_{11} g_{22}}{g_{11} g_{22} - g_{12} g_{21}}
                        = \frac{1}{1 - κ},
        \qquad λ_{12} = λ_{21} = 1 - λ_{11} = \frac{-κ}{1 - κ},

    computed through ``κ`` so that a decoupled plant (``g12 g21 = 0``) gives
    ``λ11 = 1`` and ``λ12 = 0`` exactly. ``λ11 ≈ 1`` means closing the other loop
    hardly changes the gain of loop 1; the RGA is independent of input and output
    scaling (units) and of a diagonal controller.

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``[..., output, input, frequency]`` as in :mod:`stagedecouple.loop.frequency`.

    Returns
    -------
    ndarray, complex, shape (..., 2, 2, F)

    Examples
    --------
    >>> g = np.array([[[2.0], [1.0]], [[1.0], [1.0]]])     # det = 1, λ11 = 2
    >>> relative_gain_array(g)[..., 0].real
    array([[ 2., -1.],
           [-1.,  2.]])
    """
    g = _as_2x2(response, "response")
    kappa = (g[..., 0, 1, :] * g[..., 1, 0, :]) / (g[..., 0, 0, :] * g[..., 1, 1, :])
    l11 = 1.0 / (1.0 - kappa)
    l12 = -kappa / (1.0 - kappa)
    out = np.empty_like(g)
    out[..., 0, 0, :] = l11
    out[..., 1, 1, :] = l11
    out[..., 0, 1, :] = l12
    out[..., 1, 0, :] = l12
    return out


def column_dominance(response: ArrayLike, controllers: ArrayLike | None = None) -> FloatArray:
    r"""Gershgorin column-dominance ratios of ``Q = G diag(c1, c2)``.

    .. math::

        δ_j(ω) = \frac{\sum_{i \ne j} |q_{ij}(jω)|}{|q_{jj}(jω)|},
        \qquad q_{ij} = g_{ij} c_j .

    Column ``j`` of ``Q`` is multiplied by ``c_j`` alone, so ``c_j`` cancels:
    **column dominance is invariant to a diagonal controller** and equals that of the
    plant, ``δ_1 = |g21|/|g11|``, ``δ_2 = |g12|/|g22|`` (the ``controllers`` argument only
    changes rounding). It does depend on the output units (rows): with outputs
    (x_m [m], θ_y [rad]), ``δ_1`` is in rad/m and ``δ_2`` in m/rad.

    Criterion: ``δ_j(ω) < 1`` ⇔ the Gershgorin disc of column ``j`` of ``Q(jω)`` (centre
    ``q_jj``, radius ``r_j = Σ_{i≠j} |q_ij|``) excludes the origin, i.e. ``Q(jω)`` is column
    diagonally dominant. Rosenbrock's Direct Nyquist Array stability theorem asks the
    discs to exclude the critical point −1, i.e. ``I + Q`` dominant,
    ``r_j(ω) < |1 + q_jj(jω)|``, or ``δ_j(ω) |T_j(jω)| < 1`` with
    ``T_j = q_jj/(1 + q_jj)`` (:attr:`LoopAnalysis.column_band_ratio`). If that holds on the
    whole Nyquist contour, the closed loop is stable if and only if the Gershgorin bands
    (the discs swept along the contour) encircle −1, in total, as many times
    anticlockwise as ``Q`` has right-half-plane poles; and the bands then encircle −1
    exactly as the diagonal loops ``q_jj`` do. For this stage (a stable plant, controllers
    whose only pole off the left half plane is the integrator at ``s = 0``, around which
    the contour is indented) ``Q`` has no right-half-plane poles, so stable SISO loops
    then imply a stable 2×2 loop.
    Since ``|T_j| → 1`` where the loop gain is high, ``δ_j < 1`` is what that needs at low
    frequency; where ``|T_j| ≪ 1`` the plant need not be dominant.

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``G``, ``[..., output, input, frequency]``.
    controllers : array_like, shape (2, F), optional
        ``c1(jω)``, ``c2(jω)``; ``None`` for the plant alone.

    Returns
    -------
    ndarray, shape (..., 2, F)
        ``δ_1``, ``δ_2``.

    Examples
    --------
    >>> g = np.array([[[1.0], [0.1]], [[0.5], [2.0]]])
    >>> column_dominance(g)[:, 0]
    array([0.5 , 0.05])
    >>> column_dominance(g, [[10.0], [3.0j]])[:, 0]      # the same with a controller
    array([0.5 , 0.05])
    """
    g = _as_2x2(response, "response")
    c = _diagonal(controllers, g)
    q = g * c[..., None, :, :]  # q_ij = g_ij c_j
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack(
            [np.abs(q[..., 1, 0, :]) / np.abs(q[..., 0, 0, :]),
             np.abs(q[..., 0, 1, :]) / np.abs(q[..., 1, 1, :])],
            axis=-2,
        )


def row_dominance(response: ArrayLike, controllers: ArrayLike | None = None) -> FloatArray:
    r"""Gershgorin row-dominance ratios of ``Q = G diag(c1, c2)``.

    .. math::

        ρ_i(ω) = \frac{\sum_{j \ne i} |q_{ij}(jω)|}{|q_{ii}(jω)|},
        \qquad ρ_1 = \frac{|g_{12} c_2|}{|g_{11} c_1|},\quad
        ρ_2 = \frac{|g_{21} c_1|}{|g_{22} c_2|} .

    Unlike the column ratios these depend on the controllers (and on the input units,
    not on the output units). ``ρ_i < 1`` ⇔ the row-``i`` Gershgorin disc of ``Q(jω)``
    (centre ``q_ii``, radius ``Σ_{j≠i} |q_ij|``) excludes the origin; the row form of the
    Direct Nyquist Array test asks ``Σ_{j≠i} |q_ij| < |1 + q_ii|`` on the Nyquist contour
    (see :func:`column_dominance` for the theorem).

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``G``, ``[..., output, input, frequency]``.
    controllers : array_like, shape (2, F), optional
        ``c1(jω)``, ``c2(jω)``; ``None`` for the plant alone.

    Returns
    -------
    ndarray, shape (..., 2, F)
        ``ρ_1``, ``ρ_2``.

    Examples
    --------
    >>> g = np.array([[[1.0], [0.1]], [[0.5], [2.0]]])
    >>> row_dominance(g)[:, 0]
    array([0.1 , 0.25])
    >>> row_dominance(g, [[10.0], [3.0]])[:, 0]
    array([0.03      , 0.83333333])
    """
    g = _as_2x2(response, "response")
    c = _diagonal(controllers, g)
    q = g * c[..., None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack(
            [np.abs(q[..., 0, 1, :]) / np.abs(q[..., 0, 0, :]),
             np.abs(q[..., 1, 0, :]) / np.abs(q[..., 1, 1, :])],
            axis=-2,
        )


# --------------------------------------------------------------------------- the loops


def _controllers(
    params: StageParameters,
    controllers: tuple[ControllerLike, ControllerLike] | None,
    loop: LoopSettings,
) -> tuple[ControllerLike, ControllerLike]:
    if controllers is None:
        return design_axis_controllers(params, pole_hz=loop.pole_hz,
                                       nominal_model=loop.nominal_model)
    if len(controllers) != 2:
        raise InputError(f"controllers must be a pair (c1, c2), got {len(controllers)}")
    return controllers


def loop_systems(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    *,
    loop: LoopSettings = LoopSettings(),
) -> tuple[Any, Any]:
    r"""The loop gains ``L_x = g11 c1`` and ``L_θ = g22 c2`` as :mod:`control` state spaces.

    ``g11`` is built as the series connection of the drive's force split
    ``f_x → (f_x1, f_x2)`` (:meth:`Drive.split`, with the complementary filter's state
    for a hybrid drive) and the ``x_m`` row of the plant's ``(f_x1, f_x2)`` columns
    (:func:`stagedecouple.model.plant.plant_state_space`), so a frequency-dependent split is
    exact; ``g22`` is the plant's ``τ_y → θ_y`` entry. Each loop is then in series with
    its controller.

    Parameters
    ----------
    params : StageParameters
        The stage.
    drive : Drive
        The thrust distribution.
    controllers : (c1, c2), optional
        Continuous controllers in any :data:`~stagedecouple.loop.closed.ControllerLike`
        form (polynomials, :class:`control.TransferFunction`, :class:`control.StateSpace`);
        by default
        :func:`stagedecouple.loop.design.design_axis_controllers` at the loop's
        ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The default design's pole frequency (Hz) and nominal model (the loop gains
        are continuous: its sample rate and delay are not used).

    Returns
    -------
    (control.StateSpace, control.StateSpace)
        ``L_x`` and ``L_θ``, SISO.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> lx, lt = loop_systems(StageParameters(), Hybrid())
    >>> lx.nstates, lt.nstates       # plant 4 + filter 1 + PID 2; plant 4 + PID 2
    (7, 6)
    """
    import control

    c1, c2 = _controllers(params, controllers, loop)
    plant = plant_state_space(params)
    p = control.ss(plant.A, plant.B, plant.C, plant.D)
    split = drive.split(params)
    s = control.ss(split.A, split.B, split.C, split.D)
    g11 = p[0, 0:2] * s
    g22 = p[1, 2]
    return g11 * _controller_system(c1), g22 * _controller_system(c2)


@dataclass(frozen=True)
class SisoLoop:
    """One SISO loop of Fig. 9 on a frequency grid.

    Attributes
    ----------
    name : str
        ``"x"`` or ``"theta_y"``.
    loop_gain : ndarray, complex, shape (F,)
        ``L = g11 c1`` or ``g22 c2``.
    sensitivity : ndarray, complex, shape (F,)
        ``S = 1/(1 + L)``.
    complementary_sensitivity : ndarray, complex, shape (F,)
        ``T = L/(1 + L)``.
    margins : Margins
        From the loop's state space (:func:`margins_from_system`), grid independent.
    peak_sensitivity : float
        ``max |S|`` over the grid.
    peak_sensitivity_hz : float
        Where it is attained on the grid, Hz.
    """

    name: str
    loop_gain: ComplexArray
    sensitivity: ComplexArray
    complementary_sensitivity: ComplexArray
    margins: Margins
    peak_sensitivity: float
    peak_sensitivity_hz: float

    def to_dict(self) -> dict[str, Any]:
        """JSON form: magnitude and phase (degrees) of L, S, T; margins; the peak."""
        return {
            "name": self.name,
            "loop_gain": _complex_json(self.loop_gain),
            "sensitivity": _complex_json(self.sensitivity),
            "complementary_sensitivity": _complex_json(self.complementary_sensitivity),
            "margins": self.margins.to_dict(),
            "peak_sensitivity": json_float(self.peak_sensitivity),
            "peak_sensitivity_hz": json_float(self.peak_sensitivity_hz),
        }


def _siso_loop(name: str, loop: ComplexArray, f: FloatArray, margins: Margins) -> SisoLoop:
    sensitivity = 1.0 / (1.0 + loop)
    complementary = loop / (1.0 + loop)
    k = int(np.argmax(np.abs(sensitivity)))
    return SisoLoop(
        name, loop, sensitivity, complementary, margins,
        float(np.abs(sensitivity[k])), float(f[k]),
    )


@dataclass(frozen=True)
class LoopAnalysis:
    """Loop and interaction analysis of Fig. 9 for one drive (build with :func:`loop_analysis`).

    Attributes
    ----------
    label : str
        The drive's label.
    frequency_hz : ndarray, shape (F,)
        The grid, Hz.
    plant : ndarray, complex, shape (2, 2, F)
        ``G`` under the drive, ``[output, input, frequency]``, outputs (x_m, θ_y),
        inputs (f_x, τ_y).
    controller_response : ndarray, complex, shape (2, F)
        ``c1(jω)``, ``c2(jω)``.
    x, theta : SisoLoop
        The x loop (``L_x = g11 c1``) and the θ_y loop (``L_θ = g22 c2``).
    rga : ndarray, complex, shape (2, 2, F)
        ``Λ = G ∘ (G⁻¹)ᵀ`` (:func:`relative_gain_array`).
    column_dominance : ndarray, shape (2, F)
        ``δ_j`` of ``Q = G diag(c1, c2)``, equal to the plant's (:func:`column_dominance`).
    row_dominance : ndarray, shape (2, F)
        ``ρ_i`` of ``Q`` (:func:`row_dominance`), controller dependent.
    column_band_ratio : ndarray, shape (2, F)
        ``Σ_{i≠j} |q_ij| / |1 + q_jj| = δ_j |T_j|``: below 1 where the column-``j``
        Gershgorin disc of ``Q`` excludes −1 (the Direct Nyquist Array condition).
    """

    label: str
    frequency_hz: FloatArray
    plant: ComplexArray
    controller_response: ComplexArray
    x: SisoLoop
    theta: SisoLoop
    rga: ComplexArray
    column_dominance: FloatArray
    row_dominance: FloatArray
    column_band_ratio: FloatArray

    @property
    def rga_11(self) -> ComplexArray:
        """``λ11(jω)``, shape (F,)."""
        return np.asarray(self.rga[0, 0], dtype=complex)

    @property
    def loops(self) -> tuple[SisoLoop, SisoLoop]:
        """``(x, theta)``."""
        return self.x, self.theta

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (lists, floats, ``None`` for non-finite margins).

        Examples
        --------
        >>> import json
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> a = loop_analysis(StageParameters(), FixedHeight("cor"), [1.0, 10.0, 100.0])
        >>> sorted(json.loads(json.dumps(a.to_dict())))[:4]
        ['column_band_ratio', 'column_dominance', 'frequency_hz', 'label']
        """
        return {
            "label": self.label,
            "frequency_hz": self.frequency_hz.tolist(),
            "loops": {"x": self.x.to_dict(), "theta_y": self.theta.to_dict()},
            "rga": {
                f"lambda{i + 1}{j + 1}": _complex_json(self.rga[i, j])
                for i in range(2) for j in range(2)
            },
            "column_dominance": self.column_dominance.tolist(),
            "row_dominance": self.row_dominance.tolist(),
            "column_band_ratio": self.column_band_ratio.tolist(),
        }


def loop_analysis(
    params: StageParameters,
    drive: Drive,
    frequency_hz: ArrayLike,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    *,
    loop: LoopSettings = LoopSettings(),
) -> LoopAnalysis:
    r"""Loop gains, sensitivities, margins and interaction measures of Fig. 9 for a drive.

    On the grid ``ω = 2π f``:

    * ``L_x = g11 c1``, ``L_θ = g22 c2`` (each loop with the other open), with ``G`` from
      :func:`stagedecouple.loop.frequency.drive_frequency_response` (``g11`` includes the drive's
      split, frequency dependent for a hybrid);
    * ``S = 1/(1 + L)``, ``T = L/(1 + L)`` (so ``S + T = 1``), and ``max |S|`` on the grid;
    * gain, phase and modulus margins from the loops' state spaces (the loops of
      :func:`loop_systems`, by :func:`margins_from_state_space`: the numbers of
      :func:`margins_from_system` without importing :mod:`control`), which do not depend
      on the grid;
    * ``Λ = G ∘ (G⁻¹)ᵀ``, ``λ11 = g11 g22 / (g11 g22 − g12 g21)``;
    * ``δ_j = Σ_{i≠j} |q_ij| / |q_jj|`` and ``ρ_i = Σ_{j≠i} |q_ij| / |q_ii|`` of
      ``Q = G diag(c1, c2)``: column dominance is invariant to the diagonal controller
      (column ``j`` scales by ``c_j``), so it is the plant's; row dominance is not. A
      value below 1 means the column (row) is diagonally dominant at that frequency: its
      Gershgorin disc excludes the origin. The Direct Nyquist Array stability argument
      needs the discs to exclude −1, ``Σ_{i≠j} |q_ij| < |1 + q_jj|``, reported as
      ``column_band_ratio = δ_j |T_j| < 1`` (see :func:`column_dominance`).

    Parameters
    ----------
    params : StageParameters
        The stage.
    drive : Drive
        The thrust distribution (CoR, CoG, fixed height, hybrid).
    frequency_hz : array_like
        Positive frequencies, Hz.
    controllers : (c1, c2), optional
        Continuous controllers in any :data:`~stagedecouple.loop.closed.ControllerLike`
        form (e.g. :class:`stagedecouple.loop.design.PIDController`, :func:`control.tf`);
        by default
        :func:`stagedecouple.loop.design.design_axis_controllers` at the loop's
        ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The default design's pole frequency (Hz) and nominal model (the loop gains
        are continuous: its sample rate and delay are not used).

    Returns
    -------
    LoopAnalysis

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> a = loop_analysis(StageParameters(), Hybrid(), np.logspace(0, 3, 301))
    >>> m = a.x.margins
    >>> round(m.phase_margin_deg, 1), round(m.gain_crossover_hz, 2), m.gain_margin
    (57.2, 22.83, inf)
    >>> round(a.theta.margins.phase_margin_deg, 1)
    70.9
    >>> round(float(a.column_dominance[0].max()), 2)      # max |g21|/|g11|, rad/m
    1.63
    """
    f = as_frequencies(frequency_hz)
    c1, c2 = _controllers(params, controllers, loop)
    g = drive_frequency_response(params, [drive], f).response[0]
    c = np.stack([_controller_response(c1, f), _controller_response(c2, f)])
    lx_sys, lt_sys = _loop_gains(params, drive, (c1, c2), None, 0)  # loop_systems' loops
    x = _siso_loop("x", g[0, 0] * c[0], f, margins_from_state_space(lx_sys))
    theta = _siso_loop("theta_y", g[1, 1] * c[1], f, margins_from_state_space(lt_sys))
    col = column_dominance(g, c)
    q = g * c[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        band = np.stack([np.abs(q[1, 0]) / np.abs(1.0 + q[0, 0]),
                         np.abs(q[0, 1]) / np.abs(1.0 + q[1, 1])])
    return LoopAnalysis(
        design_label(drive, params), f, g, c, x, theta, relative_gain_array(g), col,
        row_dominance(g, c), band,
    )


# --------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class InteractionRow:
    """One drive's worst interaction over a band (a row of the report's table).

    Attributes
    ----------
    label : str
        The drive.
    band_hz : (float, float)
        Lowest and highest frequency of the grid, Hz.
    max_column1_dominance : float
        ``max δ_1 = max |g21|/|g11|`` over the band, rad/m.
    column1_dominance_hz : float
        Where, Hz.
    max_rga_deviation : float
        ``max |λ11 − 1|`` over the band.
    rga_deviation_hz : float
        Where, Hz.
    max_column2_dominance : float
        ``max δ_2 = max |g12|/|g22|``, m/rad (the same for every drive).
    """

    label: str
    band_hz: tuple[float, float]
    max_column1_dominance: float
    column1_dominance_hz: float
    max_rga_deviation: float
    rga_deviation_hz: float
    max_column2_dominance: float

    def to_dict(self) -> dict[str, Any]:
        """Plain values for JSON.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> row = interaction_table(StageParameters(), [FixedHeight("cor")], [1.0, 10.0])[0]
        >>> row.to_dict()["label"], row.to_dict()["band_hz"]
        ('CoR', [1.0, 10.0])
        """
        return {
            "label": self.label,
            "band_hz": list(self.band_hz),
            "max_column1_dominance": json_float(self.max_column1_dominance),
            "column1_dominance_hz": json_float(self.column1_dominance_hz),
            "max_rga_deviation": json_float(self.max_rga_deviation),
            "rga_deviation_hz": json_float(self.rga_deviation_hz),
            "max_column2_dominance": json_float(self.max_column2_dominance),
        }


def interaction_table(
    params: StageParameters, drives: Sequence[Drive], frequency_hz: ArrayLike
) -> tuple[InteractionRow, ...]:
    r"""Per drive, the worst column-1 dominance and RGA deviation over a frequency band.

    For each drive, over the grid ``frequency_hz`` (the band):
    ``max_ω δ_1(ω) = max |g21|/|g11|`` (the x column of ``G``; controller independent, see
    :func:`column_dominance`) and ``max_ω |λ11(jω) − 1|`` with
    ``λ11 = g11 g22 / (g11 g22 − g12 g21)``, in one batched frequency response.

    Parameters
    ----------
    params : StageParameters
        The stage.
    drives : sequence of Drive
        The drives to compare.
    frequency_hz : array_like
        The band, sampled densely enough to catch the peaks, Hz.

    Returns
    -------
    tuple of InteractionRow
        One per drive, in order.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> drives = [FixedHeight("cor"), FixedHeight("cog"), Hybrid()]
    >>> rows = interaction_table(StageParameters(), drives, np.logspace(0, 3, 3001))
    >>> [(r.label, round(r.max_column1_dominance, 1)) for r in rows]
    [('CoR', 18.0), ('CoG', 10.1), ('hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 1.6)]
    """
    if len(drives) == 0:
        raise InputError("give at least one drive")
    f = as_frequencies(frequency_hz)
    g = drive_frequency_response(params, drives, f).response  # [N, 2, 2, F]
    col = column_dominance(g)
    deviation = np.abs(relative_gain_array(g)[:, 0, 0, :] - 1.0)
    rows = []
    for n, drive in enumerate(drives):
        i = int(np.argmax(col[n, 0]))
        k = int(np.argmax(deviation[n]))
        rows.append(InteractionRow(
            design_label(drive, params), (float(f[0]), float(f[-1])), float(col[n, 0, i]),
            float(f[i]),
            float(deviation[n, k]), float(f[k]), float(col[n, 1].max()),
        ))
    return tuple(rows)

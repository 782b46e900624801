r"""Stability margins of the SISO loops of Fig. 9: gain, phase and modulus margins.

Of a SISO loop gain ``L`` under negative feedback (:class:`Margins`): every phase crossover
and its gain margin, every gain crossover and its phase margin, and the modulus margin
``min |1 + L| = 1/‖S‖∞``; frequencies in Hz at the interface.

Contents
--------
:func:`margins_from_system`, :func:`margins_from_response`, :func:`margins_from_state_space`
    From a :mod:`control` system (polynomial method of :func:`control.stability_margins`),
    from a sampled frequency response (interpolation), or from a continuous
    :class:`~stagedecouple.model.lti.StateSpace` without :mod:`control`.
:func:`margins_from_sampled`, :func:`sampled_margins`
    Of a sampled loop gain up to Nyquist, and of the sampled loops as the target runs them
    (the loop gains of :mod:`stagedecouple.loop.gains`).
:func:`loop_margins`
    Of a :class:`~stagedecouple.loop.closed.ClosedLoop`: the continuous margins and,
    for a sampled loop, the sampled ones beside them (what ``step --json`` prints).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive
from stagedecouple.errors import InputError
from stagedecouple.io.tables import json_float
from stagedecouple.loop.closed import ClosedLoop, ControllerLike
from stagedecouple.loop.frequency import as_frequencies
from stagedecouple.loop.gains import loop_gains, sampled_loop_systems
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters

__all__ = [
    "Margins",
    "loop_margins",
    "margins_from_response",
    "margins_from_sampled",
    "margins_from_state_space",
    "margins_from_system",
    "sampled_margins",
]

_CROSSING_BRACKET = 1e-4
"""Relative half-width of the bracket in which a phase crossover of the polynomial method
must show a sign change of Im L (else it is a rounding artefact and is dropped)."""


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


def sampled_margins(
    params: StageParameters,
    drive: Drive,
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    loop: LoopSettings = LoopSettings(),
    effects: PlantEffects | None = None,
) -> tuple[Margins, Margins]:
    r"""Margins of the sampled loops ``L_x(z)``, ``L_θ(z)``
    (:func:`~stagedecouple.loop.gains.sampled_loop_systems`).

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
    lx, lt = sampled_loop_systems(params, drive, controllers=controllers, loop=loop,
                                  effects=effects)
    return margins_from_sampled(lx), margins_from_sampled(lt)


def loop_margins(loop: ClosedLoop) -> dict[str, Any]:
    """The margins of a closed loop's two SISO loops, continuous and (if sampled) sampled.

    ``"margins"``: of the continuous loop gains (the kernel's parts,
    :func:`margins_from_state_space`: the numbers of
    :func:`~stagedecouple.loop.gains.loop_systems` and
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
    lx, lt = loop_gains(loop.params, loop.drive, controllers, loop=CONTINUOUS,
                        effects=loop.effects)
    out: dict[str, Any] = {
        "margins": {"x": margins_from_state_space(lx).to_dict(),
                    "theta_y": margins_from_state_space(lt).to_dict()},
        "margins_sampled": None,
        "delay_samples": loop.delay_samples,
    }
    dt = loop.system.dt
    if dt is not None:
        mx, mt = sampled_margins(loop.params, loop.drive, controllers=controllers,
                                 loop=LoopSettings(sample_rate_hz=1.0 / dt,
                                                   delay_samples=loop.delay_samples),
                                 effects=loop.effects)
        out["margins_sampled"] = {"x": mx.to_dict(), "theta_y": mt.to_dict()}
    return out

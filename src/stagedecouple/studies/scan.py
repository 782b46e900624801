r"""The scan test: a jerk-limited scan move, feedforward, and the lithography error metrics.

What a lithography stage actually does is not a step but a *scan*: accelerate
smoothly, cross the exposure field at a constant velocity, decelerate. This
module runs that move through the sampled loop of Fig. 9 and measures the
errors the way lithography does.

**Setpoint.** :class:`ScanProfile` is the jerk-limited ("third-order", in the
terminology of Lambrechts et al. 2005: the position is piecewise cubic) point-to-point
profile with bounds on velocity ``V``, acceleration ``A`` and jerk ``J``, seven
phases of piecewise-constant jerk

    +J, 0, −J  (accelerate to V),   0  (scan at V),   −J, 0, +J  (decelerate),

each jerk phase ``t_j`` long and each constant-acceleration phase ``t_a`` long, with

    t_j = A/J,   t_a = V/A − A/J          if V J ≥ A²   (A is reached),
    t_j = √(V/J), t_a = 0, peak a = √(VJ)  if V J < A²   (A is not reached),

so that one acceleration phase lasts ``T_acc = 2 t_j + t_a`` and covers
``V T_acc / 2``. What is left of the distance ``D`` is scanned at ``V`` for
``t_scan = D/V − T_acc``. A scan must have a constant-velocity part, so
``D > V T_acc`` is required (:class:`~stagedecouple.errors.InputError`
otherwise). The deceleration mirrors the acceleration:
``x(T − t) = D − x(t)``, which also lands the move on ``D`` exactly.

**Feedforward.** A force ``f_ff`` computed from the setpoint is added to the
x-controller output ``f_x*`` (input ``d_fx`` of
:attr:`stagedecouple.loop.closed.ClosedLoop.disturbed`), so it passes through the
drive's force split like the feedback force. ``"mass"`` is textbook acceleration
feedforward, ``f_ff = (M_x1 + M_x2) a``. This stage, however, sits on a
suspension (``K_x1 = 11 000 N/m``, ``C_x1 = 430 N/(m/s)``), which over a 2 mm
scan pushes back with 22 N, twice the inertial force; acceleration
feedforward alone leaves the integrator to supply it, and the x error stays at
tens of µm. ``"model"`` (the default) is the inverse of the nominal x axis model that
the controller ``c1`` is designed on (:func:`stagedecouple.loop.design.nominal_axis_models`):

    f_ff = (M_x1 + M_x2) a + C_x1 v + K_x1 x.

The plant holds each force sample for one period (zero-order hold), which
delays its effect by half a period; the feedforward sample ``k`` is therefore
taken at ``t_k + 1/(2 f_s)``. Without that advance the stage lags the setpoint
by ``v/(2 f_s)``, 1 µm at 20 mm/s and 10 kHz.

**Metrics.** Over an exposure window of length ``T_e`` sliding along the error
``e`` (``e_x`` or ``e_θ``), the moving average and the moving standard
deviation

    MA(t) = (1/T_e) ∫_{t−T_e/2}^{t+T_e/2} e dτ,
    MSD(t) = √( (1/T_e) ∫_{t−T_e/2}^{t+T_e/2} (e − MA(t))² dτ ),

(MA moves the image, MSD blurs it) are taken for every window lying wholly in
the constant-velocity part, and their largest magnitudes are reported, in nm
and µrad, with the peak errors during the acceleration phases and the peak
motor forces. :func:`moving_average_std` computes both on the samples.

References
----------
P. Lambrechts, M. Boerlage, M. Steinbuch, "Trajectory planning and feedforward
design for electromechanical motion systems", Control Engineering Practice 13(2),
145–157, 2005 (the profile and the feedforward). H. Butler, "Position control in
lithographic equipment", IEEE Control Systems Magazine 31(5), 28–47, 2011 (MA and MSD).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._checks import positive
from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid, design_label
from stagedecouple.errors import InputError
from stagedecouple.experiment.measurement import simulate
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    RationalController,
    closed_loop,
)
from stagedecouple.loop.design import nominal_axis_models
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.parameters import StageParameters

MAX_PHASE_S = 1e3
"""The longest acceleration phase a scan profile may have, s."""

Feedforward = Literal["model", "mass", "none"]
"""The feedforward force added at ``d_fx``: the nominal x model's inverse, the mass alone, none."""

FEEDFORWARD_MODES: tuple[Feedforward, ...] = ("model", "mass", "none")

COMPARED_DRIVES: tuple[Drive, ...] = (FixedHeight("cor"), FixedHeight("cog"), Hybrid(),
                                      ExactDecoupling())
"""What a scan comparison runs (`scan --all-drives`, the report): CoR, CoG, hybrid, exact."""

DEFAULT_EXPOSURE_WINDOW_S = 0.010
"""10 ms: 0.2 mm of the default scan at 20 mm/s, about an eighth of its constant-velocity part."""

_SIGNAL_UNITS = {"x_m": "m", "theta_y": "rad", "f_x1": "N", "f_x2": "N", "tau_y": "N_m",
                 "e_x": "m", "e_theta": "rad", "f_ff": "N"}


# --------------------------------------------------------------------------- the setpoint


@dataclass(frozen=True)
class Setpoint:
    """A scan profile sampled at the controller rate: ``t`` and ``x, v, a, j`` at ``t``.

    Attributes
    ----------
    t : ndarray
        Sample instants ``k / f_s``, s, from 0 to past the end of the move.
    x, v, a, j : ndarray
        Position (m), velocity (m/s), acceleration (m/s²) and jerk (m/s³).
    scan_start_s, scan_end_s : float
        The constant-velocity part ``[T_acc, T_acc + t_scan]``, s.
    move_end_s : float
        End of the move, s; after it the setpoint rests at the distance.
    sample_rate_hz : float
        ``f_s``, Hz.
    """

    t: FloatArray
    x: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray
    scan_start_s: float
    scan_end_s: float
    move_end_s: float
    sample_rate_hz: float

    @property
    def scan_mask(self) -> NDArray[np.bool_]:
        """True at the samples of the constant-velocity part (ends included)."""
        return np.asarray((self.t >= self.scan_start_s) & (self.t <= self.scan_end_s))

    @property
    def acceleration_mask(self) -> NDArray[np.bool_]:
        """True at the samples of the two acceleration phases (the move outside the scan)."""
        moving = self.t <= self.move_end_s
        return np.asarray(moving & ~self.scan_mask)


@dataclass(frozen=True)
class ScanProfile:
    """A jerk-limited scan move: accelerate, scan at constant velocity, decelerate, rest.

    The defaults (2 mm at 20 mm/s, 2 m/s², 400 m/s³) give 15 ms of acceleration
    (5 ms jerk, 5 ms constant acceleration, 5 ms jerk) over 0.15 mm, 85 ms of
    scan over 1.7 mm and a 115 ms move. For Table I the inertial force is
    ``5.377 kg × 2 m/s² = 10.8 N`` and the suspension's ``K_x1 D = 22 N`` at the
    end: the motors stay within about 25 N, and the 20 Hz loop has time to
    settle inside the scan.

    Parameters
    ----------
    distance_m : float
        Length of the whole move, m.
    velocity_m_s : float
        Scan velocity, m/s; the move always reaches it.
    acceleration_m_s2 : float
        Acceleration bound, m/s² (reached only if ``V J ≥ A²``).
    jerk_m_s3 : float
        Jerk bound, m/s³.
    settle_s : float
        Time simulated at rest after the move, s.

    Raises
    ------
    InputError
        A bound that is not positive and finite, a negative settling time, or a
        distance too short to reach the scan velocity and still scan at it.

    Examples
    --------
    >>> p = ScanProfile()
    >>> p.acceleration_time_s, round(p.scan_time_s, 6), round(p.move_time_s, 6)
    (0.015, 0.085, 0.115)
    >>> ScanProfile(distance_m=0.2e-3)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: distance 0.2 mm is too short to scan at 20 mm/s: ...
    """

    _: KW_ONLY
    distance_m: float = 2e-3
    velocity_m_s: float = 20e-3
    acceleration_m_s2: float = 2.0
    jerk_m_s3: float = 400.0
    settle_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("distance_m", "velocity_m_s", "acceleration_m_s2", "jerk_m_s3"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        settle = self.settle_s
        if isinstance(settle, bool) or not isinstance(settle, int | float | np.floating) or not (
            math.isfinite(settle) and settle >= 0.0
        ):
            raise InputError(f"settle_s must be finite and not negative, got {settle!r}")
        object.__setattr__(self, "settle_s", float(settle))
        try:
            times = (self.jerk_time_s, self.acceleration_time_s)
        except (ZeroDivisionError, OverflowError):  # a bound so small its inverse overflows
            times = (math.inf, math.inf)
        if not all(math.isfinite(t) and 0.0 < t <= MAX_PHASE_S for t in times):
            raise InputError(
                f"the acceleration phase of this profile is not a usable time (acceleration "
                f"{self.acceleration_m_s2!r} m/s², jerk {self.jerk_m_s3!r} m/s³ give "
                f"{times[1]!r} s; at most {MAX_PHASE_S:g} s): raise the acceleration or jerk bound")
        ramp = self.velocity_m_s * self.acceleration_time_s
        if self.distance_m <= ramp:
            raise InputError(
                f"distance {self.distance_m * 1e3:.4g} mm is too short to scan at "
                f"{self.velocity_m_s * 1e3:.4g} mm/s: accelerating to that velocity and back "
                f"takes {ramp * 1e3:.4g} mm, and a scan needs a constant-velocity part; "
                f"lengthen the move, lower the velocity, or raise the acceleration or jerk bound"
            )

    @property
    def jerk_time_s(self) -> float:
        """``t_j``, each of the four jerk phases, s."""
        v, a, j = self.velocity_m_s, self.acceleration_m_s2, self.jerk_m_s3
        return a / j if v * j >= a * a else math.sqrt(v / j)

    @property
    def peak_acceleration_m_s2(self) -> float:
        """``J t_j``: the acceleration bound, or ``√(VJ)`` when the move cannot reach it."""
        return self.jerk_m_s3 * self.jerk_time_s

    @property
    def constant_acceleration_time_s(self) -> float:
        """``t_a = V/a_peak − t_j``, each of the two constant-acceleration phases, s (≥ 0)."""
        return max(0.0, self.velocity_m_s / self.peak_acceleration_m_s2 - self.jerk_time_s)

    @property
    def acceleration_time_s(self) -> float:
        """``T_acc = 2 t_j + t_a``, from rest to the scan velocity, s."""
        return 2.0 * self.jerk_time_s + self.constant_acceleration_time_s

    @property
    def scan_time_s(self) -> float:
        """``t_scan = D/V − T_acc``, the constant-velocity part, s."""
        return self.distance_m / self.velocity_m_s - self.acceleration_time_s

    @property
    def move_time_s(self) -> float:
        """``T = 2 T_acc + t_scan = D/V + T_acc``, the whole move, s."""
        return 2.0 * self.acceleration_time_s + self.scan_time_s

    @property
    def scan_interval_s(self) -> tuple[float, float]:
        """``(T_acc, T_acc + t_scan)``: the constant-velocity part, s."""
        return self.acceleration_time_s, self.acceleration_time_s + self.scan_time_s

    def _first_half(self, t: FloatArray) -> tuple[FloatArray, ...]:
        """x, v, a, j for ``0 ≤ t ≤ T/2`` (accelerate, then scan), by the exact polynomials."""
        jm, tj, ta = self.jerk_m_s3, self.jerk_time_s, self.constant_acceleration_time_s
        ap, vel = self.peak_acceleration_m_s2, self.velocity_m_s
        t1, t2, t3 = tj, tj + ta, 2.0 * tj + ta
        # states at the phase boundaries
        v1, x1 = jm * tj**2 / 2.0, jm * tj**3 / 6.0
        v2, x2 = v1 + ap * ta, x1 + v1 * ta + ap * ta**2 / 2.0
        x3 = x2 + v2 * tj + ap * tj**2 / 2.0 - jm * tj**3 / 6.0
        phase = np.searchsorted(np.array([t1, t2, t3]), t, side="right")
        x = np.empty_like(t)
        v = np.empty_like(t)
        a = np.empty_like(t)
        j = np.empty_like(t)
        m = phase == 0  # +J
        tau = t[m]
        j[m], a[m], v[m], x[m] = jm, jm * tau, jm * tau**2 / 2.0, jm * tau**3 / 6.0
        m = phase == 1  # constant acceleration
        tau = t[m] - t1
        j[m], a[m], v[m], x[m] = 0.0, ap, v1 + ap * tau, x1 + v1 * tau + ap * tau**2 / 2.0
        m = phase == 2  # −J
        tau = t[m] - t2
        j[m] = -jm
        a[m] = ap - jm * tau
        v[m] = v2 + ap * tau - jm * tau**2 / 2.0
        x[m] = x2 + v2 * tau + ap * tau**2 / 2.0 - jm * tau**3 / 6.0
        m = phase == 3  # scan
        j[m], a[m], v[m], x[m] = 0.0, 0.0, vel, x3 + vel * (t[m] - t3)
        return x, v, a, j

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Position, velocity, acceleration and jerk at the times ``t`` (s).

        Before 0 the setpoint is at rest at 0, after the move at rest at ``D``.
        The second half mirrors the first, ``x(T − t) = D − x(t)``,
        ``v(T − t) = v(t)``, ``a(T − t) = −a(t)``, ``j(T − t) = j(t)``.

        Parameters
        ----------
        t : array_like
            Times, s.

        Examples
        --------
        >>> p = ScanProfile()
        >>> x, v, a, j = p.evaluate([0.0025, 0.05, p.move_time_s - 0.0025, 1.0])
        >>> [round(float(u), 4) for u in x * 1e6]          # µm
        [1.0417, 850.0, 1998.9583, 2000.0]
        >>> v * 1e3, a, j               # mm/s, m/s², m/s³
        (array([ 1.25, 20.  ,  1.25,  0.  ]), array([ 1.,  0., -1.,  0.]),
         array([400.,   0., 400.,   0.]))
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if not np.all(np.isfinite(tt)):
            raise InputError("times must be finite")
        total = self.move_time_s
        x = np.zeros_like(tt)
        v = np.zeros_like(tt)
        a = np.zeros_like(tt)
        j = np.zeros_like(tt)
        first = (tt >= 0.0) & (tt <= total / 2.0)
        second = (tt > total / 2.0) & (tt < total)
        x[first], v[first], a[first], j[first] = self._first_half(tt[first])
        xm, vm, am, jm = self._first_half(total - tt[second])
        x[second], v[second], a[second], j[second] = self.distance_m - xm, vm, -am, jm
        x[tt >= total] = self.distance_m
        return x, v, a, j

    def sample(self, sample_rate_hz: float) -> Setpoint:
        """The setpoint at ``t_k = k / f_s``, from 0 until ``settle_s`` after the move.

        Parameters
        ----------
        sample_rate_hz : float
            Sample rate f_s, Hz.

        Examples
        --------
        >>> sp = ScanProfile().sample(10e3)
        >>> sp.t.size, float(sp.x[-1]), float(sp.v[sp.scan_mask].min())
        (2151, 0.002, 0.02)
        """
        fs = positive("sample rate (Hz)", sample_rate_hz)
        end = self.move_time_s + self.settle_s
        n = math.ceil(end * fs - 1e-9) + 1
        t = np.arange(n, dtype=float) / fs
        x, v, a, j = self.evaluate(t)
        start, stop = self.scan_interval_s
        return Setpoint(t, x, v, a, j, start, stop, self.move_time_s, fs)

    def to_dict(self) -> dict[str, float]:
        """The bounds and the phase durations, for JSON.

        Examples
        --------
        >>> ScanProfile().to_dict()["scan_time_s"]
        0.085
        """
        out = asdict(self)
        out.update(
            peak_acceleration_m_s2=self.peak_acceleration_m_s2,
            jerk_time_s=self.jerk_time_s,
            constant_acceleration_time_s=self.constant_acceleration_time_s,
            acceleration_time_s=self.acceleration_time_s,
            scan_time_s=self.scan_time_s,
            move_time_s=self.move_time_s,
        )
        return {k: float(v) for k, v in out.items()}


# --------------------------------------------------------------------------- MA and MSD


def moving_average_std(
    signal: ArrayLike, window_samples: int
) -> tuple[FloatArray, FloatArray]:
    r"""Moving average and moving (population) standard deviation over a sliding window.

    For window ``i`` (samples ``i … i + W − 1``, ``i = 0 … N − W``)

    .. math::

        MA_i = \frac{1}{W} \sum_{k=i}^{i+W-1} e_k, \qquad
        MSD_i = \sqrt{\frac{1}{W} \sum_{k=i}^{i+W-1} (e_k - MA_i)^2} .

    Vectorized with cumulative sums, and numerically careful: the signal is cut
    into blocks of ``W`` samples and centred on each block's own mean before
    the (block-restarted) cumulative sums of ``d`` and ``d²`` are taken, so no
    sum grows beyond one block and a large offset never enters a square. A
    window covers the tail ``A`` of one block and the head ``B`` of the next;
    their moments are combined by the pairwise formula of Chan, Golub and
    LeVeque (1979),

    .. math::

        M_2 = M_{2,A} + M_{2,B} + n_A (\bar e_A - MA)^2 + n_B (\bar e_B - MA)^2,

    a sum of non-negative terms. The naive ``mean(e²) − mean(e)²`` loses every
    digit when the offset is ``10⁸`` times the spread; this does not.

    Parameters
    ----------
    signal : array_like, 1-D
        The samples, finite.
    window_samples : int
        ``W``, between 1 and the number of samples.

    Returns
    -------
    ma, msd : ndarray, shape (N − W + 1,)

    Examples
    --------
    >>> ma, msd = moving_average_std([1.0, 3.0, 5.0, 4.0], 2)
    >>> ma, msd
    (array([2. , 4. , 4.5]), array([1. , 1. , 0.5]))
    >>> ma, msd = moving_average_std(1e8 + np.array([0.0, 1.0, 0.0, -1.0] * 2), 4)
    >>> ma - 1e8, msd**2            # exact, despite the offset
    (array([0., 0., 0., 0., 0.]), array([0.5, 0.5, 0.5, 0.5, 0.5]))
    """
    e = np.asarray(signal, dtype=float)
    if e.ndim != 1:
        raise InputError(f"the signal must be one-dimensional, got shape {e.shape}")
    if not np.all(np.isfinite(e)):
        raise InputError("the signal must be finite")
    n = e.size
    if isinstance(window_samples, bool) or not isinstance(window_samples, int | np.integer):
        raise InputError(f"window_samples must be a whole number, got {window_samples!r}")
    w = int(window_samples)
    if not 1 <= w <= n:
        raise InputError(f"window_samples must be between 1 and the {n} samples, got {w}")
    n_blocks = n // w + 1
    padded = np.zeros(n_blocks * w)
    padded[:n] = e
    real = np.zeros(n_blocks * w, dtype=bool)
    real[:n] = True
    blocks = padded.reshape(n_blocks, w)
    counts = real.reshape(n_blocks, w).sum(axis=1)
    centre = np.divide(blocks.sum(axis=1), counts, out=np.zeros(n_blocks), where=counts > 0)
    d = np.where(real.reshape(n_blocks, w), blocks - centre[:, None], 0.0)
    # exclusive prefix sums within each block: p[b, r] = sum of the first r samples of block b
    p1 = np.zeros((n_blocks, w + 1))
    p2 = np.zeros((n_blocks, w + 1))
    p1[:, 1:] = np.cumsum(d, axis=1)
    p2[:, 1:] = np.cumsum(d * d, axis=1)
    b, r = np.divmod(np.arange(n - w + 1), w)
    n_a = (w - r).astype(float)
    n_b = r.astype(float)
    s1_a, s2_a = p1[b, w] - p1[b, r], p2[b, w] - p2[b, r]
    s1_b, s2_b = p1[b + 1, r], p2[b + 1, r]
    # means of the two parts, relative to the first block's centre
    step = centre[b + 1] - centre[b]
    mean_a = s1_a / n_a
    mean_b = np.divide(s1_b, n_b, out=np.zeros_like(s1_b), where=n_b > 0) + step
    shift = (n_a * mean_a + n_b * mean_b) / w
    m2_a = np.maximum(s2_a - s1_a * mean_a, 0.0)
    m2_b = np.maximum(s2_b - s1_b * (mean_b - step), 0.0)
    m2 = m2_a + m2_b + n_a * (mean_a - shift) ** 2 + n_b * (mean_b - shift) ** 2
    return centre[b] + shift, np.sqrt(m2 / w)


# --------------------------------------------------------------------------- the scan test


@dataclass(frozen=True)
class ScanMetrics:
    """The numbers of one scan test, units in the names.

    ``ma_*`` and ``msd_*`` are the largest ``|MA|`` and ``MSD`` over the
    exposure windows lying wholly in the constant-velocity part;
    ``peak_accel_*`` the largest ``|e|`` during the two acceleration phases,
    ``peak_scan_*`` during the constant-velocity part; forces over the whole run.

    Parameters
    ----------
    ma_x_nm, msd_x_nm : float
        Largest |MA| and MSD of e_x over the exposure windows, nm.
    ma_theta_urad, msd_theta_urad : float
        Largest |MA| and MSD of e_θ over the exposure windows, µrad.
    peak_accel_x_error_nm, peak_accel_theta_error_urad : float
        Largest |e_x| (nm) and |e_θ| (µrad) while accelerating.
    peak_scan_x_error_nm, peak_scan_theta_error_urad : float
        Largest |e_x| (nm) and |e_θ| (µrad) at constant velocity.
    peak_force_n : dict of str to float
        Largest |force| of each x motor (``"f_x1"``, ``"f_x2"``), N.
    peak_torque_nm : float
        Largest |τ_y|, N·m.
    peak_feedforward_n : float
        Largest |feedforward force|, N.
    """

    ma_x_nm: float
    msd_x_nm: float
    ma_theta_urad: float
    msd_theta_urad: float
    peak_accel_x_error_nm: float
    peak_accel_theta_error_urad: float
    peak_scan_x_error_nm: float
    peak_scan_theta_error_urad: float
    peak_force_n: dict[str, float]
    peak_torque_nm: float
    peak_feedforward_n: float

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary.

        Examples
        --------
        >>> m = ScanMetrics(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0,
        ...                 {"f_x1": 9.0, "f_x2": 10.0}, 11.0, 12.0)
        >>> m.to_dict()["peak_force_n"]
        {'f_x1': 9.0, 'f_x2': 10.0}
        """
        out = asdict(self)
        out["peak_force_n"] = dict(self.peak_force_n)
        return out


@dataclass(frozen=True)
class ScanResult:
    """One scan test: the setpoint, the loop's signals, the MA/MSD traces and the metrics.

    Attributes
    ----------
    label : str
        The drive's label.
    profile : ScanProfile
    setpoint : Setpoint
    feedforward : {"model", "mass", "none"}
    exposure_window_s : float
        The exposure window actually used, ``W / f_s``, s.
    signals : dict of str to ndarray
        :data:`stagedecouple.loop.closed.LOOP_OUTPUTS` and the feedforward force
        ``f_ff``, SI units, at ``setpoint.t``.
    window_time_s : ndarray
        Centres of the exposure windows inside the scan, s.
    ma_x, msd_x, ma_theta, msd_theta : ndarray
        MA and MSD of ``e_x`` (m) and ``e_θ`` (rad) at ``window_time_s``.
    metrics : ScanMetrics
    """

    label: str
    profile: ScanProfile
    setpoint: Setpoint
    feedforward: Feedforward
    exposure_window_s: float
    signals: dict[str, FloatArray]
    window_time_s: FloatArray
    ma_x: FloatArray
    msd_x: FloatArray
    ma_theta: FloatArray
    msd_theta: FloatArray
    metrics: ScanMetrics

    def to_dict(self) -> dict[str, Any]:
        """The settings and the metrics as a JSON-ready dictionary.

        Examples
        --------
        >>> from stagedecouple.drive.drives import ExactDecoupling
        >>> r = scan_test(StageParameters(), ExactDecoupling())
        >>> d = r.to_dict()
        >>> d["drive"], d["feedforward"], d["exposure_window_s"], d["msd_theta_urad"] < 1e-3
        ('exact', 'model', 0.01, True)
        """
        return {
            "drive": self.label,
            "feedforward": self.feedforward,
            "sample_rate_hz": self.setpoint.sample_rate_hz,
            "exposure_window_s": self.exposure_window_s,
            "scan_interval_s": [self.setpoint.scan_start_s, self.setpoint.scan_end_s],
            "profile": self.profile.to_dict(),
            **self.metrics.to_dict(),
        }

    def to_rows(self) -> tuple[list[str], FloatArray]:
        """Column names (with units) and the samples, for CSV: setpoint, then signals."""
        sp = self.setpoint
        names = ["time_s", "x_ref_m", "v_ref_m_per_s", "a_ref_m_per_s2"]
        names += [f"{k}_{_SIGNAL_UNITS[k]}" for k in self.signals]
        data = np.column_stack([sp.t, sp.x, sp.v, sp.a, *self.signals.values()])
        return names, data


def _feedforward_mode(feedforward: bool | str) -> Feedforward:
    if feedforward is True:
        return "model"
    if feedforward is False:
        return "none"
    for mode in FEEDFORWARD_MODES:
        if feedforward == mode:
            return mode
    raise InputError(
        f"feedforward must be True, False, 'model', 'mass' or 'none', got {feedforward!r}"
    )


def feedforward_force(
    params: StageParameters, profile: ScanProfile, t: ArrayLike, feedforward: bool | str = True
) -> FloatArray:
    """The feedforward force ``f_ff`` (N) of a profile at the times ``t`` (s).

    ``"model"`` (or ``True``): ``M_t a + C_x1 v + K_x1 x``, the inverse of the
    nominal x model (:func:`stagedecouple.loop.design.nominal_axis_models`);
    ``"mass"``: ``M_t a`` with ``M_t = M_x1 + M_x2``; ``"none"`` (or ``False``): 0.

    Parameters
    ----------
    params : StageParameters
        The stage model the gains come from, SI units.
    profile : ScanProfile
        The move.
    t : array_like
        Times, s.
    feedforward : bool or {"model", "mass", "none"}, optional
        The feedforward mode (default ``True``, ``"model"``).

    Examples
    --------
    >>> prof, p = ScanProfile(), StageParameters()
    >>> t = np.linspace(0.0, prof.move_time_s, 1001)
    >>> round(float(feedforward_force(p, prof, t, "mass").max()), 3)
    10.754
    >>> round(float(feedforward_force(p, prof, [1.0])[0]), 3)   # 22 N of spring at 2 mm
    22.0
    """
    mode = _feedforward_mode(feedforward)
    x, v, a, _ = profile.evaluate(t)
    if mode == "none":
        return np.zeros_like(x)
    x_axis, _ = nominal_axis_models(params)
    force = x_axis.inertia * a
    if mode == "model":
        force = force + x_axis.damping * v + x_axis.stiffness * x
    return np.asarray(force / x_axis.gain, dtype=float)


def _window_samples(exposure_window_s: float, setpoint: Setpoint) -> int:
    window = positive("exposure_window_s", exposure_window_s)
    fs = setpoint.sample_rate_hz
    w = round(window * fs)
    if w < 2:
        raise InputError(
            f"exposure window {window:g} s is shorter than two samples at {fs:g} Hz"
        )
    scan_s = setpoint.scan_end_s - setpoint.scan_start_s
    available = int(np.count_nonzero(setpoint.scan_mask))
    if window > scan_s or w > available:
        raise InputError(
            f"exposure window {window:g} s is longer than the constant-velocity part of the "
            f"scan ({scan_s:.6g} s); shorten the window or lengthen the scan"
        )
    return int(w)


def scan_test(
    params: StageParameters,
    drive: Drive,
    *,
    profile: ScanProfile | None = None,
    loop: LoopSettings = LoopSettings(),
    feedforward: bool | Feedforward = True,
    exposure_window_s: float = DEFAULT_EXPOSURE_WINDOW_S,
    controllers: tuple[RationalController, RationalController] | None = None,
    feedforward_params: StageParameters | None = None,
    effects: PlantEffects | None = None,
) -> ScanResult:
    """Run the scan test: the sampled loop of Fig. 9 follows a scan with feedforward.

    ``x_ref = x(t)`` of the profile, ``θ_ref = 0``, and the feedforward force
    (:func:`feedforward_force`) at ``d_fx``, so the drive splits it like the
    feedback force; the loop starts at rest.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant).
    drive : Drive
        The thrust distribution.
    profile : ScanProfile, optional
        The move; :class:`ScanProfile` ``()`` by default.
    loop : LoopSettings
        The sampled loop: its rate (Hz), the pole frequency (Hz) and nominal model
        of the default controllers, and the computation delay between controller and
        plant (samples; the feedforward, computed by the target too, is delayed with
        the controller's output).
    feedforward : bool or {"model", "mass", "none"}
        ``True`` means ``"model"``, ``False`` ``"none"``.
    exposure_window_s : float
        Length of the sliding exposure window, s (rounded to whole samples).
    controllers : (c1, c2), optional
        As for :func:`stagedecouple.loop.closed.closed_loop`; pole assignment at the
        loop's ``pole_hz`` by default.
    feedforward_params : StageParameters, optional
        The stage model the feedforward gains are taken from; ``params`` by default.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Raises
    ------
    InputError
        An unstable loop, an exposure window longer than the constant-velocity
        part or shorter than two samples, a bad feedforward mode, or a continuous loop.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> r = scan_test(StageParameters(), FixedHeight("cor"))
    >>> m = r.metrics
    >>> round(m.ma_theta_urad), round(m.peak_accel_theta_error_urad), round(m.ma_x_nm)
    (158, 193, 3053)
    """
    prof = profile if profile is not None else ScanProfile()
    mode = _feedforward_mode(feedforward)
    if loop.sample_rate_hz is None:
        raise InputError("the scan test runs the sampled loop (give a sample rate)")
    setpoint = prof.sample(loop.sample_rate_hz)
    w = _window_samples(exposure_window_s, setpoint)
    closed = closed_loop(params, drive, controllers=controllers, loop=loop, effects=effects)
    stability = closed.stability()
    if not stability.stable:
        raise InputError(f"cannot run the scan test: the closed loop is {stability.describe()}")
    # half a sample ahead, against the zero-order hold's delay (see the module docstring)
    f_ff = feedforward_force(feedforward_params or params, prof,
                             setpoint.t + 0.5 / setpoint.sample_rate_hz, mode)
    inputs = np.zeros((len(DISTURBED_INPUTS), setpoint.t.size))
    inputs[DISTURBED_INPUTS.index("x_ref")] = setpoint.x
    inputs[DISTURBED_INPUTS.index("d_fx")] = f_ff
    out = simulate(closed.disturbed, inputs)
    signals = {name: out[k] for k, name in enumerate(LOOP_OUTPUTS)}
    signals["f_ff"] = f_ff

    scan = np.flatnonzero(setpoint.scan_mask)
    first, last = int(scan[0]), int(scan[-1])
    e_x = signals["e_x"][first:last + 1]
    e_t = signals["e_theta"][first:last + 1]
    ma_x, msd_x = moving_average_std(e_x, w)
    ma_t, msd_t = moving_average_std(e_t, w)
    window_time = setpoint.t[first:last - w + 2] + (w - 1) / (2.0 * setpoint.sample_rate_hz)
    accel = setpoint.acceleration_mask

    def peak(x: FloatArray) -> float:
        return float(np.max(np.abs(x))) if x.size else 0.0

    metrics = ScanMetrics(
        ma_x_nm=peak(ma_x) * 1e9,
        msd_x_nm=float(msd_x.max()) * 1e9,
        ma_theta_urad=peak(ma_t) * 1e6,
        msd_theta_urad=float(msd_t.max()) * 1e6,
        peak_accel_x_error_nm=peak(signals["e_x"][accel]) * 1e9,
        peak_accel_theta_error_urad=peak(signals["e_theta"][accel]) * 1e6,
        peak_scan_x_error_nm=peak(e_x) * 1e9,
        peak_scan_theta_error_urad=peak(e_t) * 1e6,
        peak_force_n={k: peak(signals[k]) for k in ("f_x1", "f_x2")},
        peak_torque_nm=peak(signals["tau_y"]),
        peak_feedforward_n=peak(f_ff),
    )
    return ScanResult(
        label=design_label(drive, params), profile=prof, setpoint=setpoint, feedforward=mode,
        exposure_window_s=w / setpoint.sample_rate_hz, signals=signals,
        window_time_s=window_time, ma_x=ma_x, msd_x=msd_x, ma_theta=ma_t, msd_theta=msd_t,
        metrics=metrics,
    )


def scan_tests(
    params: StageParameters,
    drives: Sequence[Drive],
    *,
    profile: ScanProfile | None = None,
    loop: LoopSettings = LoopSettings(),
    feedforward: bool | Feedforward = True,
    exposure_window_s: float = DEFAULT_EXPOSURE_WINDOW_S,
    controllers: tuple[RationalController, RationalController] | None = None,
    feedforward_params: StageParameters | None = None,
    effects: PlantEffects | None = None,
) -> list[ScanResult]:
    """:func:`scan_test` for several drives with the same move and settings.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant), SI units.
    drives : sequence of Drive
        The thrust distributions, one test each.
    profile : ScanProfile, optional
        The move; :class:`ScanProfile` ``()`` by default.
    loop : LoopSettings
        The sampled loop (rate, default controllers, delay), as for :func:`scan_test`.
    feedforward : bool or {"model", "mass", "none"}, optional
        ``True`` (default) means ``"model"``, ``False`` ``"none"``.
    exposure_window_s : float, optional
        Length of the sliding exposure window, s (default 10 ms).
    controllers : (c1, c2), optional
        As for :func:`stagedecouple.loop.closed.closed_loop`; pole assignment at the
        loop's ``pole_hz`` by default.
    feedforward_params : StageParameters, optional
        The stage model the feedforward gains are taken from; ``params`` by default.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> rs = scan_tests(StageParameters(), [FixedHeight("cor"), Hybrid()])
    >>> [r.label for r in rs]
    ['CoR', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)']
    """
    if not drives:
        raise InputError("give at least one drive for the scan test")
    return [
        scan_test(params, d, profile=profile, loop=loop, feedforward=feedforward,
                  exposure_window_s=exposure_window_s, controllers=controllers,
                  feedforward_params=feedforward_params, effects=effects)
        for d in drives
    ]

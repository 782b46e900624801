r"""Online estimation of the coupling the drive must cancel: the CoG from the motion itself.

What a real controller has: the force commands (f_x1*, f_x2*, τ_y*, applied
through the zero-order hold) and the two sensors (x_m, θ_y); no acceleration
sensor. The regression is the model's own equations (:mod:`stagedecouple.model.plant`),
written in the measured coordinates, ``x_g1 = x_m − L_m θ_y``:

**pitch** (row 2 of ``M q̈ + C q̇ + K q = B u``)

    τ_y = μ ẍ_m + J' θ̈ + C_y θ̇ + K_net θ − L_fx2 f_x − Δ f_x1,

with ``μ = M_x2 L_g2``, ``J' = J_y + M_x2 L_g2² − μ L_m``, ``K_net = K_y − M_x2 g L_g2``,
``f_x = f_x1 + f_x2`` and ``Δ = L_fx1 − L_fx2`` (``L_fx1 f_x1 + L_fx2 f_x2 = L_fx2 f_x + Δ f_x1``);

**x** (row 1)

    f_x = M_t ẍ_m + (μ − M_t L_m) θ̈ + C_x1 ẋ_m − C_x1 L_m θ̇ + K_x1 x_m − K_x1 L_m θ,

with ``M_t = M_x1 + M_x2``. Both are linear in their six coefficients
(:data:`PITCH_COEFFICIENTS`, :data:`X_COEFFICIENTS`), and exact in continuous time.

What is estimated, and why
--------------------------
The drive needs, in the *ratio* the controller commands, the CoR (``a_r``) and
the CoG (``a_g``) of the true stage: ``a_r = −L_fx2/Δ`` and
``a_g = (L_g2 − L_fx2)/Δ``. The pitch equation gives μ and the two motor heights
(through ``L_fx2`` and ``Δ``: the two motors' forces are independent regressors
because the hybrid's split is frequency dependent; under a *fixed* split
``f_x1 = a f_x`` they are collinear and only ``L_fx2 + a Δ`` is seen). The x
equation gives ``M_t``, ``C_x1``, ``K_x1``. As in :mod:`stagedecouple.experiment.identify`,
the stage's mass and its CoG height are seen only through ``μ = M_x2 L_g2``
(and the mass matrix through ``M_t``, ``μ`` and ``J_y + M_x2 L_g2²``): the split of
``M_t`` into ``M_x1`` and ``M_x2`` is not identifiable, so one mass must be given.
We take the small one, ``M_x1`` (the air bearing, 1.4 % of ``M_t``), from the
model: ``M_x2 = M_t − M_x1`` and ``L_g2 = μ / M_x2``; a 10 % error in ``M_x1``
costs 0.15 % in ``L_g2``. (Giving ``M_x2`` instead, weighed on a scale, would
carry the scale's error into ``L_g2`` one for one.) The cutoff follows from
``M_x1``, ``M_x2``, ``C_x1``, ``K_x1`` (:func:`stagedecouple.model.plant.break_frequency_of`).

Band limits and the motion between samples
-------------------------------------------
ẍ_m and θ̈ are not measured: every signal passes one state-variable filter
``F(s) = λⁿ/(s + λ)ⁿ`` (order ``n = 4`` ≥ 2 + 2, so ``s² F`` is proper and
rolls off), and the equations hold for the filtered signals. ``F`` is the band
limit: above ``λ`` (30 Hz by default, just above the loop's 20 Hz poles) the
sensor noise is cut at 80 dB/decade (:mod:`stagedecouple.studies.band_filter`).
The commands are held, so they are filtered exactly. The sensors are samples of a
continuous motion: taken linear between samples they leave a bias of 1e-5
relative on L_g2 at 10 kHz (``O((ωT)²)``), so the motion between samples is put
back from the model the estimator has learnt so far
(:func:`~stagedecouple.studies.band_filter.intersample_correction`), and once
more from the estimate the corrected window gives (``refinements``): noiseless,
one 100 µm step at 10 kHz gives the true L_g2 to about 1e-9.

Recursion
---------
Least squares with exponential forgetting, in information form: every window
(one move) adds ``Σ_k λ_s^(K−1−k) φ_k φ_kᵀ`` to the information, whose old part
is multiplied by ``λ_s^K``; this is exactly the sample-by-sample RLS with
forgetting factor ``λ_s`` (:func:`rls_step` is that recursion, and the tests
compare them), evaluated a window at a time. The prior (the nominal model,
weight ``prior_weight``) is never forgotten, so the information stays positive
definite and the estimate bounded; a window whose filtered force command is
below ``min_excitation`` of the nominal scale (a stage at rest: noise only) is
not used at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import integer, positive
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.effects import NO_EFFECTS, PlantEffects, effects_plant
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, stacked
from stagedecouple.model.plant import (
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    break_frequency_of,
    plant_system,
)
from stagedecouple.studies.band_filter import (
    BandLimit,
    filter_bank,
    intersample_correction,
    lagged_filter_bank,
)

__all__ = [
    "CABLE_COEFFICIENTS",
    "PITCH_COEFFICIENTS",
    "X_COEFFICIENTS",
    "CoGEstimate",
    "CoGEstimator",
    "EstimatedEffects",
    "EstimatorSettings",
    "RLSState",
    "Regression",
    "estimated_plant",
    "estimated_stage",
    "long_run_score",
    "regressors",
    "rls_init",
    "rls_step",
    "rls_update",
    "true_coefficients",
]

PITCH_COEFFICIENTS = ("mu", "J_prime", "C_y", "K_net", "L_fx2", "Delta")
"""The pitch equation's unknowns: M_x2 L_g2, J_y + M_x2 L_g2² − μ L_m, C_y, K_y − M_x2 g L_g2,
L_fx2, L_fx1 − L_fx2."""

CABLE_COEFFICIENTS = ("c_h", "k_h")
"""With a cable (:class:`EstimatedEffects`), the pitch row's two more unknowns after
:data:`PITCH_COEFFICIENTS`: the ẋ_m and x_m terms ``c h`` and ``k h``."""

CABLE_PRIOR = 0.01
"""The cable terms' prior (their normalization), relative to ``C_x1`` and ``K_x1`` times 1 m:
of a typical size (2 kN/m at 50 mm is ``k h`` = 100 N, the prior 110 N), so the information
stays well scaled; its weight (``prior_weight``) makes its pull negligible."""

X_COEFFICIENTS = ("M_t", "b_theta", "C_x1", "c_theta", "K_x1", "k_theta")
"""The x equation's unknowns: M_x1 + M_x2, μ − M_t L_m, C_x1, −C_x1 L_m, K_x1, −K_x1 L_m."""

ERROR_LAGS = 3.0
"""The equation error's correlation length, in ``n/λ`` (:meth:`EstimatorSettings.error_lags`)."""

REFINE_BELOW = 1e-3
"""A window's model this close to the one its correction used (the largest relative change
of the plant's A and B) changes the correction by about 1e-3 of itself: it is not redone."""

FIT_FLOOR_RELATIVE = 1e-4
"""The smallest noise floor of an equation, relative to its left side's RMS: without
sensor noise the model's own equation error (the motion between samples, the prior's
pull) is far below it (about 1e-8)."""

SIMPLE_ENOUGH = 0.5
"""A structure whose window error is below half its noise floor fits as well as any: the
simplest such is taken (noiseless, more effects only fit the floor's 1e-4 closer)."""

_NOISE_IMPULSE_S = 0.1
# The rows of the stacked sensors and commands (:func:`_stacked`), resolved by name once.
_X, _THETA = PLANT_OUTPUTS.index("x_m"), PLANT_OUTPUTS.index("theta_y")
_F1, _F2, _TAU = (PLANT_INPUTS.index(name) for name in ("f_x1", "f_x2", "tau_y"))
"""The length of the band limit's impulse responses the noise floor is formed from, s."""


Intersample = Literal["model", "linear"]
"""How the sensors are taken between samples: the learnt model's motion, or linear."""


def true_coefficients(params: StageParameters, effects: PlantEffects | None = None
                      ) -> tuple[FloatArray, FloatArray]:
    """The coefficients of the pitch and x regressions of a stage (what noiseless data gives).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    effects : PlantEffects, optional
        With a cable (stiffness k, damping c at the height h), the pitch row has the
        :data:`CABLE_COEFFICIENTS` ``c h``, ``k h`` too (eight coefficients), and the
        cable's ``c`` and ``k`` add to the x row's damping and stiffness terms.

    Examples
    --------
    >>> pitch, x = true_coefficients(StageParameters())
    >>> round(float(pitch[0]), 4), round(float(x[0]), 3)      # M_x2 L_g2, M_t
    (-0.2703, 5.377)
    >>> cable = PlantEffects(cable_stiffness_n_per_m=2000.0, cable_height_m=0.05)
    >>> pitch, x = true_coefficients(StageParameters(), cable)
    >>> round(float(pitch[7]), 3), round(float(x[4]), 1)       # k h, K_x1 + k
    (100.0, 13000.0)
    """
    p = params
    mu = p.M_x2 * p.L_g2
    mt = p.total_mass
    e = effects or NO_EFFECTS
    k, c, h = e.cable_stiffness_n_per_m, e.cable_damping_n_s_per_m, e.cable_height_m
    c_x, k_x = p.C_x1 + c, p.K_x1 + k
    pitch = np.array([mu, p.J_y + p.M_x2 * p.L_g2**2 - mu * p.L_m,
                      p.C_y + c * h**2 - c * h * p.L_m,
                      p.pitch_stiffness + k * h**2 - k * h * p.L_m,
                      p.L_fx2, p.L_fx1 - p.L_fx2])
    if k != 0.0 or c != 0.0:
        pitch = np.append(pitch, [c * h, k * h])
    x = np.array([mt, mu - mt * p.L_m, c_x, c * h - c_x * p.L_m, k_x, k * h - k_x * p.L_m])
    return pitch, x


@dataclass(frozen=True)
class EstimatedEffects:
    """The effects beyond the model the estimator's regression takes (its structure).

    Found by the estimator itself when the model does not fit a window
    (:meth:`CoGEstimator.update`), the same for a whole stack of estimators.

    Parameters
    ----------
    cable : bool
        A stiffness and damping from ground at a height: the pitch row's
        :data:`CABLE_COEFFICIENTS`. Its ``x_m`` and ``ẋ_m`` terms with the x row's
        make ``f_x`` a combination of the regressors, so the pitch row's ``−L_fx2 f_x``
        is exactly collinear with them: ``L_fx2`` is taken from the model, and every
        height is then seen relative to it (only differences of heights and the
        motion are identifiable, which is what the drive needs).
    lag_hz : float or None
        A first-order lag on every command, Hz: the commands are filtered through it
        (:func:`~stagedecouple.studies.band_filter.lagged_filter_bank`).
    delay_samples : int
        Whole samples by which the sensors lag the commands (a sensor delay).

    Examples
    --------
    >>> EstimatedEffects().none, EstimatedEffects(cable=True, delay_samples=1).describe()
    (True, 'a cable, a delay of 1 sample')
    """

    _: KW_ONLY
    cable: bool = False
    lag_hz: float | None = None
    delay_samples: int = 0

    @property
    def none(self) -> bool:
        """True when the regression is the model's own."""
        return self == EstimatedEffects()

    def describe(self) -> str:
        """The effects in words (``"none"`` without any).

        Examples
        --------
        >>> EstimatedEffects(lag_hz=151.2).describe()
        'an actuator lag at 151 Hz'
        """
        words = (["a cable"] if self.cable else []) + (
            [f"an actuator lag at {self.lag_hz:.3g} Hz"] if self.lag_hz is not None else []) + (
            [f"a delay of {self.delay_samples} sample{'s' if self.delay_samples > 1 else ''}"]
            if self.delay_samples else [])
        return ", ".join(words) or "none"


@dataclass(frozen=True)
class EstimatorSettings:
    """The band limit and the recursion of the estimator.

    Parameters
    ----------
    filter_hz : float
        λ/2π of the state-variable filter ``F(s) = λⁿ/(s + λ)ⁿ``, Hz.
    filter_order : int
        n, at least 3 (``s² F`` must be strictly proper).
    forgetting : float
        The weight, in (0, 1], that one move's worth of data keeps after the next
        move: the per-sample factor is ``forgetting ** (1 / samples of a move)``.
    move_samples : int
        The samples of one move for the per-sample forgetting factor.
    prior_weight : float
        Weight of the nominal model, in samples of normalized data (never forgotten).
        It keeps the information positive definite; it also pulls the estimate
        towards the nominal model, by ``1.5 · prior_weight`` relative on L_g2
        after one step move (measured: the pull is linear in the weight), hence 1e-9.
    intersample : {"model", "linear"}
        The sensors between samples: the motion of the model learnt so far
        (:func:`~stagedecouple.studies.band_filter.intersample_correction`), or
        linear (the first-order hold alone, a bias of ``O((ωT)²)``).
    refinements : int
        How many times, at most, a window's correction is recomputed from the
        estimate the window itself gives (0 to 3; with ``intersample="model"``);
        not when that estimate's model is within :data:`REFINE_BELOW` of the one
        the correction used.
    min_excitation : float
        A window is used only if the RMS of its filtered f_x exceeds this fraction
        of ``force_scale_n``.
    force_scale_n, torque_scale_nm : float
        The scales the two equations are divided by (a nominal step move's RMS), N and N·m.
    change_threshold : float
        A window whose a-priori equation error (RMS, relative to its left side's RMS,
        either equation) exceeds this is taken as a change of the stage (a payload).
    change_floor : float
        A change is detected only where that a-priori error is also above this many
        times the error the window's sensor noise leaves (:meth:`CoGEstimator.noise_floor`):
        without it, noise 100x the virtual experiment's took every move for a change.
    change_discount : float
        The factor on the old data's weight after a detected change. 1e-4: with
        1e-2 the old moves still outweighed the first new step move in its least
        excited direction (the payload scenario's first estimate after the change
        was 5 mm off, and 0.13 mm with 1e-4).
    estimate_effects : bool
        Whether a window the model does not fit (``fit_ratio`` above
        ``effect_threshold``) makes a single estimator search the effects it can
        estimate (:class:`EstimatedEffects`: a cable, an actuator lag, a delay) and
        start again with the ones that fit.
    effect_threshold : float
        The fit ratio above which the effects are searched, and at most which the
        window must fit with them.
    max_delay : int
        The largest delay searched, samples.
    lag_range_hz : (float, float)
        The actuator lags searched, Hz.
    max_condition : float
        The largest condition number of a window's information (normalized
        coefficients) for the effects found to be taken: above it they are not
        identifiable from the motion, and the model stays invalid.
    """

    _: KW_ONLY
    filter_hz: float = 30.0
    filter_order: int = 4
    forgetting: float = 0.5
    move_samples: int = 4001
    prior_weight: float = 1e-9
    intersample: Intersample = "model"
    refinements: int = 1
    min_excitation: float = 0.01
    force_scale_n: float = 2.0
    torque_scale_nm: float = 0.01
    change_threshold: float = 0.05
    change_floor: float = 2.0
    change_discount: float = 1e-4
    estimate_effects: bool = True
    effect_threshold: float = 3.0
    max_delay: int = 3
    lag_range_hz: tuple[float, float] = (20.0, 2000.0)
    max_condition: float = 1e10

    def __post_init__(self) -> None:
        positive("filter_hz", self.filter_hz)
        integer("filter_order", self.filter_order, low=3, high=8)
        if not 0.0 < self.forgetting <= 1.0:
            raise InputError(f"forgetting must be in (0, 1], got {self.forgetting!r}")
        integer("move_samples", self.move_samples, low=1, high=10**9)
        positive("prior_weight", self.prior_weight)
        if self.intersample not in ("model", "linear"):
            raise InputError(f"intersample must be 'model' or 'linear', got {self.intersample!r}")
        integer("refinements", self.refinements, low=0, high=3)
        if not 0.0 <= self.min_excitation < 1.0:
            raise InputError(f"min_excitation must be in [0, 1), got {self.min_excitation!r}")
        positive("force_scale_n", self.force_scale_n)
        positive("torque_scale_nm", self.torque_scale_nm)
        positive("change_floor", self.change_floor)
        positive("effect_threshold", self.effect_threshold)
        integer("max_delay", self.max_delay, low=0, high=100)
        lo, hi = self.lag_range_hz
        if not 0.0 < lo < hi < math.inf:
            raise InputError(f"lag_range_hz must be two increasing positive numbers, got "
                             f"{self.lag_range_hz!r}")
        positive("max_condition", self.max_condition)

    @property
    def band(self) -> BandLimit:
        """The state-variable filter."""
        return BandLimit(self.filter_hz, self.filter_order)

    def error_lags(self, dt: float) -> int:
        """The equation error's correlation length, samples: ``ERROR_LAGS · n / (λ T)``.

        The error is sensor noise through the band limit, whose impulse response
        lasts a few ``n/λ``; the standard errors take it into account
        (:meth:`RLSState.covariance`).

        Parameters
        ----------
        dt : float
            The sample time, s.

        Examples
        --------
        >>> EstimatorSettings().error_lags(1e-4)
        637
        """
        return max(1, math.ceil(ERROR_LAGS * self.filter_order / (self.band.rate * dt)))

    @property
    def sample_forgetting(self) -> float:
        """λ_s, the forgetting factor of one sample."""
        return float(self.forgetting ** (1.0 / self.move_samples))


@dataclass(frozen=True)
class Regression:
    """The two regressions of one window: ``y ≈ φ c`` (rows are samples).

    Parameters
    ----------
    pitch_phi : ndarray, shape (..., K, 6)
        Regressors of the pitch equation (coefficients :data:`PITCH_COEFFICIENTS`).
    pitch_y : ndarray, shape (..., K)
        Its left side, the filtered τ_y, N·m.
    x_phi : ndarray, shape (..., K, 6)
        Regressors of the x equation (coefficients :data:`X_COEFFICIENTS`).
    x_y : ndarray, shape (..., K)
        Its left side, the filtered f_x, N.
    """

    pitch_phi: FloatArray
    pitch_y: FloatArray
    x_phi: FloatArray
    x_y: FloatArray


def regressors(x_m: ArrayLike, theta: ArrayLike, f_x1: ArrayLike, f_x2: ArrayLike,
               tau: ArrayLike, dt: float, settings: EstimatorSettings,
               *,
               model: StateSpace | None = None, effects: EstimatedEffects | None = None,
               l_fx2: float = 0.0) -> Regression:
    """The filtered regressions of the module docstring from the signals a controller has.

    Parameters
    ----------
    x_m, theta : array_like, shape (..., K)
        The measured x (m) and θ_y (rad), deviations from the rest before the window.
    f_x1, f_x2, tau : array_like, shape (..., K)
        The commands, N, N, N·m (held by the zero-order hold).
    dt : float
        The sample time, s.
    settings : EstimatorSettings
        The band limit.
    model : StateSpace, optional
        The continuous plant (:func:`~stagedecouple.model.plant.plant_system`, batch
        shape ``(...)``) whose motion between samples corrects the sensors'
        first-order hold; without it the sensors are taken linear between samples.
    effects : EstimatedEffects, optional
        The effects the regression takes (a cable: eight pitch coefficients, the
        ``L_fx2`` column zero and ``l_fx2 f_x`` on the left side; a lag, a delay: the
        commands through them).
    l_fx2 : float
        The motor height taken from the model with a cable, m.

    Examples
    --------
    >>> k = np.arange(4001) * 1e-4
    >>> r = regressors(*(np.sin(40 * k) * s for s in (1e-4, 1e-5, 1.0, 1.0, 0.1)), 1e-4,
    ...                EstimatorSettings())
    >>> r.pitch_phi.shape, r.x_y.shape
    ((4001, 6), (4001,))
    """
    fx = effects or EstimatedEffects()
    measured, held = _stacked(x_m, theta, f_x1, f_x2, tau)
    sensors = filter_bank(measured, dt, settings.band, "foh")
    commands = _filtered_commands(held, dt, settings.band, fx)
    if model is not None:
        sensors = sensors + intersample_correction(model, measured,
                                                   _delayed(held, fx.delay_samples), dt,
                                                   settings.band)
    return _regression(sensors, commands, fx.cable, l_fx2)


def _delayed(held: FloatArray, samples: int) -> FloatArray:
    """The commands ``samples`` late (zero before the window): what the sensors answer."""
    if samples == 0:
        return held
    out = np.zeros_like(held)
    out[..., samples:] = held[..., :-samples]
    return out


def _filtered_commands(held: FloatArray, dt: float, band: BandLimit,
                       effects: EstimatedEffects) -> FloatArray:
    """The held commands through the delay and the lag of ``effects``, filtered."""
    late = _delayed(held, effects.delay_samples)
    if effects.lag_hz is None:
        return filter_bank(late, dt, band, "zoh")
    return lagged_filter_bank(late, dt, band, effects.lag_hz)


def _stacked(x_m: ArrayLike, theta: ArrayLike, f_x1: ArrayLike, f_x2: ArrayLike,
             tau: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The sensors ``[..., 2, K]`` (:data:`PLANT_OUTPUTS`) and the commands ``[..., 3, K]``
    (:data:`PLANT_INPUTS`), of one batch shape."""
    given = {"x_m": x_m, "theta_y": theta, "f_x1": f_x1, "f_x2": f_x2, "tau_y": tau}
    names = (*PLANT_OUTPUTS, *PLANT_INPUTS)
    signals = np.broadcast_arrays(*(np.asarray(given[name], dtype=float) for name in names))
    p = len(PLANT_OUTPUTS)
    return np.stack(signals[:p], axis=-2), np.stack(signals[p:], axis=-2)


def _regression(sensors: FloatArray, commands: FloatArray, cable: bool = False,
                l_fx2: float = 0.0) -> Regression:
    """The two regressions from the filtered sensors and commands (their batches broadcast);
    with a cable the pitch row's eight columns, ``L_fx2`` given."""
    batch = np.broadcast_shapes(sensors.shape[:-3], commands.shape[:-3])
    sensors = np.broadcast_to(sensors, (*batch, *sensors.shape[-3:]))
    commands = np.broadcast_to(commands, (*batch, *commands.shape[-3:]))
    sx, st = sensors[..., _X, :, :], sensors[..., _THETA, :, :]
    f1, f2, ft = commands[..., _F1, 0, :], commands[..., _F2, 0, :], commands[..., _TAU, 0, :]
    fx = f1 + f2
    if cable:
        pitch_phi = np.stack([sx[..., 2, :], st[..., 2, :], st[..., 1, :], st[..., 0, :],
                              np.zeros_like(fx), -f1, sx[..., 1, :], sx[..., 0, :]], axis=-1)
        x_phi = np.stack([sx[..., 2, :], st[..., 2, :], sx[..., 1, :], st[..., 1, :],
                          sx[..., 0, :], st[..., 0, :]], axis=-1)
        return Regression(pitch_phi, ft + l_fx2 * fx, x_phi, fx)
    pitch_phi = np.stack([sx[..., 2, :], st[..., 2, :], st[..., 1, :], st[..., 0, :], -fx, -f1],
                         axis=-1)
    x_phi = np.stack([sx[..., 2, :], st[..., 2, :], sx[..., 1, :], st[..., 1, :], sx[..., 0, :],
                      st[..., 0, :]], axis=-1)
    return Regression(pitch_phi, ft, x_phi, fx)


@dataclass(frozen=True)
class RLSState:
    """Least squares with forgetting in information form, for a stack of estimators.

    Coefficients are normalized, ``c = θ / θ₀`` (1 at the prior ``θ₀``), and the
    equation is divided by a fixed scale, so the information is dimensionless.

    Parameters
    ----------
    prior : ndarray, shape (p,)
        θ₀, the nominal coefficients (the normalization; never zero).
    scale : float
        The scale the equation is divided by (its left side's unit).
    information : ndarray, shape (..., p, p)
        ``R = Σ w φ̃ φ̃ᵀ`` plus the prior's ``prior_weight · I``.
    moment : ndarray, shape (..., p)
        ``Σ w φ̃ y`` plus the prior's ``prior_weight · 1``.
    score : ndarray, shape (..., p, p)
        ``S``, the long-run covariance of the score ``Σ w φ̃ e`` (e the equation
        error after each window; correlated over ``lags`` samples, see
        :func:`rls_update`): the estimate's covariance is ``R⁻¹ S R⁻¹``.
    prior_weight : float
        The prior's weight, in samples of normalized data (never forgotten).
    """

    prior: FloatArray
    scale: float
    information: FloatArray
    moment: FloatArray
    score: FloatArray
    prior_weight: float = 1.0

    @property
    def coefficients(self) -> FloatArray:
        """θ̂ = θ₀ ⊙ R⁻¹ r, ``[..., p]``."""
        c = np.linalg.solve(self.information, self.moment[..., None])[..., 0]
        return np.asarray(c * self.prior, dtype=float)

    def covariance(self) -> FloatArray:
        """The covariance of θ̂, the sandwich ``R⁻¹ S R⁻¹`` scaled to θ's units, ``[..., p, p]``.

        With the equation error correlated (filtered noise), ``σ² R⁻¹`` is too
        small by about the error's correlation length (6.5–10× below the spread
        of the estimates over noise draws); the sandwich is 1.6–1.9× below it
        (tests/test_cog_estimator.py), because the residual is that of the
        estimate fitted to the same smooth window.
        """
        inv = np.linalg.inv(self.information)
        out = inv @ self.score @ inv * np.outer(self.prior, self.prior)
        return np.asarray(out, dtype=float)


def long_run_score(g: ArrayLike, lags: int) -> FloatArray:
    """``Σ_k Σ_l κ(k − l) g_k g_lᵀ`` with the Bartlett window ``κ = 1 − |k − l|/(lags + 1)``.

    The Newey–West estimate of the covariance of ``Σ_k g_k`` when the terms are
    correlated over about ``lags`` samples. Evaluated as overlapping batch
    means: every run of ``lags + 1`` consecutive terms (the window sliding over
    zeros at both ends) is summed, and a pair of terms ``|k − l|`` apart lies in
    ``lags + 1 − |k − l|`` of those runs, so ``Σ_t B_t B_tᵀ / (lags + 1)`` is the
    Bartlett sum exactly, positive semidefinite by construction, in one matrix
    product.

    Parameters
    ----------
    g : array_like, shape (..., K, p)
        The terms (for least squares, regressor times residual).
    lags : int
        The largest lag with weight, samples (0: the terms are taken independent).

    Examples
    --------
    >>> g = np.ones((4, 1))
    >>> float(long_run_score(g, 0)[0, 0]), float(long_run_score(g, 1)[0, 0])   # 4, 4 + 2·3·½
    (4.0, 7.0)
    """
    terms = np.asarray(g, dtype=float)
    pad = np.zeros((*terms.shape[:-2], lags, terms.shape[-1]))
    running = np.cumsum(np.concatenate([pad, terms, pad], axis=-2), axis=-2)
    running = np.concatenate([np.zeros_like(running[..., :1, :]), running], axis=-2)
    runs = running[..., lags + 1:, :] - running[..., :-(lags + 1), :]  # [..., K + lags, p]
    out = np.swapaxes(runs, -1, -2) @ runs / (lags + 1)
    return np.asarray(0.5 * (out + np.swapaxes(out, -1, -2)), dtype=float)


def rls_init(prior: ArrayLike, scale: float, *, prior_weight: float = 1.0,
             batch: tuple[int, ...] = ()) -> RLSState:
    """An estimator that knows only the prior θ₀, with weight ``prior_weight``.

    Parameters
    ----------
    prior : array_like, shape (p,)
        θ₀, the nominal coefficients (non-zero: they normalize).
    scale : float
        The scale the equation is divided by.
    prior_weight : float
        The prior's weight, in samples of normalized data.
    batch : tuple of int
        The shape of a stack of estimators.

    Examples
    --------
    >>> s = rls_init([2.0, -1.0], 1.0)
    >>> s.coefficients
    array([ 2., -1.])
    """
    theta0 = np.asarray(prior, dtype=float)
    if np.any(theta0 == 0.0) or not np.all(np.isfinite(theta0)):
        raise InputError("the prior coefficients must be finite and non-zero (they normalize)")
    p = theta0.size
    eye = np.broadcast_to(np.eye(p) * prior_weight, (*batch, p, p)).copy()
    return RLSState(theta0, float(scale), eye, np.full((*batch, p), float(prior_weight)),
                    np.zeros((*batch, p, p)), float(prior_weight))


def rls_update(state: RLSState, phi: ArrayLike, y: ArrayLike, forgetting: float,
               *,
               use: ArrayLike | None = None, discount: ArrayLike = 1.0,
               lags: int = 0) -> RLSState:
    """A window of K samples added with per-sample forgetting ``λ``: the RLS recursion at once.

    ``R ← λ^K (R − R₀) + R₀ + Σ_k λ^(K−1−k) φ̃_k φ̃_kᵀ`` (the prior ``R₀`` is not
    forgotten), and likewise for the moment: the same numbers as K steps of
    :func:`rls_step`. Estimators where ``use`` is False are left as they are.
    The score's covariance takes the window's terms ``w φ̃ e`` with the residual
    e of the updated estimate (:func:`long_run_score`), the old part forgotten
    with the square of the data's factor.

    Parameters
    ----------
    state : RLSState
        The estimators, batch shape ``(...)``.
    phi : array_like, shape (..., K, p)
        The regressors, in θ's units.
    y : array_like, shape (..., K)
        The left side.
    forgetting : float
        λ, per sample, in (0, 1].
    use : array_like of bool, shape (...), optional
        Which estimators take the window (default all).
    discount : array_like, shape (...), optional
        A further factor on the old data's weight (a detected change: see
        :meth:`CoGEstimator.update`); 1 by default.
    lags : int
        The equation error's correlation length, samples (0: white).

    Examples
    --------
    >>> s = rls_init([1.0], 1.0, prior_weight=1e-9)
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> s = rls_update(s, (3.0 * t)[:, None] / 3.0, 2.0 * t, 0.99)   # y = 2 φ
    >>> round(float(s.coefficients[0]), 6)
    2.0
    """
    phi_n = np.asarray(phi, dtype=float) * state.prior / state.scale
    y_n = np.asarray(y, dtype=float) / state.scale
    k = y_n.shape[-1]
    w = forgetting ** np.arange(k - 1, -1, -1, dtype=float)
    decay = forgetting**k * np.asarray(discount, dtype=float)
    p = state.prior.size
    w0 = state.prior_weight
    eye = np.eye(p)
    weighted = np.swapaxes(phi_n * w[:, None], -1, -2)  # [..., p, K]: matrix products (BLAS)
    info = (decay[..., None, None] * (state.information - w0 * eye) + w0 * eye
            + weighted @ phi_n)
    moment = (decay[..., None] * (state.moment - w0) + w0 + (weighted @ y_n[..., None])[..., 0])
    coefficients = np.linalg.solve(info, moment[..., None])  # [..., p, 1]
    error = y_n - (phi_n @ coefficients)[..., 0]
    score = (decay[..., None, None] ** 2 * state.score
             + long_run_score(phi_n * (w * error)[..., None], lags))
    if use is not None:
        keep = ~np.asarray(use, dtype=bool)
        info = np.where(keep[..., None, None], state.information, info)
        moment = np.where(keep[..., None], state.moment, moment)
        score = np.where(keep[..., None, None], state.score, score)
    return replace(state, information=info, moment=moment, score=score)


def rls_step(theta: ArrayLike, p_matrix: ArrayLike, phi: ArrayLike, y: float,
             forgetting: float) -> tuple[FloatArray, FloatArray]:
    """One sample of recursive least squares with forgetting (the textbook form).

    ``k = P φ / (λ + φᵀ P φ)``, ``θ ← θ + k (y − φᵀ θ)``, ``P ← (P − k φᵀ P) / λ``.
    Without a prior that is never forgotten, ``P`` grows without bound when
    φ = 0 (a stage at rest); :func:`rls_update` keeps the prior.

    Parameters
    ----------
    theta : array_like, shape (p,)
        The estimate.
    p_matrix : array_like, shape (p, p)
        Its covariance (up to the noise variance), P = R⁻¹.
    phi : array_like, shape (p,)
        The regressor of the sample.
    y : float
        The left side of the sample.
    forgetting : float
        λ in (0, 1].

    Examples
    --------
    >>> th, p = np.zeros(1), np.eye(1) * 1e9
    >>> for _ in range(3):
    ...     th, p = rls_step(th, p, [1.0], 2.0, 1.0)
    >>> round(float(th[0]), 6)
    2.0
    """
    th = np.asarray(theta, dtype=float)
    pm = np.asarray(p_matrix, dtype=float)
    ph = np.asarray(phi, dtype=float)
    pphi = pm @ ph
    gain = pphi / (forgetting + ph @ pphi)
    th = th + gain * (y - ph @ th)
    pm = (pm - np.outer(gain, pphi)) / forgetting
    return th, pm


@dataclass(frozen=True)
class CoGEstimate:
    """What the estimator says about the true stage (arrays of the batch shape).

    Parameters
    ----------
    L_g2 : ndarray
        The CoG height, ``μ / (M_t − M_x1)`` with M_x1 from the model, m.
    M_x2 : ndarray
        ``M_t − M_x1``, kg.
    L_fx1, L_fx2 : ndarray
        The motor heights, m.
    ratio_cor, ratio_cog : ndarray
        The ratios that put the virtual point at the CoR and at the CoG on the true
        motors, ``−L_fx2/Δ`` and ``(L_g2 − L_fx2)/Δ``.
    cutoff_hz : ndarray
        The break frequency of g21 of the estimated stage, Hz (NaN where it has none).
    std_L_g2, std_ratio_cor, std_ratio_cog : ndarray
        Their standard errors (delta method on the two regressions' covariances), m
        and dimensionless.
    """

    L_g2: FloatArray
    M_x2: FloatArray
    L_fx1: FloatArray
    L_fx2: FloatArray
    ratio_cor: FloatArray
    ratio_cog: FloatArray
    cutoff_hz: FloatArray
    std_L_g2: FloatArray
    std_ratio_cor: FloatArray
    std_ratio_cog: FloatArray


def _derived(pitch: FloatArray, x: FloatArray, m_x1: float) -> FloatArray:
    """(L_g2, M_x2, L_fx1, L_fx2, a_r, a_g) from the coefficients, ``[..., 6]``."""
    mu, l2, delta = pitch[..., 0], pitch[..., 4], pitch[..., 5]
    m2 = x[..., 0] - m_x1
    lg = mu / m2
    return np.stack([lg, m2, l2 + delta, l2, -l2 / delta, (lg - l2) / delta], axis=-1)


@dataclass(frozen=True)
class CoGEstimator:
    """The two regressions of the module docstring, estimated recursively (a stack of them).

    Build one with :meth:`start`; :meth:`update` takes a window of signals and
    returns the updated estimator (values, not state: the object is frozen).

    Parameters
    ----------
    settings : EstimatorSettings
        Band limit and recursion.
    nominal : StageParameters
        The model the controller has: the prior, the air bearing's mass M_x1 (the
        one mass that is given) and g.
    pitch : RLSState
        The pitch regression (:data:`PITCH_COEFFICIENTS`).
    x : RLSState
        The x regression (:data:`X_COEFFICIENTS`).
    windows : ndarray of int
        The windows each estimator has used so far.
    changes : ndarray of int
        The changes of the stage each estimator has detected.
    fit_ratio : ndarray, shape (..., 2)
        The last window's equation error (pitch, x) after the update, RMS, over the
        error its sensor noise alone would leave (:meth:`noise_floor`): about 1 where
        the model holds, NaN before a window is used (:meth:`model_valid`).
    effects : EstimatedEffects
        The effects beyond the model the regressions take (found by :meth:`update`).

    Examples
    --------
    >>> est = CoGEstimator.start(StageParameters())
    >>> round(float(est.estimate().L_g2), 4)          # the prior: the nominal CoG
    -0.051
    """

    settings: EstimatorSettings
    nominal: StageParameters
    pitch: RLSState
    x: RLSState
    _: KW_ONLY
    windows: FloatArray = field(default_factory=lambda: np.zeros(()))
    changes: FloatArray = field(default_factory=lambda: np.zeros(()))
    fit_ratio: FloatArray = field(default_factory=lambda: np.full((2,), np.nan))
    effects: EstimatedEffects = field(default_factory=EstimatedEffects)

    @classmethod
    def start(cls, nominal: StageParameters, *, settings: EstimatorSettings | None = None,
              batch: tuple[int, ...] = (), effects: EstimatedEffects | None = None
              ) -> CoGEstimator:
        """An estimator whose prior is the nominal model.

        Parameters
        ----------
        nominal : StageParameters
            The model the controller has, SI units.
        settings : EstimatorSettings, optional
            Band limit and recursion; the defaults by default.
        batch : tuple of int
            The shape of a stack of estimators (one per true stage).
        effects : EstimatedEffects, optional
            The effects the regressions take (none by default); a cable's terms start
            at :data:`CABLE_PRIOR`.

        Examples
        --------
        >>> CoGEstimator.start(StageParameters(), batch=(3,)).estimate().L_g2.shape
        (3,)
        >>> CoGEstimator.start(StageParameters(), effects=EstimatedEffects(cable=True)
        ...                    ).pitch.coefficients.shape
        (8,)
        """
        cfg = settings or EstimatorSettings()
        fx = effects or EstimatedEffects()
        pitch0, x0 = true_coefficients(nominal)
        if fx.cable:
            pitch0 = np.append(pitch0, [CABLE_PRIOR * nominal.C_x1, CABLE_PRIOR * nominal.K_x1])
        return cls(cfg, nominal,
                   rls_init(pitch0, cfg.torque_scale_nm, prior_weight=cfg.prior_weight,
                            batch=batch),
                   rls_init(x0, cfg.force_scale_n, prior_weight=cfg.prior_weight, batch=batch),
                   windows=np.zeros(batch), changes=np.zeros(batch),
                   fit_ratio=np.full((*batch, 2), np.nan), effects=fx)

    def excitation(self, f_x: ArrayLike, dt: float) -> FloatArray:
        """The RMS of the filtered force command over the force scale, per estimator.

        Parameters
        ----------
        f_x : array_like, shape (..., K)
            The total x-force command, N.
        dt : float
            The sample time, s.

        Examples
        --------
        >>> est = CoGEstimator.start(StageParameters())
        >>> float(est.excitation(np.zeros(100), 1e-4))
        0.0
        """
        ff = filter_bank(f_x, dt, self.settings.band, "zoh")[..., 0, :]
        return np.asarray(np.sqrt(np.mean(ff**2, axis=-1)) / self.settings.force_scale_n,
                          dtype=float)

    @property
    def M_x1(self) -> float:
        """The air bearing's mass, kg: the model's (not identifiable, see the module docstring)."""
        return self.nominal.M_x1

    def model(self, dt: float | None = None) -> StateSpace:
        """The continuous plant of the current estimates, batch shape of the estimators.

        Each estimator's stage is :func:`estimated_plant` of its coefficients (its
        cable included; not its lag and delay, the motion between samples is taken
        under the held command), or
        the nominal model where those are not a valid stage, or (given ``dt``)
        where the stage would move faster than the sampling can follow (a pole
        with ``|s| T > 1``: a wild estimate, e.g. a tiny inertia, whose motion
        between samples would be no correction at all).

        Parameters
        ----------
        dt : float, optional
            The sample time the model is used at, s.

        Examples
        --------
        >>> CoGEstimator.start(StageParameters(), batch=(2,)).model().A.shape
        (2, 4, 4)
        """
        batch = self.pitch.moment.shape[:-1]
        nominal = (self.nominal, NO_EFFECTS)
        stages = [pair or nominal for pair in self.estimated_plants()]
        plant = _plant_of(stages)
        if dt is not None:
            fast = np.max(np.abs(np.linalg.eigvals(plant.A)), axis=-1) * dt > 1.0
            if np.any(fast):
                plant = _plant_of([nominal if f else st
                                   for st, f in zip(stages, fast, strict=True)])
        def shaped(m: FloatArray) -> FloatArray:
            return np.reshape(m, (*batch, *m.shape[1:]))

        return replace(plant, A=shaped(plant.A), B=shaped(plant.B), C=shaped(plant.C),
                       D=shaped(plant.D))

    def estimated_plants(self) -> list[tuple[StageParameters, PlantEffects] | None]:
        """Each estimator's stage and effects (:func:`estimated_plant`), flattened.

        Examples
        --------
        >>> stage, effects = CoGEstimator.start(StageParameters()).estimated_plants()[0]
        >>> round(stage.L_g2, 4), effects.none
        (-0.051, True)
        """
        pitch = self.pitch.coefficients.reshape(-1, self.pitch.prior.size)
        x = self.x.coefficients.reshape(-1, len(X_COEFFICIENTS))
        return [estimated_plant(p, q, self.nominal, self.effects)
                for p, q in zip(pitch, x, strict=True)]

    def condition(self) -> FloatArray:
        """The condition number of each equation's information (normalized coefficients,
        the prior's included; a coefficient the model gives is left out), ``[..., 2]``.

        What is identifiable from the moves so far: a direction the motion does not
        excite has only the prior's weight (``prior_weight``), a condition of 1e9 or more.

        Examples
        --------
        >>> float(CoGEstimator.start(StageParameters()).condition()[0])   # the prior alone
        1.0
        """
        out = []
        for state, fixed in ((self.pitch, self._fixed()), (self.x, ())):
            keep = [i for i in range(state.prior.size) if i not in fixed]
            info = state.information[..., keep, :][..., :, keep]
            out.append(np.linalg.cond(info))
        return np.asarray(np.stack(out, axis=-1), dtype=float)

    def _fixed(self) -> tuple[int, ...]:
        """The pitch coefficients the model gives (L_fx2 with a cable)."""
        return (PITCH_COEFFICIENTS.index("L_fx2"),) if self.effects.cable else ()

    def update(self, x_m: ArrayLike, theta: ArrayLike, f_x1: ArrayLike, f_x2: ArrayLike,
               tau: ArrayLike, dt: float) -> CoGEstimator:
        """The estimator after one window (a move) of measured signals and commands.

        A window whose excitation (:meth:`excitation`) is below
        ``settings.min_excitation`` leaves an estimator as it is. With
        ``settings.intersample == "model"`` the sensors between samples follow the
        model learnt before the window, then (``settings.refinements`` times) the
        model the window itself gives. A single estimator (batch of one) whose
        window does not fit (``fit_ratio`` above ``settings.effect_threshold``)
        searches the effects it can estimate (:meth:`search_effects`) and, where
        some fit the window and are identifiable, starts again from the prior
        with them (the old data were fitted with a wrong model).

        Parameters
        ----------
        x_m, theta : array_like, shape (..., K)
            The measured x (m) and θ_y (rad), deviations from the rest before the window.
        f_x1, f_x2, tau : array_like, shape (..., K)
            The commands, N, N, N·m.
        dt : float
            The sample time, s.

        Examples
        --------
        >>> est = CoGEstimator.start(StageParameters())
        >>> z = np.zeros(4001)
        >>> float(est.update(z, z, z, z, z, 1e-4).windows)  # at rest: nothing is learnt
        0.0
        """
        cfg = self.settings
        measured, held = _stacked(x_m, theta, f_x1, f_x2, tau)
        after = self._window(measured, held, dt)
        used = np.asarray(after.windows > self.windows)
        if not (cfg.estimate_effects and used.size == 1 and bool(np.all(used))
                and not bool(np.all(after.model_valid(cfg.effect_threshold)))):
            return after
        found = self.search_effects(measured, held, dt)
        if found is None or found == self.effects:
            return after
        fresh = CoGEstimator.start(self.nominal, settings=cfg, batch=self.windows.shape,
                                   effects=found)
        retry = fresh._window(measured, held, dt)
        if not bool(np.all(retry.model_valid(cfg.effect_threshold))):
            return after
        return replace(retry, windows=self.windows + 1, changes=self.changes)

    def search_effects(self, measured: ArrayLike, held: ArrayLike, dt: float
                       ) -> EstimatedEffects | None:
        """The effects that make a window fit, or None where none do or they are not
        identifiable (a single estimator).

        Every delay up to ``settings.max_delay``, with and without a cable, without
        a lag and with the lag in ``settings.lag_range_hz`` that fits best (a golden
        section in its logarithm); each is fitted to the window alone by least
        squares and scored by the larger of the two equations' errors over their
        noise floors. The simplest whose score is within 20 % of the best, or below
        :data:`SIMPLE_ENOUGH`, is taken,
        if its score is at most ``settings.effect_threshold`` and its information's
        condition at most ``settings.max_condition``.

        Parameters
        ----------
        measured : array_like, shape (2, K)
            The sensors x_m (m) and θ_y (rad) of the window.
        held : array_like, shape (3, K)
            The commands f_x1, f_x2 (N), τ_y (N·m).
        dt : float
            The sample time, s.

        Examples
        --------
        >>> est = CoGEstimator.start(StageParameters())
        >>> est.search_effects(np.zeros((2, 100)), np.zeros((3, 100)), 1e-4) is None
        True
        """
        cfg = self.settings
        band = cfg.band
        data = np.reshape(np.asarray(measured, dtype=float), (2, -1))
        commands = np.reshape(np.asarray(held, dtype=float), (3, -1))
        one = replace(self, pitch=_first_state(self.pitch), x=_first_state(self.x),
                      windows=np.zeros(()), changes=np.zeros(()))
        floor = np.reshape(one.noise_floor(data, dt), -1)
        if not np.any(commands):
            return None
        model = one.model(dt) if cfg.intersample == "model" else None
        sensors = filter_bank(data, dt, band, "foh")
        l2 = self.nominal.L_fx2
        prior_p, prior_x = (true_coefficients(self.nominal)[i] for i in (0, 1))
        cable_prior = np.append(prior_p, [CABLE_PRIOR * self.nominal.C_x1,
                                          CABLE_PRIOR * self.nominal.K_x1])

        def fit(fx: EstimatedEffects, corrected: FloatArray) -> tuple[float, float]:
            reg = _regression(corrected, _filtered_commands(commands, dt, band, fx), fx.cable,
                              l2)
            scores, conds = [], []
            for phi, y, f, prior in ((reg.pitch_phi, reg.pitch_y, floor[0],
                                      cable_prior if fx.cable else prior_p),
                                     (reg.x_phi, reg.x_y, floor[1], prior_x)):
                ratio, cond = _window_fit(phi * prior, y, f)
                scores.append(ratio)
                conds.append(cond)
            return max(scores), max(conds)

        lo, hi = (math.log(v) for v in cfg.lag_range_hz)
        found: list[tuple[int, float, float, EstimatedEffects]] = []
        for n in range(cfg.max_delay + 1):
            corrected = sensors if model is None else sensors + intersample_correction(
                model, data, _delayed(commands, n), dt, band)
            for cable in (False, True):
                plain = EstimatedEffects(cable=cable, lag_hz=None, delay_samples=n)
                found.append((int(cable) + int(n > 0), *fit(plain, corrected), plain))
                def misfit(v: float, c: bool = cable, n: int = n,
                           s: FloatArray = corrected) -> float:
                    return fit(EstimatedEffects(cable=c, lag_hz=math.exp(v), delay_samples=n), s)[0]

                lag = _golden(misfit, lo, hi)
                lagged = EstimatedEffects(cable=cable, lag_hz=float(math.exp(lag)), delay_samples=n)
                found.append((1 + int(cable) + int(n > 0), *fit(lagged, corrected), lagged))
        best = min(score for _, score, _, _ in found)
        simple = min((f for f in found if f[1] <= max(1.2 * best, SIMPLE_ENOUGH)),
                     key=lambda f: (f[0], f[1]))
        _, score, cond, effects = simple
        if score > cfg.effect_threshold or cond > cfg.max_condition:
            return None
        return effects

    def _window(self, measured: FloatArray, held: FloatArray, dt: float) -> CoGEstimator:
        """The estimator after one window with its own effects (see :meth:`update`)."""
        cfg = self.settings
        fx = self.effects
        sensors = filter_bank(measured, dt, cfg.band, "foh")
        commands = _filtered_commands(held, dt, cfg.band, fx)
        late = _delayed(held, fx.delay_samples)
        l2 = self.nominal.L_fx2
        floor = self.noise_floor(measured, dt)
        if cfg.intersample == "linear":
            reg = _regression(sensors, commands, fx.cable, l2)
            after = self._with(reg, dt, floor)
            return after._fitted(reg, measured, dt, after.windows > self.windows)
        model = self.model(dt)
        after = self
        for _ in range(1 + cfg.refinements):
            between = intersample_correction(model, measured, late, dt, cfg.band)
            reg = _regression(sensors + between, commands, fx.cable, l2)
            after = self._with(reg, dt, floor)
            learnt = after.model(dt)
            if _model_change(model, learnt) < REFINE_BELOW:
                break  # the window's own model would give the same correction
            model = learnt
        return after._fitted(reg, measured, dt, after.windows > self.windows)

    def _fitted(self, reg: Regression, measured: FloatArray, dt: float,
                used: BoolArray) -> CoGEstimator:
        """This estimator with ``fit_ratio`` of the window ``reg`` it has just taken."""
        floor = self.noise_floor(measured, dt)
        ratio = []
        for phi, y, state, i in ((reg.pitch_phi, reg.pitch_y, self.pitch, 0),
                                 (reg.x_phi, reg.x_y, self.x, 1)):
            pred = np.einsum("...kp,...p->...k", phi, state.coefficients)
            rms = np.sqrt(np.mean((y - pred) ** 2, axis=-1))
            size = np.sqrt(np.mean(y**2, axis=-1))
            scale = np.maximum(floor[..., i], FIT_FLOOR_RELATIVE * size)
            ratio.append(np.where(scale > 0.0, rms / np.where(scale > 0.0, scale, 1.0), np.nan))
        fit = np.stack(ratio, axis=-1)
        new = np.where(np.asarray(used)[..., None], fit, np.nan)
        old = np.broadcast_to(self.fit_ratio, new.shape)
        return replace(self, fit_ratio=np.where(np.isnan(new), old, new))

    def noise_floor(self, measured: ArrayLike, dt: float) -> FloatArray:
        """The equation error (pitch, x) the sensor noise alone leaves, RMS, ``[..., 2]``.

        The noise is estimated from the samples themselves: the fourth difference of a
        motion the loop's bandwidth limits is far below the noise (``(ωT)⁴``), so its
        median absolute deviation over ``√70 · 0.6745`` is the noise's RMS, robust to
        the few samples of a step. Through the sensors' pipeline (the band limit and
        the motion between samples, both linear in the samples) and the current
        coefficients, white noise of that RMS on x_m and θ_y leaves in each equation
        ``σ ‖Σ_j c_j h_j‖`` (h_j the impulse responses of the regressors).

        Parameters
        ----------
        measured : array_like, shape (..., 2, K)
            The sensors x_m (m) and θ_y (rad) of a window.
        dt : float
            The sample time, s.

        Examples
        --------
        >>> est = CoGEstimator.start(StageParameters())
        >>> noise = np.random.default_rng(0).normal(0.0, [[1e-9], [1e-7]], (2, 20001))
        >>> floor = est.noise_floor(noise, 1e-4)
        >>> bool(floor[0] > 0.0 and floor[1] > 0.0)
        True
        """
        data = np.asarray(measured, dtype=float)
        d4 = np.diff(data, n=4, axis=-1)
        sigma = np.median(np.abs(d4 - np.median(d4, axis=-1, keepdims=True)), axis=-1) \
            / (0.6745 * math.sqrt(70.0))                              # [..., 2]
        cfg = self.settings
        n = max(8, round(_NOISE_IMPULSE_S / dt))
        batch = self.pitch.moment.shape[:-1]
        model = self.model(dt) if cfg.intersample == "model" else None
        cp, cx = self.pitch.coefficients, self.x.coefficients
        total = np.zeros((*np.broadcast_shapes(batch, sigma.shape[:-1]), 2))
        for j in range(2):  # white noise on x_m, then on θ_y: the sensors' pipeline
            pulse = np.zeros((2, n))
            pulse[j, 1] = 1.0
            h = np.broadcast_to(filter_bank(pulse, dt, cfg.band, "foh"), (*batch, 2, 3, n))
            if model is not None:
                h = h + intersample_correction(model, np.broadcast_to(pulse, (*batch, 2, n)),
                                               np.zeros((*batch, 3, n)), dt, cfg.band)
            hx, ht = h[..., _X, :, :], h[..., _THETA, :, :]
            pitch = (cp[..., 0, None] * hx[..., 2, :] + cp[..., 1, None] * ht[..., 2, :]
                     + cp[..., 2, None] * ht[..., 1, :] + cp[..., 3, None] * ht[..., 0, :])
            if self.effects.cable:
                pitch = pitch + cp[..., 6, None] * hx[..., 1, :] + cp[..., 7, None] * hx[..., 0, :]
            x = (cx[..., 0, None] * hx[..., 2, :] + cx[..., 1, None] * ht[..., 2, :]
                 + cx[..., 2, None] * hx[..., 1, :] + cx[..., 3, None] * ht[..., 1, :]
                 + cx[..., 4, None] * hx[..., 0, :] + cx[..., 5, None] * ht[..., 0, :])
            energy = np.stack([np.sum(pitch**2, axis=-1), np.sum(x**2, axis=-1)], axis=-1)
            total = total + energy * sigma[..., j, None] ** 2
        return np.asarray(np.sqrt(total), dtype=float)

    def model_valid(self, threshold: float = 3.0) -> FloatArray:
        """Whether the last window fits the model: ``fit_ratio`` at most ``threshold`` in both
        equations (True before any window: nothing says otherwise).

        Parameters
        ----------
        threshold : float
            The largest ratio of the equation error to its noise floor.

        Examples
        --------
        >>> bool(CoGEstimator.start(StageParameters()).model_valid())
        True
        """
        r = self.fit_ratio
        return np.asarray(np.all(np.isnan(r) | (r <= threshold), axis=-1))

    def _with(self, reg: Regression, dt: float, floor: FloatArray | None = None
              ) -> CoGEstimator:
        """The estimator after the window ``reg``: change detection, then the RLS update.

        ``floor`` (``[..., 2]``, :meth:`noise_floor`) keeps the sensor noise from being
        taken for a change."""
        cfg = self.settings
        lags = cfg.error_lags(dt)
        rms = np.sqrt(np.mean(reg.x_y**2, axis=-1)) / cfg.force_scale_n
        use = rms >= cfg.min_excitation
        change = np.zeros(np.shape(use), dtype=bool)
        if np.any(self.windows > 0):
            change = np.zeros(np.shape(use), dtype=bool)
            for i, (phi, y, state) in enumerate(((reg.pitch_phi, reg.pitch_y, self.pitch),
                                                 (reg.x_phi, reg.x_y, self.x))):
                rel = self.prior_error(phi, y, state)
                seen = rel > cfg.change_threshold
                if floor is not None:
                    size = np.sqrt(np.mean(y**2, axis=-1))
                    seen &= rel * size > cfg.change_floor * floor[..., i]
                change = change | seen
            change &= self.windows > 0
        discount = np.where(change, cfg.change_discount, 1.0)
        lam = cfg.sample_forgetting
        return replace(self,
                       pitch=rls_update(self.pitch, reg.pitch_phi, reg.pitch_y, lam, use=use,
                                        discount=discount, lags=lags),
                       x=rls_update(self.x, reg.x_phi, reg.x_y, lam, use=use, discount=discount,
                                    lags=lags),
                       windows=self.windows + use, changes=self.changes + (change & use))

    @staticmethod
    def prior_error(phi: FloatArray, y: FloatArray, state: RLSState) -> FloatArray:
        """The a-priori equation error of a window: RMS(y − φ θ̂) / RMS(y), per estimator.

        Parameters
        ----------
        phi : ndarray, shape (..., K, p)
            The window's regressors.
        y : ndarray, shape (..., K)
            Its left side.
        state : RLSState
            The estimate before the window.
        """
        pred = np.einsum("...kp,...p->...k", phi, state.coefficients)
        num = np.sqrt(np.mean((y - pred) ** 2, axis=-1))
        den = np.sqrt(np.mean(y**2, axis=-1))
        return np.asarray(np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0), dtype=float)

    def estimate(self) -> CoGEstimate:
        """The estimate and its standard errors (infinite before any window is used).

        Examples
        --------
        >>> e = CoGEstimator.start(StageParameters()).estimate()
        >>> round(float(e.ratio_cor), 4), round(float(e.ratio_cog), 4)
        (0.7879, 0.2727)
        """
        pitch, x = self.pitch.coefficients, self.x.coefficients
        d = _derived(pitch, x, self.M_x1)
        cov_p, cov_x = self.pitch.covariance(), self.x.covariance()
        # delta method, by central differences in each coefficient
        grads_p = np.zeros((*d.shape, pitch.shape[-1]))
        grads_x = np.zeros((*d.shape, x.shape[-1]))
        for i in range(pitch.shape[-1]):
            h = 1e-6 * np.maximum(np.abs(pitch[..., i]), 1e-12)
            up, dn = pitch.copy(), pitch.copy()
            up[..., i] += h
            dn[..., i] -= h
            grads_p[..., i] = (_derived(up, x, self.M_x1) - _derived(dn, x, self.M_x1)) \
                / (2 * h[..., None])
        for i in range(x.shape[-1]):
            h = 1e-6 * np.maximum(np.abs(x[..., i]), 1e-12)
            up, dn = x.copy(), x.copy()
            up[..., i] += h
            dn[..., i] -= h
            grads_x[..., i] = (_derived(pitch, up, self.M_x1) - _derived(pitch, dn, self.M_x1)) \
                / (2 * h[..., None])
        var = (np.einsum("...ai,...ij,...aj->...a", grads_p, cov_p, grads_p)
               + np.einsum("...ai,...ij,...aj->...a", grads_x, cov_x, grads_x))
        std = np.sqrt(np.maximum(var, 0.0))
        # no data yet: the prior is not a measurement, its error is unknown
        std = np.where((self.windows > 0)[..., None], std, np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            cutoff = break_frequency_of(self.M_x1, d[..., 1], x[..., 2], x[..., 4])
        return CoGEstimate(L_g2=d[..., 0], M_x2=d[..., 1], L_fx1=d[..., 2], L_fx2=d[..., 3],
                           ratio_cor=d[..., 4], ratio_cog=d[..., 5],
                           cutoff_hz=np.asarray(cutoff, dtype=float),
                           std_L_g2=std[..., 0], std_ratio_cor=std[..., 4],
                           std_ratio_cog=std[..., 5])


def _model_change(before: StateSpace, after: StateSpace) -> float:
    """The largest relative change of the plants' A and B over a stack of estimators."""
    change = 0.0
    for m0, m1 in ((before.A, after.A), (before.B, after.B)):
        scale = np.linalg.norm(m0, axis=(-2, -1))
        change = max(change, float(np.max(np.linalg.norm(m1 - m0, axis=(-2, -1)) / scale)))
    return change


def _plant_of(stages: list[tuple[StageParameters, PlantEffects]]) -> StateSpace:
    """The continuous plants of a list of stages with their cables (not their lags or
    delays), batch shape ``(len(stages),)``."""
    cables = [PlantEffects(cable_stiffness_n_per_m=e.cable_stiffness_n_per_m,
                           cable_damping_n_s_per_m=e.cable_damping_n_s_per_m,
                           cable_height_m=e.cable_height_m) for _, e in stages]
    if all(c.none for c in cables):
        return plant_system(stacked([st for st, _ in stages]))
    plants = [effects_plant(st.to_dict(), c) for (st, _), c in zip(stages, cables, strict=True)]
    return replace(plants[0], A=np.stack([p.A for p in plants]), B=np.stack([p.B for p in plants]),
                   C=np.stack([p.C for p in plants]), D=np.stack([p.D for p in plants]))


def _first_state(state: RLSState) -> RLSState:
    """The first estimator of a stack's RLS state (batch shape ``()``)."""
    p = state.prior.size
    return replace(state, information=state.information.reshape(-1, p, p)[0],
                   moment=state.moment.reshape(-1, p)[0], score=state.score.reshape(-1, p, p)[0])


def _window_fit(phi: FloatArray, y: FloatArray, floor: float) -> tuple[float, float]:
    """A window's own least squares: its error over the noise floor (at least
    :data:`FIT_FLOOR_RELATIVE` of the left side), and the condition of its information
    (the columns as given, zero columns left out)."""
    a = np.reshape(phi, (-1, phi.shape[-1]))
    b = np.reshape(y, -1)
    a = a[:, np.linalg.norm(a, axis=0) > 0.0]
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    rms = float(np.sqrt(np.mean((b - a @ coef) ** 2)))
    scale = max(floor, FIT_FLOOR_RELATIVE * float(np.sqrt(np.mean(b**2))))
    cond = float(np.linalg.cond(a.T @ a))
    return (rms / scale if scale > 0.0 else math.inf), cond


def _golden(f: Callable[[float], float], lo: float, hi: float, iterations: int = 20) -> float:
    """The minimum of a unimodal ``f`` on ``[lo, hi]`` by golden sections."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    return c if fc < fd else d


def estimated_plant(pitch: ArrayLike, x: ArrayLike, nominal: StageParameters,
                    effects: EstimatedEffects | None = None
                    ) -> tuple[StageParameters, PlantEffects] | None:
    """The stage and the effects the regressions describe (None if not a valid stage).

    Without a cable, :func:`estimated_stage` and the lag and delay of ``effects``.
    With one, the regressions see the stiffness matrix's three entries (``K_x1 + k``,
    ``k h``, the pitch's) and the damping's, never ``k`` and ``h`` apart (a cable at
    twice the height with half the stiffness, and ``K_x1`` and ``K_y`` made up, moves
    alike): the cable is put at the height ``±|L_fx1 − L_fx2|`` of the model's motors
    (the sign of ``k h``), ``k = |k h|/|L_fx1 − L_fx2|``, ``c`` from ``c h`` (at least 0),
    and the stage's ``K_x1``, ``C_x1``, ``K_y``, ``C_y`` take the rest: the same motion.

    Parameters
    ----------
    pitch : array_like, shape (6,) or (8,)
        The pitch coefficients (:data:`PITCH_COEFFICIENTS`, then with a cable
        :data:`CABLE_COEFFICIENTS`).
    x : array_like, shape (6,)
        The x coefficients (:data:`X_COEFFICIENTS`).
    nominal : StageParameters
        The model (its M_x1, g and motor heights are used).
    effects : EstimatedEffects, optional
        The effects the regressions took.

    Examples
    --------
    >>> cable = PlantEffects(cable_stiffness_n_per_m=2000.0, cable_height_m=0.05)
    >>> p = StageParameters()
    >>> stage, found = estimated_plant(*true_coefficients(p, cable), p,
    ...                                EstimatedEffects(cable=True))
    >>> round(found.cable_stiffness_n_per_m * found.cable_height_m, 6)   # k h
    100.0
    """
    fx = effects or EstimatedEffects()
    lag, late = fx.lag_hz, fx.delay_samples
    p = np.asarray(pitch, dtype=float)
    q = np.asarray(x, dtype=float)
    if not fx.cable:
        stage = estimated_stage(p[:6], q, nominal)
        return None if stage is None else (stage, PlantEffects(actuator_lag_hz=lag,
                                                               sensor_delay_samples=late))
    c_h, k_h = float(p[6]), float(p[7])
    span = abs(nominal.L_fx1 - nominal.L_fx2)
    h = span if k_h >= 0.0 else -span
    k = abs(k_h) / span
    c = max(c_h / h, 0.0)
    if q[0] == 0.0:
        return None
    lm = (p[0] - q[1]) / q[0]
    base_p = p[:6].copy()
    base_p[2] = p[2] + c_h * lm - c * h**2
    base_p[3] = p[3] + k_h * lm - k * h**2
    base_x = q.copy()
    base_x[2] = q[2] - c
    base_x[4] = q[4] - k
    stage = estimated_stage(base_p, base_x, nominal)
    if stage is None:
        return None
    return stage, PlantEffects(cable_stiffness_n_per_m=k, cable_damping_n_s_per_m=c,
                               cable_height_m=h, actuator_lag_hz=lag, sensor_delay_samples=late)


def estimated_stage(pitch: ArrayLike, x: ArrayLike, nominal: StageParameters
                    ) -> StageParameters | None:
    """The whole stage the two regressions describe (None if it is not a valid stage).

    With ``M_x1`` and ``g`` from the model: ``M_x2 = M_t − M_x1``, ``L_g2 = μ/M_x2``,
    ``L_m = (μ − b_θ)/M_t``, ``J_y = J' + μ L_m − M_x2 L_g2²``,
    ``K_y = K_net + M_x2 g L_g2``, and C_x1, K_x1, C_y, L_fx1 = L_fx2 + Δ, L_fx2 as
    estimated: what a controller can simulate to tune its drive.

    Parameters
    ----------
    pitch : array_like, shape (6,)
        The pitch coefficients (:data:`PITCH_COEFFICIENTS`).
    x : array_like, shape (6,)
        The x coefficients (:data:`X_COEFFICIENTS`).
    nominal : StageParameters
        The model (its M_x1 and g are used).

    Examples
    --------
    >>> p = StageParameters(L_g2=-0.06, L_fx1=0.025)
    >>> s = estimated_stage(*true_coefficients(p), StageParameters())
    >>> round(s.L_g2, 6), round(s.L_fx1, 6), round(s.J_y, 6)
    (-0.06, 0.025, 0.1)
    """
    mu, j_prime, c_y, k_net, l2, delta = (float(v) for v in np.asarray(pitch, dtype=float))
    mt, b_theta, c_x1, _, k_x1, _ = (float(v) for v in np.asarray(x, dtype=float))
    m1 = nominal.M_x1
    m2 = mt - m1
    try:
        lg = mu / m2
        lm = (mu - b_theta) / mt
        return StageParameters(
            M_x1=m1, C_x1=c_x1, K_x1=k_x1, M_x2=m2, J_y=j_prime + mu * lm - m2 * lg**2,
            C_y=max(c_y, 0.0), K_y=k_net + m2 * nominal.g * lg, L_m=lm, L_g2=lg,
            L_fx1=l2 + delta, L_fx2=l2, g=nominal.g)
    except (InputError, ZeroDivisionError):
        return None

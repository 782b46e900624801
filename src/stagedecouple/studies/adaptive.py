"""The adaptive hybrid: the drive follows the CoG that the motion itself reveals.

A stage in production moves all day; :mod:`stagedecouple.studies.cog_estimator`
estimates from every move the true stage's CoR and CoG ratios (``a_r``, ``a_g``)
and the break frequency of g21, and this module turns them into the hybrid of
the drive vocabulary (:class:`~stagedecouple.drive.drives.Hybrid`, so figures and
``to_dict`` work on it):

* **update law** (:func:`adapted_drive`), once per move — a rate far below the
  20 Hz loop bandwidth, so the loop is LTI during a move: each ratio moves a
  fraction ``gain`` of the way to its estimate, the cutoff likewise in log;
* **projection**: the ratios stay in ``ratio_bounds`` (default [0, 1], the
  virtual point between the two motors, so neither motor pushes against the
  other and each carries at most the total force), the cutoff within
  ``cutoff_range`` of the nominal break frequency;
* **freeze**: no update while the estimate's standard error of ``a_g`` exceeds
  ``freeze_std`` (not excited enough), or after a move whose peak motor force
  exceeded ``force_limit_n``.

The scenario (:func:`run_scenario`) runs repeated moves — the 100 µm step test
and the scan test (:mod:`stagedecouple.studies.scan`), alternately and in
alternating directions — on a true stage whose payload may change between
moves (:func:`~stagedecouple.model.parameters.with_payload`), with the sensor
noise of the virtual experiment, for five strategies: the paper's rule on the
nominal model, a robust hybrid (given), the exact drive on the nominal model,
re-tuning from a fresh FRF measurement after every payload change
(:mod:`stagedecouple.experiment.identify`), and the adaptive hybrid; beside
them the hybrid tuned on the true stage, the reference of the goals.
:func:`evaluate_over_uncertainty` repeats the adaptation on the uncertainty set
of ``optimize`` (Monte Carlo and a worst-case search).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from stagedecouple._checks import integer, positive
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import Drive, ExactDecoupling, Hybrid, height_for_ratio
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    RationalController,
    close_loop,
    controller_system,
    sampled_parts,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.model.lti import StateSpace, is_stable, zoh
from stagedecouple.model.parameters import StageParameters, parameter_names, with_payload
from stagedecouple.model.plant import break_frequency_hz, plant_system
from stagedecouple.studies.cog_estimator import (
    CoGEstimate,
    CoGEstimator,
    EstimatorSettings,
    estimated_stage,
)
from stagedecouple.studies.robust import ImplementedDrive, StepPeaks, StepTester
from stagedecouple.studies.scan import ScanProfile, feedforward_force

__all__ = [
    "STRATEGIES",
    "AdaptationSettings",
    "AdaptiveRun",
    "AdaptiveTester",
    "PayloadChange",
    "ScenarioSettings",
    "StrategyRow",
    "adapted_drive",
    "evaluate_over_uncertainty",
    "move_inputs",
    "optimal_targets",
    "parse_payload_change",
    "rule_target",
    "run_scenario",
    "simulate_batch",
    "true_optimal",
    "true_tuned",
]

STRATEGIES = ("paper rule", "robust", "exact", "re-tuned", "adaptive")
"""The five strategies the scenario compares (``robust`` only when a robust drive is given)."""

MoveKind = Literal["step", "scan"]


@dataclass(frozen=True)
class AdaptationSettings:
    """The update law of the adaptive hybrid.

    Parameters
    ----------
    gain : float
        The fraction, in (0, 1], of the way to the estimate a ratio moves per move.
    ratio_bounds : (float, float)
        The ratios allowed (the projection), default (0, 1): between the motors.
    cutoff_range : (float, float)
        The cutoff allowed, as factors of the nominal break frequency.
    freeze_std : float
        No update while the standard error of the estimated ``a_g`` exceeds this.
    force_limit_n : float
        No update after a move whose peak motor force exceeded this, N.
    adapt_low : bool
        Adapt the low-frequency ratio too.
    adapt_cutoff : bool
        Adapt the cutoff too.
    target : {"optimal", "rule"}
        What the drive moves toward: ``"optimal"``, the first-order hybrid whose
        step test is best on the *estimated* stage (a pattern search the
        controller runs on its model, :func:`optimal_targets`), or ``"rule"``, the
        paper's rule on the estimated stage (CoR and CoG ratios of the true motors,
        cutoff at the estimated break frequency).
    reoptimize : float
        The optimal target is searched again only when the rule target has moved
        by more than this (in ratio, and in relative cutoff) since the last search.
    """

    gain: float = 0.7
    ratio_bounds: tuple[float, float] = (0.0, 1.0)
    cutoff_range: tuple[float, float] = (0.5, 2.0)
    freeze_std: float = 0.01
    force_limit_n: float = 50.0
    adapt_low: bool = True
    adapt_cutoff: bool = True
    target: Literal["optimal", "rule"] = "optimal"
    reoptimize: float = 0.002

    def __post_init__(self) -> None:
        if self.target not in ("optimal", "rule"):
            raise InputError(f"target must be 'optimal' or 'rule', got {self.target!r}")
        if not 0.0 < self.gain <= 1.0:
            raise InputError(f"gain must be in (0, 1], got {self.gain!r}")
        lo, hi = self.ratio_bounds
        if not lo < hi:
            raise InputError(f"ratio_bounds must be (low, high) with low < high, got "
                             f"{self.ratio_bounds!r}")
        c_lo, c_hi = self.cutoff_range
        if not 0.0 < c_lo <= 1.0 <= c_hi:
            raise InputError(f"cutoff_range must be (low, high) with 0 < low <= 1 <= high, "
                             f"got {self.cutoff_range!r}")
        positive("freeze_std", self.freeze_std)
        positive("force_limit_n", self.force_limit_n)


def rule_target(estimate: CoGEstimate) -> tuple[float, float, float]:
    """The paper's rule on the estimated stage: ``(a_r, a_g, cutoff_hz)`` on the true motors.

    Parameters
    ----------
    estimate : CoGEstimate
        One estimator's estimate (scalars).

    Examples
    --------
    >>> from stagedecouple.studies.cog_estimator import CoGEstimator
    >>> [round(v, 4) for v in rule_target(CoGEstimator.start(StageParameters()).estimate())]
    [0.7879, 0.2727, 13.437]
    """
    return (float(estimate.ratio_cor), float(estimate.ratio_cog), float(estimate.cutoff_hz))


def adapted_drive(current: Hybrid, target: tuple[float, float, float], std_ratio: float,
                  nominal: StageParameters, settings: AdaptationSettings | None = None,
                  last_peak_force_n: float = 0.0) -> tuple[Hybrid, bool]:
    """The hybrid after one update: a step toward the target, projected; and whether it moved.

    ``current`` is resolved on the nominal model (heights in m as the controller
    computes them, with the nominal motor heights); the target's ratios are
    those of the true motors, and the result puts them into the same nominal
    coordinates, ``height = a L_fx1⁰ + (1 − a) L_fx2⁰``, so the split the controller
    computes commands exactly those ratios.

    Parameters
    ----------
    current : Hybrid
        The drive now, resolved on ``nominal`` (numeric heights and cutoff).
    target : (float, float, float)
        ``(a_r, a_g, cutoff_hz)`` to move toward (:func:`rule_target`, :func:`optimal_targets`).
    std_ratio : float
        The standard error of the estimated ``a_g`` (the freeze test).
    nominal : StageParameters
        The model the controller has, SI units.
    settings : AdaptationSettings, optional
        Gain, bounds, freeze; the defaults by default.
    last_peak_force_n : float
        The larger motor's peak force in the last move, N.

    Examples
    --------
    >>> p = StageParameters()
    >>> target = (0.7879, 0.2, 13.0)
    >>> d, moved = adapted_drive(Hybrid().resolved(p), target, 1e-4, p,
    ...                          AdaptationSettings(gain=1.0))
    >>> moved, round(float(d.high), 4)
    (True, -0.0582)
    >>> adapted_drive(Hybrid().resolved(p), target, 0.5, p)[1]      # not excited: frozen
    False
    """
    cfg = settings or AdaptationSettings()
    a_r, a_g = current.constant_ratios(nominal)
    cut = current.cutoff(nominal)
    if (not math.isfinite(std_ratio) or std_ratio > cfg.freeze_std
            or last_peak_force_n > cfg.force_limit_n
            or not all(math.isfinite(t) for t in target) or target[2] <= 0.0):
        return current, False
    lo, hi = cfg.ratio_bounds
    k = cfg.gain
    new_r = float(np.clip(a_r + k * (target[0] - a_r), lo, hi)) if cfg.adapt_low else a_r
    new_g = float(np.clip(a_g + k * (target[1] - a_g), lo, hi))
    new_cut = cut
    if cfg.adapt_cutoff:
        f0 = break_frequency_hz(nominal)
        log_cut = math.log(cut) + k * (math.log(target[2]) - math.log(cut))
        new_cut = float(np.clip(math.exp(log_cut), cfg.cutoff_range[0] * f0,
                                cfg.cutoff_range[1] * f0))
    drive = Hybrid(low=height_for_ratio(nominal, new_r), high=height_for_ratio(nominal, new_g),
                   cutoff_hz=new_cut, form=current.form, filter_order=current.filter_order)
    return drive, True


def _step_peaks_of(plants: StateSpace, ratios: FloatArray,
                   controllers: tuple[RationalController, RationalController],
                   rate: float, step_m: float, duration_s: float) -> FloatArray:
    """Peak |e_θ| (µrad, inf unstable) of N (plant, first-order hybrid ``(a_r, a_g, f_c)``)."""
    from stagedecouple.loop.timeresp import step_signals

    split = kernel.hybrid_split(ratios[:, 0], ratios[:, 1], ratios[:, 2])
    k = _controllers(split, controllers, rate)
    loops = close_loop(plants, k)
    _, y, ok = step_signals(loops, step_m, duration_s, rate, ["e_theta"])
    with np.errstate(invalid="ignore"):
        peak = np.max(np.abs(y["e_theta"]), axis=1) * 1e6
    return np.asarray(np.where(ok, peak, np.inf), dtype=float)


def optimal_targets(
    models: Sequence[StageParameters], start: FloatArray,
    controllers: tuple[RationalController, RationalController], nominal: StageParameters,
    settings: AdaptationSettings | None = None, sample_rate_hz: float = 10e3,
    step_m: float = 100e-6, duration_s: float = 0.4, iterations: int = 12,
) -> tuple[FloatArray, FloatArray]:
    """The first-order hybrid with the best step test on each model: a batched pattern search.

    Variables ``(a_r, a_g, log f_c)``: each iteration tries ±step along every
    variable for every model at once (one batched step test), moves to the best
    trial that improves, else halves that model's steps; the ratios stay in
    ``ratio_bounds``, the cutoff in ``cutoff_range`` of the nominal break frequency.
    The controllers are the nominal ones and the split is applied with each
    model's motor heights, as the real loop would. Local, deterministic,
    ``1 + 6 × iterations`` step tests a model.

    Parameters
    ----------
    models : sequence of StageParameters
        The stages to tune on (the controller's estimates).
    start : ndarray, shape (N, 3)
        ``(a_r, a_g, cutoff_hz)`` to start from, one row a model.
    controllers : (c1, c2)
        The loop's controllers.
    nominal : StageParameters
        The model whose break frequency bounds the cutoff.
    settings : AdaptationSettings, optional
        The bounds.
    sample_rate_hz : float
        The loop's rate, Hz.
    step_m : float
        The step test's step, m.
    duration_s : float
        Its length, s.
    iterations : int
        Pattern-search iterations.

    Returns
    -------
    targets : ndarray, shape (N, 3)
        ``(a_r, a_g, cutoff_hz)``.
    peaks : ndarray, shape (N,)
        Their peak |e_θ| on the models, µrad.

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> t, peak = optimal_targets([p], np.array([[0.7879, 0.2727, 13.44]]),
    ...                           design_axis_controllers(p, 20.0), p, iterations=4)
    >>> bool(peak[0] < 15.0)                       # the paper's rule: 15.1 µrad
    True
    """
    cfg = settings or AdaptationSettings()
    n = len(models)
    if n == 0:
        return np.zeros((0, 3)), np.zeros(0)
    f0 = break_frequency_hz(nominal)
    lo = np.array([cfg.ratio_bounds[0], cfg.ratio_bounds[0], math.log(cfg.cutoff_range[0] * f0)])
    hi = np.array([cfg.ratio_bounds[1], cfg.ratio_bounds[1], math.log(cfg.cutoff_range[1] * f0)])
    v = np.column_stack([start[:, 0], start[:, 1], np.log(start[:, 2])])
    v = np.clip(v, lo, hi)
    steps = np.tile([0.05, 0.05, 0.2], (n, 1))
    dt = 1.0 / sample_rate_hz
    plants = _plants(list(models), dt)

    def run(points: FloatArray, repeat: int) -> FloatArray:
        a, b, c, d = (np.repeat(m, repeat, axis=0) for m in (plants.A, plants.B, plants.C,
                                                              plants.D))
        pl = StateSpace(a, b, c, d, dt)
        ratios = np.column_stack([points[:, 0], points[:, 1], np.exp(points[:, 2])])
        return _step_peaks_of(pl, ratios, controllers, sample_rate_hz, step_m, duration_s)

    best = run(v, 1)
    eye = np.eye(3)
    rows = np.arange(n)
    for _ in range(iterations):
        trials = np.concatenate([v[:, None] + sign * eye[None] * steps[:, None]
                                 for sign in (1.0, -1.0)], axis=1)  # [N, 6, 3]
        trials = np.clip(trials, lo, hi)
        values = run(trials.reshape(-1, 3), 6).reshape(n, 6)
        i = np.argmin(values, axis=1)
        better = values[rows, i] < best
        v = np.where(better[:, None], trials[rows, i], v)
        best = np.where(better, values[rows, i], best)
        steps = np.where(better[:, None], steps, steps / 2.0)
    return np.column_stack([v[:, 0], v[:, 1], np.exp(v[:, 2])]), best


class _Targets:
    """The target of each of N estimators, the optimal one searched again only when needed."""

    def __init__(self, n: int, nominal: StageParameters, law: AdaptationSettings,
                 controllers: tuple[RationalController, RationalController],
                 settings: ScenarioSettings) -> None:
        self.n, self.nominal, self.law = n, nominal, law
        self.controllers, self.settings = controllers, settings
        self.rule_seen = np.full((n, 3), np.nan)
        self.optimum = np.full((n, 3), np.nan)

    def __call__(self, est: CoGEstimator) -> list[tuple[float, float, float]]:
        e = est.estimate()
        rules = np.column_stack([np.reshape(e.ratio_cor, -1), np.reshape(e.ratio_cog, -1),
                                 np.reshape(e.cutoff_hz, -1)])
        if self.law.target == "rule":
            return [(float(r[0]), float(r[1]), float(r[2])) for r in rules]
        moved = np.abs(rules[:, :2] - self.rule_seen[:, :2]).max(axis=1)
        moved = np.maximum(moved, np.abs(np.log(rules[:, 2] / self.rule_seen[:, 2])))
        again = ~(moved <= self.law.reoptimize) & np.all(np.isfinite(rules), axis=1)
        if again.any():
            pitch = np.reshape(est.pitch.coefficients, (self.n, -1))
            xs = np.reshape(est.x.coefficients, (self.n, -1))
            idx = [i for i in np.flatnonzero(again)]
            models = [estimated_stage(pitch[i], xs[i], self.nominal) for i in idx]
            ok = [i for i, m in zip(idx, models, strict=True) if m is not None]
            found = [m for m in models if m is not None]
            if ok:
                cfg = self.settings
                t, _ = optimal_targets(found, rules[ok], self.controllers, self.nominal,
                                       self.law, cfg.sample_rate_hz, cfg.step_m,
                                       cfg.step_duration_s)
                self.optimum[ok] = t
            self.rule_seen[idx] = rules[idx]
        out = np.where(np.isfinite(self.optimum), self.optimum, rules)
        return [(float(r[0]), float(r[1]), float(r[2])) for r in out]


# --------------------------------------------------------------------------- the scenario


@dataclass(frozen=True)
class PayloadChange:
    """A payload put on the stage before move ``move`` (0-based): mass and CoG height.

    Parameters
    ----------
    move : int
        The move before which it is added (0 is before the first).
    mass_kg : float
        Its mass, kg.
    height_m : float
        Its CoG height above the CoR, m.
    """

    move: int
    mass_kg: float
    height_m: float

    def to_dict(self) -> dict[str, float]:
        """JSON form."""
        return {"move": self.move, "mass_kg": self.mass_kg, "height_m": self.height_m}


def parse_payload_change(text: str, option: str = "--payload-at") -> PayloadChange:
    """``MOVE:KG:HEIGHT_M`` → a :class:`PayloadChange`; errors name the option and the text.

    Parameters
    ----------
    text : str
        As typed, e.g. ``"10:1.0:0.05"`` (1 kg at 50 mm above the CoR before move 10).
    option : str
        The option's name, for messages.

    Examples
    --------
    >>> parse_payload_change("10:1.0:0.05")
    PayloadChange(move=10, mass_kg=1.0, height_m=0.05)
    """
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(f"{option} {text!r}: expected MOVE:KG:HEIGHT_M, e.g. 10:1.0:0.05")
    try:
        move = int(parts[0])
        mass, height = float(parts[1]), float(parts[2])
    except ValueError:
        raise InputError(f"{option} {text!r}: MOVE must be a whole number and KG, HEIGHT_M "
                         f"numbers") from None
    if move < 0:
        raise InputError(f"{option} {text!r}: MOVE must be >= 0")
    if not (math.isfinite(mass) and mass > 0.0):
        raise InputError(f"{option} {text!r}: KG must be a positive mass")
    if not math.isfinite(height) or abs(height) > 1.0:
        raise InputError(f"{option} {text!r}: HEIGHT_M must be a height within ±1 m")
    return PayloadChange(move, mass, height)


@dataclass(frozen=True)
class ScenarioSettings:
    """The repeated moves, the noise and the payload changes.

    Parameters
    ----------
    moves : int
        Number of moves.
    pattern : tuple of {"step", "scan"}
        The kinds of move, repeated in order (each kind alternates its direction).
    step_m : float
        The step test's step, m.
    step_duration_s : float
        The length of a step move, s.
    profile : ScanProfile
        The scan move.
    sample_rate_hz : float
        The loop's rate, Hz.
    pole_hz : float
        The nominal controllers' poles, Hz.
    noise_x_m, noise_theta_rad : float
        RMS sensor noise (the virtual experiment's defaults), m and rad.
    noise_scale : float
        A factor on both noise levels.
    payloads : tuple of PayloadChange
        Payloads added before given moves (they add up).
    seed : int
        Seed of the noise.
    """

    moves: int = 20
    pattern: tuple[MoveKind, ...] = ("step", "scan")
    step_m: float = 100e-6
    step_duration_s: float = 0.4
    profile: ScanProfile = field(default_factory=ScanProfile)
    sample_rate_hz: float = 10e3
    pole_hz: float = 20.0
    noise_x_m: float = 1e-9
    noise_theta_rad: float = 0.1e-6
    noise_scale: float = 1.0
    payloads: tuple[PayloadChange, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        integer("moves", self.moves, low=1, high=10_000)
        if not self.pattern or any(k not in ("step", "scan") for k in self.pattern):
            raise InputError(f"pattern must be a non-empty sequence of 'step' and 'scan', "
                             f"got {self.pattern!r}")
        positive("step_duration_s", self.step_duration_s, largest=100.0)
        positive("sample_rate_hz", self.sample_rate_hz)
        if self.noise_scale < 0.0 or not math.isfinite(self.noise_scale):
            raise InputError(f"noise_scale must be finite and >= 0, got {self.noise_scale!r}")
        for change in self.payloads:
            if change.move >= self.moves:
                raise InputError(f"a payload before move {change.move} is after the last move "
                                 f"({self.moves - 1})")

    def kind(self, move: int) -> MoveKind:
        """The kind of move ``move``.

        Parameters
        ----------
        move : int
            The move, 0-based.
        """
        return self.pattern[move % len(self.pattern)]

    def sign(self, move: int) -> float:
        """+1 or −1: each kind of move alternates its direction.

        Parameters
        ----------
        move : int
            The move, 0-based.
        """
        same = sum(1 for m in range(move) if self.kind(m) == self.kind(move))
        return 1.0 if same % 2 == 0 else -1.0

    def stage_at(self, plant: StageParameters, move: int) -> StageParameters:
        """The true stage during move ``move``: ``plant`` with the payloads added so far.

        Parameters
        ----------
        plant : StageParameters
            The true stage before any payload, SI units.
        move : int
            The move, 0-based.
        """
        stage = plant
        for change in sorted(self.payloads, key=lambda c: c.move):
            if change.move <= move:
                stage = with_payload(stage, change.mass_kg, change.height_m)
        return stage

    @property
    def dt(self) -> float:
        """The sample time, s."""
        return 1.0 / self.sample_rate_hz


def move_inputs(settings: ScenarioSettings, nominal: StageParameters, move: int,
                rng: np.random.Generator, batch: int = 1) -> FloatArray:
    """The loop inputs of one move, ``[batch, DISTURBED_INPUTS, K]``: reference, feedforward, noise.

    A step move is the step test (``x* = ±step_m``, no feedforward); a scan move
    the scan test (the profile, ±, with the nominal model's feedforward at
    ``d_fx``, half a sample ahead). The noise is white, seeded by ``rng``, one
    draw per member of the batch.

    Parameters
    ----------
    settings : ScenarioSettings
        The scenario.
    nominal : StageParameters
        The model the feedforward is computed on.
    move : int
        The move, 0-based.
    rng : numpy.random.Generator
        The noise source.
    batch : int
        How many independent noise draws.

    Examples
    --------
    >>> w = move_inputs(ScenarioSettings(), StageParameters(), 0, np.random.default_rng(0))
    >>> w.shape
    (1, 6, 4001)
    """
    sign = settings.sign(move)
    if settings.kind(move) == "step":
        k = round(settings.step_duration_s * settings.sample_rate_hz) + 1
        w = np.zeros((batch, len(DISTURBED_INPUTS), k))
        w[:, DISTURBED_INPUTS.index("x_ref")] = sign * settings.step_m
    else:
        sp = settings.profile.sample(settings.sample_rate_hz)
        k = sp.t.size
        w = np.zeros((batch, len(DISTURBED_INPUTS), k))
        w[:, DISTURBED_INPUTS.index("x_ref")] = sign * sp.x
        w[:, DISTURBED_INPUTS.index("d_fx")] = sign * feedforward_force(
            nominal, settings.profile, sp.t + 0.5 * settings.dt)
    scale = settings.noise_scale
    w[:, DISTURBED_INPUTS.index("n_x")] = rng.normal(0.0, settings.noise_x_m * scale, (batch, k))
    w[:, DISTURBED_INPUTS.index("n_theta")] = rng.normal(
        0.0, settings.noise_theta_rad * scale, (batch, k))
    return w


def simulate_batch(loops: StateSpace, inputs: FloatArray) -> FloatArray:
    """Outputs of N sampled loops from rest, ``[N, out, K]``, for inputs ``[N, in, K]``.

    Parameters
    ----------
    loops : StateSpace
        Sampled systems, batch shape ``(N,)``.
    inputs : ndarray, shape (N, in, K)
        Their input samples.

    Examples
    --------
    >>> s = StateSpace(np.full((1, 1, 1), 0.5), np.ones((1, 1, 1)), np.ones((1, 1, 1)),
    ...                np.zeros((1, 1, 1)), dt=1.0)
    >>> simulate_batch(s, np.ones((1, 1, 4)))[0, 0]
    array([0.  , 1.  , 1.5 , 1.75])
    """
    a = loops.A
    n_sys, k = inputs.shape[0], inputs.shape[2]
    n = a.shape[-1]
    bu = np.einsum("nij,njk->kni", loops.B, inputs).reshape(k, n_sys * n)  # [K, N·n]
    if n_sys * n <= 512:
        # one block-diagonal matrix: a plain matrix-vector product a sample
        big = np.zeros((n_sys * n, n_sys * n))
        for i in range(n_sys):
            big[i * n:(i + 1) * n, i * n:(i + 1) * n] = a[i]
        step = big.T.copy()
        states = np.empty((k, n_sys * n))
        states[0] = 0.0
        for i in range(k - 1):
            np.matmul(states[i], step, out=states[i + 1])
            states[i + 1] += bu[i]
        x = states.reshape(k, n_sys, n)
    else:
        x = np.empty((k, n_sys, n))
        x[0] = 0.0
        at = np.swapaxes(a, 1, 2)
        for i in range(k - 1):
            x[i + 1] = np.einsum("ni,nij->nj", x[i], at) + bu[i].reshape(n_sys, n)
    out = (np.einsum("noi,kni->nok", loops.C, x)
           + np.einsum("noi,nik->nok", loops.D, inputs))
    return np.asarray(out, dtype=float)


def _plants(stages: Sequence[StageParameters], dt: float) -> StateSpace:
    arrays = {k: np.array([getattr(p, k) for p in stages], dtype=float) for k in parameter_names()}
    return zoh(plant_system(arrays), dt)


def _controllers(splits: StateSpace,
                 controllers: tuple[RationalController, RationalController], rate: float
                 ) -> StateSpace:
    c1, c2 = controllers
    return sampled_parts(controller_system(c1), controller_system(c2), splits, rate)


def _hybrid_splits(nominal: StageParameters, drives: Sequence[Hybrid]) -> StateSpace:
    """The splits of N hybrids (one order and form) as one batched system, on the nominal model."""
    ratios = np.array([d.constant_ratios(nominal) for d in drives])
    cut = np.array([d.cutoff(nominal) for d in drives])
    return kernel.hybrid_split(ratios[:, 0], ratios[:, 1], cut, drives[0].filter_order,
                               drives[0].form)


@dataclass(frozen=True)
class _MoveResult:
    peak_theta_urad: FloatArray  # [N]
    peak_force_n: FloatArray  # [N, 2]
    stable: BoolArray
    signals: FloatArray  # [N, out, K] (outputs of LOOP_OUTPUTS)


def _run_move(plants: StateSpace, k_blocks: StateSpace, w: FloatArray) -> _MoveResult:
    loops = close_loop(plants, k_blocks)
    ok = np.asarray(is_stable(loops), dtype=bool).reshape(-1)
    n = plants.A.shape[0]
    if not ok.all():
        # an unstable loop is not simulated (it would overflow): report it
        y = np.full((n, len(LOOP_OUTPUTS), w.shape[-1]), np.nan)
        if ok.any():
            y[ok] = simulate_batch(loops[ok], w[ok])
    else:
        y = simulate_batch(loops, w)
    e_theta = y[:, LOOP_OUTPUTS.index("e_theta")]
    forces = np.stack([np.max(np.abs(y[:, LOOP_OUTPUTS.index(f)]), axis=-1)
                       for f in ("f_x1", "f_x2")], axis=-1)
    return _MoveResult(np.max(np.abs(e_theta), axis=-1) * 1e6, forces, ok, y)


def _measured(y: FloatArray, w: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """What the estimator sees: x_m, θ_y with sensor noise, and the three commands."""
    i = LOOP_OUTPUTS.index
    return (y[:, i("x_m")] + w[:, DISTURBED_INPUTS.index("n_x")],
            y[:, i("theta_y")] + w[:, DISTURBED_INPUTS.index("n_theta")],
            y[:, i("f_x1")], y[:, i("f_x2")], y[:, i("tau_y")])


def true_optimal(stages: Sequence[StageParameters],
                 controllers: tuple[RationalController, RationalController],
                 nominal: StageParameters, law: AdaptationSettings | None = None,
                 settings: ScenarioSettings | None = None) -> FloatArray:
    """``(a_r, a_g, cutoff_hz)`` of the step-optimal hybrid on each true stage (the reference).

    :func:`optimal_targets` started from the paper's rule on each true stage.

    Parameters
    ----------
    stages : sequence of StageParameters
        The true stages.
    controllers : (c1, c2)
        The loop's controllers (the nominal ones).
    nominal : StageParameters
        The model (bounds the cutoff).
    law : AdaptationSettings, optional
        The bounds.
    settings : ScenarioSettings, optional
        Rate and step test.

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> true_optimal([p], design_axis_controllers(p, 20.0), p).shape
    (1, 3)
    """
    cfg = settings or ScenarioSettings()
    start = np.array([[*Hybrid().constant_ratios(s), break_frequency_hz(s)] for s in stages])
    t, _ = optimal_targets(stages, start, controllers, nominal, law, cfg.sample_rate_hz,
                           cfg.step_m, cfg.step_duration_s)
    return t


def true_tuned(stage: StageParameters) -> ImplementedDrive:
    """The hybrid tuned on the true stage (paper rule, true motors, true break frequency).

    The reference of the goals: what a controller that knew the true stage
    exactly would run (the controllers stay the nominal ones).

    Parameters
    ----------
    stage : StageParameters
        The true stage, SI units.

    Examples
    --------
    >>> true_tuned(StageParameters()).label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    return ImplementedDrive(Hybrid().resolved(stage), stage)


@dataclass(frozen=True)
class AdaptiveRun:
    """The scenario's results, one entry a move.

    Parameters
    ----------
    nominal : StageParameters
        The model the controller has.
    plant : StageParameters
        The true stage before payloads.
    settings : ScenarioSettings
        The scenario.
    move_time_s : ndarray, shape (M,)
        When each move starts, s (moves back to back).
    true_L_g2_m : ndarray, shape (M,)
        The true CoG height during each move, m.
    L_g2_estimate_m : ndarray, shape (M,)
        The estimate after each move, m.
    L_g2_std_m : ndarray, shape (M,)
        Its standard error after each move, m.
    peak_theta_error_urad : dict of str to ndarray
        Strategy (:data:`STRATEGIES` present, and ``"true-tuned"``) to the peak
        |e_θ| of each move, µrad (noise included).
    peak_force_n : dict of str to ndarray
        Strategy to the larger motor's peak force of each move, N.
    drives : tuple of dict
        The adaptive hybrid during each move, in the one JSON form.
    frozen : ndarray of bool, shape (M,)
        Moves after which the adaptive update was frozen.
    final_drive : Hybrid
        The adaptive hybrid after the last move.
    retune_seconds : float
        The FRF experiment time the re-tuning strategy spent, s.
    converged_after_moves : int or None
        Moves after the last payload change until the adaptive hybrid's peak error stays
        within ``1.1×`` of the true-tuned hybrid's (None if it never does).
    """

    nominal: StageParameters
    plant: StageParameters
    settings: ScenarioSettings
    move_time_s: FloatArray
    true_L_g2_m: FloatArray
    L_g2_estimate_m: FloatArray
    L_g2_std_m: FloatArray
    peak_theta_error_urad: dict[str, FloatArray]
    peak_force_n: dict[str, FloatArray]
    drives: tuple[dict[str, Any], ...]
    frozen: BoolArray
    final_drive: Hybrid
    retune_seconds: float
    converged_after_moves: int | None

    @property
    def converged_after_s(self) -> float | None:
        """``converged_after_moves`` in seconds of motion, s."""
        m = self.converged_after_moves
        if m is None:
            return None
        start = _last_change(self.settings)
        end = start + m
        times = np.append(self.move_time_s, self._end_s)
        return float(times[min(end, times.size - 1)] - times[start])

    @property
    def _end_s(self) -> float:
        k = self.settings
        last = k.moves - 1
        return float(self.move_time_s[-1] + _move_duration(k, last))

    def to_dict(self) -> dict[str, Any]:
        """JSON form (lists, one entry a move)."""
        return {
            "peak_theta_error_urad": self.peak_theta_error_urad["adaptive"].tolist(),
            "L_g2_estimate_m": self.L_g2_estimate_m.tolist(),
            "L_g2_std_m": self.L_g2_std_m.tolist(),
            "true_L_g2_m": self.true_L_g2_m.tolist(),
            "converged_after_moves": self.converged_after_moves,
            "converged_after_s": self.converged_after_s,
            "drive": self.final_drive.to_dict(),
            "drives": list(self.drives),
            "frozen": self.frozen.tolist(),
            "move_time_s": self.move_time_s.tolist(),
            "strategies": {k: v.tolist() for k, v in self.peak_theta_error_urad.items()},
            "peak_force_n": {k: v.tolist() for k, v in self.peak_force_n.items()},
            "retune_experiment_s": self.retune_seconds,
            "payloads": [c.to_dict() for c in self.settings.payloads],
        }


def _move_duration(settings: ScenarioSettings, move: int) -> float:
    if settings.kind(move) == "step":
        return settings.step_duration_s + settings.dt
    return float(settings.profile.sample(settings.sample_rate_hz).t.size * settings.dt)


def _last_change(settings: ScenarioSettings) -> int:
    return max((c.move for c in settings.payloads), default=0)


def _converged(adaptive: FloatArray, reference: FloatArray, start: int,
               factor: float = 1.1) -> int | None:
    ok = adaptive[start:] <= factor * reference[start:]
    if not ok.size or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if bad.size else 0


def _retuned(stage: StageParameters, nominal: StageParameters, known: StageParameters,
             controllers: tuple[RationalController, RationalController], seed: int,
             noise_scale: float) -> tuple[Drive, float]:
    """Re-tune from a fresh FRF measurement on the true stage (the tune path), and its time."""
    from stagedecouple.drive.drives import FixedHeight
    from stagedecouple.experiment.identify import identify, tune
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf

    cfg = MeasurementSettings(f_max_hz=500.0, resolution_hz=2.0, periods=3, seed=seed,
                              noise_x_m=1e-9 * noise_scale,
                              noise_theta_rad=0.1e-6 * noise_scale)
    height = -0.033
    frf = measure_frf(stage, ImplementedDrive(FixedHeight(height), nominal), cfg,
                      controllers=controllers)
    fitted = identify(frf, known, L_fx=height)
    drive = tune(fitted).drive()
    seconds = 2 * (cfg.periods + cfg.transient_periods) / cfg.resolution_hz
    return ImplementedDrive(drive.resolved(fitted.parameters), fitted.parameters), seconds


def run_scenario(
    nominal: StageParameters,
    plant: StageParameters,
    settings: ScenarioSettings | None = None,
    adaptation: AdaptationSettings | None = None,
    estimator: EstimatorSettings | None = None,
    robust_drive: Drive | None = None,
    retune: bool = True,
) -> AdaptiveRun:
    """Repeated moves on the true stage for the five strategies (see the module docstring).

    Every strategy sees the same noise in each move (common random numbers).
    The adaptive hybrid starts as the paper's rule on the nominal model; the
    known mass for re-tuning is the nominal ``M_x2`` plus the payloads' masses
    (weighed), their heights are unknown.

    Parameters
    ----------
    nominal : StageParameters
        The model the controller has, SI units.
    plant : StageParameters
        The true stage before any payload.
    settings : ScenarioSettings, optional
        Moves, noise, payloads.
    adaptation : AdaptationSettings, optional
        The update law.
    estimator : EstimatorSettings, optional
        The estimator's band limit and recursion.
    robust_drive : Drive, optional
        A robust hybrid (``optimize``) to compare; left out if None.
    retune : bool
        Whether to run the re-tuning strategy (an FRF measurement and a fit after
        every payload change; the slowest part).

    Examples
    --------
    >>> p = StageParameters()
    >>> run = run_scenario(p, p.replace(L_g2=-0.06), ScenarioSettings(moves=4), retune=False)
    >>> peaks = run.peak_theta_error_urad
    >>> bool(peaks["adaptive"][-2] < peaks["paper rule"][-2])   # a step move
    True
    """
    cfg = settings or ScenarioSettings()
    law = adaptation or AdaptationSettings()
    ctrl = design_axis_controllers(nominal, cfg.pole_hz)
    rate = cfg.sample_rate_hz
    rng = np.random.default_rng(cfg.seed)
    fixed: dict[str, Drive] = {"paper rule": Hybrid().resolved(nominal)}
    if robust_drive is not None:
        fixed["robust"] = robust_drive.resolved(nominal)
    fixed["exact"] = ExactDecoupling(nominal)
    fixed_k = {name: _controllers(ImplementedDrive(d, nominal).split(nominal), ctrl,
                                  rate) for name, d in fixed.items()}
    est = CoGEstimator.start(nominal, replace(estimator or EstimatorSettings()))
    adaptive = Hybrid().resolved(nominal)
    names = [*fixed, *(("re-tuned",) if retune else ()), "adaptive", "true-tuned",
             "true-optimal"]
    targets = _Targets(1, nominal, law, ctrl, cfg)
    peaks = {n: np.zeros(cfg.moves) for n in names}
    forces = {n: np.zeros(cfg.moves) for n in names}
    est_lg, est_std, truth = (np.zeros(cfg.moves) for _ in range(3))
    frozen = np.zeros(cfg.moves, dtype=bool)
    drives: list[dict[str, Any]] = []
    times = np.zeros(cfg.moves)
    retune_s = 0.0
    retuned_k: StateSpace | None = None
    stage_before: StageParameters | None = None
    known = nominal
    last_force = 0.0
    t = 0.0
    for m in range(cfg.moves):
        stage = cfg.stage_at(plant, m)
        if stage != stage_before:
            known = nominal
            for c in cfg.payloads:
                if c.move <= m:
                    known = known.replace(M_x2=known.M_x2 + c.mass_kg)
            if retune:
                drive, seconds = _retuned(stage, nominal, known, ctrl, cfg.seed + m,
                                          cfg.noise_scale)
                retune_s += seconds
                retuned_k = _controllers(drive.split(nominal), ctrl, rate)
            true_k = _controllers(true_tuned(stage).split(nominal), ctrl, rate)
            best = true_optimal([stage], ctrl, nominal, law, cfg)[0]
            optimal_k = _controllers(kernel.hybrid_split(*best), ctrl, rate)
            stage_before = stage
        times[m] = t
        t += _move_duration(cfg, m)
        truth[m] = stage.L_g2
        drives.append(adaptive.to_dict())
        adaptive_k = _controllers(ImplementedDrive(adaptive, nominal).split(nominal),
                                  ctrl, rate)
        blocks = [fixed_k[n] for n in fixed]
        if retune and retuned_k is not None:
            blocks.append(retuned_k)
        blocks += [adaptive_k, true_k, optimal_k]
        k_all = _stack(blocks)
        plants = _plants([stage] * len(names), cfg.dt)
        w = np.repeat(move_inputs(cfg, nominal, m, rng), len(names), axis=0)
        result = _run_move(plants, k_all, w)
        for i, n in enumerate(names):
            peaks[n][m] = result.peak_theta_urad[i]
            forces[n][m] = float(np.max(result.peak_force_n[i]))
        ia = names.index("adaptive")
        xm, th, f1, f2, tau = (s[ia:ia + 1] for s in _measured(result.signals, w))
        est = est.update(xm, th, f1, f2, tau, cfg.dt)
        one = _first(est.estimate())
        est_lg[m], est_std[m] = float(one.L_g2), float(one.std_L_g2)
        last_force = float(np.max(result.peak_force_n[ia]))
        target = targets(est)[0]
        adaptive, moved = adapted_drive(adaptive, target, float(one.std_ratio_cog), nominal, law,
                                        last_force)
        frozen[m] = not moved
    reference = "true-optimal" if law.target == "optimal" else "true-tuned"
    conv = _converged(peaks["adaptive"], peaks[reference], _last_change(cfg))
    return AdaptiveRun(nominal, plant, cfg, times, truth, est_lg, est_std, peaks, forces,
                       tuple(drives), frozen, adaptive, retune_s, conv)


def _first(e: CoGEstimate) -> CoGEstimate:
    """The first estimator's estimate of a stack of one."""
    return CoGEstimate(**{k: np.asarray(v).reshape(-1)[0]
                          for k, v in e.__dict__.items()})


def _stack(blocks: Sequence[StateSpace]) -> StateSpace:
    size = max(b.n_states for b in blocks)

    def grow(b: StateSpace) -> tuple[FloatArray, ...]:
        pad = size - b.n_states  # zero states that nothing drives and nothing reads
        a = np.zeros((size, size))
        a[:b.n_states, :b.n_states] = b.A
        bb = np.zeros((size, b.B.shape[-1]))
        bb[:b.n_states] = b.B
        c = np.zeros((b.C.shape[-2], size))
        c[:, :b.n_states] = b.C
        del pad
        return a, bb, c, b.D

    parts = [grow(b) for b in blocks]
    a, b, c, d = (np.stack([p[i] for p in parts]) for i in range(4))
    return StateSpace(a, b, c, d, blocks[0].dt)


# --------------------------------------------------------------------------- uncertainty


@dataclass(frozen=True)
class _RatioDrive(Drive):
    """A first-order hybrid given by its ratios on the true motors (the true-optimal reference)."""

    ratios: tuple[float, float, float]
    kind = Hybrid.kind

    @property
    def label(self) -> str:
        return "hybrid (ratios)"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "hybrid", "ratios": list(self.ratios)}

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        return self.ratios[:2]

    def split(self, params: StageParameters) -> StateSpace:
        return kernel.hybrid_split(*self.ratios)

    def resolved(self, params: StageParameters) -> _RatioDrive:
        return self


class AdaptiveTester(StepTester):
    """A :class:`~stagedecouple.studies.robust.StepTester` whose drive adapts on each stage first.

    ``run(drive, stages)`` runs ``moves`` moves of the scenario on every stage
    (batched, noise included, the adaptive hybrid starting from ``drive``), then
    the noiseless step test of each stage's final hybrid: the adaptive hybrid
    *after convergence*, which :func:`stagedecouple.studies.robust.worst_case`
    and the Monte Carlo then search over. ``mode="true-tuned"`` runs the hybrid
    tuned on each true stage instead (the reference).

    Parameters
    ----------
    nominal : StageParameters
        The model the controller has.
    scenario : ScenarioSettings, optional
        Moves and noise of the adaptation.
    adaptation : AdaptationSettings, optional
        The update law.
    estimator : EstimatorSettings, optional
        The estimator.
    mode : {"adaptive", "true-tuned", "true-optimal"}
        What is tested on each stage: the adaptive hybrid after the moves, the
        paper's rule on the true stage, or the step-optimal hybrid on the true stage.

    Examples
    --------
    >>> p = StageParameters()
    >>> t = AdaptiveTester(p, ScenarioSettings(moves=3))
    >>> peaks = t.run(Hybrid(), [p.replace(L_g2=-0.06)])
    >>> bool(peaks.theta_urad[0] < 20.0)
    True
    """

    def __init__(self, nominal: StageParameters, scenario: ScenarioSettings | None = None,
                 adaptation: AdaptationSettings | None = None,
                 estimator: EstimatorSettings | None = None,
                 mode: Literal["adaptive", "true-tuned", "true-optimal"] = "adaptive") -> None:
        super().__init__(nominal)
        self.scenario = scenario or ScenarioSettings()
        self.adaptation = adaptation or AdaptationSettings()
        self.estimator = estimator or EstimatorSettings()
        self.mode = mode
        self.final_drives: list[Hybrid] = []

    def adapt(self, drive: Hybrid, stages: Sequence[StageParameters]
              ) -> tuple[list[Hybrid], BoolArray]:
        """The adaptive hybrid after the scenario's moves on each stage, and which stayed stable.

        Parameters
        ----------
        drive : Hybrid
            The starting hybrid, resolved on the nominal model.
        stages : sequence of StageParameters
            The true stages.
        """
        cfg, nominal = self.scenario, self.nominal
        n = len(stages)
        rng = np.random.default_rng(cfg.seed)
        est = CoGEstimator.start(nominal, self.estimator, (n,))
        current = [drive] * n
        plants = _plants(list(stages), cfg.dt)
        stable = np.ones(n, dtype=bool)
        targets = _Targets(n, nominal, self.adaptation, self.controllers, cfg)
        for m in range(cfg.moves):
            k = _controllers(_hybrid_splits(nominal, current), self.controllers,
                             cfg.sample_rate_hz)
            w = move_inputs(cfg, nominal, m, rng, n)
            result = _run_move(plants, k, w)
            stable &= result.stable
            signals = np.nan_to_num(result.signals)  # an unstable loop teaches nothing
            xm, th, f1, f2, tau = _measured(signals, w)
            est = est.update(xm, th, f1, f2, tau, cfg.dt)
            std = np.reshape(est.estimate().std_ratio_cog, -1)
            forces = np.nan_to_num(result.peak_force_n.max(axis=-1), nan=np.inf)
            goal = targets(est)
            for i in range(n):
                current[i], _ = adapted_drive(current[i], goal[i], float(std[i]), nominal,
                                              self.adaptation, float(forces[i]))
        return current, stable

    def run(self, drive: Drive, stages: Sequence[StageParameters] | StateSpace,
            forces: bool = False) -> StepPeaks:
        """The step test after adaptation (or of the true-tuned hybrid) on each stage.

        Parameters
        ----------
        drive : Drive
            The starting drive (a hybrid; others start from the paper's rule).
        stages : sequence of StageParameters
            The true stages (sampled plants are not accepted: the adaptation needs them).
        forces : bool, optional
            Whether to compute the motor forces too.
        """
        if isinstance(stages, StateSpace):
            raise InputError("AdaptiveTester needs the stages, not their sampled plants")
        if not stages:
            return super().run(drive, stages, forces)
        start = drive.drive if isinstance(drive, ImplementedDrive) else drive
        start = start.resolved(self.nominal) if isinstance(start, Hybrid) \
            else Hybrid().resolved(self.nominal)
        if self.mode == "true-tuned":
            finals: list[Drive] = [true_tuned(s) for s in stages]
        elif self.mode == "true-optimal":
            best = true_optimal(stages, self.controllers, self.nominal, self.adaptation,
                                self.scenario)
            finals = [_RatioDrive((float(b[0]), float(b[1]), float(b[2]))) for b in best]
        else:
            adapted, during = self.adapt(start, stages)
            self.final_drives = adapted
            finals = [ImplementedDrive(d, self.nominal) for d in adapted]
        parts = [StepTester.run(self, d, [s], forces) for d, s in zip(finals, stages,
                                                                       strict=True)]
        stable = np.concatenate([p.stable for p in parts])
        if self.mode == "adaptive":
            stable &= during
        theta = np.where(stable, np.concatenate([p.theta_urad for p in parts]), np.nan)
        return StepPeaks(stable, theta, np.concatenate([p.force_n for p in parts]))


@dataclass(frozen=True)
class StrategyRow:
    """One strategy over the uncertainty set: the step test's peak θ_y error, µrad.

    Parameters
    ----------
    name : str
        The strategy.
    nominal_urad : float
        On the nominal stage.
    mean_urad, p95_urad : float
        Monte Carlo mean and 95th percentile (unstable counted as +inf in p95).
    worst_urad : float
        The worst case found (a lower bound; the Monte Carlo maximum where no search ran).
    searched : bool
        Whether a worst-case search ran (else ``worst_urad`` is the sample's maximum).
    moves_to_converge : float or None
        Moves until converged (0 for a fixed drive; None if not applicable).
    n_samples : int
        Monte Carlo stages.
    """

    name: str
    nominal_urad: float
    mean_urad: float
    p95_urad: float
    worst_urad: float
    searched: bool
    moves_to_converge: float | None
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dict(self.__dict__)


def evaluate_over_uncertainty(
    nominal: StageParameters,
    n_samples: int = 50,
    seed: int = 0,
    scenario: ScenarioSettings | None = None,
    robust_drive: Drive | None = None,
    retune_samples: int = 8,
    worst_search: bool = True,
) -> list[StrategyRow]:
    """The comparison table of the goals: every strategy on the uncertainty set of ``optimize``.

    ±10 % on every stage parameter and a payload moving the CoG by ±20 %
    (:func:`stagedecouple.studies.robust.default_uncertainty`), a seeded Monte Carlo
    sample and the worst-case search of :func:`stagedecouple.studies.robust.worst_case`.
    Fixed drives are tested as in ``robust``; the adaptive hybrid after
    ``scenario.moves`` moves (with noise) on each stage (:class:`AdaptiveTester`);
    the hybrid tuned on each true stage likewise; re-tuning (an FRF measurement
    and a fit per stage, seconds each) on the first ``retune_samples`` stages, its
    worst case the maximum over them. Rows: CoR (fixed), paper rule, robust (if
    given), exact, re-tuned, adaptive, true-tuned.

    Parameters
    ----------
    nominal : StageParameters
        The model, SI units.
    n_samples : int
        Monte Carlo stages.
    seed : int
        Their seed.
    scenario : ScenarioSettings, optional
        The adaptation's moves and noise (default 20 moves, step and scan).
    robust_drive : Drive, optional
        The robust hybrid to include.
    retune_samples : int
        Stages re-tuned (0 to leave the row out).
    worst_search : bool
        Whether to run the worst-case search (else the Monte Carlo maximum).

    Examples
    --------
    >>> rows = evaluate_over_uncertainty(StageParameters(), n_samples=2, retune_samples=0,
    ...                                  scenario=ScenarioSettings(moves=2), worst_search=False)
    >>> [r.name for r in rows][:3]
    ['CoR', 'paper rule', 'exact']
    """
    from stagedecouple.drive.drives import FixedHeight
    from stagedecouple.studies.robust import (
        Statistics,
        WorstCaseSettings,
        default_uncertainty,
        draw_stages,
        worst_case,
    )

    cfg = scenario or ScenarioSettings()
    box = default_uncertainty(nominal)
    sample = draw_stages(nominal, box, n_samples, seed)
    plain = StepTester(nominal)
    rows: list[StrategyRow] = []
    light = WorstCaseSettings(corner_parameters=4, starts=1, maxiter=4)

    def row(name: str, tester: StepTester, drive: Drive, moves: float | None,
            budget: WorstCaseSettings | None) -> None:
        nom = tester.run(drive, [nominal]).objective[0]
        values = tester.run(drive, list(sample.stages)).objective
        stats = Statistics.of(values)
        if worst_search:
            wc = worst_case(drive, nominal, box, known=(sample.points, values), settings=budget,
                            tester=tester).peak_theta_error_urad
        else:
            wc = stats.max
        rows.append(StrategyRow(name, float(nom), stats.mean, stats.p95, float(wc),
                                worst_search, moves, len(sample)))

    row("CoR", plain, FixedHeight("cor"), 0, None)
    row("paper rule", plain, Hybrid(), 0, None)
    if robust_drive is not None:
        row("robust", plain, robust_drive, 0, None)
    row("exact", plain, ExactDecoupling(), 0, None)
    if retune_samples:
        ctrl = plain.controllers
        stages = [nominal, *sample.stages[:retune_samples]]
        vals = []
        for i, s in enumerate(stages):
            d, _ = _retuned(s, nominal, nominal, ctrl, seed + i, 1.0)
            vals.append(plain.run(d, [s]).objective[0])
        st = Statistics.of(np.array(vals[1:]))
        rows.append(StrategyRow("re-tuned", float(vals[0]), st.mean, st.p95, st.max, False, 0,
                                len(stages) - 1))
    adaptive = AdaptiveTester(nominal, cfg)
    row("adaptive", adaptive, Hybrid(), float(cfg.moves), light)
    row("true-tuned", AdaptiveTester(nominal, cfg, mode="true-tuned"), Hybrid(), None, light)
    row("true-optimal", AdaptiveTester(nominal, cfg, mode="true-optimal"), Hybrid(), None, light)
    return rows

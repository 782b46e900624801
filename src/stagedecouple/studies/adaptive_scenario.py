"""The adaptive hybrid's scenario: repeated moves on a stage whose payload changes.

:func:`run_scenario` runs repeated moves — the 100 µm step test and the scan
test (:mod:`stagedecouple.studies.scan`), alternately and in alternating
directions — on a true stage whose payload may change between moves
(:func:`~stagedecouple.model.parameters.with_payload`, :class:`PayloadChange`),
with the sensor noise of the virtual experiment (:func:`move_inputs`), for five
strategies (:data:`STRATEGIES`): the paper's rule on the nominal model, a robust
hybrid (given), the exact drive on the nominal model, re-tuning from a fresh FRF
measurement after every payload change (:func:`retuned_drive`,
:mod:`stagedecouple.experiment.identify`), and the adaptive hybrid
(:mod:`stagedecouple.studies.adaptation`, fed by
:mod:`stagedecouple.studies.cog_estimator`); beside them the hybrids tuned on
the true stage (:func:`true_tuned`, :func:`true_optimal`), the references of the
goals. All strategies of a move are one batched simulation
(:mod:`stagedecouple.studies.batched_moves`); the result is an
:class:`AdaptiveRun`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from stagedecouple._checks import integer, positive
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import Drive, ExactDecoupling, Hybrid
from stagedecouple.drive.implemented import ImplementedDrive
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import DISTURBED_INPUTS, RationalController
from stagedecouple.loop.design import PIDController, design_axis_controllers
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, with_payload
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.studies.adaptation import (
    AdaptationSettings,
    Supervisor,
    TargetSearch,
    adapted_drive,
    optimal_targets,
)
from stagedecouple.studies.batched_moves import (
    controller_blocks,
    measured_signals,
    run_move,
    sampled_plants,
    stack_blocks,
)
from stagedecouple.studies.cog_estimator import CoGEstimate, CoGEstimator, EstimatorSettings
from stagedecouple.studies.robust import EvaluationSettings
from stagedecouple.studies.scan import ScanProfile, feedforward_force

__all__ = [
    "REFERENCES",
    "STRATEGIES",
    "AdaptiveRun",
    "PayloadChange",
    "ScenarioSettings",
    "model_warning",
    "move_inputs",
    "move_records",
    "parse_payload_change",
    "retuned_drive",
    "run_scenario",
    "target_search",
    "true_optimal",
    "true_tuned",
]

STRATEGIES = ("paper rule", "robust", "exact", "re-tuned", "adaptive")
"""The five strategies the scenario compares (``robust`` only when a robust drive is given,
``re-tuned`` only when re-tuning runs)."""

REFERENCES = ("true-tuned", "true-optimal")
"""The references beside them: the paper's rule and the optimal first-order hybrid (by the
law's criterion) on the true stage: what a controller that knew the true stage would run."""

MoveKind = Literal["step", "scan"]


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
    test : StepTest
        A step move: the step (m) and its length (s, at most 100).
    profile : ScanProfile
        The scan move.
    loop : LoopSettings
        The sampled loop: its rate (Hz), the nominal controllers' poles (Hz) and axis
        models, the computation delay between controller and plant (samples; the
        estimator is given the commands the plant receives, which the controller knows).
    noise_x_m, noise_theta_rad : float
        RMS sensor noise (the virtual experiment's defaults), m and rad.
    noise_scale : float
        A factor on both noise levels.
    payloads : tuple of PayloadChange
        Payloads added before given moves (they add up).
    seed : int
        Seed of the noise.
    """

    _: KW_ONLY
    moves: int = 20
    pattern: tuple[MoveKind, ...] = ("step", "scan")
    test: StepTest = StepTest()
    profile: ScanProfile = field(default_factory=ScanProfile)
    loop: LoopSettings = LoopSettings()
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
        positive("duration_s", self.test.duration_s, largest=100.0)
        if self.loop.sample_rate_hz is None:
            raise InputError("the adaptive scenario runs the sampled loop (give a sample rate)")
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
    def sample_rate_hz(self) -> float:
        """The loop's sample rate, Hz (always sampled here)."""
        assert self.loop.sample_rate_hz is not None  # checked on construction
        return self.loop.sample_rate_hz

    @property
    def dt(self) -> float:
        """The sample time, s."""
        return 1.0 / self.sample_rate_hz

    @property
    def step_test(self) -> EvaluationSettings:
        """The step test of a step move on this scenario's loop (rate, poles, model, delay)."""
        return EvaluationSettings(loop=self.loop, test=self.test)

    def controllers(self, nominal: StageParameters) -> tuple[PIDController, PIDController]:
        """c1, c2 designed on ``nominal`` at the loop's ``pole_hz`` on its ``nominal_model``.

        Parameters
        ----------
        nominal : StageParameters
            The model the controller has, SI units.
        """
        return design_axis_controllers(nominal, pole_hz=self.loop.pole_hz,
                                       nominal_model=self.loop.nominal_model)

    def blocks(self, splits: StateSpace,
               controllers: tuple[RationalController, RationalController]) -> StateSpace:
        """The sampled controller blocks of ``splits`` on this loop (rate, delay).

        Parameters
        ----------
        splits : StateSpace
            Continuous force splits, any batch shape.
        controllers : (c1, c2)
            The loop's controllers.
        """
        return controller_blocks(splits, controllers, loop=self.loop)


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
        k = round(settings.test.duration_s * settings.sample_rate_hz) + 1
        w = np.zeros((batch, len(DISTURBED_INPUTS), k))
        w[:, DISTURBED_INPUTS.index("x_ref")] = sign * settings.test.step_m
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


def move_records(settings: ScenarioSettings, nominal: StageParameters) -> list[FloatArray]:
    """One noiseless input record ``[DISTURBED_INPUTS, K]`` of each kind of move the stage runs.

    The moves the controller knows it makes (the step and the scan of
    ``settings.pattern``, in its order, positive direction; a loop is linear, so
    the direction does not change a peak), on which the optimal target is searched.

    Parameters
    ----------
    settings : ScenarioSettings
        The scenario.
    nominal : StageParameters
        The model the scan's feedforward is computed on.

    Examples
    --------
    >>> [w.shape for w in move_records(ScenarioSettings(), StageParameters())]
    [(6, 4001), (6, 2151)]
    """
    quiet = replace(settings, noise_scale=0.0)
    firsts = {k: settings.pattern.index(k) for k in dict.fromkeys(settings.pattern)}
    return [move_inputs(quiet, nominal, m, np.random.default_rng(0))[0] for m in firsts.values()]


def target_search(n: int, nominal: StageParameters, law: AdaptationSettings,
                  controllers: tuple[RationalController, RationalController],
                  settings: ScenarioSettings) -> TargetSearch:
    """The :class:`~stagedecouple.studies.adaptation.TargetSearch` of N estimators on this scenario.

    Its optimal target is searched on the moves the stage runs
    (:func:`move_records`) when ``law.criterion == "moves"``, on the step test
    alone when ``"step"``; on the scenario's loop either way.

    Parameters
    ----------
    n : int
        The number of estimators.
    nominal : StageParameters
        The model the controller has.
    law : AdaptationSettings
        The update law (target and criterion).
    controllers : (c1, c2)
        The loop's controllers.
    settings : ScenarioSettings
        The scenario (moves, loop).

    Examples
    --------
    >>> p = StageParameters()
    >>> s = target_search(1, p, AdaptationSettings(), (None, None), ScenarioSettings())
    >>> [w.shape[-1] for w in s.records]
    [4001, 2151]
    """
    records = move_records(settings, nominal) if law.criterion == "moves" else None
    return TargetSearch(n, nominal, law, controllers, settings.step_test, records)


def true_optimal(stages: Sequence[StageParameters],
                 controllers: tuple[RationalController, RationalController],
                 nominal: StageParameters, *, law: AdaptationSettings | None = None,
                 settings: ScenarioSettings | None = None) -> FloatArray:
    """``(a_r, a_g, cutoff_hz)`` of the optimal hybrid on each true stage (the reference).

    :func:`optimal_targets` started from the paper's rule on each true stage, by
    the law's criterion (on :func:`move_records` for ``"moves"``, the step test for
    ``"step"``).

    Parameters
    ----------
    stages : sequence of StageParameters
        The true stages.
    controllers : (c1, c2)
        The loop's controllers (the nominal ones).
    nominal : StageParameters
        The model (bounds the cutoff).
    law : AdaptationSettings, optional
        The bounds and the criterion.
    settings : ScenarioSettings, optional
        The moves and the loop.

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> true_optimal([p], design_axis_controllers(p, pole_hz=20.0), p).shape
    (1, 3)
    """
    cfg = settings or ScenarioSettings()
    start = np.array([[*Hybrid().constant_ratios(s), break_frequency_hz(s)] for s in stages])
    rec = move_records(cfg, nominal) if (law or AdaptationSettings()).criterion == "moves" \
        else None
    t, _ = optimal_targets(stages, start, controllers, nominal, settings=law, test=cfg.step_test,
                           records=rec)
    return t


def true_tuned(plant: StageParameters) -> ImplementedDrive:
    """The hybrid tuned on the true stage (paper rule, true motors, true break frequency).

    The reference of the goals: what a controller that knew the true stage
    exactly would run (the controllers stay the nominal ones).

    Parameters
    ----------
    plant : StageParameters
        The true stage, SI units.

    Examples
    --------
    >>> true_tuned(StageParameters()).label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    return ImplementedDrive(Hybrid().resolved(plant), plant)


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
        Strategy (:data:`STRATEGIES` present, and :data:`REFERENCES`) to the peak
        |e_θ| of each move, µrad (noise included; NaN where that loop is unstable).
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
    model_valid : ndarray of bool, shape (M,)
        Whether the estimator found the model fitting each move's motion
        (:meth:`~stagedecouple.studies.cog_estimator.CoGEstimator.model_valid`).
    fit_ratio : ndarray, shape (M, 2)
        Each move's equation error over its noise floor (pitch, x).
    fallback : ndarray of bool, shape (M,)
        Moves after which the supervisor fell back to an earlier design
        (:class:`~stagedecouple.studies.adaptation.Supervisor`).
    warnings : tuple of str
        One line each: what the estimator and the supervisor found (model not valid,
        its likely cause, a fallback).
    effects : PlantEffects or None
        The true plant's effects beyond the model.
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
    _: KW_ONLY
    model_valid: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    fit_ratio: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    fallback: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    warnings: tuple[str, ...] = ()
    effects: PlantEffects | None = None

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
            "move_kind": [self.settings.kind(m) for m in range(self.settings.moves)],
            "strategies": [k for k in self.peak_theta_error_urad if k in STRATEGIES],
            "references": [k for k in self.peak_theta_error_urad if k in REFERENCES],
            "peak_theta_error_urad_by_strategy": {k: v.tolist() for k, v
                                                  in self.peak_theta_error_urad.items()},
            "peak_motor_force_n_by_strategy": {k: v.tolist() for k, v
                                               in self.peak_force_n.items()},
            "retune_experiment_s": self.retune_seconds,
            "payloads": [c.to_dict() for c in self.settings.payloads],
            "model_valid": self.model_valid.tolist(),
            "fit_ratio": self.fit_ratio.tolist(),
            "supervisor_fallback": self.fallback.tolist(),
            "warnings": list(self.warnings),
            "plant_effects": None if self.effects is None else self.effects.to_dict(),
        }


def _move_duration(settings: ScenarioSettings, move: int) -> float:
    if settings.kind(move) == "step":
        return settings.test.duration_s + settings.dt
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


def retuned_drive(plant: StageParameters, nominal: StageParameters, known: StageParameters,
                  controllers: tuple[RationalController, RationalController], seed: int,
                  noise_scale: float, *, loop: LoopSettings = LoopSettings(),
                  effects: PlantEffects | None = None) -> tuple[Drive, float]:
    """Re-tune from a fresh FRF measurement on the true stage (the tune path), and its time.

    The offline strategy: a multisine FRF measurement (2 Hz resolution to
    500 Hz, the virtual experiment's noise times ``noise_scale``) of the loop
    run with a fixed height of −33 mm, :func:`~stagedecouple.experiment.identify.identify`
    with the masses ``known``, and the paper's rule on the fitted stage
    (:func:`~stagedecouple.experiment.identify.tune`).

    Parameters
    ----------
    plant : StageParameters
        The true stage, SI units.
    nominal : StageParameters
        The model the controller has (the measured loop's drive is implemented on it).
    known : StageParameters
        What the fit takes as known (the nominal masses plus the weighed payloads).
    controllers : (c1, c2)
        The loop's controllers.
    seed : int
        Seed of the measurement noise.
    noise_scale : float
        Factor on the sensor noise.
    loop : LoopSettings
        The sampled loop the measurement runs: its rate (Hz) and computation delay
        (samples; the plant FRF, estimated from the plant inputs, does not contain it).
    effects : PlantEffects, optional
        What the true plant has beyond the model (:mod:`stagedecouple.model.effects`).

    Returns
    -------
    drive : Drive
        The re-tuned hybrid, implemented from the fitted stage.
    seconds : float
        The experiment's length, s of motion.

    Examples
    --------
    >>> p = StageParameters()
    >>> drive, seconds = retuned_drive(p.replace(L_g2=-0.06), p, p, design_axis_controllers(p),
    ...                                0, 1.0)
    >>> drive.label, seconds
    ('hybrid (0.0 mm, -60.0 mm, 13.44 Hz)', 4.0)
    """
    from stagedecouple.drive.drives import FixedHeight
    from stagedecouple.experiment.identify import identify, tune
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf

    if loop.sample_rate_hz is None:
        raise InputError("the re-tuning experiment runs the sampled loop (give a sample rate)")
    cfg = MeasurementSettings(f_max_hz=500.0, resolution_hz=2.0, periods=3, seed=seed,
                              noise_x_m=1e-9 * noise_scale,
                              noise_theta_rad=0.1e-6 * noise_scale,
                              sample_rate_hz=loop.sample_rate_hz)
    height = -0.033
    frf = measure_frf(plant, ImplementedDrive(FixedHeight(height), nominal), settings=cfg,
                      controllers=controllers, loop=loop, effects=effects)
    fitted = identify(frf, known, L_fx=height)
    drive = tune(fitted).drive()
    seconds = 2 * (cfg.periods + cfg.transient_periods) / cfg.resolution_hz
    return ImplementedDrive(drive.resolved(fitted.parameters), fitted.parameters), seconds


def run_scenario(
    nominal: StageParameters,
    plant: StageParameters,
    *,
    settings: ScenarioSettings | None = None,
    adaptation: AdaptationSettings | None = None,
    estimator: EstimatorSettings | None = None,
    robust_drive: Drive | None = None,
    retune: bool = True,
    effects: PlantEffects | None = None,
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
    effects : PlantEffects, optional
        What the true plant has beyond the model (:mod:`stagedecouple.model.effects`:
        a cable, an actuator lag, a sensor delay, motor gains), which no strategy knows;
        the references tuned on the true stage know its ``[stage]`` only.

    Examples
    --------
    >>> p = StageParameters()
    >>> run = run_scenario(p, p.replace(L_g2=-0.06), settings=ScenarioSettings(moves=4),
    ...                    retune=False)
    >>> peaks = run.peak_theta_error_urad
    >>> bool(peaks["adaptive"][-2] < peaks["paper rule"][-2])   # a step move
    True
    """
    cfg = settings or ScenarioSettings()
    law = adaptation or AdaptationSettings()
    ctrl = cfg.controllers(nominal)
    rng = np.random.default_rng(cfg.seed)
    fixed: dict[str, Drive] = {"paper rule": Hybrid().resolved(nominal)}
    if robust_drive is not None:
        fixed["robust"] = robust_drive.resolved(nominal)
    fixed["exact"] = ExactDecoupling(nominal)
    fixed_k = {name: cfg.blocks(ImplementedDrive(d, nominal).split(nominal), ctrl)
               for name, d in fixed.items()}
    est = CoGEstimator.start(nominal, settings=replace(estimator or EstimatorSettings()))
    adaptive = Hybrid().resolved(nominal)
    names = [*fixed, *(("re-tuned",) if retune else ()), "adaptive", "true-tuned",
             "true-optimal"]
    targets = target_search(1, nominal, law, ctrl, cfg)
    stale = adaptive
    supervisor = Supervisor(stale, nominal, tuple(dict.fromkeys(cfg.pattern)))
    valid = np.ones(cfg.moves, dtype=bool)
    fit = np.full((cfg.moves, 2), np.nan)
    fell_back = np.zeros(cfg.moves, dtype=bool)
    notes: list[str] = []
    invalid_since: int | None = None
    aimed: tuple[float, float, float] | None = None   # the target the running design came from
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
                drive, seconds = retuned_drive(stage, nominal, known, ctrl, cfg.seed + m,
                                               cfg.noise_scale, loop=cfg.loop,
                                               effects=effects)
                retune_s += seconds
                retuned_k = cfg.blocks(drive.split(nominal), ctrl)
            true_k = cfg.blocks(true_tuned(stage).split(nominal), ctrl)
            best = true_optimal([stage], ctrl, nominal, law=law, settings=cfg)[0]
            optimal_k = cfg.blocks(kernel.hybrid_split(*best), ctrl)
            stage_before = stage
        times[m] = t
        t += _move_duration(cfg, m)
        truth[m] = stage.L_g2
        drives.append(adaptive.to_dict())
        adaptive_k = cfg.blocks(ImplementedDrive(adaptive, nominal).split(nominal), ctrl)
        blocks = [fixed_k[n] for n in fixed]
        if retune and retuned_k is not None:
            blocks.append(retuned_k)
        blocks += [adaptive_k, true_k, optimal_k]
        k_all = stack_blocks(blocks)
        plants = sampled_plants([stage] * len(names), cfg.dt, effects)
        w = np.repeat(move_inputs(cfg, nominal, m, rng), len(names), axis=0)
        result = run_move(plants, k_all, w)
        for i, n in enumerate(names):
            peaks[n][m] = result.peak_theta_urad[i]
            forces[n][m] = float(np.max(result.peak_force_n[i]))
        ia = names.index("adaptive")
        changes_before = float(np.sum(est.changes))
        effects_before = est.effects
        if result.stable[ia]:  # an unstable loop teaches nothing, and freezes the update
            xm, th, f1, f2, tau = (s[ia:ia + 1] for s in measured_signals(result.signals, w))
            est = est.update(xm, th, f1, f2, tau, cfg.dt)
            last_force = float(np.max(result.peak_force_n[ia]))
        else:
            last_force = math.inf
        one = _first(est.estimate())
        est_lg[m], est_std[m] = float(one.L_g2), float(one.std_L_g2)
        fit[m] = np.reshape(est.fit_ratio, -1)[:2]
        valid[m] = bool(np.all(est.model_valid(law.fit_threshold)))
        if est.effects != effects_before:
            notes.append(f"move {m}: the model alone does not fit the motion; estimated "
                         f"{est.effects.describe()}, the adaptation tunes on the stage with "
                         f"{'them' if ', ' in est.effects.describe() else 'it'}")
            if valid[m]:
                invalid_since = None
        if not valid[m] and invalid_since is None:
            invalid_since = m
            notes.append(f"move {m}: {model_warning(fit[m], law.fit_threshold)}")
        changed = float(np.sum(est.changes)) > changes_before
        back, note = None, None
        if law.supervise:
            supervisor, back, note = supervisor.observe(adaptive, cfg.kind(m),
                                                        peaks["adaptive"][m], changed, aimed)
        target = targets(est)[0]
        moved = False
        if back is not None:
            adaptive, aimed, fell_back[m] = back, None, True
            notes.append(f"move {m}: {note}")
        elif invalid_since is None and (not law.supervise or (supervisor.ready
                                                              and not supervisor.blocked(target))):
            adaptive, moved = adapted_drive(adaptive, target, float(one.std_ratio_cog), nominal,
                                            settings=law, last_peak_force_n=last_force)
            if moved:
                aimed = target
        frozen[m] = not moved
    reference = "true-optimal" if law.target == "optimal" else "true-tuned"
    conv = _converged(peaks["adaptive"], peaks[reference], _last_change(cfg))
    return AdaptiveRun(nominal, plant, cfg, times, truth, est_lg, est_std, peaks, forces,
                       tuple(drives), frozen, adaptive, retune_s, conv, model_valid=valid,
                       fit_ratio=fit, fallback=fell_back,
                       warnings=tuple(notes), effects=effects)


def model_warning(fit_ratio: FloatArray, threshold: float) -> str:
    """One line: the model does not fit the motion, by how much, and the likely cause.

    Which equation does not fit names the cause: the x equation takes a stiffness or
    a damping at x (its coefficients are free), so a pitch equation alone that does not
    fit is a force at a height the model lacks (a cable above or below the CoR); the x
    equation alone, motors that deliver other forces than commanded (their gains); both,
    a plant that answers the commands late (an actuator lag, a sensor delay).

    Parameters
    ----------
    fit_ratio : ndarray, shape (2,)
        The equation errors over their noise floors (pitch, x).
    threshold : float
        The largest ratio of a model that fits.

    Examples
    --------
    >>> print(model_warning(np.array([40.0, 0.2]), 3.0).split("likely cause: ")[1])
    a force on the stage at a height the model lacks (a cable's stiffness?)
    """
    pitch, x = (float(v) for v in fit_ratio)
    bad_p, bad_x = not pitch <= threshold, not x <= threshold
    if bad_p and not bad_x:
        cause = "a force on the stage at a height the model lacks (a cable's stiffness?)"
    elif bad_x and not bad_p:
        cause = "motors that deliver other forces than commanded (motor gains?)"
    else:
        cause = "a plant that answers the commands late (an actuator lag or a sensor delay?)"
    return (f"the model does not fit the motion (equation error {pitch:.3g}x its noise floor "
            f"in pitch, {x:.3g}x in x; above {threshold:g} is not the model): the adaptation "
            f"is frozen; likely cause: {cause}")


def _first(e: CoGEstimate) -> CoGEstimate:
    """The first estimator's estimate of a stack of one."""
    return CoGEstimate(**{k: np.asarray(v).reshape(-1)[0]
                          for k, v in e.__dict__.items()})



"""The virtual FRF experiment: the stabilized stage measured in closed loop.

A real stage cannot be run open loop, so its plant FRF is measured with the
loops of Fig. 9 closed. One multisine at a time is added to the controller
output f_x* (experiment 1) and to τ_y* (experiment 2); the sampled loop runs
with sensor noise on x_m and θ_y; after transient periods are discarded, the
spectra at the excited lines are averaged over periods.

Estimator (the *indirect* method through the excitation): in experiment j,
let ``Y_j`` be the averaged spectrum of the measured outputs (x_m, θ_y) and
``U_j`` that of the plant inputs (f_x, τ_y) = (f_x1 + f_x2, τ_y) at a line.
Both are linear in the excitation, and the noise is uncorrelated with it, so

    G = [Y_1 Y_2] [U_1 U_2]⁻¹

is unbiased with feedback (a plain H1 from u to y is not: u carries noise fed
back by the controllers). Coherence of output i in experiment j,
``|mean_p Y_p|² / mean_p |Y_p|²`` over periods p, is reported as coh_ij.

What is measured is the *sampled* plant, zero-order hold and all (and the
drive's split as the controller implements it, Tustin); without noise the
estimate equals :func:`sampled_model_frf` at the excited lines.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, FixedHeight, resolve_height
from stagedecouple.errors import InputError
from stagedecouple.experiment.estimate import estimate_frf
from stagedecouple.experiment.excitation import LineSet, Multisine, Phases
from stagedecouple.experiment.frf import FRF, INPUTS
from stagedecouple.experiment.logs import ExperimentLog
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    RationalController,
    closed_loop,
)
from stagedecouple.loop.settings import DEFAULT_RATE_HZ, LoopSettings
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace, tustin, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space
from stagedecouple.model.simulation import simulate_from_rest


@dataclass(frozen=True)
class MeasurementSettings:
    """How the virtual experiment is run.

    Parameters
    ----------
    f_min_hz, f_max_hz, resolution_hz : float
        Excited band and line spacing, Hz (default 1–1000 Hz at 1 Hz).
    sample_rate_hz : float
        Sample rate of the controller and the measurement, Hz.
    force_rms, torque_rms : float
        RMS of the excitation added to f_x* (N) and to τ_y* (N·m).
    spacing, phases : str
        Multisine line spacing ("linear", "log") and phases ("low-crest", the crest
        factor minimized; "random"; "schroeder").
    periods : int
        Periods averaged.
    transient_periods : int
        Periods discarded first (the loop's transient).
    noise_x_m, noise_theta_rad : float
        RMS white sensor noise on x_m (m) and θ_y (rad); defaults 1 nm, 0.1 µrad.
    seed : int
        Seed of phases and noise: the same settings give the same data.
    line_set : {"all", "odd", "odd-odd"}
        The lines excited: all (default), odd, or ``4m + 1`` (detection lines free).

    Examples
    --------
    >>> MeasurementSettings(periods=2).multisine("tau_y").rms
    1.0
    """

    _: KW_ONLY
    f_min_hz: float = 1.0
    f_max_hz: float = 1000.0
    resolution_hz: float = 1.0
    sample_rate_hz: float = DEFAULT_RATE_HZ
    force_rms: float = 1.0
    torque_rms: float = 1.0
    spacing: Literal["linear", "log"] = "linear"
    phases: Phases = "low-crest"
    periods: int = 4
    transient_periods: int = 1
    noise_x_m: float = 1e-9
    noise_theta_rad: float = 0.1e-6
    seed: int = 0
    line_set: LineSet = "all"

    def __post_init__(self) -> None:
        for name in ("periods", "transient_periods"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(f"{name} must be a whole number >= 0, got {value!r}")
        if self.periods < 1:
            raise InputError(f"periods must be at least 1, got {self.periods}")
        for name in ("noise_x_m", "noise_theta_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name} must be finite and not negative, got {value!r}")
        self.multisine("f_x")  # validates band, resolution and amplitudes

    def multisine(self, channel: Literal["f_x", "tau_y"]) -> Multisine:
        """The excitation of one channel (its own phases, the same lines).

        Parameters
        ----------
        channel : {"f_x", "tau_y"}
            The excited channel: the force f_x (RMS ``force_rms``, N) or the torque
            τ_y (RMS ``torque_rms``, N·m).
        """
        return Multisine(
            f_min_hz=self.f_min_hz, f_max_hz=self.f_max_hz, resolution_hz=self.resolution_hz,
            sample_rate_hz=self.sample_rate_hz,
            rms=self.force_rms if channel == "f_x" else self.torque_rms,
            phases=self.phases, spacing=self.spacing,
            seed=2 * self.seed + (0 if channel == "f_x" else 1), line_set=self.line_set,
        )

    @property
    def total_periods(self) -> int:
        """Periods each experiment plays: the transient ones, then the averaged ones."""
        return self.transient_periods + self.periods

    def excitations(self) -> tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """``(r_fx, r_tau)`` of experiment 1 and of experiment 2, sample by sample.

        Experiment 1 plays the f_x multisine on f_x* (``r_tau`` zero), experiment 2
        the τ_y multisine on τ_y* (``r_fx`` zero), each :attr:`total_periods` periods
        long: the signals :func:`run_experiment` adds, and ``stagedecouple excitation``
        writes for a real target.

        Examples
        --------
        >>> (r1, t1), (r2, t2) = MeasurementSettings(periods=2).excitations()
        >>> r1.shape, float(abs(t1).max()), float(abs(r2).max())
        ((30000,), 0.0, 0.0)
        """
        f_x = self.multisine("f_x").signal(self.total_periods)
        tau = self.multisine("tau_y").signal(self.total_periods)
        return (f_x, np.zeros_like(f_x)), (np.zeros_like(tau), tau)


def simulate(system: StateSpace, inputs: NDArray[np.float64]) -> NDArray[np.float64]:
    """Outputs of a discrete system from rest for ``inputs`` shaped ``[input, sample]``.

    By blocks of samples (:func:`stagedecouple.model.simulation.simulate_from_rest`).

    Parameters
    ----------
    system : StateSpace
        A discrete-time system (``dt`` set).
    inputs : ndarray
        Input samples, ``[input, sample]``, in the inputs' SI units.

    Examples
    --------
    >>> s = StateSpace(np.array([[0.5]]), np.eye(1), np.eye(1), np.zeros((1, 1)), dt=1.0)
    >>> simulate(s, np.ones((1, 4)))
    array([[0.  , 1.  , 1.5 , 1.75]])
    """
    return simulate_from_rest(system, inputs)  # which refuses a continuous system


def sampled_model_frf(
    params: StageParameters, drive: Drive, frequency_hz: ArrayLike, sample_rate_hz: float
) -> ComplexArray:
    """The plant a sampled controller sees: ZOH plant after the drive's Tustin split.

    ``[output, input, frequency]`` with inputs (f_x*, τ_y*), outputs (x_m, θ_y).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    drive : Drive
        The thrust distribution between the two x motors.
    frequency_hz : array_like
        Frequencies, Hz (below the Nyquist frequency).
    sample_rate_hz : float
        Sample rate of the controller, Hz.

    Examples
    --------
    >>> sampled_model_frf(StageParameters(), FixedHeight("cor"), [1.0, 10.0], 10e3).shape
    (2, 2, 2)
    """
    dt = 1.0 / sample_rate_hz
    plant = zoh(plant_state_space(params), dt)
    split = tustin(drive.split(params), dt)
    p = plant.frequency_response(frequency_hz)  # [plant output, plant input, F]
    s = split.frequency_response(frequency_hz)  # [motor, f_x, F]
    g = np.empty((len(plant.outputs), len(INPUTS), p.shape[-1]), dtype=complex)
    motors = [(plant.inputs.index(name), k) for k, name in enumerate(split.outputs)]
    (first, k0), *others = motors
    f_x, demand = INPUTS.index("f_x"), split.inputs.index("f_x")
    g[:, f_x] = p[:, first] * s[k0, demand]
    for column, k in others:
        g[:, f_x] += p[:, column] * s[k, demand]
    g[:, INPUTS.index("tau_y")] = p[:, plant.inputs.index("tau_y")]
    return g


def run_experiment(
    params: StageParameters,
    drive: Drive,
    *,
    settings: MeasurementSettings | None = None,
    controllers: tuple[RationalController, RationalController] | None = None,
    loop: LoopSettings | None = None,
    excitations: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    | None = None,
    effects: PlantEffects | None = None,
) -> ExperimentLog:
    """Run the virtual experiment: the raw records of both experiments, transient included.

    The records are what a real target logs (:mod:`stagedecouple.experiment.logs`):
    the excitations (:meth:`MeasurementSettings.excitations`), the plant inputs
    f_x1, f_x2, τ_y and the measured outputs x_m, θ_y with their sensor noise.

    Parameters
    ----------
    params : StageParameters
        The simulated stage, SI units.
    drive : Drive
        The thrust distribution between the two x motors.
    settings : MeasurementSettings, optional
        Excitation, averaging, noise and sample rate; the defaults by default.
    controllers : (c1, c2), optional
        The x and θ_y controllers closing the loop; by default designed by
        pole assignment with every pole at the loop's ``pole_hz``.
    loop : LoopSettings, optional
        The loop the target runs: the pole frequency (Hz) and nominal model of the
        default controllers and the computation delay (samples); it runs at the
        measurement's sample rate, so a sampled loop's rate must be
        ``settings.sample_rate_hz``. By default :class:`LoopSettings` at that rate.
    excitations : ((r_fx, r_tau), (r_fx, r_tau)), optional
        Other signals for experiments 1 and 2 (N, N·m), of one length, e.g. a
        swept sine; the log then holds each as one period. By default
        :meth:`MeasurementSettings.excitations`.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Examples
    --------
    >>> log = run_experiment(StageParameters(), FixedHeight("cor"),
    ...                      settings=MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0,
    ...                                                   periods=2))
    >>> log.periods(1), log.period_samples, log.L_fx
    (3, 5000, 0.0)
    """
    cfg = settings or MeasurementSettings()
    run = _measured_loop(loop, cfg)
    closed = closed_loop(params, drive, controllers=controllers, loop=run, effects=effects)
    stability = closed.stability()
    if not stability.stable:
        raise InputError(f"cannot measure: the closed loop is {stability.describe()}")
    system = closed.disturbed
    if excitations is None:
        signals = cfg.excitations()
        n = cfg.multisine("f_x").samples_per_period
        samples = cfg.total_periods * n
    else:
        signals = excitations
        samples = n = int(np.asarray(signals[0][0]).size)
        if any(np.asarray(r).shape != (n,) for pair in signals for r in pair):
            raise InputError("excitations must be four 1-D signals of one length")
    rng = np.random.default_rng(cfg.seed)
    outputs = LOOP_OUTPUTS
    records = []
    for r_fx, r_tau in signals:
        inputs = np.zeros((len(DISTURBED_INPUTS), samples))
        inputs[DISTURBED_INPUTS.index("d_fx")] = r_fx
        inputs[DISTURBED_INPUTS.index("d_tau")] = r_tau
        inputs[DISTURBED_INPUTS.index("n_x")] = rng.normal(0.0, 1.0, samples) * cfg.noise_x_m
        inputs[DISTURBED_INPUTS.index("n_theta")] = (
            rng.normal(0.0, 1.0, samples) * cfg.noise_theta_rad
        )
        out = simulate(system, inputs)
        records.append(np.vstack([
            r_fx, r_tau,
            out[outputs.index("f_x1")], out[outputs.index("f_x2")], out[outputs.index("tau_y")],
            out[outputs.index("x_m")] + inputs[DISTURBED_INPUTS.index("n_x")],
            out[outputs.index("theta_y")] + inputs[DISTURBED_INPUTS.index("n_theta")],
        ]))
    height = resolve_height(params, drive.height) if isinstance(drive, FixedHeight) else None
    comments = (
        f"virtual experiment: drive {drive.label}, poles at {run.pole_hz:g} Hz, seed {cfg.seed}",
        f"sensor noise {cfg.noise_x_m:g} m RMS on x_m, {cfg.noise_theta_rad:g} rad RMS on "
        f"theta_y; the first {cfg.transient_periods} period(s) of each experiment are transient",
    )
    return ExperimentLog(cfg.sample_rate_hz, n, (records[0], records[1]), L_fx=height,
                         comments=comments, source="virtual experiment")


def _measured_loop(loop: LoopSettings | None, settings: MeasurementSettings) -> LoopSettings:
    """The loop at the measurement's sample rate (the loop's own rate, if sampled, must be it)."""
    if loop is None:
        return LoopSettings(sample_rate_hz=settings.sample_rate_hz)
    if loop.sample_rate_hz is not None and loop.sample_rate_hz != settings.sample_rate_hz:
        raise InputError(f"the experiment runs the loop at the measurement's sample rate "
                         f"({settings.sample_rate_hz:g} Hz), not at {loop.sample_rate_hz:g} Hz")
    return loop.with_(sample_rate_hz=settings.sample_rate_hz)


def frf_of_run(
    log: ExperimentLog, drive: Drive, *, settings: MeasurementSettings | None = None,
    loop: LoopSettings = LoopSettings(),
) -> FRF:
    """The FRF :func:`measure_frf` returns, from the records of :func:`run_experiment`.

    The indirect estimator (:func:`stagedecouple.experiment.estimate.estimate_frf`) at
    the multisine's lines, after the transient periods.

    Parameters
    ----------
    log : ExperimentLog
        The records of :func:`run_experiment`.
    drive : Drive
        The drive it ran with (for the comments).
    settings : MeasurementSettings, optional
        The settings it ran with; the defaults by default.
    loop : LoopSettings
        The loop it ran (its pole frequency, Hz, for the comments).

    Examples
    --------
    >>> cfg = MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0, periods=2)
    >>> log = run_experiment(StageParameters(), FixedHeight("cor"), settings=cfg)
    >>> frf_of_run(log, FixedHeight("cor"), settings=cfg).frequency_hz[:3]
    array([2., 4., 6.])
    """
    cfg = settings or MeasurementSettings()
    comments = (
        f"measured with drive {drive.label}, poles at {loop.pole_hz:g} Hz",
        f"multisine {cfg.f_min_hz:g}-{cfg.f_max_hz:g} Hz every {cfg.resolution_hz:g} Hz, "
        f"{cfg.periods} periods averaged after {cfg.transient_periods} discarded, seed {cfg.seed}",
        f"sensor noise {cfg.noise_x_m:g} m RMS on x_m, {cfg.noise_theta_rad:g} rad RMS on theta_y",
    )
    return estimate_frf(log, skip_periods=cfg.transient_periods, lines=cfg.multisine("f_x").lines,
                        comments=comments)


def measure_frf(
    params: StageParameters,
    drive: Drive,
    *,
    settings: MeasurementSettings | None = None,
    controllers: tuple[RationalController, RationalController] | None = None,
    loop: LoopSettings | None = None,
    effects: PlantEffects | None = None,
) -> FRF:
    """Measure the 2×2 plant FRF of a stage under a drive, in closed loop, with noise.

    Returns an :class:`~stagedecouple.experiment.frf.FRF` at the excited lines, with
    coherence, the virtual height used (for a fixed-height drive) and the
    sample rate: :func:`run_experiment`, then :func:`frf_of_run`.

    Parameters
    ----------
    params : StageParameters
        The simulated stage, SI units.
    drive : Drive
        The thrust distribution between the two x motors.
    settings : MeasurementSettings, optional
        Excitation, averaging, noise and sample rate; the defaults by default.
    controllers : (c1, c2), optional
        The x and θ_y controllers closing the loop; by default designed by
        pole assignment with every pole at the loop's ``pole_hz``.
    loop : LoopSettings, optional
        The loop the target runs: the pole frequency (Hz) and nominal model of the
        default controllers and the computation delay (samples); it runs at the
        measurement's sample rate, so a sampled loop's rate must be
        ``settings.sample_rate_hz``. By default :class:`LoopSettings` at that rate. The plant FRF
        estimated from the plant inputs does not contain the delay.
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Examples
    --------
    >>> frf = measure_frf(StageParameters(), FixedHeight(-0.033),
    ...                   settings=MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0,
    ...                                                periods=2))
    >>> frf.response.shape, frf.L_fx
    ((2, 2, 50), -0.033)
    """
    cfg = settings or MeasurementSettings()
    run = _measured_loop(loop, cfg)
    log = run_experiment(params, drive, settings=cfg, controllers=controllers, loop=run,
                         effects=effects)
    return frf_of_run(log, drive, settings=cfg, loop=run)


def noiseless(settings: MeasurementSettings) -> MeasurementSettings:
    """The same settings without sensor noise.

    Parameters
    ----------
    settings : MeasurementSettings
        The settings to copy.

    Examples
    --------
    >>> noiseless(MeasurementSettings()).noise_x_m
    0.0
    """
    return replace(settings, noise_x_m=0.0, noise_theta_rad=0.0)

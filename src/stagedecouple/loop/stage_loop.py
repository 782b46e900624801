"""The closed loop of any :class:`~stagedecouple.model.protocol.StageModel`, wired by name.

One decentralized controller a task axis (pole assignment on the model's nominal axis
models, :func:`axis_controllers`), the drive's thrust distribution (the virtual wrench →
the actuators), the plant (actuators → sensors) and the pose map (sensors → the task
axes), joined by :func:`~stagedecouple.loop.interconnect.interconnect`:

    e_a = a_ref − a_pose,   w* = c_a e_a,   w = w* + d_w,   u = T w,
    y = plant(u),   a_pose = P (y + n).

The signal names (``a`` a task axis, ``w`` its wrench entry, ``s`` a sensor, ``i`` an
actuator): inputs ``{a}_ref``, ``d_{w}``, ``n_{s}`` (:func:`loop_inputs`); outputs the
sensors, the actuators, ``e_{a}`` and ``{a}_pose`` (:func:`loop_outputs`). Continuous, or
sampled as :func:`~stagedecouple.loop.closed.assemble_loop` samples the 2-DOF loop: every
controller and the distribution by Tustin on its own, the plant by a zero-order hold, the
computation delay as ``z^-N`` on every actuator command. The 2-DOF stage
(:class:`~stagedecouple.model.two_dof.TwoDofStage` with its drive's split,
:func:`two_dof_distribution`) gives :func:`~stagedecouple.loop.closed.closed_loop`'s loop
(the tests: the step to 1e-9, the FRFs to 1e-12); the 6-DOF stage
(:class:`~stagedecouple.model.rigid_body.RigidStage` with
:func:`~stagedecouple.drive.virtual_point.distribution_system`) is the same function.

Examples
--------
>>> from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
>>> from stagedecouple.model.rigid_file import example_stage
>>> stage = example_stage()
>>> sl = stage_loop(stage, distribution_system(stage, HybridPointDrive()))
>>> sl.system.inputs[:2], sl.stability().stable, sl.system.n_states
(('x_ref', 'y_ref'), True, 27)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import ControllerLike, Stability, controller_system, stability_of
from stagedecouple.loop.design import PIDController, SecondOrderAxis, design_pid
from stagedecouple.loop.interconnect import interconnect
from stagedecouple.loop.settings import LoopSettings, StepTest, delay_samples, sample_rate
from stagedecouple.model.lti import StateSpace, output_delay, tustin, zoh
from stagedecouple.model.protocol import StageModel, signal_names

__all__ = ["StageLoop", "axis_controllers", "axis_step", "axis_steps", "loop_inputs",
           "loop_outputs", "stage_loop", "two_dof_distribution", "wire_stage_loop"]


def loop_inputs(model: StageModel) -> tuple[str, ...]:
    """The loop's inputs: ``{axis}_ref``, ``d_{wrench}`` (added to the controllers' outputs),
    ``n_{sensor}`` (sensor noise).

    Parameters
    ----------
    model : StageModel
        The stage model whose signals name them.

    Examples
    --------
    >>> from stagedecouple.model.two_dof import TwoDofStage
    >>> loop_inputs(TwoDofStage())
    ('x_ref', 'theta_y_ref', 'd_f_x', 'd_tau_y', 'n_x_m', 'n_theta_y')
    """
    return (*(f"{a}_ref" for a in signal_names(model.axes)),
            *(f"d_{w}" for w in signal_names(model.wrench)),
            *(f"n_{s}" for s in signal_names(model.sensors)))


def loop_outputs(model: StageModel) -> tuple[str, ...]:
    """The loop's outputs: the sensors, the actuators, ``e_{axis}``, ``{axis}_pose``.

    Parameters
    ----------
    model : StageModel
        The stage model whose signals name them.

    Examples
    --------
    >>> from stagedecouple.model.two_dof import TwoDofStage
    >>> loop_outputs(TwoDofStage())[:5]
    ('x_m', 'theta_y', 'f_x1', 'f_x2', 'tau_y')
    """
    axes = signal_names(model.axes)
    return (*signal_names(model.sensors), *signal_names(model.actuators),
            *(f"e_{a}" for a in axes), *(f"{a}_pose" for a in axes))


def _nominal_coefficients(model: StageModel, nominal_model: str) -> FloatArray:
    """``(inertia, damping, stiffness)`` of each task axis, ``[axes, 3]``."""
    nominal_axes = getattr(model, "nominal_axes", None)
    if nominal_axes is None:
        raise InputError(f"{type(model).__name__} gives no nominal axis models "
                         f"(nominal_axes); give the controllers")
    coefficients = np.asarray(nominal_axes(nominal_model), dtype=float)
    if coefficients.shape != (len(model.axes), 3):
        raise InputError(f"nominal_axes must give [{len(model.axes)}, 3] for one design, "
                         f"got {coefficients.shape}")
    return coefficients


def axis_controllers(model: StageModel, loop: LoopSettings = LoopSettings()
                     ) -> tuple[PIDController, ...]:
    """One controller a task axis: all four poles at ``loop.pole_hz`` on its nominal model.

    :func:`~stagedecouple.loop.design.design_pid` (the closed form
    :func:`~stagedecouple.loop.design.pid_polynomials`) on each axis of the model's
    ``nominal_axes(loop.nominal_model)``; for the 2-DOF stage these are
    :func:`~stagedecouple.loop.design.design_axis_controllers`' c1 and c2.

    Parameters
    ----------
    model : StageModel
        One design with ``nominal_axes`` (``RigidStage``, ``TwoDofStage``).
    loop : LoopSettings
        The pole frequency (Hz) and the nominal model.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> [round(c.kp) for c in axis_controllers(example_stage())][:3]
    [82470, 82470, 48060]
    """
    coefficients = _nominal_coefficients(model, loop.nominal_model)
    return tuple(design_pid(SecondOrderAxis(float(m), float(c), float(k), name=a),
                            pole_hz=loop.pole_hz)
                 for (m, c, k), a in zip(coefficients, signal_names(model.axes), strict=True))


def two_dof_distribution(split: StateSpace) -> StateSpace:
    """The 2-DOF drive as a thrust distribution: ``(f_x, τ_y) → (f_x1, f_x2, τ_y)``.

    The drive's force split on ``f_x`` (:meth:`~stagedecouple.drive.base.Drive.split`),
    ``τ_y`` passed to the pitch actuator.

    Parameters
    ----------
    split : StateSpace
        The split ``f_x* → (f_x1*, f_x2*)``, N to N (any batch shape).

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> two_dof_distribution(static_split(0.25)).D
    array([[0.25, 0.  ],
           [0.75, 0.  ],
           [0.  , 1.  ]])
    """
    from stagedecouple.model.two_dof import ACTUATORS, WRENCH

    batch, n = split.batch_shape, split.n_states
    a = np.asarray(split.A)
    b = np.zeros((*batch, n, 2))
    b[..., 0:1] = split.B
    c = np.zeros((*batch, 3, n))
    c[..., :2, :] = split.C
    d = np.zeros((*batch, 3, 2))
    d[..., :2, 0:1] = split.D
    d[..., 2, 1] = 1.0
    return StateSpace(np.broadcast_to(a, (*batch, n, n)), b, c, d, dt=split.dt,
                      inputs=signal_names(WRENCH), outputs=signal_names(ACTUATORS),
                      states=split.states)


def _renamed(part: StateSpace, inputs: tuple[str, ...], outputs: tuple[str, ...]) -> StateSpace:
    if part.inputs == inputs and part.outputs == outputs:
        return part
    return StateSpace(part.A, part.B, part.C, part.D, dt=part.dt, inputs=inputs,
                      outputs=outputs, states=part.states)


def wire_stage_loop(model: StageModel, plant: StateSpace, distribution: StateSpace,
                    controllers: Sequence[StateSpace], delay: int = 0) -> StateSpace:
    """The loop of a model from its parts, wired by name (the parts used as given).

    All continuous, or all sampled at one ``dt`` (:func:`stage_loop` samples them). The blocks
    (the controllers, the distribution, the delay's registers, the plant, the pose map) are
    joined in this order, so the states are theirs in this order; a model with a
    ``join_loop(blocks, sums, *, inputs, outputs)`` method joins them itself (the same system,
    its own elimination order: the 2-DOF loop of :func:`~stagedecouple.loop.closed.wire_loop`
    keeps Fig. 9's, and so its numbers).

    Parameters
    ----------
    model : StageModel
        Names the signals and gives the pose map.
    plant : StateSpace
        Actuators → sensors (by the model's names), strictly proper.
    distribution : StateSpace
        The virtual wrench → the actuators (by the model's names).
    controllers : sequence of StateSpace
        One SISO controller a task axis, in the order of ``model.axes``: error (m, rad)
        → wrench entry (N, N·m).
    delay : int, optional
        The computation delay on every actuator command, samples (sampled only).

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> from stagedecouple.model.lti import realize
    >>> from stagedecouple.model.two_dof import TwoDofStage
    >>> m = TwoDofStage()
    >>> k = [realize([2e4, 1e4], [1.0, 0.0]), realize([1e2], [1.0])]
    >>> wire_stage_loop(m, m.plant(), two_dof_distribution(static_split(0.5)), k).n_states
    5
    """
    axes, wrench = signal_names(model.axes), signal_names(model.wrench)
    sensors, actuators = signal_names(model.sensors), signal_names(model.actuators)
    if len(controllers) != len(axes):
        raise InputError(f"give one controller a task axis ({len(axes)}: {', '.join(axes)}), "
                         f"got {len(controllers)}")
    dt = plant.dt
    commands = actuators
    if delay_samples(delay, "delay samples"):
        commands = tuple(f"{a}_cmd" for a in actuators)
    blocks = [_renamed(c, (f"e_{a}",), (f"{w}_star",))
              for c, a, w in zip(controllers, axes, wrench, strict=True)]
    blocks.append(_renamed(distribution, tuple(f"{w}_virtual" for w in wrench), commands))
    if commands != actuators:
        n = len(actuators)
        register = StateSpace(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), np.eye(n),
                              dt=dt, inputs=commands, outputs=actuators)
        blocks.append(output_delay(register, delay, what="a computation delay"))
    blocks.append(_renamed(plant, actuators, sensors))
    pose = np.asarray(model.pose_map(), dtype=float)
    blocks.append(StateSpace(np.zeros((0, 0)), np.zeros((0, len(sensors))),
                             np.zeros((len(axes), 0)), pose, dt=dt,
                             inputs=tuple(f"{s}_read" for s in sensors),
                             outputs=tuple(f"{a}_pose" for a in axes)))
    sums: dict[str, tuple[str, ...]] = {}
    sums.update({f"e_{a}": (f"{a}_ref", f"-{a}_pose") for a in axes})
    sums.update({f"{w}_virtual": (f"{w}_star", f"d_{w}") for w in wrench})
    sums.update({f"{s}_read": (s, f"n_{s}") for s in sensors})
    join = getattr(model, "join_loop", None)  # the model's own elimination order, if it has one
    if join is not None:
        joined: StateSpace = join(blocks, sums, inputs=loop_inputs(model),
                                  outputs=loop_outputs(model))
        return joined
    return interconnect(blocks, sums, inputs=loop_inputs(model), outputs=loop_outputs(model))


@dataclass(frozen=True, repr=False)
class StageLoop:
    """The closed loop of a stage model: inputs :func:`loop_inputs`, outputs :func:`loop_outputs`.

    Build it with :func:`stage_loop`.

    Parameters
    ----------
    model : StageModel
        The stage (the plant of the loop).
    disturbed : StateSpace
        The loop with every input (references, excitations, sensor noise).
    loop : LoopSettings
        The pole frequency (Hz), nominal model, sample rate (Hz) and delay (samples).
    """

    model: StageModel
    disturbed: StateSpace
    loop: LoopSettings

    def __repr__(self) -> str:
        """One line: the model, the timing, the size."""
        timing = "continuous" if self.disturbed.dt is None else \
            f"sampled at {1.0 / self.disturbed.dt:g} Hz"
        return (f"StageLoop({type(self.model).__name__}, {timing}, "
                f"{self.disturbed.n_states} states)")

    @property
    def system(self) -> StateSpace:
        """The loop from the references ``{axis}_ref`` alone."""
        return self.disturbed.columns(slice(0, len(self.model.axes)))

    def stability(self) -> Stability:
        """Poles, damping ratios and stability (:func:`~stagedecouple.loop.closed.stability_of`).

        Examples
        --------
        >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
        >>> from stagedecouple.model.rigid_file import example_stage
        >>> st = example_stage()
        >>> stage_loop(st, distribution_system(st, PointDrive("cog"))).stability().stable
        True
        """
        return stability_of(self.system)


def stage_loop(model: StageModel, distribution: StateSpace, *,
               controllers: Sequence[ControllerLike] | None = None,
               loop: LoopSettings = LoopSettings()) -> StageLoop:
    """The closed loop of a stage model under a thrust distribution, continuous or sampled.

    Parameters
    ----------
    model : StageModel
        One design (its plant, signals and pose map; ``nominal_axes`` for the default
        controllers).
    distribution : StateSpace
        The continuous thrust distribution, the wrench → the actuators (by name).
    controllers : sequence of ControllerLike, optional
        One controller a task axis (our polynomial controllers, python-control objects,
        state spaces; continuous, or sampled at the loop's rate); default
        :func:`axis_controllers`.
    loop : LoopSettings
        Pole frequency (Hz) and nominal model of the default controllers, sample rate
        (Hz, ``None``: continuous; controllers and distribution by Tustin, the plant by
        ZOH) and the computation delay (samples).

    Examples
    --------
    >>> from stagedecouple.loop.settings import CONTINUOUS
    >>> from stagedecouple.drive.virtual_point import ExactPointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> stage_loop(st, distribution_system(st, ExactPointDrive()), loop=CONTINUOUS)
    StageLoop(RigidStage, continuous, 30 states)
    """
    if controllers is None:
        controllers = axis_controllers(model, loop)
    if isinstance(controllers, str | bytes) or not isinstance(controllers, Sequence):
        raise InputError(f"controllers must be a sequence, one a task axis, got "
                         f"{type(controllers).__name__}")
    axes = signal_names(model.axes)
    if len(controllers) != len(axes):
        raise InputError(f"give one controller a task axis ({len(axes)}: {', '.join(axes)}), "
                         f"got {len(controllers)}")
    plant = model.plant()
    rate = loop.sample_rate_hz
    if rate is None:
        if loop.delay_samples:
            raise InputError("a computation delay needs a sampled loop (give a sample rate)")
        parts = [controller_system(c, name=f"controllers[{k}] ({a})", dt=None)
                 for k, (c, a) in enumerate(zip(controllers, axes, strict=True))]
        system = wire_stage_loop(model, plant, distribution, parts)
        return StageLoop(model, system, loop)
    dt = 1.0 / sample_rate(rate)
    parts = []
    for k, (c, a) in enumerate(zip(controllers, axes, strict=True)):
        part = controller_system(c, name=f"controllers[{k}] ({a})", dt=dt)
        parts.append(tustin(part, dt) if part.dt is None else part)
    sampled = tustin(distribution, dt) if distribution.dt is None else distribution
    system = wire_stage_loop(model, zoh(plant, dt) if plant.dt is None else plant, sampled,
                             parts, loop.delay_samples)
    return StageLoop(model, system, loop)


def _peak_scale(unit: str) -> tuple[str, float]:
    """The suffix and factor of a peak in the JSON: m → µm, rad → µrad, N → N, N·m → N·m."""
    return {"m": ("um", 1e6), "rad": ("urad", 1e6)}.get(unit, ("", 1.0))


def axis_step(sl: StageLoop, axis: str, step: float, *, test: StepTest = StepTest()
              ) -> dict[str, Any]:
    """The step test on one task axis: every other axis's peak deviation, every actuator's
    peak force.

    Parameters
    ----------
    sl : StageLoop
        The loop.
    axis : str
        The stepped axis (``x`` … ``theta_z``).
    step : float
        The step in the axis's unit (m or rad).
    test : StepTest
        The duration (s) and the output rate of a continuous loop (Hz); its ``step_m``
        is not used.

    Returns
    -------
    dict
        ``peak_deviation`` (``{axis}_um`` / ``{axis}_urad`` of every other axis),
        ``peak_actuator_force_n`` (by actuator name), ``stable``.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> r = axis_step(stage_loop(st, distribution_system(st, PointDrive("cog"))), "x", 1e-4,
    ...               test=StepTest(duration_s=0.2))
    >>> sorted(r["peak_deviation"])[:2], r["stable"]
    (['theta_x_urad', 'theta_y_urad'], True)
    """
    from stagedecouple.loop.timeresp import step_signals

    axes = signal_names(sl.model.axes)
    if axis not in axes:
        raise InputError(f"--axis must be one of {', '.join(axes)}, got {axis!r}")
    others = [a for a in sl.model.axes if a.name != axis]
    actuators = signal_names(sl.model.actuators)
    outputs = [f"e_{a.name}" for a in others] + list(actuators)
    _, y, ok = step_signals(sl.system[None], step, test.duration_s,
                            output_rate_hz=test.output_rate_hz, outputs=outputs,
                            step_input=f"{axis}_ref")
    stable = bool(ok[0])

    def peak(name: str, scale: float) -> float | None:
        return float(np.max(np.abs(y[name][0])) * scale) if stable else None

    deviation = {}
    for a in others:
        suffix, scale = _peak_scale(a.unit)
        deviation[f"{a.name}_{suffix}"] = peak(f"e_{a.name}", scale)
    return {"peak_deviation": deviation,
            "peak_actuator_force_n": {name: peak(name, 1.0) for name in actuators},
            "stable": stable}


def axis_steps(models: Sequence[StageModel], distributions: Sequence[StateSpace], *,
               axis: str, step: float, loop: LoopSettings = LoopSettings(),
               test: StepTest = StepTest()) -> list[dict[str, Any]]:
    """:func:`axis_step` of many designs: design ``k`` is ``models[k]`` under
    ``distributions[k]`` with the default controllers of ``loop``.

    Parameters
    ----------
    models : sequence of StageModel
        One stage a design (all with the same signals).
    distributions : sequence of StateSpace
        One continuous thrust distribution a design (the wrench → the actuators).
    axis : str
        The stepped axis (``x`` … ``theta_z``).
    step : float
        The step in the axis's unit (m or rad).
    loop : LoopSettings
        The loop of every design.
    test : StepTest
        The duration (s) and the output rate of a continuous loop (Hz).

    Returns
    -------
    list of dict
        One :func:`axis_step` result a design, in order.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> ts = [distribution_system(st, PointDrive(p)) for p in ("cor", "cog")]
    >>> r = axis_steps([st, st], ts, axis="x", step=1e-4, test=StepTest(duration_s=0.1))
    >>> len(r), r[1]["stable"]
    (2, True)
    """
    if len(models) != len(distributions):
        raise InputError(f"give one distribution a model: {len(models)} models, "
                         f"{len(distributions)} distributions")
    return [axis_step(stage_loop(m, t, loop=loop), axis, step, test=test)
            for m, t in zip(models, distributions, strict=True)]

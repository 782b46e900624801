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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import ControllerLike, Stability, controller_system, stability_of
from stagedecouple.loop.design import PIDController, SecondOrderAxis, design_pid
from stagedecouple.loop.interconnect import interconnect
from stagedecouple.loop.settings import LoopSettings, StepTest, delay_samples, sample_rate
from stagedecouple.model.lti import StateSpace, output_delay, realize, tustin, zoh
from stagedecouple.model.protocol import Signal, StageModel, signal_names

if TYPE_CHECKING:
    from stagedecouple.loop.timeresp import Kernel

__all__ = ["LoopBatch", "StageLoop", "axis_controllers", "axis_step", "axis_steps",
           "loop_controllers", "loop_inputs", "loop_outputs", "sampled_loop_parts", "stage_loop",
           "stage_loops", "two_dof_distribution", "wire_stage_loop"]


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
    batch = pose.shape[:-2]  # a batch of designs may have one a design (stage_loops)
    blocks.append(StateSpace(np.zeros((*batch, 0, 0)), np.zeros((*batch, 0, len(sensors))),
                             np.zeros((*batch, len(axes), 0)), pose, dt=dt,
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


def sampled_loop_parts(model: StageModel, distribution: StateSpace,
                       controllers: Sequence[ControllerLike], loop: LoopSettings
                       ) -> tuple[StateSpace, StateSpace, list[StateSpace]]:
    """The parts of a stage loop as :func:`stage_loop` runs them: the plant, the thrust
    distribution and one controller a task axis, continuous, or sampled at the loop's rate
    (the plant by ZOH, the distribution and continuous controllers by Tustin; parts given
    sampled used as given). The computation delay is the loop's (``loop.delay_samples``).

    Parameters
    ----------
    model : StageModel
        The stage the loop runs on (its plant; its task axes name the controllers).
    distribution : StateSpace
        The thrust distribution, the wrench → the actuators (continuous, or sampled).
    controllers : sequence of ControllerLike
        One controller a task axis (continuous, or sampled at the loop's rate).
    loop : LoopSettings
        The sample rate (Hz; ``None``: continuous; a delay needs a sampled loop).

    Returns
    -------
    plant, distribution : StateSpace
    controllers : list of StateSpace
        One SISO system a task axis.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> plant, t, c = sampled_loop_parts(st, distribution_system(st, PointDrive("cog")),
    ...                                  axis_controllers(st), LoopSettings())
    >>> plant.dt == t.dt == c[0].dt == 1.0 / LoopSettings().sample_rate_hz, len(c)
    (True, 6)
    """
    plant = model.plant()
    rate = loop.sample_rate_hz
    if rate is None:
        if loop.delay_samples:
            raise InputError("a computation delay needs a sampled loop (give a sample rate)")
        return plant, distribution, loop_controllers(model, controllers, None)
    dt = 1.0 / sample_rate(rate)
    return (zoh(plant, dt) if plant.dt is None else plant,
            tustin(distribution, dt) if distribution.dt is None else distribution,
            loop_controllers(model, controllers, dt))


def loop_controllers(model: StageModel, controllers: Sequence[ControllerLike],
                     dt: float | None) -> list[StateSpace]:
    """One controller a task axis as the loop runs it: continuous, or sampled at ``dt``
    (a continuous one by Tustin; a sampled one must be at ``dt``).

    Parameters
    ----------
    model : StageModel
        Names the task axes (one controller each, in its order).
    controllers : sequence of ControllerLike
        Our polynomial controllers, python-control objects or state spaces.
    dt : float or None
        The loop's sample time, s; None for a continuous loop.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> [c.dt for c in loop_controllers(st, axis_controllers(st), 1e-4)][:2]
    [0.0001, 0.0001]
    """
    if isinstance(controllers, str | bytes) or not isinstance(controllers, Sequence):
        raise InputError(f"controllers must be a sequence, one a task axis, got "
                         f"{type(controllers).__name__}")
    axes = signal_names(model.axes)
    if len(controllers) != len(axes):
        raise InputError(f"give one controller a task axis ({len(axes)}: {', '.join(axes)}), "
                         f"got {len(controllers)}")
    parts = []
    for k, (c, a) in enumerate(zip(controllers, axes, strict=True)):
        part = controller_system(c, name=f"controllers[{k}] ({a})", dt=dt)
        parts.append(tustin(part, dt) if dt is not None and part.dt is None else part)
    return parts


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
    plant, sampled, parts = sampled_loop_parts(model, distribution, controllers, loop)
    system = wire_stage_loop(model, plant, sampled, parts, loop.delay_samples)
    return StageLoop(model, system, loop)


@dataclass(frozen=True, repr=False)
class LoopBatch:
    """The loops of designs whose structure agrees, as one batched system (:func:`stage_loops`).

    Parameters
    ----------
    indices : tuple of int
        The designs it holds (their positions in what :func:`stage_loops` was given), in
        batch order.
    model : StageModel
        The first of them (its signals name those of all).
    disturbed : StateSpace
        The loops with every input (:func:`loop_inputs`, :func:`loop_outputs`), batch shape
        ``(len(indices),)``.
    loop : LoopSettings
        The loop of every design.
    """

    indices: tuple[int, ...]
    model: StageModel
    disturbed: StateSpace
    loop: LoopSettings

    def __repr__(self) -> str:
        """One line: the model, the number of designs, the size."""
        return (f"LoopBatch({type(self.model).__name__}, {len(self.indices)} designs, "
                f"{self.disturbed.n_states} states)")

    @property
    def system(self) -> StateSpace:
        """The loops from the references ``{axis}_ref`` alone."""
        return self.disturbed.columns(slice(0, len(self.model.axes)))


def _signals_of(model: StageModel) -> tuple[tuple[tuple[str, str], ...], ...]:
    return tuple(tuple((s.name, s.unit) for s in group)
                 for group in (model.axes, model.wrench, model.sensors, model.actuators))


@dataclass(frozen=True)
class _Parts:
    """What the loop of one model takes from it (continuous unless given sampled)."""

    plant: StateSpace
    coefficients: FloatArray  # [axes, 3]: the nominal axis models of axis_controllers
    pose: FloatArray


def _model_parts(model: StageModel, loop: LoopSettings) -> _Parts:
    coefficients = _nominal_coefficients(model, loop.nominal_model)
    m, _, _ = coefficients.T
    a1 = 4.0 * 2.0 * np.pi * loop.pole_hz - coefficients[:, 1] / m
    if not (np.all(np.isfinite(coefficients)) and np.all(m > 0.0) and np.all(a1 != 0.0)):
        axis_controllers(model, loop)  # refuses it, naming what is wrong
    return _Parts(model.plant(), coefficients, np.asarray(model.pose_map(), dtype=float))


def _controller_stacks(coefficients: FloatArray, loop: LoopSettings) -> list[StateSpace]:
    """The controllers of :func:`axis_controllers` as :func:`controller_system` realizes them
    (``realize`` of ``[b2, b1, b0] / [1, a1, 0]``), one stack a task axis, for the nominal
    axis models ``coefficients`` ``[..., axes, 3]`` (:func:`~stagedecouple.loop.design.
    pid_polynomials`, element-wise: the numbers of ``design_pid`` axis by axis)."""
    from stagedecouple.loop.design import pid_polynomials

    num, den = pid_polynomials(coefficients[..., 0], coefficients[..., 1],
                               coefficients[..., 2], loop.pole_hz)
    return [realize(num[..., a, :], den[..., a, :]) for a in range(num.shape[-2])]


def _check_distribution(k: int, wrench: tuple[str, ...], actuators: tuple[str, ...],
                        distribution: StateSpace) -> None:
    """Design ``k``'s distribution must map its model's wrench to its actuators."""
    if not isinstance(distribution, StateSpace) or distribution.batch_shape != ():
        raise InputError(f"distributions[{k}] must be one StateSpace (one design), got "
                         f"{type(distribution).__name__}"
                         + ("" if not isinstance(distribution, StateSpace) else
                            f" of batch shape {distribution.batch_shape}"))
    if distribution.B.shape[-1] != len(wrench) or distribution.C.shape[-2] != len(actuators):
        raise InputError(f"distributions[{k}] maps {distribution.B.shape[-1]} inputs to "
                         f"{distribution.C.shape[-2]} outputs; models[{k}] has {len(wrench)} "
                         f"wrench entries and {len(actuators)} actuators")
    for what, have, want in (("inputs", distribution.inputs, wrench),
                             ("outputs", distribution.outputs, actuators)):
        if have and have != want:
            raise InputError(f"distributions[{k}] {what} ({', '.join(have)}) are not those of "
                             f"models[{k}] ({', '.join(want)})")


def _stacked(systems: Sequence[StateSpace], pos: Sequence[int], dt: float | None,
             how: str) -> StateSpace:
    """One system (sampled) if all are equal, else the stack of them sampled, ``[pos]``."""
    first = systems[0]
    if all(s is first or all(np.array_equal(getattr(s, m), getattr(first, m)) for m in "ABCD")
           for s in systems[1:]):
        return _sampled(first, dt, how)
    stack = _sampled(StateSpace(*(np.stack([getattr(s, m) for s in systems]) for m in "ABCD"),
                                dt=first.dt, inputs=first.inputs, outputs=first.outputs,
                                states=first.states), dt, how)
    return stack[np.asarray(pos)]


@dataclass(frozen=True)
class _Posed:
    """A model's signals with the pose map of a batch (one map, or a stack of them)."""

    model: StageModel
    pose: FloatArray

    @property
    def actuators(self) -> tuple[Signal, ...]:
        return self.model.actuators

    @property
    def sensors(self) -> tuple[Signal, ...]:
        return self.model.sensors

    @property
    def axes(self) -> tuple[Signal, ...]:
        return self.model.axes

    @property
    def wrench(self) -> tuple[Signal, ...]:
        return self.model.wrench

    def plant(self) -> StateSpace:
        return self.model.plant()

    def pose_map(self) -> FloatArray:
        return self.pose


def _sampled(system: StateSpace, dt: float | None, how: str) -> StateSpace:
    if dt is None or system.dt is not None:
        return system
    return zoh(system, dt) if how == "zoh" else tustin(system, dt)


def _grouped(models: Sequence[StageModel], distributions: Sequence[StateSpace],
             loop: LoopSettings) -> tuple[dict[int, _Parts], dict[Any, list[int]], float | None]:
    """The parts of every distinct model (once), the designs by structure, the sample time."""
    if len(models) != len(distributions):
        raise InputError(f"give one distribution a model: {len(models)} models, "
                         f"{len(distributions)} distributions")
    rate = loop.sample_rate_hz
    if rate is None and loop.delay_samples:
        raise InputError("a computation delay needs a sampled loop (give a sample rate)")
    dt = None if rate is None else 1.0 / sample_rate(rate)
    parts: dict[int, _Parts] = {}
    shapes: dict[int, tuple[Any, ...]] = {}  # what of a model's loop decides its structure
    names: dict[int, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    groups: dict[Any, list[int]] = {}
    for k, (m, t) in enumerate(zip(models, distributions, strict=True)):
        shape = shapes.get(id(m))
        if shape is None:
            p = parts[id(m)] = _model_parts(m, loop)
            shape = shapes[id(m)] = (_signals_of(m), p.plant.n_states, p.plant.dt,
                                     p.pose.shape)
            names[id(m)] = (signal_names(m.wrench), signal_names(m.actuators))
        _check_distribution(k, *names[id(m)], t)
        groups.setdefault((shape, t.n_states, t.dt), []).append(k)
    return parts, groups, dt


def _batch(models: Sequence[StageModel], distributions: Sequence[StateSpace],
           indices: Sequence[int], parts: Mapping[int, _Parts], loop: LoopSettings,
           dt: float | None) -> LoopBatch:
    """The loops of ``indices`` (one structure) as one batched system, wired once."""
    owners = list(dict.fromkeys(id(models[k]) for k in indices))
    where = {o: i for i, o in enumerate(owners)}
    pos = [where[id(models[k])] for k in indices]
    mine = [parts[o] for o in owners]
    plant = _stacked([p.plant for p in mine], pos, dt, "zoh")
    coefficients = [p.coefficients for p in mine]
    if all(np.array_equal(c, coefficients[0]) for c in coefficients[1:]):
        controllers = [_sampled(c, dt, "tustin")
                       for c in _controller_stacks(coefficients[0], loop)]
    else:
        controllers = [_sampled(c, dt, "tustin")[np.asarray(pos)]
                       for c in _controller_stacks(np.stack(coefficients), loop)]
    poses = [p.pose for p in mine]
    pose = (poses[0] if all(np.array_equal(q, poses[0]) for q in poses[1:])
            else np.stack(poses)[np.asarray(pos)])
    ts = [distributions[k] for k in indices]
    first = ts[0]
    stack = StateSpace(*(np.stack([getattr(t, m) for t in ts]) for m in "ABCD"), dt=first.dt,
                       inputs=first.inputs, outputs=first.outputs, states=first.states)
    model = models[indices[0]]
    system = wire_stage_loop(_Posed(model, pose), plant, _sampled(stack, dt, "tustin"),
                             controllers, loop.delay_samples if dt is not None else 0)
    return LoopBatch(tuple(indices), model, system, loop)


def stage_loops(models: Sequence[StageModel], distributions: Sequence[StateSpace], *,
                loop: LoopSettings = LoopSettings()) -> tuple[LoopBatch, ...]:
    """The loops of many designs, batched where their structure agrees.

    Design ``k`` is ``models[k]`` under ``distributions[k]`` with the default controllers
    of ``loop`` (:func:`stage_loop` of it, to rounding). Designs whose signals and state
    counts (plant, controllers, distribution) agree are one :class:`LoopBatch`, wired once
    by :func:`~stagedecouple.loop.interconnect.interconnect` over the batch axis; what they
    share (a model given for many designs: its plant, controllers and pose map) is built and
    sampled once.

    Parameters
    ----------
    models : sequence of StageModel
        One stage a design (the same object for designs on one stage: built once).
    distributions : sequence of StateSpace
        One continuous (or sampled at the loop's rate) thrust distribution a design, the
        wrench → the actuators (by the model's names).
    loop : LoopSettings
        The loop of every design.

    Returns
    -------
    tuple of LoopBatch
        One a structure, in the order of each structure's first design.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import HybridPointDrive, PointDrive
    >>> from stagedecouple.drive.virtual_point import distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> drives = [HybridPointDrive(cutoff_hz=5.0), PointDrive("cog"), HybridPointDrive()]
    >>> batches = stage_loops([st] * 3, [distribution_system(st, d) for d in drives])
    >>> batches
    (LoopBatch(RigidStage, 2 designs, 27 states), LoopBatch(RigidStage, 1 designs, 24 states))
    >>> batches[0].indices, batches[0].system.batch_shape
    ((0, 2), (2,))
    """
    parts, groups, dt = _grouped(models, distributions, loop)
    return tuple(_batch(models, distributions, idx, parts, loop, dt) for idx in groups.values())


def _peak_scale(unit: str) -> tuple[str, float]:
    """The suffix and factor of a peak in the JSON: m → µm, rad → µrad, N → N, N·m → N·m."""
    return {"m": ("um", 1e6), "rad": ("urad", 1e6)}.get(unit, ("", 1.0))


def _axis_results(model: StageModel, system: StateSpace, axis: str, step: float,
                  test: StepTest, kernel: Kernel) -> list[dict[str, Any]]:
    """:func:`axis_step`'s dict for every loop of a batch of ``model``'s structure."""
    axes = signal_names(model.axes)
    if axis not in axes:
        raise InputError(f"--axis must be one of {', '.join(axes)}, got {axis!r}")
    others = [a for a in model.axes if a.name != axis]
    actuators = signal_names(model.actuators)
    outputs = [f"e_{a.name}" for a in others] + list(actuators)
    from stagedecouple.loop.timeresp import step_peaks

    by_name, ok = step_peaks(system, step, test.duration_s, output_rate_hz=test.output_rate_hz,
                             outputs=outputs, step_input=f"{axis}_ref", kernel=kernel)
    peaks = np.stack([by_name[name] for name in outputs], axis=1)
    keys, scales = [], []
    for a in others:
        suffix, scale = _peak_scale(a.unit)
        keys.append(f"{a.name}_{suffix}")
        scales.append(scale)
    values = (peaks * np.array(scales + [1.0] * len(actuators))).tolist()
    n = len(others)
    out = []
    for row, stable in zip(values, ok.tolist(), strict=True):
        out.append({"peak_deviation": dict(zip(keys, row[:n], strict=True)) if stable
                    else dict.fromkeys(keys),
                    "peak_actuator_force_n": dict(zip(actuators, row[n:], strict=True))
                    if stable else dict.fromkeys(actuators),
                    "stable": bool(stable)})
    return out


def axis_step(sl: StageLoop, axis: str, step: float, *, test: StepTest = StepTest(),
              kernel: Kernel = "auto") -> dict[str, Any]:
    """The step test on one task axis: every other axis's peak deviation, every actuator's
    peak force.

    The peaks by :func:`~stagedecouple.loop.timeresp.step_peaks` (the compiled step kernel
    where it takes the loop), the numbers of the step's samples.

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
    kernel : {"auto", "c", "numpy"}
        The implementation (:data:`~stagedecouple.loop.timeresp.Kernel`).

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
    return _axis_results(sl.model, sl.system[None], axis, step, test, kernel)[0]


def axis_steps(models: Sequence[StageModel], distributions: Sequence[StateSpace], *,
               axis: str, step: float, loop: LoopSettings = LoopSettings(),
               test: StepTest = StepTest(), kernel: Kernel = "auto",
               chunk: int = 500) -> list[dict[str, Any]]:
    """:func:`axis_step` of many designs: design ``k`` is ``models[k]`` under
    ``distributions[k]`` with the default controllers of ``loop``.

    Batched: the designs whose structure agrees are wired as one batch
    (:func:`stage_loops`, ``chunk`` designs at a time, so memory stays bounded) and their
    step tests run together in the compiled kernel
    (:func:`~stagedecouple.loop.timeresp.step_peaks`); the numbers of :func:`axis_step` of
    :func:`stage_loop` design by design (to rounding).

    Parameters
    ----------
    models : sequence of StageModel
        One stage a design (the same object for designs on one stage: built once).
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
    kernel : {"auto", "c", "numpy"}
        The implementation of the step test (:data:`~stagedecouple.loop.timeresp.Kernel`).
    chunk : int
        At most this many designs a batch (dimensionless, >= 1).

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
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"chunk must be a whole number >= 1, got {chunk!r}")
    parts, groups, dt = _grouped(models, distributions, loop)
    results: list[dict[str, Any]] = [{} for _ in range(len(models))]
    for indices in groups.values():
        for start in range(0, len(indices), chunk):
            batch = _batch(models, distributions, indices[start:start + chunk], parts, loop, dt)
            for k, r in zip(batch.indices, _axis_results(batch.model, batch.system, axis, step,
                                                         test, kernel), strict=True):
                results[k] = r
    return results

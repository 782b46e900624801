"""The closed loop of Fig. 9, continuous and sampled.

References ``r = (x*, θ_y*)`` enter two SISO controllers, ``c1`` on the x
error and ``c2`` on the θ_y error; ``c1`` gives the total force ``f_x*``,
which the drive splits between the two motors, and ``c2`` gives ``τ_y*``:

    e = r − y,   f_x* = c1 e_x,   τ_y* = c2 e_θ,
    (f_x1*, f_x2*) = split(f_x*),   y = (x_m, θ_y) = plant(f_x1, f_x2, τ_y).

Everything between the error and the plant input (the two controllers and
the force split, with its complementary filter) is one state-space block
``K: e → u``, and the parts are wired by signal name: :func:`wire_loop` is the loop of the
2-DOF stage model by :func:`~stagedecouple.loop.stage_loop.wire_stage_loop` (the loop of
any stage model), joined in Fig. 9's order (K, then the plant); :func:`wire_controller`
and :func:`close_loop` give K alone and close one K over many plants. With the plant
``(A_p, B_p, C_p, 0)`` the loop is

    ẋ_p = (A_p − B_p D_k C_p) x_p + B_p C_k x_k + B_p D_k r
    ẋ_k = −B_k C_p x_p + A_k x_k + B_k r

with outputs ``(x_m, θ_y, f_x1, f_x2, τ_y, e_x, e_θ)``. The *sampled* loop is
what a real stage runs: ``K`` discretized by Tustin (a bilinear map, so
discretizing c1, c2 and the filter one by one gives the same), the plant by a
zero-order hold, at ``sample_rate_hz``; the same formulas then hold for the
discrete matrices. A computation delay of ``N`` samples (from reading the
sensors to writing the actuators; one sample on most targets) is ``z^-N`` on
every channel between ``K`` and the plant (:func:`delayed`); none unless asked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, Literal, Protocol, TypeAlias

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive
from stagedecouple.errors import InputError
from stagedecouple.loop.design import NominalModel, design_axis_controllers
from stagedecouple.loop.interconnect import interconnect
from stagedecouple.loop.settings import (  # the checks live there; re-exported here
    MAX_DELAY_SAMPLES as MAX_DELAY_SAMPLES,
)
from stagedecouple.loop.settings import SAMPLE_RATES_HZ as SAMPLE_RATES_HZ
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.settings import delay_samples as _checked_delay
from stagedecouple.loop.settings import delay_samples as delay_samples
from stagedecouple.loop.settings import sample_rate as sample_rate
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import (  # realize: for the examples
    StateSpace,
    as_state_space,
    is_stable,
    output_delay,
    realize,  # noqa: F401
    tustin,
    zoh,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import PLANT_INPUTS, PLANT_OUTPUTS
from stagedecouple.model.two_dof import TwoDofStage

LOOP_INPUTS = ("x_ref", "theta_ref")
"""The inputs of :attr:`ClosedLoop.system`: the references x* (m) and θ_y* (rad)."""
DISTURBED_INPUTS = ("x_ref", "theta_ref", "d_fx", "d_tau", "n_x", "n_theta")
"""All inputs of :attr:`ClosedLoop.disturbed`: references, excitations added to f_x* and τ_y*
(N, N·m), and sensor noise on x_m and θ_y (m, rad)."""
LOOP_OUTPUTS = ("x_m", "theta_y", "f_x1", "f_x2", "tau_y", "e_x", "e_theta")
"""The outputs of every loop: y = (x_m, θ_y) in m, rad; u = (f_x1, f_x2, τ_y) in N, N, N·m;
e = (e_x, e_θ) in m, rad."""

BADLY_DAMPED = 0.05
"""A closed-loop pole with damping ratio below this is reported as badly damped."""


class RationalController(Protocol):
    """Anything with a numerator and a denominator polynomial (highest power first)."""

    @property
    def numerator(self) -> NDArray[np.float64]: ...

    @property
    def denominator(self) -> NDArray[np.float64]: ...


ControllerLike: TypeAlias = RationalController | StateSpace
"""A SISO controller in any accepted form: an object with ``numerator`` and ``denominator``
polynomials in s (:class:`~stagedecouple.loop.design.PIDController`, ``Controller``), a
:class:`~stagedecouple.model.lti.StateSpace`, or a :class:`control.TransferFunction` /
:class:`control.StateSpace`, continuous or sampled at the loop's rate
(:func:`~stagedecouple.model.lti.as_state_space` converts them all)."""


def controller_system(controller: ControllerLike, *, name: str = "controller",
                      dt: float | Literal["any"] | None = "any") -> StateSpace:
    """A SISO controller as a :class:`StateSpace` (polynomials in controllable canonical form).

    The boundary where controllers enter: :func:`~stagedecouple.model.lti.as_state_space`
    with one input and one output. A pure gain has no state.

    Parameters
    ----------
    controller : ControllerLike
        Numerator and denominator polynomials in s (rad/s), highest first; or a
        :class:`control.TransferFunction` / :class:`control.StateSpace`; or a ``StateSpace``.
    name : str, optional
        What the error message calls it.
    dt : float, None or "any", optional
        The loop's sample time, s: a sampled controller must run at it; ``None`` for a
        continuous loop, where a sampled controller is refused; ``"any"`` (default)
        leaves the check to :func:`sampled_parts`.

    Examples
    --------
    >>> from stagedecouple.loop.design import PIDController
    >>> controller_system(PIDController(b2=6.0, b1=4.0, b0=1.0, a1=4.0)).n_states
    2
    """
    return as_state_space(controller, name, dt=dt, shape=(1, 1))


def controller_pair(
    controllers: Sequence[ControllerLike], sample_rate_hz: float | None = None
) -> tuple[StateSpace, StateSpace]:
    """``(c1, c2)`` as state spaces for a loop at ``sample_rate_hz`` (``None``: continuous).

    Each may be continuous (discretized with the loop) or sampled at exactly the
    loop's rate (used as it is); the error names ``controllers[0]`` or ``[1]``.

    Parameters
    ----------
    controllers : (c1, c2)
        The x and θ_y controllers, any :data:`ControllerLike` form.
    sample_rate_hz : float, optional
        The loop's sample rate, Hz; ``None`` for the continuous loop.

    Examples
    --------
    >>> import control
    >>> c1, c2 = controller_pair((control.tf([2.0, 1.0], [1.0, 0.0]),
    ...                           control.c2d(control.tf([3.0], [1.0, 1.0]), 1e-4)), 10e3)
    >>> c1.dt, c2.dt
    (None, 0.0001)
    """
    if isinstance(controllers, str | bytes) or not isinstance(controllers, Sequence):
        raise InputError(f"controllers must be a pair (c1, c2), got {type(controllers).__name__}")
    if len(controllers) != 2:
        raise InputError(f"controllers must be a pair (c1, c2), got {len(controllers)}")
    dt = None if sample_rate_hz is None else 1.0 / sample_rate(sample_rate_hz)
    return (controller_system(controllers[0], name="controllers[0] (c1, x)", dt=dt),
            controller_system(controllers[1], name="controllers[1] (c2, θ_y)", dt=dt))


def controller_block(c1: StateSpace, c2: StateSpace, split: StateSpace) -> StateSpace:
    """``K: (e_x, e_θ, d_fx, d_τ) → (f_x1, f_x2, τ_y)``: c1 then the split, beside c2.

    ``d_fx`` and ``d_τ`` are excitations added to the controller outputs
    ``f_x*`` and ``τ_y*`` (where an FRF measurement injects its signal). Any
    batch shapes that broadcast; the state is ``(c1, split, c2)``.

    Parameters
    ----------
    c1 : StateSpace
        The x controller, e_x (m) → f_x* (N).
    c2 : StateSpace
        The θ_y controller, e_θ (rad) → τ_y* (N·m).
    split : StateSpace
        The force split f_x* (N) → (f_x1*, f_x2*) (N).

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> k = controller_block(realize([2.0], [1.0]), realize([3.0], [1.0]), static_split(0.25))
    >>> k.D
    array([[0.5 , 0.  , 0.25, 0.  ],
           [1.5 , 0.  , 0.75, 0.  ],
           [0.  , 3.  , 0.  , 1.  ]])
    """
    return wire_controller(c1, c2, split, 0)


def wire_controller(c1: StateSpace, c2: StateSpace, split: StateSpace,
                    delay_samples: int = 0) -> StateSpace:
    """K wired by name: c1 → the split (plus d_fx), c2 (plus d_τ), then the delay if any.

    :func:`controller_block` followed by ``delay_samples`` samples on its three outputs (a shift
    register block, :func:`~stagedecouple.model.lti.output_delay`), the parts used as
    given (all continuous, or all sampled at one dt); inputs (e_x, e_θ, d_fx, d_τ),
    outputs (f_x1, f_x2, τ_y); states (c1, split, c2, registers). It is the controller side
    of the 2-DOF stage loop (:func:`~stagedecouple.loop.stage_loop.wire_stage_loop`, joined
    by itself: the K that :func:`wire_loop` closes with the plant), for one K closed over
    many plants by :func:`close_loop`.

    Parameters
    ----------
    c1, c2 : StateSpace
        The x controller (e_x in m → f_x* in N) and the θ_y controller (rad → N·m).
    split : StateSpace
        The force split f_x* (N) → (f_x1*, f_x2*) (N).
    delay_samples : int, optional
        The computation delay, samples (a sampled K only).

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> parts = [tustin(s, 1e-4) for s in (realize([2.0], [1.0, 1.0]), realize([3.0], [1.0]),
    ...                                    static_split(0.25))]
    >>> k = wire_controller(*parts, delay_samples=2)
    >>> k.n_states, k.outputs
    (7, ('f_x1', 'f_x2', 'tau_y'))
    """
    from stagedecouple.loop.stage_loop import two_dof_distribution, wire_stage_loop

    # the stage loop's controller side alone (the plant is not joined: an empty stand-in)
    stand_in = StateSpace(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)),
                          np.zeros((2, 3)), dt=c1.dt, inputs=PLANT_INPUTS, outputs=PLANT_OUTPUTS)
    k = wire_stage_loop(_CONTROLLER, stand_in, two_dof_distribution(split), (c1, c2),
                        delay_samples)
    return StateSpace(k.A, k.B, k.C, k.D, dt=k.dt, inputs=("e_x", "e_theta", "d_fx", "d_tau"),
                      outputs=PLANT_INPUTS, states=k.states)


def close_loop(plant: StateSpace, k: StateSpace) -> StateSpace:
    """The loop of the plant and ``K`` with ``e = r − (y + n)`` (plant strictly proper).

    Inputs :data:`DISTURBED_INPUTS` ``(r, d, n)``: references, excitations at
    the controller outputs, sensor noise. Outputs :data:`LOOP_OUTPUTS`
    ``(y, u, e)``. Both may be stacks (their batch shapes broadcast); both
    continuous, or both sampled at one ``dt``:

        ẋ_p = (A_p − B_p D_k C_p) x_p + B_p C_k x_k + B_p D_k r …
        ẋ_k = −B_k C_p x_p + A_k x_k + B_k r …

    Parameters
    ----------
    plant : StateSpace
        The strictly proper plant, (f_x1, f_x2, τ_y) in N, N·m → (x_m, θ_y) in m, rad.
    k : StateSpace
        The block of :func:`controller_block`; continuous, or sampled at the plant's dt, s.

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.model.plant import plant_state_space
    >>> k = controller_block(realize([2e4, 1e4], [1.0, 0.0]), realize([1e2], [1.0]),
    ...                      static_split(0.5))
    >>> close_loop(plant_state_space(StageParameters()), k).B.shape
    (5, 6)
    """
    return interconnect(
        [_named(plant, PLANT_INPUTS, PLANT_OUTPUTS),
         _named(k, ("e_x", "e_theta", "d_fx", "d_tau"), PLANT_INPUTS)],
        _ERRORS, inputs=DISTURBED_INPUTS, outputs=LOOP_OUTPUTS)


_ERRORS = {"e_x": ("x_ref", "-x_m", "-n_x"), "e_theta": ("theta_ref", "-theta_y", "-n_theta")}
"""e = r − (y + n), by name."""


def _named(part: StateSpace, inputs: tuple[str, ...], outputs: tuple[str, ...]) -> StateSpace:
    """``part`` with the loop's names for its signals (its states keep theirs)."""
    if part.inputs == inputs and part.outputs == outputs:
        return part
    return StateSpace(part.A, part.B, part.C, part.D, dt=part.dt, inputs=inputs, outputs=outputs,
                      states=part.states)


def wire_loop(plant: StateSpace, c1: StateSpace, c2: StateSpace, split: StateSpace,
              delay_samples: int = 0) -> StateSpace:
    """Fig. 9 from its parts: the 2-DOF case of the one loop wiring, in Fig. 9's layout.

    The plant (f_x1, f_x2, τ_y → x_m, θ_y), c1 (e_x → f_x*), the split
    (f_x = f_x* + d_fx → f_x1, f_x2), c2 (e_θ → τ_y*, plus d_τ) and, sampled, the
    computation delay (``z^-delay_samples`` on the three commands) are the loop of the
    stage model :class:`~stagedecouple.model.two_dof.TwoDofStage` under the distribution
    :func:`~stagedecouple.loop.stage_loop.two_dof_distribution` of the split, wired by
    :func:`~stagedecouple.loop.stage_loop.wire_stage_loop` with ``e = r − (y + n)``, joined
    in Fig. 9's order (the model's ``join_loop``: a sweep of the drive at once, every other
    loop K first, then the plant: the numbers of the assembly this replaced) and renamed:
    inputs :data:`DISTURBED_INPUTS`, outputs :data:`LOOP_OUTPUTS`, states (plant, c1,
    split, c2, registers). The parts are used as
    given (all continuous, or all sampled at one ``dt``: Tustin part by part is
    :func:`assemble_loop`'s); batch shapes broadcast, and the parts shared by all designs
    (a batch shape of ones) are joined once.

    Parameters
    ----------
    plant : StateSpace
        The strictly proper plant, N, N·m → m, rad.
    c1, c2 : StateSpace
        The x controller (e_x in m → f_x* in N) and the θ_y controller (rad → N·m).
    split : StateSpace
        The force split f_x* (N) → (f_x1*, f_x2*) (N).
    delay_samples : int, optional
        The computation delay between the controller and the plant, samples (sampled only).

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> from stagedecouple.model.plant import plant_state_space
    >>> loop = wire_loop(plant_state_space(StageParameters()), realize([2e4, 1e4], [1.0, 0.0]),
    ...                  realize([1e2], [1.0]), static_split(0.5))
    >>> loop.n_states, loop.inputs == DISTURBED_INPUTS, loop.outputs == LOOP_OUTPUTS
    (5, True, True)
    """
    from stagedecouple.loop.stage_loop import two_dof_distribution, wire_stage_loop

    # one plant and one pair of controllers for N splits (a sweep of the drive): all parts
    # in one interconnect, so that the N-fold work is the splits' own size; otherwise K
    # first, then the plant
    flat = all(math.prod(x.batch_shape) == 1 for x in (plant, c1, c2)) \
        and bool(split.batch_shape) and math.prod(split.batch_shape) > 1
    system = wire_stage_loop(_FLAT if flat else _NESTED, plant, two_dof_distribution(split),
                             (c1, c2), delay_samples)
    return StateSpace(system.A, system.B, system.C, system.D, dt=system.dt,
                      inputs=DISTURBED_INPUTS, outputs=LOOP_OUTPUTS, states=system.states)


@dataclass(frozen=True)
class _Fig9Stage(TwoDofStage):
    """The 2-DOF stage model whose stage loop is joined in Fig. 9's order: the blocks as
    (plant, c1, split, c2, registers, pose map), all at once (``join="flat"``) or the
    controller block K first (c1, split, c2, registers), then the plant before it
    (``"nested"``); ``"controller"`` gives K alone. The states are then (plant, c1, split,
    c2, registers), and the numbers those of the 2-DOF loop before it was a stage loop (the
    elimination order sets the rounding). The outputs are Fig. 9's, the stage loop's but the
    poses (x_m and θ_y again)."""

    join: Literal["flat", "nested", "controller"] = "nested"

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """One pose map for every design."""
        return ()

    def pose_map(self) -> FloatArray:
        """The identity (the sensors read the task axes)."""
        return _IDENTITY

    def join_loop(self, blocks: Sequence[StateSpace], sums: dict[str, tuple[str, ...]], *,
                  inputs: tuple[str, ...], outputs: tuple[str, ...]) -> StateSpace:
        """:func:`~stagedecouple.loop.stage_loop.wire_stage_loop`'s blocks joined.

        Parameters
        ----------
        blocks : sequence of StateSpace
            c1, c2, the distribution, the registers (if any), the plant, the pose map.
        sums : dict
            The loop's sums by name.
        inputs, outputs : tuple of str
            The loop's external signals (of the outputs, the first seven).
        """
        c1, c2, distribution, *registers, plant, pose = blocks
        outputs = outputs[:len(LOOP_OUTPUTS)]  # Fig. 9's, by the stage loop's names
        if self.join == "flat":
            return interconnect([plant, c1, distribution, c2, *registers, pose], sums,
                                inputs=inputs, outputs=outputs)
        virtual = ("f_x_virtual", "tau_y_virtual")
        k = interconnect([c1, distribution, c2, *registers], {v: sums[v] for v in virtual},
                         inputs=("e_x", "e_theta_y", "d_f_x", "d_tau_y"), outputs=PLANT_INPUTS)
        if self.join == "controller":
            return k
        batch = np.broadcast_shapes(plant.batch_shape, k.batch_shape)
        if pose.batch_shape != batch:  # joined with them, not as a part they share
            pose = StateSpace(*(np.broadcast_to(x, (*batch, *x.shape[-2:]))
                                for x in (pose.A, pose.B, pose.C, pose.D)), dt=pose.dt,
                              inputs=pose.inputs, outputs=pose.outputs)
        return interconnect([plant, k, pose], {s: t for s, t in sums.items() if s not in virtual},
                            inputs=inputs, outputs=outputs)


_IDENTITY = np.eye(2)
_IDENTITY.setflags(write=False)
_NESTED = _Fig9Stage()
"""The 2-DOF stage model's signals and pose map (the identity), for :func:`wire_loop`."""
_FLAT = _Fig9Stage(join="flat")
"""The same, its loop joined at once."""
_CONTROLLER = _Fig9Stage(join="controller")
"""The same, its controller side alone (:func:`wire_controller`)."""


def delayed(k: StateSpace, samples: int) -> StateSpace:
    """The sampled block ``k`` followed by ``z^-N`` on every output (a computation delay).

    The delay is a shift register of ``N`` samples on each output: with the
    output ``v = C_k x_k + D_k e`` of ``k`` and registers ``w_1 … w_N``,

        x_k[n+1] = A_k x_k + B_k e,   w_1[n+1] = C_k x_k + D_k e,
        w_i[n+1] = w_(i−1)[n],        u[n] = w_N[n],

    so ``u[n] = v[n − N]``; ``N = 0`` returns ``k`` itself (the same object, the
    same numbers). Any batch shape.

    Parameters
    ----------
    k : StateSpace
        A sampled system (``dt`` in s), e.g. the block of :func:`sampled_parts`.
    samples : int
        N, the delay in samples (dimensionless).

    Examples
    --------
    >>> k = delayed(realize([2.0], [1.0]), 0)
    >>> kd = delayed(tustin(realize([2.0], [1.0]), 1e-4), 2)
    >>> kd.n_states, kd.D, np.abs(kd.evaluate([1j])).round(6)[0, 0]   # |z^-2 · 2| at z = j
    (2, array([[0.]]), array([2.]))
    """
    return output_delay(k, _checked_delay(samples, "delay samples"), what="a computation delay")


def sampled_part(part: StateSpace, name: str, dt: float) -> StateSpace:
    """One part of the controller block as the sampled loop runs it: a continuous part by
    Tustin at ``dt``, a part already sampled used as given (its ``dt`` must be the loop's).

    Parameters
    ----------
    part : StateSpace
        c1, c2 or the split, continuous (``dt`` None) or sampled.
    name : str
        Its name, for messages.
    dt : float
        The loop's sample time, s.

    Examples
    --------
    >>> k = sampled_part(realize([1.0, 2.0], [1.0, 0.0]), "c1", 1e-4)
    >>> k.dt, sampled_part(k, "c1", 1e-4) is k
    (0.0001, True)
    """
    return tustin(part, dt) if part.dt is None else as_state_space(part, name, dt=dt)


def sampled_parts(
    c1: StateSpace, c2: StateSpace, split: StateSpace, sample_rate_hz: float | None,
    delay_samples: int = 0,
) -> StateSpace:
    """The block ``K`` of :func:`controller_block`, continuous or as the target runs it.

    Sampled, each continuous part (c1, c2, the split) is discretized by Tustin on
    its own and then joined (a part given sampled, at this rate, is used as it
    is): the bilinear map commutes with the interconnection, so the transfer
    functions are those of the joint block discretized at once, but the parts are
    far better scaled (a PID's 1e9 beside a filter's 1 would cost the
    joint map about 1e-11 in its small entries).

    Parameters
    ----------
    c1, c2 : StateSpace
        The x and θ_y controllers, continuous or sampled at ``1 / sample_rate_hz``.
    split : StateSpace
        The continuous force split f_x* → (f_x1*, f_x2*).
    sample_rate_hz : float or None
        The sample rate, Hz; ``None`` for the continuous block.
    delay_samples : int
        The computation delay, samples: ``z^-delay_samples`` on every output (:func:`delayed`);
        only for a sampled block.

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> k = sampled_parts(realize([2e4, 1e4], [1.0, 0.0]), realize([1e2], [1.0]),
    ...                   static_split(0.5), 10e3)
    >>> k.dt, k.D.shape
    (0.0001, (3, 4))
    """
    if sample_rate_hz is None:
        if _checked_delay(delay_samples, "delay samples"):
            raise InputError("a computation delay needs a sampled loop (give a sample rate)")
        return controller_block(c1, c2, split)
    dt = 1.0 / sample_rate(sample_rate_hz)
    return wire_controller(sampled_part(c1, "c1", dt), sampled_part(c2, "c2", dt),
                           sampled_part(split, "split", dt), delay_samples)


def assemble_loop(
    plant: StateSpace, c1: StateSpace, c2: StateSpace, split: StateSpace,
    sample_rate_hz: float | None, delay_samples: int = 0,
) -> StateSpace:
    """Fig. 9 from its parts, continuous or sampled (K by Tustin, the plant by ZOH).

    A sampled loop may have a computation delay of ``delay_samples`` samples between
    ``K`` and the plant (:func:`delayed`).

    Parameters
    ----------
    plant : StateSpace
        The continuous plant, inputs (f_x1, f_x2, τ_y), outputs (x_m, θ_y); for a
        sampled loop it may be given sampled at the loop's rate (used as it is).
    c1, c2 : StateSpace
        The continuous x and θ_y controllers.
    split : StateSpace
        The continuous force split f_x* → (f_x1*, f_x2*).
    sample_rate_hz : float or None
        The sample rate of the implementation, Hz; ``None`` for the continuous loop.
    delay_samples : int
        The computation delay of the sampled loop, samples.

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.model.plant import plant_state_space
    >>> loop = assemble_loop(plant_state_space(StageParameters()), realize([2e4, 1e4], [1.0, 0.0]),
    ...                      realize([1e2], [1.0]), static_split(0.5), 10e3)
    >>> loop.dt
    0.0001
    """
    if sample_rate_hz is None:
        if _checked_delay(delay_samples, "delay samples"):
            raise InputError("a computation delay needs a sampled loop (give a sample rate)")
        return wire_loop(plant, c1, c2, split)
    dt = 1.0 / sample_rate(sample_rate_hz)
    return wire_loop(zoh(plant, dt) if plant.dt is None else plant, sampled_part(c1, "c1", dt),
                     sampled_part(c2, "c2", dt), sampled_part(split, "split", dt), delay_samples)


@dataclass(frozen=True)
class Stability:
    """The closed-loop poles and what they say.

    ``poles`` are in the s-plane (rad/s) for a continuous loop and in the
    z-plane for a sampled one; ``damping`` is the damping ratio of each pole
    (for a sampled loop, of its s-plane equivalent ``ln(z)/dt``).

    Parameters
    ----------
    poles : ndarray of complex
        The closed-loop poles: s-plane in rad/s, or z-plane (dimensionless) if sampled.
    damping : ndarray of float
        The damping ratio of each pole, dimensionless.
    stable : bool
        True when every pole is in the stability region.
    min_damping : float
        The smallest damping ratio, dimensionless (1 when there are no poles).
    """

    poles: NDArray[np.complex128]
    damping: FloatArray
    stable: bool
    min_damping: float

    @property
    def badly_damped(self) -> bool:
        """True when a pole's damping ratio is below :data:`BADLY_DAMPED`."""
        return self.min_damping < BADLY_DAMPED

    def describe(self) -> str:
        """A plain sentence for the terminal and the report."""
        if not self.stable:
            return "UNSTABLE: a closed-loop pole is outside the stability region"
        if self.badly_damped:
            return f"stable but badly damped (minimum damping ratio {self.min_damping:.3f})"
        return f"stable (minimum damping ratio {self.min_damping:.3f})"


def stability_of(system: StateSpace) -> Stability:
    """Poles, damping ratios and stability of one loop (any loop: the 2-DOF, a stage model's).

    Parameters
    ----------
    system : StateSpace
        The loop, continuous (poles in rad/s) or sampled (z-plane poles).

    Examples
    --------
    >>> stability_of(realize([1.0], [1.0, 2.0, 1.0])).stable
    True
    """
    poles = system.poles()
    dt = system.dt
    s = poles if dt is None else np.log(poles + 0j) / dt
    mag = np.abs(s)
    damping = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    return Stability(poles, damping, bool(is_stable(system)), float(damping.min(initial=1.0)))


@dataclass(frozen=True, repr=False)
class ClosedLoop:
    """Fig. 9 as one system, inputs (x*, θ_y*), outputs :data:`LOOP_OUTPUTS`.

    Build it with :func:`closed_loop`. :attr:`disturbed` is the same loop with
    excitation and sensor-noise inputs as well, for FRF measurements.

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant of the loop).
    drive : Drive
        The thrust distribution the loop uses.
    c1 : ControllerLike
        The x controller, e_x (m) → f_x* (N), as it was given.
    c2 : ControllerLike
        The θ_y controller, e_θ (rad) → τ_y* (N·m), as it was given.
    disturbed : StateSpace
        The loop with every input of :data:`DISTURBED_INPUTS` (continuous, or sampled at dt in s).
    nominal_model : {"suspended", "rigid"}
        The axis models the default controllers were designed on.
    delay_samples : int
        The computation delay of a sampled loop between K and the plant, samples.
    effects : PlantEffects or None
        The true plant's effects beyond the model (cable, motor gains, actuator lag,
        sensor delay); None for the model's plant.
    """

    params: StageParameters
    drive: Drive
    c1: ControllerLike
    c2: ControllerLike
    disturbed: StateSpace
    """The loop with every input of :data:`DISTURBED_INPUTS`."""
    _: KW_ONLY
    nominal_model: NominalModel = "suspended"
    """The axis models the default controllers were designed on."""
    delay_samples: int = 0
    """The computation delay of a sampled loop, samples."""
    effects: PlantEffects | None = None
    """The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`)."""

    def __repr__(self) -> str:
        """One line: the drive, the loop and its size (not every array).

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> from stagedecouple.loop.settings import CONTINUOUS
        >>> closed_loop(StageParameters(), FixedHeight("cor"), loop=CONTINUOUS)
        ClosedLoop(drive='CoR', continuous, 8 states, nominal_model='suspended')
        """
        system = self.system
        timing = ("continuous" if system.dt is None else
                  f"sampled at {1.0 / system.dt:g} Hz, delay_samples={self.delay_samples}")
        effects = "" if self.effects is None else ", with plant effects"
        return (f"ClosedLoop(drive={self.drive.label!r}, {timing}, {system.A.shape[-1]} states, "
                f"nominal_model={self.nominal_model!r}{effects})")

    @property
    def system(self) -> StateSpace:
        """The loop from the references (x*, θ_y*) alone to :data:`LOOP_OUTPUTS`."""
        return self.disturbed.columns(slice(0, 2))

    @property
    def sampled(self) -> bool:
        """True for the sampled implementation, False for the continuous loop."""
        return self.system.dt is not None

    def stability(self) -> Stability:
        """Poles, damping ratios and stability of the loop.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> loop = closed_loop(StageParameters(), FixedHeight("cor"))
        >>> loop.stability().stable
        True
        """
        return stability_of(self.system)

    def to_control(self, *, disturbed: bool = False, name: str = "closed_loop") -> Any:
        """The loop as a :class:`control.StateSpace` with named signals (dt for a sampled loop).

        Inputs ``x_ref``, ``theta_ref`` (and with ``disturbed`` also ``d_fx``, ``d_tau``,
        ``n_x``, ``n_theta``), outputs :data:`LOOP_OUTPUTS` (``x_m``, ``theta_y``, ``f_x1``,
        ``f_x2``, ``tau_y``, ``e_x``, ``e_theta``): signals for :func:`control.interconnect`.

        Parameters
        ----------
        disturbed : bool, optional
            Also the excitation and sensor-noise inputs (:data:`DISTURBED_INPUTS`).
        name : str, optional
            The python-control system name.

        Examples
        --------
        >>> from stagedecouple.drive.drives import Hybrid
        >>> sys = closed_loop(StageParameters(), Hybrid()).to_control()
        >>> sys.name, sys.ninputs, sys.noutputs, sys.input_labels
        ('closed_loop', 2, 7, ['x_ref', 'theta_ref'])
        """
        return (self.disturbed if disturbed else self.system).to_control(name=name)


def closed_loop(
    params: StageParameters,
    drive: Drive,
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    loop: LoopSettings = LoopSettings(),
    effects: PlantEffects | None = None,
) -> ClosedLoop:
    """The closed loop of Fig. 9 for a stage and a drive.

    The batch of one of :func:`assemble_loop`, the function the batched face
    (:mod:`stagedecouple.loop.batch`) calls for many designs. By default the loop
    is the one of :func:`~stagedecouple.loop.batch.evaluate` and of every command:
    sampled at 10 kHz, poles at 20 Hz (``LoopSettings()``); pass
    ``loop=CONTINUOUS`` (:data:`~stagedecouple.loop.settings.CONTINUOUS`) for the
    continuous-time loop (the default before issue 22: ``loop_step_response`` of the
    hybrid then gives 14.99 µrad, the sampled loop 15.07).

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant of the loop).
    drive : Drive
        The thrust distribution (fixed height, CoR, CoG, hybrid in either form, exact).
    controllers : (c1, c2), optional
        The x and θ_y controllers, each in any :data:`ControllerLike` form (our
        polynomial controllers, :class:`control.TransferFunction`,
        :class:`control.StateSpace`; continuous, or sampled at the loop's rate);
        by default designed by pole assignment on the loop's nominal axis models
        with every pole at its ``pole_hz``
        (:func:`stagedecouple.loop.design.design_axis_controllers`).
    loop : LoopSettings
        The pole frequency (Hz) and nominal model of the default controllers, the
        sample rate (Hz; ``None``: continuous; otherwise controllers and filter by
        Tustin, plant by zero-order hold) and the computation delay (``z^-N``
        between the controller block and the plant, samples).
    effects : PlantEffects, optional
        What the true plant has beyond the model (:mod:`stagedecouple.model.effects`);
        the controllers and the drive know nothing of it. A sensor delay needs the
        sampled loop.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.settings import CONTINUOUS
    >>> loop = closed_loop(StageParameters(), Hybrid())
    >>> loop.sampled, loop.stability().stable
    (True, True)
    >>> closed_loop(StageParameters(), Hybrid(), loop=CONTINUOUS).sampled
    False
    """
    sample_rate_hz = loop.sample_rate_hz
    if controllers is None:
        controllers = design_axis_controllers(params, pole_hz=loop.pole_hz,
                                              nominal_model=loop.nominal_model)
    k1, k2 = controller_pair(controllers, sample_rate_hz)
    if effects is None or effects.none:
        plant = TwoDofStage.of(params).plant()  # the stage model's plant, named
        effects = None
    else:
        plant = _true_plant(params, effects, sample_rate_hz)
    system = assemble_loop(plant, k1, k2, drive.split(params), sample_rate_hz,
                           loop.delay_samples)
    return ClosedLoop(params, drive, controllers[0], controllers[1], system,
                      nominal_model=loop.nominal_model, delay_samples=loop.delay_samples,
                      effects=effects)


def _true_plant(params: StageParameters, effects: PlantEffects,
                sample_rate_hz: float | None) -> StateSpace:
    """The plant with its effects: continuous, or sampled (ZOH, then the sensor delay)."""
    from stagedecouple.model.effects import effects_plant, sampled_effects_plant

    if sample_rate_hz is None:
        if effects.sensor_delay_samples:
            raise InputError("a sensor delay ([plant] sensor_delay_samples) needs the "
                             "sampled loop (give a sample rate)")
        return effects_plant(params.to_dict(), effects)
    return sampled_effects_plant(params.to_dict(), effects, 1.0 / sample_rate(sample_rate_hz))

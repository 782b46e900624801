r"""The loop gains of Fig. 9: ``L_x = g11 c1`` and ``L_θ = g22 c2``, continuous or sampled.

Fig. 9 closes two single-input single-output loops on the 2×2 plant ``G`` (outputs
(x_m, θ_y), inputs (f_x, τ_y)); with ``f_x = c1 e_x`` and ``τ_y = c2 e_θ`` the two SISO
loop gains (each with the other loop open, as the controllers were designed) are
``L_x = g11 c1`` and ``L_θ = g22 c2``. ``g11`` includes the drive's force split (with the
complementary filter's state for a hybrid), so a frequency-dependent split is exact.

Contents
--------
:func:`loop_systems`
    ``L_x`` and ``L_θ`` as :mod:`control` state-space systems (plant, split, controllers).
:func:`loop_gains`, :func:`sampled_loop_systems`
    The same from the kernel's parts as :class:`~stagedecouple.model.lti.StateSpace`,
    continuous or as the target runs them (Tustin controller and split, ZOH plant, the
    computation delay ``z^-N``).
:func:`loop_controllers`
    The controllers ``(c1, c2)``: given, or designed on the stage.

Their margins are :mod:`stagedecouple.loop.margins`; ``S``, ``T`` and the whole analysis on a
grid :mod:`stagedecouple.loop.analysis`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stagedecouple.drive.drives import Drive
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import ControllerLike, controller_system, sampled_parts
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

__all__ = ["loop_controllers", "loop_gains", "loop_systems", "sampled_loop_systems"]


def _controller_system(c: ControllerLike) -> Any:
    return controller_system(c, name="controller", dt=None).to_control()


def loop_controllers(
    params: StageParameters,
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    loop: LoopSettings = LoopSettings(),
) -> tuple[ControllerLike, ControllerLike]:
    """The controllers ``(c1, c2)`` of the loop gains: those given (checked), or designed.

    Parameters
    ----------
    params : StageParameters
        The stage the default controllers are designed on.
    controllers : (c1, c2), optional
        Controllers in any :data:`~stagedecouple.loop.closed.ControllerLike` form; by
        default :func:`~stagedecouple.loop.design.design_axis_controllers` at the loop's
        ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The default design's pole frequency (Hz) and nominal model.

    Examples
    --------
    >>> c1, c2 = loop_controllers(StageParameters())
    >>> type(c1).__name__
    'PIDController'
    """
    if controllers is None:
        return design_axis_controllers(params, pole_hz=loop.pole_hz,
                                       nominal_model=loop.nominal_model)
    if len(controllers) != 2:
        raise InputError(f"controllers must be a pair (c1, c2), got {len(controllers)}")
    return controllers


def loop_systems(
    params: StageParameters,
    drive: Drive,
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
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

    c1, c2 = loop_controllers(params, controllers=controllers, loop=loop)
    plant = plant_state_space(params)
    p = control.ss(plant.A, plant.B, plant.C, plant.D)
    split = drive.split(params)
    s = control.ss(split.A, split.B, split.C, split.D)
    g11 = p[0, 0:2] * s
    g22 = p[1, 2]
    return g11 * _controller_system(c1), g22 * _controller_system(c2)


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
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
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
    return loop_gains(params, drive, controllers, loop=loop, effects=effects)


def loop_gains(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[ControllerLike, ControllerLike],
    *,
    loop: LoopSettings = LoopSettings(),
    effects: PlantEffects | None = None,
) -> tuple[StateSpace, StateSpace]:
    """``L_x``, ``L_θ`` from the kernel's parts, sampled (ZOH plant) or continuous.

    The controller block of :func:`~stagedecouple.loop.closed.sampled_parts` (c1, c2 and
    the split; by Tustin and with the delay ``z^-N`` on a sampled loop) in series with the
    plant (by zero-order hold on a sampled loop); ``L_x`` is its ``x_m ← e_x`` entry,
    ``L_θ`` its ``θ_y ← e_θ`` entry. With ``effects``, the true plant's (continuous:
    without its sensor delay, which exists only sampled).

    Parameters
    ----------
    params : StageParameters
        The stage (the true plant).
    drive : Drive
        The thrust distribution.
    controllers : (c1, c2)
        The controllers, in any :data:`~stagedecouple.loop.closed.ControllerLike` form.
    loop : LoopSettings
        The sample rate (Hz, or continuous) and the computation delay (samples).
    effects : PlantEffects, optional
        The true plant's effects beyond the model (:mod:`stagedecouple.model.effects`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.settings import CONTINUOUS
    >>> p = StageParameters()
    >>> lx, lt = loop_gains(p, Hybrid(), loop_controllers(p), loop=CONTINUOUS)
    >>> lx.n_states, lt.n_states, lx.dt
    (9, 9, None)
    """
    c1, c2 = loop_controllers(params, controllers=controllers)  # checks the pair
    k = sampled_parts(controller_system(c1), controller_system(c2), drive.split(params),
                      loop.sample_rate_hz, loop.delay_samples)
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

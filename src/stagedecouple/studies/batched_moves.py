"""Moves of many sampled loops at once: plants, controller blocks, the recursion, the sensors.

The machinery the adaptive hybrid's scenario
(:mod:`stagedecouple.studies.adaptive_scenario`), its update law
(:mod:`stagedecouple.studies.adaptation`) and its uncertainty study
(:mod:`stagedecouple.studies.adaptive_uncertainty`) share: the zero-order-hold
plants of N true stages (:func:`sampled_plants`), the controller blocks of N
splits with the nominal controllers (:func:`controller_blocks`,
:func:`hybrid_splits`, :func:`stack_blocks`), one move of the N loops from rest
for N input records (:func:`run_move`, by
:func:`~stagedecouple.model.simulation.simulate_from_rest`), and what a real
controller measures of it (:func:`measured_signals`: x_m and θ_y with sensor
noise, and its own commands).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    RationalController,
    close_loop,
    controller_system,
    sampled_parts,
)
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects, sampled_effects_plant
from stagedecouple.model.lti import StateSpace, is_stable, zoh
from stagedecouple.model.parameters import StageParameters, stacked
from stagedecouple.model.plant import plant_system
from stagedecouple.model.simulation import simulate_from_rest

__all__ = [
    "MoveResult",
    "controller_blocks",
    "hybrid_splits",
    "measured_signals",
    "peak_responses",
    "run_move",
    "sampled_plants",
    "stack_blocks",
]


def peak_responses(loops: StateSpace, record: FloatArray, output: int) -> FloatArray:
    """Peak |y_output| of N sampled loops from rest for one input record, ``[N]``.

    ``max |simulate_from_rest(loops, record)[:, output]|`` of the loops cut to that
    output and the inputs the record drives (one output row: long blocks, few
    products; 3.5x faster than convolving impulse responses by FFT, as this did
    before, and nearer the sample loop's numbers). The loops must be stable (check
    with :func:`~stagedecouple.model.lti.is_stable`): an unstable one's powers overflow.

    Parameters
    ----------
    loops : StateSpace
        Sampled loops, batch shape ``(N,)``.
    record : ndarray, shape (in, K)
        One input record for all of them.
    output : int
        The output's index.

    Examples
    --------
    >>> s = StateSpace(np.full((1, 1, 1), 0.5), np.ones((1, 1, 1)), np.ones((1, 1, 1)),
    ...                np.zeros((1, 1, 1)), dt=1.0)
    >>> peak_responses(s, np.ones((1, 4)), 0)                # 0, 1, 1.5, 1.75
    array([1.75])
    """
    used = np.flatnonzero(np.any(record != 0.0, axis=1))
    n_sys = loops.A.shape[0]
    if used.size == 0 or record.shape[1] == 0:
        return np.zeros(n_sys)
    row = slice(output, output + 1)
    cut = StateSpace(loops.A, loops.B[:, :, used], loops.C[:, row], loops.D[:, row, used],
                     dt=loops.dt)
    driven = record[used]
    y = simulate_from_rest(cut, np.broadcast_to(driven, (n_sys, *driven.shape)))
    return np.asarray(np.max(np.abs(y[:, 0]), axis=-1), dtype=float)


def sampled_plants(stages: Sequence[StageParameters], dt: float,
                   effects: PlantEffects | None = None) -> StateSpace:
    """The zero-order-hold plants of N stages, batch shape ``(N,)``.

    Parameters
    ----------
    stages : sequence of StageParameters
        The true stages, SI units.
    dt : float
        The sample time, s.
    effects : PlantEffects, optional
        What the true plants have beyond the model, the same for all
        (:func:`~stagedecouple.model.effects.sampled_effects_plant`); None: the model's.

    Examples
    --------
    >>> p = StageParameters()
    >>> sampled_plants([p, p.replace(L_g2=-0.06)], 1e-4).A.shape
    (2, 4, 4)
    """
    if effects is not None and not effects.none:
        return sampled_effects_plant(stacked(stages), effects, dt)
    return zoh(plant_system(stacked(stages)), dt)


def controller_blocks(splits: StateSpace,
                      controllers: tuple[RationalController, RationalController], *,
                      loop: LoopSettings = LoopSettings()) -> StateSpace:
    """The sampled controller blocks (c1, the split, c2) of one split or a batch of splits.

    With a computation delay the block's outputs (the commands the plant
    receives) are the controller's ``loop.delay_samples`` samples late
    (:func:`~stagedecouple.loop.closed.delayed`), as in every loop command.

    Parameters
    ----------
    splits : StateSpace
        Continuous force splits ``f_x* → (f_x1*, f_x2*)``, any batch shape.
    controllers : (c1, c2)
        The x and θ_y controllers (the nominal ones).
    loop : LoopSettings
        The loop's sample rate (Hz) and computation delay between controller and
        plant (samples); its poles and model are the given controllers'.

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> from stagedecouple.loop.settings import LoopSettings
    >>> k = controller_blocks(hybrid_splits(p, [Hybrid().resolved(p)] * 2),
    ...                       design_axis_controllers(p))
    >>> k.batch_shape, k.outputs
    ((2,), ('f_x1', 'f_x2', 'tau_y'))
    >>> controller_blocks(hybrid_splits(p, [Hybrid().resolved(p)]), design_axis_controllers(p),
    ...                   loop=LoopSettings(delay_samples=1)).n_states - k.n_states  # 3 outputs
    3
    """
    c1, c2 = controllers
    return sampled_parts(controller_system(c1), controller_system(c2), splits,
                         loop.sample_rate_hz, loop.delay_samples)


def hybrid_splits(nominal: StageParameters, drives: Sequence[Hybrid]) -> StateSpace:
    """The splits of N hybrids (one order and form) as one batched system, on the nominal model.

    Parameters
    ----------
    nominal : StageParameters
        The model the controller computes the split on.
    drives : sequence of Hybrid
        The hybrids, resolved on ``nominal``; the first one's order and form are used.

    Examples
    --------
    >>> p = StageParameters()
    >>> hybrid_splits(p, [Hybrid().resolved(p)] * 3).batch_shape
    (3,)
    """
    ratios = np.array([d.constant_ratios(nominal) for d in drives])
    cut = np.array([d.cutoff(nominal) for d in drives])
    return kernel.hybrid_split(ratios[:, 0], ratios[:, 1], cut, filter_order=drives[0].filter_order,
                               form=drives[0].form)


def stack_blocks(blocks: Sequence[StateSpace]) -> StateSpace:
    """Controller blocks of different state counts as one batch (zero states padded).

    The padded states are driven by nothing and read by nothing, so each
    member's input-output behaviour is its own.

    Parameters
    ----------
    blocks : sequence of StateSpace
        Sampled blocks of one ``dt`` and one input/output count, each batch shape ``()``.

    Examples
    --------
    >>> one = StateSpace(np.eye(1) * 0.5, np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
    ...                  dt=1.0)
    >>> two = StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)),
    ...                  dt=1.0)
    >>> stack_blocks([one, two]).A.shape
    (2, 2, 2)
    """
    size = max(b.n_states for b in blocks)

    def grow(b: StateSpace) -> tuple[FloatArray, ...]:
        a = np.zeros((size, size))
        a[:b.n_states, :b.n_states] = b.A
        bb = np.zeros((size, b.B.shape[-1]))
        bb[:b.n_states] = b.B
        c = np.zeros((b.C.shape[-2], size))
        c[:, :b.n_states] = b.C
        return a, bb, c, b.D

    parts = [grow(b) for b in blocks]
    a, b, c, d = (np.stack([p[i] for p in parts]) for i in range(4))
    return StateSpace(a, b, c, d, dt=blocks[0].dt)


@dataclass(frozen=True)
class MoveResult:
    """One move of N loops: peaks, stability and the signals.

    Parameters
    ----------
    peak_theta_urad : ndarray, shape (N,)
        Peak |e_θ| of each loop, µrad (NaN where unstable).
    peak_force_n : ndarray, shape (N, 2)
        Peak |f_x1|, |f_x2| of each loop, N.
    stable : ndarray of bool, shape (N,)
        Whether each loop is stable (an unstable one is not simulated).
    signals : ndarray, shape (N, out, K)
        The outputs :data:`~stagedecouple.loop.closed.LOOP_OUTPUTS` of each loop.
    """

    peak_theta_urad: FloatArray
    peak_force_n: FloatArray
    stable: BoolArray
    signals: FloatArray


def run_move(plants: StateSpace, k_blocks: StateSpace, w: FloatArray) -> MoveResult:
    """One move of N loops from rest: plant ``i`` with block ``i`` and inputs ``w[i]``.

    Parameters
    ----------
    plants : StateSpace
        The sampled plants, batch shape ``(N,)`` (:func:`sampled_plants`).
    k_blocks : StateSpace
        The sampled controller blocks, batch shape ``(N,)`` or one for all.
    w : ndarray, shape (N, len(DISTURBED_INPUTS), K)
        The loop inputs (references, excitations, sensor noise).

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> k = controller_blocks(hybrid_splits(p, [Hybrid().resolved(p)]),
    ...                       design_axis_controllers(p))
    >>> w = np.zeros((1, len(DISTURBED_INPUTS), 4001))
    >>> w[:, DISTURBED_INPUTS.index("x_ref")] = 100e-6
    >>> r = run_move(sampled_plants([p], 1e-4), k, w)
    >>> r.stable.tolist(), round(float(r.peak_theta_urad[0]), 1)     # the step test
    ([True], 15.1)
    """
    loops = close_loop(plants, k_blocks)
    ok = np.asarray(is_stable(loops), dtype=bool).reshape(-1)
    n = plants.A.shape[0]
    if not ok.all():
        # an unstable loop is not simulated (it would overflow): report it
        y = np.full((n, len(LOOP_OUTPUTS), w.shape[-1]), np.nan)
        if ok.any():
            y[ok] = simulate_from_rest(loops[ok], w[ok])
    else:
        y = simulate_from_rest(loops, w)
    e_theta = y[:, LOOP_OUTPUTS.index("e_theta")]
    forces = np.stack([np.max(np.abs(y[:, LOOP_OUTPUTS.index(f)]), axis=-1)
                       for f in ("f_x1", "f_x2")], axis=-1)
    return MoveResult(np.max(np.abs(e_theta), axis=-1) * 1e6, forces, ok, y)


def measured_signals(y: FloatArray, w: FloatArray
                     ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """What the estimator sees: x_m, θ_y with sensor noise, and the three commands.

    The commands are those the plant receives: with a computation delay, the
    controller's own commands ``N`` samples late, which it knows.

    Parameters
    ----------
    y : ndarray, shape (N, len(LOOP_OUTPUTS), K)
        The loop outputs of a move (:attr:`MoveResult.signals`).
    w : ndarray, shape (N, len(DISTURBED_INPUTS), K)
        Its inputs (the sensor noise is read from them).

    Returns
    -------
    x_m, theta_y, f_x1, f_x2, tau_y : ndarray, shape (N, K)
        m, rad, N, N, N·m.

    Examples
    --------
    >>> y = np.zeros((1, len(LOOP_OUTPUTS), 3))
    >>> w = np.zeros((1, len(DISTURBED_INPUTS), 3))
    >>> w[:, DISTURBED_INPUTS.index("n_x")] = 1e-9
    >>> measured_signals(y, w)[0].tolist()
    [[1e-09, 1e-09, 1e-09]]
    """
    i = LOOP_OUTPUTS.index
    return (y[:, i("x_m")] + w[:, DISTURBED_INPUTS.index("n_x")],
            y[:, i("theta_y")] + w[:, DISTURBED_INPUTS.index("n_theta")],
            y[:, i("f_x1")], y[:, i("f_x2")], y[:, i("tau_y")])

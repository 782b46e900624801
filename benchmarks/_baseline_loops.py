"""Main's loop assembly before issue 22 (e84b314), kept as the baseline of bench_sweep.py.

``main_closed_loops`` is ``loop.batch.closed_loops`` as it was: the controller block and the
loop closure written by hand for the 7 × 6 layout of Fig. 9 (``controller_block``,
``close_loop``), every part indexed out to the N designs. Not used by the package.
"""

from __future__ import annotations

import numpy as np

from stagedecouple._checks import positive
from stagedecouple.loop.batch import Designs, _distinct_rows, controllers_of, split_of
from stagedecouple.loop.closed import DISTURBED_INPUTS, LOOP_OUTPUTS, delayed
from stagedecouple.model.lti import StateSpace, tustin, zoh
from stagedecouple.model.parameters import parameter_names
from stagedecouple.model.plant import PLANT_INPUTS, plant_system


def _stacked(*systems: StateSpace) -> list[StateSpace]:
    """main's code (e84b314), kept as the baseline."""
    batch = np.broadcast_shapes(*(s.batch_shape for s in systems))

    def grow(s: StateSpace) -> StateSpace:
        a, b, c, d = (np.broadcast_to(m, (*batch, *m.shape[-2:])) for m in (s.A, s.B, s.C, s.D))
        return StateSpace(a, b, c, d, dt=s.dt, inputs=s.inputs, outputs=s.outputs, states=s.states)

    return [grow(s) for s in systems]


def controller_block(c1: StateSpace, c2: StateSpace, split: StateSpace) -> StateSpace:
    """main's code (e84b314), kept as the baseline."""
    c1, c2, split = _stacked(c1, c2, split)
    batch = c1.batch_shape
    n1, ns, n2 = c1.n_states, split.n_states, c2.n_states
    i1, i_s, i2 = slice(0, n1), slice(n1, n1 + ns), slice(n1 + ns, n1 + ns + n2)
    size = n1 + ns + n2
    d1 = c1.D[..., 0, 0]
    a = np.zeros((*batch, size, size))
    a[..., i1, i1] = c1.A
    a[..., i_s, i1] = split.B @ c1.C
    a[..., i_s, i_s] = split.A
    a[..., i2, i2] = c2.A
    b = np.zeros((*batch, size, 4))
    b[..., i1, 0] = c1.B[..., 0]
    b[..., i_s, 0] = split.B[..., 0] * d1[..., None]
    b[..., i_s, 2] = split.B[..., 0]
    b[..., i2, 1] = c2.B[..., 0]
    c = np.zeros((*batch, 3, size))
    c[..., :2, i1] = split.D @ c1.C
    c[..., :2, i_s] = split.C
    c[..., 2, i2] = c2.C[..., 0, :]
    d = np.zeros((*batch, 3, 4))
    d[..., :2, 0] = split.D[..., 0] * d1[..., None]
    d[..., :2, 2] = split.D[..., 0]
    d[..., 2, 1] = c2.D[..., 0, 0]
    d[..., 2, 3] = 1.0
    return StateSpace(a, b, c, d, dt=c1.dt, inputs=("e_x", "e_theta", "d_fx", "d_tau"),
                      outputs=PLANT_INPUTS)


def close_loop(plant: StateSpace, k: StateSpace) -> StateSpace:
    """main's code (e84b314), kept as the baseline."""
    plant, k = _stacked(plant, k)
    ap, bp, cp = plant.A, plant.B, plant.C
    ak, ck = k.A, k.C
    bke, bkd = k.B[..., :2], k.B[..., 2:]
    dke, dkd = k.D[..., :2], k.D[..., 2:]
    batch, n_p, nk = plant.batch_shape, plant.n_states, k.n_states
    a = np.zeros((*batch, n_p + nk, n_p + nk))
    a[..., :n_p, :n_p] = ap - bp @ dke @ cp
    a[..., :n_p, n_p:] = bp @ ck
    a[..., n_p:, :n_p] = -bke @ cp
    a[..., n_p:, n_p:] = ak
    b = np.concatenate([
        np.concatenate([bp @ dke, bp @ dkd, -bp @ dke], axis=-1),
        np.concatenate([bke, bkd, -bke], axis=-1),
    ], axis=-2)
    c = np.zeros((*batch, 7, n_p + nk))
    c[..., :2, :n_p] = cp                    # y = (x_m, θ_y)
    c[..., 2:5, :n_p] = -dke @ cp            # u = (f_x1, f_x2, τ_y)
    c[..., 2:5, n_p:] = ck
    c[..., 5:, :n_p] = -cp                   # e = r − y − n
    d = np.zeros((*batch, 7, 6))
    d[..., 2:5, :2] = dke
    d[..., 2:5, 2:4] = dkd
    d[..., 2:5, 4:] = -dke
    d[..., 5:, :2] = np.eye(2)
    d[..., 5:, 4:] = -np.eye(2)
    return StateSpace(a, b, c, d, dt=plant.dt, inputs=DISTURBED_INPUTS, outputs=LOOP_OUTPUTS)


def main_closed_loops(designs: Designs, sample_rate_hz: float | None = 10e3,
                 delay_samples: int = 0) -> StateSpace:
    """main's code (e84b314), kept as the baseline."""
    names = parameter_names()
    stage_key = np.column_stack([np.asarray(designs.stage[k], dtype=float) for k in names])
    plant_first, plant_of = _distinct_rows(stage_key)
    control_first, control_of = _distinct_rows(np.column_stack([stage_key, designs.pole_hz]))
    plant = plant_system({k: np.asarray(designs.stage[k])[plant_first] for k in names})
    c1, c2 = controllers_of(designs.select(control_first))
    split = split_of(designs)
    if sample_rate_hz is None:
        k = delayed(controller_block(c1[control_of], c2[control_of], split), delay_samples)
        return close_loop(plant[plant_of], k)
    dt = 1.0 / positive("sample_rate_hz", sample_rate_hz)
    k = controller_block(tustin(c1, dt)[control_of], tustin(c2, dt)[control_of],
                         tustin(split, dt))
    return close_loop(zoh(plant, dt)[plant_of], delayed(k, delay_samples))

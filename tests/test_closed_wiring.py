"""The 2-DOF loop is the stage loop of the 2-DOF model (loop/closed.py's wire_loop through
loop/stage_loop.py's wire_stage_loop), with the numbers of the assembly it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, Hybrid, parse_drive
from stagedecouple.loop.batch import closed_loops, controllers_of, designs_from, split_of
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    close_loop,
    closed_loop,
    wire_controller,
    wire_loop,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.interconnect import interconnect
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.stage_loop import stage_loop, two_dof_distribution
from stagedecouple.model.lti import StateSpace, realize, tustin, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import PLANT_INPUTS, PLANT_OUTPUTS
from stagedecouple.model.two_dof import TwoDofStage

P = StageParameters()
DRIVES = {"cor": parse_drive(name="cor"), "hybrid": parse_drive(name="hybrid"),
          "hybrid_c2": parse_drive(name="hybrid", form="c", filter_order=2, cutoff_hz=10.0),
          "lfx": FixedHeight(-0.033), "exact": parse_drive(name="exact")}


def _parts(stage: StageParameters, split: StateSpace, rate: float | None
           ) -> tuple[StateSpace, StateSpace, StateSpace, StateSpace]:
    c1, c2 = (realize(c.numerator, c.denominator) for c in design_axis_controllers(stage))
    plant = TwoDofStage.of(stage).plant()
    if rate is None:
        return plant, c1, c2, split
    dt = 1.0 / rate
    return zoh(plant, dt), tustin(c1, dt), tustin(c2, dt), tustin(split, dt)


def _same(a: StateSpace, b: StateSpace) -> None:
    assert a.inputs == b.inputs and a.outputs == b.outputs and a.dt == b.dt
    for m in "ABCD":
        assert np.array_equal(getattr(a, m), getattr(b, m)), m


@pytest.mark.parametrize(("rate", "delay"), [(None, 0), (10e3, 0), (10e3, 1), (10e3, 2)])
@pytest.mark.parametrize("drive_name", sorted(DRIVES))
def test_one_loop_is_k_then_the_plant_bit_for_bit(drive_name: str, rate: float | None,
                                                  delay: int) -> None:
    plant, c1, c2, split = _parts(P, DRIVES[drive_name].split(P), rate)
    loop = wire_loop(plant, c1, c2, split, delay)
    # the former assembly: the controller block K wired by itself, then closed with the plant
    _same(loop, close_loop(plant, wire_controller(c1, c2, split, delay)))
    assert loop.inputs == DISTURBED_INPUTS and loop.outputs == LOOP_OUTPUTS
    assert loop.states[:4] == plant.states                    # (plant, c1, split, c2, registers)
    assert loop.n_states == sum(x.n_states for x in (plant, c1, c2, split)) + 3 * delay


def test_a_batch_of_stages_is_k_then_the_plant_bit_for_bit() -> None:
    stages = [P.replace(L_g2=v, J_y=j) for v, j in ((-0.07, 0.1), (-0.05, 0.12), (-0.04, 0.09))]
    d = designs_from(stages, [Hybrid(cutoff_hz=c) for c in (5.0, 13.0, 30.0)])
    k1, k2 = controllers_of(d)
    plant = TwoDofStage(d.stage).plant()
    split = split_of(d)
    for rate in (None, 10e3):
        args = (plant, k1, k2, split) if rate is None else (
            zoh(plant, 1 / rate), tustin(k1, 1 / rate), tustin(k2, 1 / rate),
            tustin(split, 1 / rate))
        _same(wire_loop(*args), close_loop(args[0], wire_controller(*args[1:])))


@pytest.mark.parametrize("rate", [None, 10e3])
def test_a_sweep_of_the_drive_is_the_one_interconnect_of_all_parts_bit_for_bit(
        rate: float | None) -> None:
    """One plant, one pair of controllers, N splits: the parts joined at once, in Fig. 9's order
    (plant, c1, split, c2), as the sweep has always built them."""
    d = designs_from([P] * 4, [Hybrid(cutoff_hz=c, high=h) for c, h in
                               ((5.0, -0.05), (13.0, -0.04), (30.0, -0.03), (60.0, -0.06))])
    plant, c1, c2, split = _parts(P, split_of(d), rate)
    plant, c1, c2 = plant[None], c1[None], c2[None]
    # the former assembly, written out: e = r − (y + n), f_x = f_x* + d_fx, τ_y = τ_y* + d_τ
    ref = interconnect([plant.with_signals(PLANT_INPUTS, PLANT_OUTPUTS),
                        c1.with_signals(("e_x",), ("fs",)),
                        split.with_signals(("f_x",), ("f_x1", "f_x2")),
                        c2.with_signals(("e_theta",), ("ts",))],
                       {"e_x": ("x_ref", "-x_m", "-n_x"),
                        "e_theta": ("theta_ref", "-theta_y", "-n_theta"),
                        "f_x": ("fs", "d_fx"), "tau_y": ("ts", "d_tau")},
                       inputs=DISTURBED_INPUTS, outputs=LOOP_OUTPUTS)
    loop = wire_loop(plant, c1, c2, split)
    _same(loop, ref)
    one = closed_loops(d, loop=LoopSettings(sample_rate_hz=rate))
    _same(one, loop)


def test_the_stage_loop_of_the_two_dof_model_is_the_same_system() -> None:
    """wire_loop's elimination order is its own; the generic loop is the same system."""
    loop = closed_loop(P, Hybrid(), loop=CONTINUOUS).disturbed
    generic = stage_loop(TwoDofStage.of(P), two_dof_distribution(Hybrid().split(P)),
                         loop=CONTINUOUS).disturbed
    f = np.logspace(-1.0, 3.0, 20)
    a = loop.frequency_response(f)
    b = generic.frequency_response(f)[:len(LOOP_OUTPUTS)]
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()

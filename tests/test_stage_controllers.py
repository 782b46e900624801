"""python-control controllers on any axis of the 6-DOF loop: the same loop as our PIDs,
continuous or sampled at the loop's rate, and one-line InputErrors for what cannot be."""

from __future__ import annotations

import control
import numpy as np
import pytest

from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import controller_system
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
from stagedecouple.loop.stage_loop import axis_controllers, axis_step, stage_loop
from stagedecouple.loop.stage_margins import stage_loop_margins
from stagedecouple.model.rigid_file import example_stage

ST = example_stage()
T = distribution_system(ST, HybridPointDrive())
F = np.array([0.3, 3.0, 30.0, 300.0, 3000.0])
DT = 1e-4


def _pid_tf(c) -> control.TransferFunction:
    """Our PID as a python-control transfer function, from its own polynomials."""
    return control.tf(list(c.numerator), list(c.denominator))


def _same_loop(a, b, rtol: float) -> None:
    ga, gb = a.system.frequency_response(F), b.system.frequency_response(F)
    assert np.abs(ga - gb).max() <= rtol * np.abs(ga).max()


def test_our_pid_polynomials_are_the_controller() -> None:
    c = axis_controllers(ST)[0]
    tf = _pid_tf(c)
    s = 2j * np.pi * F
    ours = controller_system(c).evaluate(s)[0, 0]
    assert np.allclose(np.asarray(tf(s)), ours, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("axis", range(6))
def test_a_transfer_function_on_one_axis_is_the_same_loop(axis: int) -> None:
    for loop in (LoopSettings(), CONTINUOUS):
        ours = axis_controllers(ST, loop)
        mixed = list(ours)
        mixed[axis] = _pid_tf(ours[axis])
        _same_loop(stage_loop(ST, T, loop=loop), stage_loop(ST, T, controllers=mixed,
                                                            loop=loop), 1e-12)


def test_state_space_and_sampled_controllers_on_every_axis() -> None:
    ours = axis_controllers(ST)
    ref = stage_loop(ST, T)
    as_ss = [control.ss(_pid_tf(c)) for c in ours]
    _same_loop(ref, stage_loop(ST, T, controllers=as_ss), 1e-12)
    # sampled at the loop's rate by python-control's Tustin: used as they are
    sampled = [control.sample_system(_pid_tf(c), DT, method="tustin") for c in ours]
    _same_loop(ref, stage_loop(ST, T, controllers=sampled), 1e-10)
    a = axis_step(ref, "theta_y", 1e-4, test=StepTest(duration_s=0.1))
    b = axis_step(stage_loop(ST, T, controllers=sampled), "theta_y", 1e-4,
                  test=StepTest(duration_s=0.1))
    for key, value in a["peak_deviation"].items():
        assert b["peak_deviation"][key] == pytest.approx(value, rel=1e-8)


def test_margins_with_python_control_controllers_are_ours() -> None:
    ours = axis_controllers(ST)
    ref = stage_loop_margins(ST, T)
    tfs = stage_loop_margins(ST, T, controllers=[_pid_tf(c) for c in ours])
    sampled = stage_loop_margins(ST, T, controllers=[
        control.sample_system(_pid_tf(c), DT, method="tustin") for c in ours])
    assert sampled["margins"] is None  # no continuous loop of a sampled controller
    for axis, m in ref["margins_sampled"].items():
        for got in (tfs["margins_sampled"][axis], sampled["margins_sampled"][axis]):
            assert got["phase_margin_deg"] == pytest.approx(m["phase_margin_deg"], rel=1e-9)
            assert got["gain_crossover_hz"] == pytest.approx(m["gain_crossover_hz"], rel=1e-9)
        assert tfs["margins"][axis]["gain_crossover_hz"] == pytest.approx(
            ref["margins"][axis]["gain_crossover_hz"], rel=1e-9)


def test_what_cannot_be_a_controller_is_refused_in_one_line() -> None:
    tfs = [_pid_tf(c) for c in axis_controllers(ST)]
    cases = [
        ([control.sample_system(t, 2 * DT, method="tustin") for t in tfs], LoopSettings(),
         r"controllers\[0\] \(x\) is sampled at dt = 0.0002 s \(5000 Hz\) but the loop runs "
         r"at dt = 0.0001 s"),
        ([control.sample_system(t, DT, method="tustin") for t in tfs], CONTINUOUS,
         r"controllers\[0\] \(x\) is sampled .* a continuous-time system is expected"),
        (tfs[:5], LoopSettings(), r"give one controller a task axis \(6: x, y, z, theta_x, "
                                  r"theta_y, theta_z\), got 5"),
        ([*tfs[:3], control.tf([[[1.0]], [[1.0]]], [[[1.0, 1.0]], [[1.0, 2.0]]]), *tfs[4:]],
         LoopSettings(), r"controllers\[3\] \(theta_x\) must have 1 output\(s\) and 1 input"),
        ([*tfs[:2], "pid", *tfs[3:]], LoopSettings(), r"controllers\[2\] \(z\) must be a "
                                                     r"control.TransferFunction"),
    ]
    for controllers, loop, message in cases:
        with pytest.raises(InputError, match=message) as err:
            stage_loop(ST, T, controllers=controllers, loop=loop)
        assert "\n" not in str(err.value)

"""python-control both ways: every system-like object goes out with names, and comes back in.

python-control is the oracle: what our objects export must evaluate as our own
numbers do, a loop closed from ``control.tf`` / ``control.ss`` controllers must be
the loop closed from our own, and the exported signal names must be enough for
:func:`control.interconnect` to rebuild Fig. 9 from its parts.
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid, design_label
from stagedecouple.drive.filters import ComplementaryFilter
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF
from stagedecouple.loop.analysis import loop_analysis
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.lti import StateSpace, as_state_space, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

FS = 10e3
F = np.logspace(-1.0, 3.5, 60)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """The largest error relative to the largest magnitude of each entry."""
    scale = np.max(np.abs(b), axis=-1, keepdims=True)
    return float(np.max(np.abs(a - b) / np.where(scale > 0, scale, 1.0)))


def _control_response(sys: Any, frequency_hz: np.ndarray) -> np.ndarray:
    """python-control's own evaluation, ``[out, in, freq]``."""
    omega = 2.0 * np.pi * frequency_hz
    points = 1j * omega if control.isctime(sys) else np.exp(1j * omega * sys.dt)
    return np.stack([sys(p) for p in points], axis=-1).reshape(sys.noutputs, sys.ninputs, -1)


@pytest.fixture(scope="module")
def stage() -> StageParameters:
    return StageParameters()


# --------------------------------------------------------------------------- round trips


def test_state_space_round_trip_is_exact_with_names(stage: StageParameters) -> None:
    plant = plant_state_space(stage)
    sys = plant.to_control("plant")
    assert sys.name == "plant"
    assert sys.input_labels == ["f_x1", "f_x2", "tau_y"]
    assert sys.output_labels == ["x_m", "theta_y"]
    back = as_state_space(sys, "plant")
    for ours, theirs in zip((plant.A, plant.B, plant.C, plant.D),
                            (back.A, back.B, back.C, back.D), strict=True):
        np.testing.assert_array_equal(ours, theirs)
    assert (back.inputs, back.outputs, back.states) == (plant.inputs, plant.outputs, plant.states)
    assert back.dt is None
    assert _rel(_control_response(sys, F), plant.frequency_response(F)) < 1e-12


def test_sampled_round_trip_keeps_dt(stage: StageParameters) -> None:
    sampled = zoh(plant_state_space(stage), 1.0 / FS)
    sys = sampled.to_control("plant_zoh")
    assert sys.dt == sampled.dt
    back = StateSpace.from_control(sys)
    assert back.dt == sampled.dt
    np.testing.assert_array_equal(back.A, sampled.A)
    assert _rel(_control_response(sys, F), sampled.frequency_response(F)) < 1e-12


def test_unnamed_signals_stay_unnamed() -> None:
    s = StateSpace(np.array([[-1.0]]), np.eye(1), np.eye(1), np.zeros((1, 1)))
    back = as_state_space(s.to_control(), "s")
    assert (back.inputs, back.outputs, back.states) == ((), (), ())


def test_transfer_function_realized_as_our_controllers(stage: StageParameters) -> None:
    c1, _ = design_axis_controllers(stage)
    ours = as_state_space(c1, "c1")
    theirs = as_state_space(c1.to_control(), "c1")
    np.testing.assert_array_equal(ours.A, theirs.A)
    np.testing.assert_array_equal(ours.C, theirs.C)
    assert _rel(_control_response(c1.to_control(), F), ours.frequency_response(F)) < 1e-12


def test_mimo_transfer_function_without_slycot() -> None:
    tf = control.tf([[[1.0], [2.0, 0.0]]], [[[1.0, 1.0], [1.0, 3.0]]])   # 1×2
    s = as_state_space(tf, "g")
    assert s.D.shape == (1, 2) and s.n_states == 2
    assert _rel(s.frequency_response(F), _control_response(tf, F)) < 1e-12


def test_split_exports_named(stage: StageParameters) -> None:
    split = Hybrid().split(stage)
    sys = split.to_control("split")
    assert sys.input_labels == ["f_x"] and sys.output_labels == ["f_x1", "f_x2"]
    assert _rel(_control_response(sys, F), split.frequency_response(F)) < 1e-12


def test_complementary_filter(stage: StageParameters) -> None:
    for order in (1, 2, 3, 4):
        pair = ComplementaryFilter(cutoff_hz=13.44, order=order)
        sys = pair.to_control()
        assert sys.output_labels == ["lowpass", "highpass"]
        s = 2j * np.pi * F
        g = _control_response(sys, F)[:, 0]
        assert _rel(g[0], pair.lowpass(s)) < 1e-12
        assert _rel(g[1], pair.highpass(s)) < 1e-12
        np.testing.assert_allclose(g[0] + g[1], 1.0, rtol=0, atol=1e-12)


def test_frf_round_trip_and_signals_by_name() -> None:
    rng = np.random.default_rng(3)
    g = rng.normal(size=(2, 2, 5)) + 1j * rng.normal(size=(2, 2, 5))
    frf = FRF(np.array([1.0, 2.0, 5.0, 10.0, 20.0]), g, L_fx=-0.02, sample_rate_hz=FS)
    sys = frf.to_control(name="measured")
    assert sys.name == "measured"
    assert FRF.from_control(sys, L_fx=-0.02, sample_rate_hz=FS) == frf
    swapped = control.frd(g[::-1, ::-1], sys.omega, inputs=["tau_y", "f_x"],
                          outputs=["theta_y", "x_m"])
    assert FRF.from_control(swapped).response.tolist() == frf.response.tolist()


@pytest.mark.parametrize("drive", [FixedHeight("cor"), Hybrid(filter_order=2), ExactDecoupling()],
                         ids=["cor", "hybrid2", "exact"])
def test_frequency_response_against_interconnected_parts(stage: StageParameters,
                                                         drive: Any) -> None:
    """FrequencyResponse.to_control equals the plant and the split joined by python-control."""
    r = drive_frequency_response(stage, [drive], F)
    frd = r.to_control()
    assert frd.name == design_label(drive, stage).replace(".", "_")  # '.' is reserved
    assert frd.input_labels == ["f_x", "tau_y"] and frd.output_labels == ["x_m", "theta_y"]
    joined = control.interconnect(
        [plant_state_space(stage).to_control("plant"), drive.split(stage).to_control("split")],
        inplist=["f_x", "tau_y"], outlist=["x_m", "theta_y"])
    got, want = np.asarray(frd.frdata), _control_response(joined, F)
    # per output row: the exact drive's g21 is zero up to rounding
    scale = np.max(np.abs(want), axis=(1, 2), keepdims=True)
    assert np.max(np.abs(got - want) / scale) < 1e-10
    np.testing.assert_array_equal(FRF.from_control(frd).response, r.response[0])


# --------------------------------------------------------------------------- controllers in


@pytest.mark.parametrize("rate", [None, FS], ids=["continuous", "sampled"])
@pytest.mark.parametrize("form", ["tf", "ss"])
def test_loop_from_control_controllers_is_our_loop(stage: StageParameters, rate: float | None,
                                                   form: str) -> None:
    ours = closed_loop(stage, Hybrid(), loop=LoopSettings(sample_rate_hz=rate))
    c1, c2 = design_axis_controllers(stage)
    given = (c1.to_control(), c2.to_control())
    if form == "ss":
        given = (control.ss(given[0]), control.ss(given[1]))
    theirs = closed_loop(stage, Hybrid(), controllers=given, loop=LoopSettings(sample_rate_hz=rate))
    if form == "tf":  # the same realization: the same matrices, bit for bit
        np.testing.assert_array_equal(theirs.system.A, ours.system.A)
        np.testing.assert_array_equal(theirs.system.B, ours.system.B)
    got, want = theirs.system.frequency_response(F), ours.system.frequency_response(F)
    assert _rel(got, want) < 1e-12
    assert loop_step_response(theirs).metrics.peak_theta_error_urad == pytest.approx(
        loop_step_response(ours).metrics.peak_theta_error_urad, rel=1e-9)


def test_sampled_controllers_are_used_as_given(stage: StageParameters) -> None:
    """c2d(c, Tustin) by python-control gives the loop our Tustin gives."""
    c1, c2 = design_axis_controllers(stage)
    ours = closed_loop(stage, Hybrid(), loop=LoopSettings(sample_rate_hz=FS))
    sampled = tuple(control.c2d(c.to_control(), 1.0 / FS, "tustin") for c in (c1, c2))
    theirs = closed_loop(stage, Hybrid(), controllers=sampled, loop=LoopSettings(sample_rate_hz=FS))
    assert theirs.sampled
    # another realization of the same Tustin map (scipy's on the polynomials): 9e-12 here
    assert _rel(theirs.system.frequency_response(F), ours.system.frequency_response(F)) < 1e-10
    unspecified = tuple(control.tf(s.num, s.den, True) for s in sampled)   # dt=True
    loop = closed_loop(stage, Hybrid(), controllers=unspecified,
                       loop=LoopSettings(sample_rate_hz=FS))
    assert _rel(loop.system.frequency_response(F), theirs.system.frequency_response(F)) < 1e-12


def test_analysis_takes_control_controllers(stage: StageParameters) -> None:
    c1, c2 = design_axis_controllers(stage)
    ours = loop_analysis(stage, Hybrid(), F)
    theirs = loop_analysis(stage, Hybrid(), F, controllers=(c1.to_control(),
                                                           control.ss(c2.to_control())))
    assert ours.x.margins.phase_margin_deg == pytest.approx(theirs.x.margins.phase_margin_deg,
                                                            rel=1e-9)
    assert _rel(theirs.theta.loop_gain, ours.theta.loop_gain) < 1e-12


@pytest.mark.parametrize(("controllers", "rate", "message"), [
    ((control.c2d(control.tf([1.0, 1.0], [1.0, 0.0]), 1e-3), control.tf(1.0, 1.0)), FS,
     r"controllers\[0\].*dt = 0.001 s.*loop runs at dt = 0.0001 s"),
    ((control.tf(1.0, 1.0), control.tf([1.0], [1.0, 1.0], 1e-4)), None,
     r"controllers\[1\].*sampled.*continuous"),
    ((control.tf(1.0, 1.0), control.tf([1.0], [1.0, 1.0], True)), None,
     r"controllers\[1\].*unspecified rate"),
    ((control.tf([[[1.0], [1.0]]], [[[1.0, 1.0], [1.0, 2.0]]]), control.tf(1.0, 1.0)), None,
     r"controllers\[0\].*1 output\(s\) and 1 input\(s\), got 1 output\(s\) and 2"),
    (("pid", control.tf(1.0, 1.0)), None, r"controllers\[0\].*got str"),
    ((control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), control.tf(1.0, 1.0)), None,
     r"controllers\[0\].*improper"),
    ((control.frd([1.0, 1.0], [1.0, 2.0]), control.tf(1.0, 1.0)), None,
     r"controllers\[0\] \(c1, x\) is a FrequencyResponseData"),
    ((control.tf(1.0, 1.0),), None, "pair"),
], ids=["wrong-dt", "sampled-in-continuous", "dt-true-in-continuous", "mimo", "string",
        "improper", "frd", "one"])
def test_bad_controllers_are_input_errors(stage: StageParameters, controllers: Any,
                                          rate: float | None, message: str) -> None:
    with pytest.raises(InputError, match=message):
        closed_loop(stage, Hybrid(), controllers=controllers,
                    loop=LoopSettings(sample_rate_hz=rate))


# --------------------------------------------------------------------------- signals out


def test_closed_loop_signals_and_interconnect(stage: StageParameters) -> None:
    """Fig. 9 rebuilt by control.interconnect from exported parts, by signal name alone."""
    loop = closed_loop(stage, Hybrid(), loop=CONTINUOUS)
    sys = loop.to_control()
    assert sys.name == "closed_loop"
    assert sys.input_labels == ["x_ref", "theta_ref"]
    assert sys.output_labels == ["x_m", "theta_y", "f_x1", "f_x2", "tau_y", "e_x", "e_theta"]
    assert loop.to_control(disturbed=True).input_labels == [
        "x_ref", "theta_ref", "d_fx", "d_tau", "n_x", "n_theta"]
    c1, c2 = design_axis_controllers(stage)
    parts = [
        plant_state_space(stage).to_control("plant"),
        Hybrid().split(stage).to_control("split"),
        control.tf(c1.numerator, c1.denominator, inputs="e_x", outputs="f_x", name="c1"),
        control.tf(c2.numerator, c2.denominator, inputs="e_theta", outputs="tau_y", name="c2"),
        control.summing_junction(["x_ref", "-x_m"], "e_x"),
        control.summing_junction(["theta_ref", "-theta_y"], "e_theta"),
    ]
    rebuilt = control.interconnect(parts, inplist=["x_ref", "theta_ref"],
                                   outlist=["x_m", "theta_y", "f_x1", "f_x2", "tau_y"])
    assert _rel(_control_response(rebuilt, F), loop.system.frequency_response(F)[:5]) < 1e-9
    # and the exported loop is a block python-control can wire into a bigger diagram by name
    prefilter = control.tf([1.0], [1e-3, 1.0], inputs="x_cmd", outputs="x_ref", name="pre")
    outer = control.interconnect([prefilter, sys], inplist=["x_cmd", "theta_ref"],
                                 outlist=["x_m"], check_unused=False)
    want = loop.system.frequency_response(F)[0, 0] / (1e-3 * 2j * np.pi * F + 1.0)
    assert _rel(_control_response(outer, F)[0, 0], want) < 1e-9


def test_to_control_refuses_a_stack(stage: StageParameters) -> None:
    stack = plant_state_space(stage)
    batch = StateSpace(stack.A[None], stack.B[None], stack.C[None], stack.D[None])
    with pytest.raises(InputError, match="one system"):
        batch.to_control()


def test_scan_and_robust_step_take_control_controllers(stage: StageParameters) -> None:
    """The studies that take controllers take python-control's, sampled ones included."""
    from stagedecouple.loop.step_tester import StepTester
    from stagedecouple.studies.scan import scan_test

    c1, c2 = design_axis_controllers(stage)
    sampled = (control.c2d(c1.to_control(), 1.0 / FS, "tustin"), control.ss(c2.to_control()))
    ours = scan_test(stage, Hybrid()).metrics
    theirs = scan_test(stage, Hybrid(), controllers=sampled).metrics
    assert theirs.peak_accel_theta_error_urad == pytest.approx(
        ours.peak_accel_theta_error_urad, rel=1e-8)
    other = StageParameters().replace(L_g2=-0.06)
    want = StepTester(stage).run(Hybrid(), [stage, other])
    got = StepTester(stage, controllers=sampled).run(Hybrid(), [stage, other])
    np.testing.assert_allclose(got.theta_urad, want.theta_urad, rtol=1e-8)
    with pytest.raises(InputError, match=r"c1.*dt = 0\.001 s"):
        StepTester(stage, controllers=(control.c2d(c1.to_control(), 1e-3), c2)).run(
            Hybrid(), [stage])

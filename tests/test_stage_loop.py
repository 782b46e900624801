"""The loop of any stage model (loop/stage_loop.py) and the step test by signal name."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, parse_drive
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    distribution_system,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import DISTURBED_INPUTS, LOOP_OUTPUTS, closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
from stagedecouple.loop.stage_loop import (
    axis_controllers,
    axis_step,
    loop_inputs,
    loop_outputs,
    stage_loop,
    two_dof_distribution,
)
from stagedecouple.loop.timeresp import loop_step_response, step_signals
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import example_stage, symmetric_stage
from stagedecouple.model.two_dof import TwoDofStage

P = StageParameters()
OUTS = dict(zip(LOOP_OUTPUTS, ("x_m", "theta_y", "f_x1", "f_x2", "tau_y", "e_x", "e_theta_y"),
                strict=True))
INS = dict(zip(DISTURBED_INPUTS, ("x_ref", "theta_y_ref", "d_f_x", "d_tau_y", "n_x_m",
                                  "n_theta_y"), strict=True))
LOOPS = {"sampled": LoopSettings(), "continuous": CONTINUOUS,
         "delayed": LoopSettings(pole_hz=30.0, delay_samples=1, nominal_model="rigid")}
DRIVES = {"cor": parse_drive(name="cor"), "cog": parse_drive(name="cog"),
          "hybrid": parse_drive(name="hybrid"),
          "hybrid_c2": parse_drive(name="hybrid", form="c", filter_order=2, cutoff_hz=10.0),
          "lfx": FixedHeight(-0.033), "exact": parse_drive(name="exact")}


def _two_dof_pair(drive_name: str, loop: LoopSettings):
    ref = closed_loop(P, DRIVES[drive_name], loop=loop)
    generic = stage_loop(TwoDofStage.of(P), two_dof_distribution(DRIVES[drive_name].split(P)),
                         loop=loop)
    return ref, generic


def test_names_of_the_two_dof_loop() -> None:
    model = TwoDofStage.of(P)
    assert set(OUTS.values()) <= set(loop_outputs(model))
    assert set(INS.values()) == set(loop_inputs(model))


def test_two_dof_controllers_are_c1_c2() -> None:
    for nominal in ("suspended", "rigid"):
        loop = LoopSettings(pole_hz=25.0, nominal_model=nominal)
        assert axis_controllers(TwoDofStage.of(P), loop) == design_axis_controllers(
            P, pole_hz=25.0, nominal_model=nominal)


@pytest.mark.parametrize("loop_name", sorted(LOOPS))
@pytest.mark.parametrize("drive_name", sorted(DRIVES))
def test_two_dof_stage_through_the_generic_loop_is_closed_loop(drive_name: str,
                                                               loop_name: str) -> None:
    loop = LOOPS[loop_name]
    ref, generic = _two_dof_pair(drive_name, loop)
    cor, _ = _two_dof_pair("cor", loop)
    rows = [generic.disturbed.outputs.index(OUTS[o]) for o in LOOP_OUTPUTS]
    cols = [generic.disturbed.inputs.index(INS[i]) for i in DISTURBED_INPUTS]
    # the same system: its matrices, the states put in closed_loop's order (plant, c1, split, c2
    # and the registers), agree to the rounding of their assembly
    g = generic.disturbed
    n_split, n_reg = DRIVES[drive_name].split(P).n_states, 3 * loop.delay_samples
    mine = dict(zip(("c1", "c2", "split", "reg", "plant"), np.split(
        np.arange(g.n_states), np.cumsum([2, 2, n_split, n_reg])), strict=True))
    order = np.concatenate([mine[k] for k in ("plant", "c1", "split", "c2", "reg")])
    for mine, theirs in ((g.A[np.ix_(order, order)], ref.disturbed.A),
                         (g.B[order][:, cols], ref.disturbed.B),
                         (g.C[rows][:, order], ref.disturbed.C),
                         (g.D[rows][:, cols], ref.disturbed.D)):
        assert np.abs(mine - theirs).max() <= 1e-15 * np.abs(theirs).max()
    f = np.logspace(-1.0, 3.6, 50)
    a = ref.disturbed.frequency_response(f)
    b = g.frequency_response(f)[rows][:, cols]
    # each entry relative to its peak (the exact drive's couplings, near zero by design,
    # relative to the CoR drive's, which it removes): 1e-12 but for the hybrid's f_x2/θ_y*
    # (and f_x2/n_θ) at 53 Hz, 1.6e-12, where the FRF of these very matrices differs by
    # 1.5e-12 from that of the same matrices in the other state order (the evaluation's own
    # conditioning)
    scale = np.maximum(np.abs(a).max(-1), np.abs(cor.disturbed.frequency_response(f)).max(-1))
    error = np.abs(b - a).max(-1) / scale
    assert error.max() <= (2e-12 if drive_name == "hybrid" else 1e-12)
    outputs = list(LOOP_OUTPUTS)
    _, ya, _ = step_signals(ref.system[None], 1e-4, 0.3, outputs=outputs)
    _, yb, ok = step_signals(generic.system[None], 1e-4, 0.3,
                             outputs=[OUTS[o] for o in outputs])
    _, yc, _ = step_signals(cor.system[None], 1e-4, 0.3, outputs=outputs)
    assert ok.all() == generic.stability().stable
    for o in outputs:
        peak = max(np.abs(ya[o]).max(), np.abs(yc[o]).max())
        assert np.abs(yb[OUTS[o]] - ya[o]).max() <= 1e-9 * peak, o


@pytest.mark.parametrize("loop_name", sorted(LOOPS))
@pytest.mark.parametrize("name", ["cor", "cog", "hybrid", "exact"])
def test_symmetric_six_dof_step_is_the_two_dof_step(name: str, loop_name: str) -> None:
    loop = LOOPS[loop_name]
    six = {"cor": PointDrive("cor"), "cog": PointDrive("cog"), "hybrid": HybridPointDrive(),
           "exact": ExactPointDrive()}[name]
    st = symmetric_stage(P)
    test = StepTest(duration_s=0.3)
    two = loop_step_response(closed_loop(P, DRIVES[name], loop=loop), test=test).metrics
    r = axis_step(stage_loop(st, distribution_system(st, six), loop=loop), "x", 1e-4, test=test)
    assert r["stable"]
    assert r["peak_deviation"]["theta_y_urad"] == pytest.approx(two.peak_theta_error_urad,
                                                                rel=1e-9, abs=1e-9)
    # the other axes of the symmetric stage stay still (rounding only)
    for key in ("y_um", "z_um", "theta_x_urad", "theta_z_urad"):
        assert r["peak_deviation"][key] < 1e-9
    forces = r["peak_actuator_force_n"]
    assert forces["x1"] + forces["x2"] > 0.0 and set(forces) == {a.name for a in st.actuators}


def test_step_on_any_named_input_settles_on_its_axis() -> None:
    st = example_stage()
    sl = stage_loop(st, distribution_system(st, HybridPointDrive()))
    for axis, step in (("z", 5e-5), ("theta_z", 1e-4)):
        _, y, ok = step_signals(sl.system[None], step, 1.0, outputs=[f"{axis}_pose", "x_pose"],
                                step_input=f"{axis}_ref")
        assert ok[0]
        # the integrators bring the stepped axis to its reference; x returns to zero
        assert y[f"{axis}_pose"][0, -1] == pytest.approx(step, rel=1e-4)
        assert abs(y["x_pose"][0, -1]) < 1e-4 * step


def test_two_dof_step_by_name_equals_the_default() -> None:
    loop = closed_loop(P, DRIVES["hybrid"])
    _, y0, _ = step_signals(loop.system[None], 1e-4, 0.2, outputs=["e_theta", "x_m"])
    _, y1, _ = step_signals(loop.system[None], 1e-4, 0.2, outputs=["x_m", "e_theta"],
                            step_input="x_ref")
    assert np.array_equal(y0["e_theta"], y1["e_theta"]) and np.array_equal(y0["x_m"], y1["x_m"])
    _, yt, _ = step_signals(loop.system[None], 1e-4, 0.5, outputs=["theta_y"],
                            step_input="theta_ref")
    assert yt["theta_y"][0, -1] == pytest.approx(1e-4, rel=1e-3)


def test_unknown_signals_are_refused() -> None:
    loop = closed_loop(P, DRIVES["cor"])
    with pytest.raises(InputError, match="no input 'z_ref'"):
        step_signals(loop.system[None], 1e-4, 0.1, step_input="z_ref")
    with pytest.raises(InputError, match="no output 'x'"):
        step_signals(loop.system[None], 1e-4, 0.1, outputs=["x"])
    st = example_stage()
    sl = stage_loop(st, distribution_system(st, PointDrive("cor")))
    with pytest.raises(InputError, match="--axis must be one of"):
        axis_step(sl, "phi", 1e-4)
    with pytest.raises(InputError, match="one controller a task axis"):
        stage_loop(st, distribution_system(st, PointDrive("cor")),
                   controllers=design_axis_controllers(P))


def test_hybrid_couples_less_than_cor_and_cog_on_the_example_stage() -> None:
    st = example_stage()
    peaks = {}
    for name, drive in (("cor", PointDrive("cor")), ("cog", PointDrive("cog")),
                        ("hybrid", HybridPointDrive()), ("exact", ExactPointDrive())):
        r = axis_step(stage_loop(st, distribution_system(st, drive)), "x", 1e-4,
                      test=StepTest(duration_s=0.3))
        assert r["stable"]
        peaks[name] = r["peak_deviation"]["theta_y_urad"]
    assert peaks["hybrid"] < min(peaks["cor"], peaks["cog"])
    assert peaks["exact"] < 1e-2 * peaks["hybrid"]

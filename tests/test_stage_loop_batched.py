"""The batched stage loops (stage_loops) and step tests (axis_steps, timeresp.step_peaks)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stagedecouple.drive.drives import parse_drive
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    distribution_system,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
from stagedecouple.loop.stage_loop import (
    axis_controllers,
    axis_step,
    axis_steps,
    stage_loop,
    stage_loops,
    two_dof_distribution,
)
from stagedecouple.loop.timeresp import (
    compiled_kernel,
    loop_step_response,
    step_peaks,
    step_signals,
)
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import example_stage, symmetric_stage
from stagedecouple.model.two_dof import TwoDofStage

TEST = StepTest(duration_s=0.3)
LOOPS = {"sampled": LoopSettings(), "continuous": CONTINUOUS,
         "delayed": LoopSettings(pole_hz=30.0, delay_samples=1, nominal_model="rigid")}


def _close(got: dict, want: dict, step: float = 1e-4, rel: float = 1e-9) -> None:
    """Each peak to ``rel`` of itself; a deviation at the rounding level (an axis the drive
    leaves still: 1e-14 µm) to ``rel`` of the step, a force to ``rel`` of the largest."""
    assert got["stable"] == want["stable"]
    for part in ("peak_deviation", "peak_actuator_force_n"):
        assert got[part].keys() == want[part].keys()
        values = [v for v in want[part].values() if v is not None]
        floor = rel * (step * 1e6 if part == "peak_deviation" else max(values, default=0.0))
        for key, value in want[part].items():
            if value is None:
                assert got[part][key] is None
            else:
                assert got[part][key] == pytest.approx(value, rel=rel, abs=floor), (part, key)


def _other_stage():
    """The example stage with its CoG and control point moved and a heavier body: the same
    signals, another plant, other controllers and another pose map."""
    st = example_stage()
    return dataclasses.replace(st, mass_kg=st.mass_kg * 1.3,
                               cog_m=np.asarray(st.cog_m) + np.array([0.004, -0.003, -0.01]),
                               control_point_m=np.array([0.002, 0.0, -0.02]))


def test_the_other_stage_differs_in_every_part() -> None:
    st, other = example_stage(), _other_stage()
    assert not np.allclose(st.pose_map(), other.pose_map())
    assert not np.allclose(st.plant().A, other.plant().A)


@pytest.mark.parametrize("loop_name", sorted(LOOPS))
def test_batched_steps_equal_the_per_design_ones(loop_name: str) -> None:
    loop = LOOPS[loop_name]
    st, other = example_stage(), _other_stage()
    drives = [HybridPointDrive(cutoff_hz=3.0), PointDrive("cor"), HybridPointDrive(),
              ExactPointDrive(), PointDrive("cog"), HybridPointDrive(cutoff_hz=40.0, order=2),
              HybridPointDrive(form="c")]  # form c: 48 filter states, past the kernel
    models = [st, st, other, st, other, other, st]
    ts = [distribution_system(m, d) for m, d in zip(models, drives, strict=True)]
    for axis, step in (("x", 1e-4), ("theta_z", 2e-4)):
        got = axis_steps(models, ts, axis=axis, step=step, loop=loop, test=TEST, chunk=2)
        for m, t, r in zip(models, ts, got, strict=True):
            # the reference: one loop at a time, every sample formed (numpy)
            want = axis_step(stage_loop(m, t, loop=loop), axis, step, test=TEST,
                             kernel="numpy")
            _close(r, want, step)
            assert r["stable"]


def test_the_kernel_and_numpy_give_the_same_peaks() -> None:
    if compiled_kernel() is None:
        pytest.skip("the compiled kernel is not built")
    st = example_stage()
    ts = [distribution_system(st, HybridPointDrive(cutoff_hz=c)) for c in (2.0, 13.0, 80.0)]
    (batch,) = stage_loops([st] * 3, ts)
    outputs = [o for o in batch.system.outputs if o.startswith("e_") or o[0] in "xyz"]
    assert len(outputs) > 8  # more outputs than the kernel forms at once: in groups
    fast, ok_fast = step_peaks(batch.system, 1e-4, TEST.duration_s, step_input="y_ref",
                               outputs=outputs, kernel="c")
    _, y, ok = step_signals(batch.system, 1e-4, TEST.duration_s, outputs=outputs,
                            step_input="y_ref")
    assert ok_fast.all() and ok.all()
    for o in outputs:
        np.testing.assert_allclose(fast[o], np.abs(y[o]).max(axis=1), rtol=1e-9, atol=0.0)


def test_shared_parts_are_built_once_and_batches_split_by_structure() -> None:
    st, other = example_stage(), _other_stage()
    drives = [HybridPointDrive(), PointDrive("cor"), HybridPointDrive(cutoff_hz=5.0),
              PointDrive("cog")]
    models = [st, other, other, st]
    ts = [distribution_system(m, d) for m, d in zip(models, drives, strict=True)]
    batches = stage_loops(models, ts)
    assert [b.indices for b in batches] == [(0, 2), (1, 3)]
    for b in batches:
        assert b.system.batch_shape == (2,)
        for i, k in enumerate(b.indices):
            one = stage_loop(models[k], ts[k]).system
            assert one.n_states == b.system.n_states
            # the same poles (states in the same order, assembled in another grouping)
            np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(b.system.A[i])),
                                       np.sort_complex(one.poles()), rtol=1e-9, atol=1e-12)


def test_unstable_designs_are_reported_unstable() -> None:
    st = example_stage()
    good = distribution_system(st, HybridPointDrive())
    # the thrust reversed: positive feedback on every axis
    bad = StateSpace(good.A, good.B, -good.C, -good.D, inputs=good.inputs,
                     outputs=good.outputs, states=good.states)
    ts = [good, bad, good, bad]
    got = axis_steps([st] * 4, ts, axis="x", step=1e-4, test=TEST)
    assert [r["stable"] for r in got] == [True, False, True, False]
    for r, t in zip(got, ts, strict=True):
        assert stage_loop(st, t).stability().stable == r["stable"]
        if not r["stable"]:
            assert set(r["peak_deviation"].values()) == {None}
            assert set(r["peak_actuator_force_n"].values()) == {None}
    _close(got[0], axis_step(stage_loop(st, good), "x", 1e-4, test=TEST, kernel="numpy"))


def test_mismatched_signals_are_refused() -> None:
    st = example_stage()
    t = distribution_system(st, PointDrive("cor"))
    renamed = t.with_signals(t.inputs, tuple(f"m{i}" for i in range(len(t.outputs))))
    with pytest.raises(InputError, match=r"distributions\[1\] outputs \(m0"):
        axis_steps([st, st], [t, renamed], axis="x", step=1e-4)
    two_dof = two_dof_distribution(parse_drive(name="cor").split(StageParameters()))
    with pytest.raises(InputError, match=r"distributions\[0\] maps 2 inputs to 3 outputs"):
        stage_loops([st], [two_dof])
    with pytest.raises(InputError, match="one distribution a model: 2 models, 1"):
        axis_steps([st, st], [t], axis="x", step=1e-4)
    with pytest.raises(InputError, match="--axis must be one of"):
        axis_steps([st], [t], axis="phi", step=1e-4)
    with pytest.raises(InputError, match="no output 'e_phi'"):
        step_peaks(stage_loop(st, t).system[None], 1e-4, 0.1, step_input="x_ref",
                   outputs=["e_phi"])
    with pytest.raises(InputError, match="chunk must be"):
        axis_steps([st], [t], axis="x", step=1e-4, chunk=0)


@pytest.mark.parametrize("loop_name", sorted(LOOPS))
def test_symmetric_stage_in_a_batch_is_the_two_dof_step(loop_name: str) -> None:
    loop = LOOPS[loop_name]
    p = StageParameters()
    st = symmetric_stage(p)
    names = {"cor": PointDrive("cor"), "cog": PointDrive("cog"), "hybrid": HybridPointDrive(),
             "exact": ExactPointDrive()}
    got = axis_steps([st] * len(names), [distribution_system(st, d) for d in names.values()],
                     axis="x", step=1e-4, loop=loop, test=TEST)
    for name, r in zip(names, got, strict=True):
        two = loop_step_response(closed_loop(p, parse_drive(name=name), loop=loop),
                                 test=TEST).metrics
        assert r["stable"]
        assert r["peak_deviation"]["theta_y_urad"] == pytest.approx(
            two.peak_theta_error_urad, rel=1e-9, abs=1e-9)


def test_the_two_dof_model_runs_batched_too() -> None:
    p = StageParameters()
    model = TwoDofStage.of(p)
    splits = [two_dof_distribution(parse_drive(name=n).split(p)) for n in ("cor", "hybrid")]
    got = axis_steps([model, model], splits, axis="x", step=1e-4, test=TEST)
    for r, name in zip(got, ("cor", "hybrid"), strict=True):
        two = loop_step_response(closed_loop(p, parse_drive(name=name)), test=TEST).metrics
        assert r["peak_deviation"]["theta_y_urad"] == pytest.approx(
            two.peak_theta_error_urad, rel=1e-9)


@pytest.mark.parametrize("nominal", ["suspended", "rigid"])
def test_batched_controllers_are_axis_controllers_bit_for_bit(nominal: str) -> None:
    from stagedecouple.loop.closed import controller_system
    from stagedecouple.loop.stage_loop import _controller_stacks, _nominal_coefficients

    loop = LoopSettings(pole_hz=27.0, nominal_model=nominal)
    models = [example_stage(), _other_stage(), symmetric_stage(StageParameters())]
    stacks = _controller_stacks(np.stack([_nominal_coefficients(m, nominal) for m in models]),
                                loop)
    for i, m in enumerate(models):
        for a, c in enumerate(axis_controllers(m, loop)):
            one = controller_system(c, dt=None)
            for name in "ABCD":
                assert np.array_equal(getattr(stacks[a], name)[i], getattr(one, name)), name


class _Unphysical:
    """The example stage's signals and plant with a nominal axis of negative inertia."""

    def __init__(self) -> None:
        self.stage = example_stage()
        self.actuators, self.sensors = self.stage.actuators, self.stage.sensors
        self.axes, self.wrench = self.stage.axes, self.stage.wrench

    def plant(self) -> StateSpace:
        return self.stage.plant()

    def pose_map(self) -> np.ndarray:
        return self.stage.pose_map()

    def nominal_axes(self, nominal_model: str) -> np.ndarray:
        coefficients = np.array(self.stage.nominal_axes(nominal_model), dtype=float)
        coefficients[2, 0] = -coefficients[2, 0]
        return coefficients


def test_a_model_without_positive_inertia_is_refused() -> None:
    model = _Unphysical()
    t = distribution_system(model.stage, PointDrive("cor"))
    with pytest.raises(InputError, match="inertia must be positive"):
        axis_steps([model], [t], axis="x", step=1e-4)
    with pytest.raises(InputError, match="inertia must be positive"):
        stage_loop(model, t)  # the one-design path says the same

"""The exported controller is safe on a target (issue 21, item 7).

Compiled with ``cc``, loaded with ctypes and closed around the ZOH plant (the harness
of tests/test_export.py): motor force and torque limits that are never exceeded, with
anti-windup (a saturated step and a 1 m sensor glitch recover within 1.5x the
unsaturated settling time), bit-for-bit the linear controller while no limit is hit, a
non-finite input, or finite inputs that overflow, held with a fault flag, a glitch of any
finite size entering as the force it applied, an excitation beyond a limit not charged to
the controllers, a bumpless init, the excitation inputs added before the split as the
virtual experiment adds them, float limits rounded toward zero and written as floats
(every build is -Wconversion -Wdouble-promotion -Werror clean), and a float build that
calls no double-precision helper on a Cortex-M4F (with a cross compiler, where one is
installed).
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.experiment.measurement import MeasurementSettings, run_experiment
from stagedecouple.export.controller import sampled_controller, write_controller
from stagedecouple.loop.design_file import Limits, LoopSettings, load_design, save_design
from stagedecouple.model.parameters import StageParameters
from test_cli import run
from test_export import WARNINGS, Compiled, _compile, closed_loop_run, needs_cc

RATE = 10e3
STEP = 100e-6
BAND = 0.02 * STEP
"""The step test's settling band (±2 %, as StepTest's settling time)."""

DRIVES: dict[str, Drive] = {"hybrid": Hybrid(), "fixed": FixedHeight(-0.02),
                            "exact": ExactDecoupling()}



def _build(folder: Path, drive: Drive, limits: Limits, real: str = "double") -> Compiled:
    folder.mkdir(parents=True, exist_ok=True)
    write_controller(folder, sampled_controller(StageParameters(), drive, LoopSettings(),
                                                limits))
    return _compile(folder, real)


def _settling(x: np.ndarray, target: float, start: int = 0) -> float:
    """Seconds from sample ``start`` until ``x`` stays within the band around ``target``."""
    outside = np.flatnonzero(np.abs(x[start:] - target) > BAND)
    return float(outside[-1] + 1) / RATE if outside.size else 0.0


@pytest.fixture(scope="module")
def unsaturated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, float]:
    """The unsaturated 100 µm step's settling time of each drive, s."""
    base = tmp_path_factory.mktemp("linear")
    p = StageParameters()
    out = {}
    for name, drive in DRIVES.items():
        lib = _build(base / name, drive, Limits())
        step = closed_loop_run(lib, p, RATE, 4000, reference=(STEP, 0.0))
        out[name] = _settling(step.y[:, 0], STEP)
        if name == "hybrid":  # the README: the demand a 4 N limit cuts
            assert round(float(np.max(np.abs(step.u[:, :2]))), 1) == 22.6
    return out


def test_the_conditioned_loops_extra_poles_are_the_controllers_zeros() -> None:
    """The README's figures: c1's and c2's zeros (the realizable reference's poles)."""
    c = sampled_controller(StageParameters(), Hybrid(), LoopSettings(), Limits(force_max_n=4.0,
                                                                               torque_max_nm=0.1))
    assert round(float(np.max(np.abs(c.c1.zeros()))), 3) == 0.994
    assert round(float(np.max(np.abs(c.c2.zeros()))), 4) == 0.9986


@needs_cc
@pytest.mark.parametrize("real", ["double", "float"])
def test_a_limit_never_hit_leaves_the_controller_bit_for_bit(tmp_path: Path, real: str) -> None:
    p = StageParameters()
    free = _build(tmp_path / "free", Hybrid(), Limits(), real)
    limited = _build(tmp_path / "limited", Hybrid(), Limits(force_max_n=1e3, torque_max_nm=1e3),
                     real)
    a = closed_loop_run(free, p, RATE, 3000, reference=(STEP, 20e-6))
    b = closed_loop_run(limited, p, RATE, 3000, reference=(STEP, 20e-6))
    assert np.max(np.abs(a.u[:, :2])) > 20.0              # a real step, far below 1 kN
    assert np.array_equal(a.u, b.u)


@needs_cc
@pytest.mark.parametrize("name", list(DRIVES))
def test_saturated_step_and_glitch_recover_within_the_limits(
    tmp_path: Path, unsaturated: dict[str, float], name: str
) -> None:
    p, limit = StageParameters(), 4.0
    lib = _build(tmp_path / name, DRIVES[name], Limits(force_max_n=limit))
    step = closed_loop_run(lib, p, RATE, 4000, reference=(STEP, 0.0))
    assert np.max(np.abs(step.u[:, :2])) == limit          # saturated (the demand is ~22 N)
    assert _settling(step.y[:, 0], STEP) <= 1.5 * unsaturated[name]
    # a 1 m sensor glitch for one sample while holding the step (c1 demands ~ -3e5 N)
    n, at = 5000, 3000
    sensor = np.zeros((n, 2))
    sensor[at, 0] = 1.0
    glitch = closed_loop_run(lib, p, RATE, n, reference=(STEP, 0.0), sensor=sensor)
    assert np.max(np.abs(glitch.u[:, :2])) <= limit
    assert np.min(glitch.u[at, :2]) == pytest.approx(-limit, rel=1e-12)  # felt, and limited
    assert _settling(glitch.y[:, 0], STEP, at) <= 1.5 * unsaturated[name]
    assert np.max(np.abs(glitch.y[at:, 0] - STEP)) < 1e-6   # the README: less than 1 µm
    # the split survived: the pitch barely notices the x motors' full force
    assert np.max(np.abs(glitch.y[at:, 1] - glitch.y[at - 1, 1])) < 1e-6


@needs_cc
def test_torque_limit_with_anti_windup(tmp_path: Path) -> None:
    p, limit = StageParameters(), 0.05
    free = _build(tmp_path / "free", Hybrid(), Limits())
    lib = _build(tmp_path / "t", Hybrid(), Limits(force_max_n=4.0, torque_max_nm=limit))
    ref, band = 20e-6, 0.02 * 20e-6
    a = closed_loop_run(free, p, RATE, 3000, reference=(0.0, ref))
    b = closed_loop_run(lib, p, RATE, 3000, reference=(0.0, ref))
    assert np.max(np.abs(a.u[:, 2])) > 2 * limit and np.max(np.abs(b.u[:, 2])) == limit

    def settled(theta: np.ndarray) -> float:
        outside = np.flatnonzero(np.abs(theta - ref) > band)
        return float(outside[-1] + 1) / RATE

    assert settled(b.y[:, 1]) <= 1.5 * settled(a.y[:, 1])
    sensor = np.zeros((3000, 2))
    sensor[1000] = (1.0, 1.0)                               # 1 m and 1 rad, one sample
    g = closed_loop_run(lib, p, RATE, 3000, reference=(0.0, ref), sensor=sensor)
    assert np.max(np.abs(g.u[:, 2])) <= limit and np.max(np.abs(g.u[:, :2])) <= 4.0
    assert np.max(np.abs(g.y[1000:, 1] - ref)) < band


@needs_cc
@pytest.mark.parametrize("real", ["double", "float"])
def test_limits_hold_in_every_sample(tmp_path: Path, real: str) -> None:
    """Steps, reversals, an excitation larger than the limit, glitches: never above it."""
    p, force, torque = StageParameters(), 3.0, 0.2
    lib = _build(tmp_path / real, ExactDecoupling(), Limits(force_max_n=force,
                                                            torque_max_nm=torque), real)
    n = 4000
    t = np.arange(n) / RATE
    reference = np.column_stack([STEP * np.sign(np.sin(2 * np.pi * 7 * t)), 0.0 * t])
    excitation = np.column_stack([5.0 * np.sin(2 * np.pi * 31 * t),
                                  0.3 * np.sin(2 * np.pi * 13 * t)])
    sensor = np.zeros((n, 2))
    sensor[::500] = (-1.0, 0.5)
    r = closed_loop_run(lib, p, RATE, n, reference=reference, sensor=sensor,
                        excitation=excitation)
    assert np.max(np.abs(r.u[:, :2])) <= force and np.max(np.abs(r.u[:, 2])) <= torque
    assert np.mean(np.abs(r.u[:, :2]) == force) > 0.05     # often at the limit


@needs_cc
def test_a_non_finite_input_holds_the_output_and_raises_the_fault(tmp_path: Path) -> None:
    p = StageParameters()
    lib = _build(tmp_path / "h", Hybrid(), Limits(force_max_n=10.0))
    state = lib.new_state()
    closed_loop_run(lib, p, RATE, 200, reference=(STEP, 0.0), state=state)
    good = (STEP, 0.0, 20e-6, 1e-7, 0.0, 0.0)
    before = lib.step(state, good)
    copy = ctypes.create_string_buffer(state.raw, len(state.raw))
    assert lib.fault(state) == 0
    held = lib.step(state, (STEP, 0.0, float("nan"), 1e-7, 0.0, 0.0))
    assert np.array_equal(held, before) and lib.fault(state) == 1 << 2
    held = lib.step(state, (STEP, 0.0, 20e-6, 1e-7, 0.0, float("inf")))
    assert np.array_equal(held, before) and lib.fault(state) == (1 << 2) | (1 << 5)
    # nothing entered the state: it goes on exactly as one that never saw them
    assert np.array_equal(lib.step(state, good), lib.step(copy, good))
    assert lib.fault(state) != 0 and lib.fault(copy) == 0   # latched until reset or init
    lib.dll.sd_controller_reset(state)
    assert lib.fault(state) == 0
    lib.init(state, float("nan"), 0.0, 1.0, 1.0, 0.0)
    assert lib.fault(state) == 1 << 6 and np.array_equal(lib.step(state, [0.0] * 6), [0, 0, 0])


@needs_cc
def test_init_while_holding_is_bumpless(tmp_path: Path) -> None:
    p = StageParameters()
    lib = _build(tmp_path / "h", Hybrid(), Limits(force_max_n=10.0, torque_max_nm=1.0))
    held = closed_loop_run(lib, p, RATE, 5000, reference=(STEP, 0.0))
    x_m, theta = held.y[-1]
    assert np.max(np.abs(held.u[-1, :2])) > 0.1             # the suspension needs a force
    # a reset loses the force: the stage sags
    reset = closed_loop_run(lib, p, RATE, 3000, reference=(x_m, theta), x0=held.x)
    assert np.max(np.abs(reset.y[:, 0] - x_m)) > 1e-6
    # init takes the forces applied now; the references start at the position
    state = lib.new_state()
    lib.init(state, x_m, theta, *held.u[-1])
    after = closed_loop_run(lib, p, RATE, 3000, reference=(x_m, theta), x0=held.x,
                            state=state)
    assert np.max(np.abs(after.y[:, 0] - x_m)) < 0.1e-6
    assert np.allclose(after.u[0], held.u[-1], rtol=1e-9, atol=1e-10)


@needs_cc
@pytest.mark.parametrize("name", ["hybrid", "exact", "fixed"])
def test_init_starts_at_the_forces_given(tmp_path: Path, name: str) -> None:
    """A dynamic split starts at the f_x1 given and relaxes to its ratio; a fixed height's
    split has no state, so the forces take its ratio; the total and τ_y always hold."""
    lib = _build(tmp_path / name, DRIVES[name], Limits(force_max_n=5.0, torque_max_nm=1.0))
    state = lib.new_state()
    lib.init(state, 0.0, 0.0, 3.0, -1.0, 0.25)
    first = lib.step(state, [0.0] * 6)
    assert first[0] + first[1] == pytest.approx(2.0, rel=1e-12)
    assert first[2] == pytest.approx(0.25, rel=1e-12)
    if name == "fixed":
        assert first[0] == pytest.approx(2.0 * 0.585858, rel=1e-5)   # its a
    else:
        assert first[0] == pytest.approx(3.0, rel=1e-12)
    lib.init(state, 0.0, 0.0, 30.0, 10.0, 5.0)              # above the limits: scaled
    first = lib.step(state, [0.0] * 6)
    assert np.max(np.abs(first[:2])) <= 5.0 and abs(first[2]) <= 1.0


@needs_cc
def test_excitation_is_added_before_the_split_as_measure_does(tmp_path: Path) -> None:
    p, drive = StageParameters(), Hybrid()
    settings = MeasurementSettings(f_max_hz=200.0, resolution_hz=10.0, periods=1,
                                   noise_x_m=0.0, noise_theta_rad=0.0)
    log = run_experiment(p, drive, settings=settings)
    lib = _build(tmp_path / "e", drive, Limits())
    for j in (1, 2):
        r = np.column_stack([log.signal(j, "r_fx"), log.signal(j, "r_tau")])
        c = closed_loop_run(lib, p, RATE, r.shape[0], excitation=r)
        for i, name in enumerate(("f_x1", "f_x2", "tau_y")):
            ref = log.signal(j, name)
            assert np.max(np.abs(c.u[:, i] - ref)) < 1e-9 * np.max(np.abs(ref)), (j, name)
        # a drive split after the excitation would differ: the split is dynamic
        assert np.max(np.abs(c.u[:, 0] + c.u[:, 1] - r[:, 0])) > 1e-3


OVERFLOW = {"double": (1e303, 1e306), "float": (1e37, 1e37)}
"""Finite readings of x_m and θ_y whose error times c1's or c2's gain (3.1e5 N/m, 7.3e3 N m/rad)
overflows."""


@needs_cc
@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("limits", [Limits(), Limits(force_max_n=10.0, torque_max_nm=1.0)],
                         ids=["free", "limited"])
def test_a_finite_input_that_overflows_holds_the_output_and_raises_the_fault(
    tmp_path: Path, real: str, limits: Limits
) -> None:
    """e_x × gain = ±inf used to give k = 0 and 0·inf = NaN, in the outputs and the states
    forever, with no fault: now it holds the last outputs, enters no state, and says so."""
    p = StageParameters()
    lib = _build(tmp_path / real, Hybrid(), limits, real)
    header = (tmp_path / real / "stagedecouple_controller.h").read_text()
    doc = json.loads((tmp_path / real / "controller.json").read_text())
    bit = doc["fault_bits"]["overflow"]
    assert bit == 1 << 7 and doc["fault_bits"]["init"] == 1 << 6     # the README's bits
    assert f"#define SD_FAULT_OVERFLOW (1u << {bit.bit_length() - 1})" in header
    assert bit not in [doc["fault_bits"][n] for n in doc["fault_bits"] if n != "overflow"]
    state = lib.new_state()
    closed_loop_run(lib, p, RATE, 200, reference=(STEP, 0.0), state=state)
    good = (STEP, 0.0, 20e-6, 1e-7, 0.0, 0.0)
    before = lib.step(state, good)
    copy = ctypes.create_string_buffer(state.raw, len(state.raw))
    big, big_theta = OVERFLOW[real]
    bad = [(STEP, 0.0, big, 1e-7, 0.0, 0.0),               # x_m: c1's output overflows
           (STEP, 0.0, -big, 1e-7, 0.0, 0.0),
           (STEP, 0.0, 20e-6, big_theta, 0.0, 0.0)]        # theta_y: c2's
    if not limits.force_max_n:
        # c1's output 1.2e308 (2.5e38) is finite, its state's 6.2e5 e_x is not
        bad.append((0.0, 0.0, {"double": 4e302, "float": 8e32}[real], 0.0, 0.0, 0.0))
    for inputs in bad:
        held = lib.step(state, inputs)
        assert np.array_equal(held, before), inputs
        assert lib.fault(state) == bit, inputs
    # nothing entered the state: it goes on exactly as one that never saw them
    a = closed_loop_run(lib, p, RATE, 1000, reference=(STEP, 0.0), state=state)
    b = closed_loop_run(lib, p, RATE, 1000, reference=(STEP, 0.0), state=copy)
    assert np.all(np.isfinite(a.u)) and np.array_equal(a.u, b.u)
    assert lib.fault(state) == bit and lib.fault(copy) == 0  # latched until reset or init
    lib.init(state, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert lib.fault(state) == 0


@needs_cc
def test_init_with_values_whose_states_overflow_is_refused(tmp_path: Path) -> None:
    """In float without a limit, f_x1 + f_x2 of two 3e38 N forces is inf."""
    lib = _build(tmp_path / "f", Hybrid(), Limits(), "float")
    state = lib.new_state()
    lib.init(state, 0.0, 0.0, 3e38, 3e38, 0.0)
    assert lib.fault(state) == 1 << 6
    assert np.array_equal(lib.step(state, [0.0] * 6), [0.0, 0.0, 0.0])   # from zero states
    limited = _build(tmp_path / "l", Hybrid(), Limits(force_max_n=5.0), "float")
    state = limited.new_state()
    limited.init(state, 0.0, 0.0, 3e38, 3e38, 0.0)         # scaled into the limit first
    assert limited.fault(state) == 0
    assert np.max(np.abs(limited.step(state, [0.0] * 6)[:2])) == 5.0


@needs_cc
@pytest.mark.parametrize(("real", "bigs", "tol"), [("double", (1e6, 1e300), 1e-12),
                                                   ("float", (1e6, 1e33), 1e-5)])
def test_a_huge_finite_glitch_enters_as_the_force_it_applied(
    tmp_path: Path, real: str, bigs: tuple[float, ...], tol: float
) -> None:
    """The realizable error is (k v − c(0)) / gain, not e + (k − 1) v / gain, which cancels
    a huge e to its rounding (in float a 1e6 m glitch then moved the stage by 0.2 mm): a
    glitch of x_m and θ_y of any finite size writes the limits, as a 1 m glitch does, and
    the controller goes on as after a 1 m glitch."""
    p = StageParameters()
    lib = _build(tmp_path / real, ExactDecoupling(), Limits(force_max_n=4.0, torque_max_nm=0.5),
                 real)
    n, at = 4000, 3000

    def glitch(size: float) -> tuple[np.ndarray, np.ndarray, int]:
        sensor = np.zeros((n, 2))
        sensor[at] = (size, size)
        state = lib.new_state()
        r = closed_loop_run(lib, p, RATE, n, reference=(STEP, 0.0), sensor=sensor, state=state)
        return r.u[at:], r.y[at:], lib.fault(state)

    u1, _, _ = glitch(1.0)
    assert np.max(np.abs(u1[0, :2])) == pytest.approx(4.0, rel=1e-6) and abs(u1[0, 2]) == 0.5
    for size in bigs:
        u, y, fault = glitch(size)
        assert fault == 0 and np.max(np.abs(u - u1)) < tol, size   # N, N m
        assert np.max(np.abs(y[:, 0] - STEP)) < 1e-6 and np.max(np.abs(y[:, 1])) < 1e-6


@needs_cc
@pytest.mark.parametrize("name", list(DRIVES))
def test_an_excitation_beyond_the_limits_is_not_charged_to_the_controllers(
    tmp_path: Path, name: str
) -> None:
    """A one-sample 100 N (1 N m) spike of r_fx (r_tau) at rest under a 4 N (0.05 N m)
    limit: c1 and c2 wrote nothing of it, so they go on as the controller without limits
    that was given the excitation applied (it used to leave c1 offset by ~0.1 N)."""
    p, at = StageParameters(), 10
    limited = _build(tmp_path / "l", DRIVES[name], Limits(force_max_n=4.0, torque_max_nm=0.05))
    free = _build(tmp_path / "f", DRIVES[name], Limits())
    spike = np.zeros((3000, 2))
    spike[at] = (100.0, 1.0)
    a = closed_loop_run(limited, p, RATE, 3000, excitation=spike)
    assert np.max(np.abs(a.u[at, :2])) == 4.0 and abs(a.u[at, 2]) == 0.05
    applied = np.zeros_like(spike)
    applied[at] = (a.u[at, 0] + a.u[at, 1], a.u[at, 2])
    b = closed_loop_run(free, p, RATE, 3000, excitation=applied)
    assert np.max(np.abs(b.u[at + 1:])) > 1e-3              # the loop answers the kick
    assert np.max(np.abs(a.u - b.u)) < 1e-12


@needs_cc
def test_float_limits_are_floats_rounded_toward_zero(tmp_path: Path) -> None:
    """3.3 N and 0.05 N m are no floats: a float build holds the largest float below each
    (written as such, so -Wdouble-promotion has no float/double comparison to flag)."""
    p, force, torque = StageParameters(), 3.3, 0.05
    sensor = np.zeros((3000, 2))
    sensor[1000::400] = (-1.0, 1.0)
    for real, as_real in (("double", float), ("float", np.float32)):
        lib = _build(tmp_path / real, Hybrid(), Limits(force_max_n=force, torque_max_nm=torque),
                     real)
        r = closed_loop_run(lib, p, RATE, 3000, reference=(STEP, 20e-6), sensor=sensor)
        largest = [as_real(v) for v in (force, torque)]
        largest = [np.nextafter(x, as_real(0)) if float(x) > v else x
                   for x, v in zip(largest, (force, torque), strict=True)]
        assert float(largest[0]) <= force and float(largest[1]) <= torque
        if real == "float":
            assert round(float(largest[0]), 10) == 3.2999999523    # the README's figure
        assert np.max(np.abs(r.u[:, 2])) == float(largest[1]), real
        top = np.max(np.abs(r.u[:, :2]))
        assert float(largest[0]) * (1 - 1e-6) <= top <= float(largest[0]), real


ARM_GCC = shutil.which("arm-none-eabi-gcc")
ARM_NM = shutil.which("arm-none-eabi-nm")


@pytest.mark.skipif(ARM_GCC is None or ARM_NM is None,
                    reason="no arm-none-eabi-gcc/nm (Debian: apt-get install gcc-arm-none-eabi)")
def test_float_build_calls_no_double_helper_on_a_cortex_m4f(tmp_path: Path) -> None:
    assert ARM_GCC is not None and ARM_NM is not None
    write_controller(tmp_path, sampled_controller(StageParameters(), ExactDecoupling(),
                                                  LoopSettings(), Limits(force_max_n=40.0,
                                                                         torque_max_nm=2.0)))
    symbols = {}
    for real in ("float", "double"):
        obj = tmp_path / f"{real}.o"
        subprocess.run([ARM_GCC, *WARNINGS,
                        "-mcpu=cortex-m4", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
                        f"-DSD_REAL={real}", "-O2", "-c", "-o", str(obj),
                        str(tmp_path / "stagedecouple_controller.c")],
                       check=True, capture_output=True)
        nm = subprocess.run([ARM_NM, str(obj)], check=True, capture_output=True, text=True)
        symbols[real] = nm.stdout
    assert "sd_controller_step" in symbols["float"]
    assert "__aeabi_d" not in symbols["float"], symbols["float"]
    assert "__aeabi_d" in symbols["double"]                # what the check would see


def test_limits_in_the_design_file_and_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = StageParameters()
    design = tmp_path / "tuned.toml"
    save_design(p, design, drive=Hybrid().resolved(p), loop=LoopSettings(),
                limits=Limits(force_max_n=40.0))
    assert load_design(design).limits == Limits(force_max_n=40.0)
    assert "[limits]" in design.read_text()
    code, out, err = run(capsys, "export", "--stage", str(design), "--out", str(tmp_path / "a"),
                         "--json")
    assert code == 0, err
    assert json.loads(out)["limits"] == {"force_max_n": 40.0, "torque_max_nm": None}
    doc = json.loads((tmp_path / "a" / "controller.json").read_text())
    assert doc["format_version"] == 2 and doc["limits"]["force_max_n"] == 40.0
    assert doc["anti_windup"]["scheme"] == "realizable reference"
    assert [i["unit"] for i in doc["inputs"]] == ["m", "rad", "m", "rad", "N", "N m"]
    assert "#define SD_FORCE_MAX_N 40.0" in (tmp_path / "a" / "stagedecouple_controller.h"
                                             ).read_text()
    code, out, err = run(capsys, "export", "--stage", str(design), "--out", str(tmp_path / "b"),
                         "--force-limit", "12", "--torque-limit", "0.5", "--json")
    assert code == 0 and json.loads(out)["limits"] == {"force_max_n": 12.0,
                                                       "torque_max_nm": 0.5}
    code, _, err = run(capsys, "export", "--out", str(tmp_path / "c"), "--force-limit", "-1")
    assert code == 2 and "--force-limit" in err and err.count("\n") == 1
    design.write_text(design.read_text().replace("force_max_n = 40.0", "force_max_n = 0.0"))
    code, _, err = run(capsys, "export", "--stage", str(design), "--out", str(tmp_path / "d"))
    assert code == 2 and "[limits] force_max_n" in err and str(design) in err
    design.write_text(design.read_text().replace("force_max_n = 0.0", "force_max = 1.0"))
    with pytest.raises(InputError, match=r"\[limits\] unknown key 'force_max'"):
        load_design(design)
    # below ~18 Hz poles c2 has a zero outside the unit circle: its anti-windup is refused
    code, _, err = run(capsys, "export", "--drive", "hybrid", "--pole-hz", "10",
                       "--torque-limit", "1", "--out", str(tmp_path / "e"))
    assert code == 2 and "--torque-limit" in err and err.count("\n") == 1
    code, _, err = run(capsys, "export", "--drive", "hybrid", "--pole-hz", "10",
                       "--force-limit", "1", "--out", str(tmp_path / "f"))
    assert code == 0, err


@needs_cc
def test_controller_json_is_enough_to_port_by_hand(tmp_path: Path) -> None:
    """A port from controller.json alone (sections, gains, limits, hold tables) writes what
    the compiled code writes, saturated, glitched and from an init."""
    lib = _build(tmp_path / "c", Hybrid(), Limits(force_max_n=3.0, torque_max_nm=0.05))
    doc = json.loads((tmp_path / "c" / "controller.json").read_text())
    port = _Port(doc)
    state = lib.new_state()
    lib.init(state, 0.0, 0.0, 0.5, 0.2, 0.01)
    port.init(0.5, 0.2, 0.01)
    rng = np.random.default_rng(1)
    for k in range(600):
        inputs = [STEP, 20e-6, STEP * rng.uniform(0, 1.2), 20e-6 * rng.uniform(0, 1.2),
                  rng.normal(0, 2.0), rng.normal(0, 0.02)]
        if k % 97 == 0:
            inputs[2] = 1.0
        if k % 89 == 0:
            inputs[4:] = [50.0, -1.0]                      # an excitation beyond the limits
        assert np.allclose(lib.step(state, inputs), port.step(inputs), rtol=1e-9, atol=1e-12)


class _Port:
    """The controller as a user would port it by hand from controller.json (no Kahan sums:
    the double port agrees with the C code to rounding)."""

    def __init__(self, doc: dict) -> None:
        self.k = {f["name"]: np.array(f["delta_sections"]) for f in doc["filters"]}
        self.w = {name: np.zeros((len(k), 2)) for name, k in self.k.items()}
        self.gain = {name: float(np.prod(k[:, 0])) for name, k in self.k.items()}
        self.force = doc["limits"]["force_max_n"]
        self.torque = doc["limits"]["torque_max_nm"]
        self.init_doc = doc["init"]

    def out(self, name: str, x: float) -> float:
        for row, w in zip(self.k[name], self.w[name], strict=True):
            x = row[0] * x + w[0]
        return x

    def update(self, name: str, x: float) -> None:
        for row, w in zip(self.k[name], self.w[name], strict=True):
            y = row[0] * x + w[0]
            w[0] += row[1] * x - row[4] * y + w[1]
            w[1] += row[2] * x - row[5] * y
            x = y

    def init(self, f_x1: float, f_x2: float, tau: float) -> None:
        f_x = f_x1 + f_x2
        for name, value in (("c1", f_x), ("split", f_x), ("c2", tau)):
            self.w[name] = np.array(self.init_doc["hold"][name]) * value
        offset = self.init_doc["split_offset"]
        self.w["split"][offset["section"], 0] += offset["scale"] * (f_x1 - self.out("split", f_x))

    def step(self, inputs: list[float]) -> np.ndarray:
        x_ref, theta_ref, x_m, theta_y, r_fx, r_tau = inputs
        e_x, e_theta = x_ref - x_m, theta_ref - theta_y
        v = self.out("c1", e_x)
        f_x = v + r_fx
        f_x1 = self.out("split", f_x)
        if max(abs(f_x1), abs(f_x - f_x1)) > self.force:
            g, h, m = self.gain["split"], self.out("split", 0.0), self.force
            k = 1.0
            for a, b in ((g * f_x, h), ((1 - g) * f_x, -h)):
                if a != 0:
                    k = min(k, (np.sign(a) * m - b) / a)
            k = max(k, 0.0)
            f_x = k * f_x
            f_x1 = float(np.clip(self.out("split", f_x), -m, m))
            e_x = (k * v - self.out("c1", 0.0)) / self.gain["c1"]     # c1's share: k v
        f_x2 = float(np.clip(f_x - f_x1, -self.force, self.force))
        v = self.out("c2", e_theta)
        tau = v + r_tau
        if abs(tau) > self.torque:
            t = float(np.clip(tau, -self.torque, self.torque))
            e_theta = (t / tau * v - self.out("c2", 0.0)) / self.gain["c2"]
            tau = t
        self.update("c1", e_x)
        self.update("split", f_x)
        self.update("c2", e_theta)
        return np.array([f_x1, f_x2, tau])

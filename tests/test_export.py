"""Tests of ``stagedecouple export``: the sampled controller as sections and as C99 code.

The generated C is compiled with the system compiler, loaded with ctypes and
closed around the project's ZOH plant (the plant the simulation samples); its
100 µm step must give the peak θ_y error and the motor forces of
``stagedecouple step --json`` to 1e-9 relative in double and 1e-4 in float (whose
interface is float too). :class:`Compiled` and :func:`closed_loop_run` are the
harness of tests/test_export_safety.py (limits, anti-windup, faults, init, excitation).
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.export.controller import sampled_controller
from stagedecouple.export.sos import split_sections, tustin_sections
from stagedecouple.loop.closed import controller_system
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.design_file import LoopSettings, save_design
from stagedecouple.model.lti import tustin, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space
from test_cli import run

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no system C compiler (cc) on this machine")

DRIVES: dict[str, Drive] = {
    "hybrid": Hybrid(),
    "fixed": FixedHeight(-0.02),
    "exact": ExactDecoupling(),
}


@dataclass
class Compiled:
    """The compiled controller: its library and the type of its interface (SD_REAL)."""

    dll: ctypes.CDLL
    real: Any  # ctypes.c_double or ctypes.c_float

    def new_state(self) -> Any:
        """A reset state (a buffer of sd_controller_state_size() bytes)."""
        state = ctypes.create_string_buffer(self.dll.sd_controller_state_size())
        self.dll.sd_controller_reset(state)
        return state

    def init(self, state: Any, x_m: float, theta_y: float, f_x1: float, f_x2: float,
             tau_y: float) -> None:
        self.dll.sd_controller_init(state, x_m, theta_y, f_x1, f_x2, tau_y)

    def step(self, state: Any, inputs: Any) -> np.ndarray:
        """One sample: six inputs in, the three outputs (as numpy) out."""
        inp, out = (self.real * 6)(*[float(v) for v in inputs]), (self.real * 3)()
        self.dll.sd_controller_step(state, inp, out)
        return np.array(out[:])

    def fault(self, state: Any) -> int:
        return int(self.dll.sd_controller_fault(state))


WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
            "-Wdouble-promotion", "-Werror")
"""What every build of the generated code is compiled with: an embedded -Werror build (in
float, a float compared with a double constant is a -Wdouble-promotion error)."""


def _compile(folder: Path, real: str) -> Compiled:
    assert CC is not None
    lib = folder / f"controller_{real}.so"
    subprocess.run([CC, *WARNINGS, "-O2", "-shared", "-fPIC", f"-DSD_REAL={real}", "-o",
                    str(lib), str(folder / "stagedecouple_controller.c")], check=True,
                   capture_output=True)
    dll = ctypes.CDLL(str(lib))
    t = ctypes.c_float if real == "float" else ctypes.c_double
    dll.sd_controller_state_size.restype = ctypes.c_size_t
    dll.sd_controller_reset.argtypes = [ctypes.c_void_p]
    dll.sd_controller_init.argtypes = [ctypes.c_void_p, t, t, t, t, t]
    dll.sd_controller_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(t), ctypes.POINTER(t)]
    dll.sd_controller_fault.argtypes = [ctypes.c_void_p]
    dll.sd_controller_fault.restype = ctypes.c_uint
    return Compiled(dll, t)


@dataclass
class Run:
    """A closed-loop run: measured outputs ``y`` (n, 2; m, rad), plant inputs ``u`` (n, 3)."""

    y: np.ndarray
    u: np.ndarray
    x: np.ndarray  # the plant's state after the last sample


def closed_loop_run(lib: Compiled, params: StageParameters, rate: float, n: int, *,
                    reference: Any = (0.0, 0.0), delay: int = 0, state: Any = None,
                    x0: Any = None, sensor: Any = None, excitation: Any = None) -> Run:
    """``n`` samples of the compiled controller around the ZOH plant.

    ``reference`` (x_ref, θ_ref), constant or (n, 2); ``sensor`` (n, 2) added to what
    the controller reads (a glitch, a NaN); ``excitation`` (n, 2) r_fx, r_τ; ``state``
    a controller state to go on with, ``x0`` the plant's state (at rest by default).
    """
    plant = zoh(plant_state_space(params), 1.0 / rate)
    state = lib.new_state() if state is None else state
    ref = np.broadcast_to(np.asarray(reference, dtype=float), (n, 2))
    extra = np.zeros((n, 2)) if sensor is None else np.asarray(sensor, dtype=float)
    r = np.zeros((n, 2)) if excitation is None else np.asarray(excitation, dtype=float)
    x = np.zeros(plant.n_states) if x0 is None else np.array(x0, dtype=float)
    queue = [np.zeros(3)] * delay
    ys, us = np.empty((n, 2)), np.empty((n, 3))
    for k in range(n):
        y = plant.C @ x
        measured = y + extra[k]
        queue.append(lib.step(state, (ref[k, 0], ref[k, 1], measured[0], measured[1],
                                      r[k, 0], r[k, 1])))
        u = queue.pop(0)
        ys[k], us[k] = y, u
        x = plant.A @ x + plant.B @ u
    return Run(ys, us, x)


def _c_step(lib: Compiled, params: StageParameters, rate: float, delay: int,
            step_m: float = 100e-6, duration_s: float = 0.4) -> dict[str, float]:
    """The step test with the compiled controller, the ZOH plant and a delay of ``delay``."""
    run_ = closed_loop_run(lib, params, rate, round(duration_s * rate) + 1,
                           reference=(step_m, 0.0), delay=delay)
    peak = np.max(np.abs(run_.u), axis=0)
    return {"theta": float(np.max(np.abs(run_.y[:, 1]))) * 1e6, "f_x1": float(peak[0]),
            "f_x2": float(peak[1]), "tau_y": float(peak[2])}


def _relative(c: dict[str, float], ref: dict[str, float]) -> float:
    return max(abs(c[k] / ref[k] - 1.0) for k in ref)


FLOAT_FLOOR = {"theta": 2e-6, "tau_y": 5e-9}
"""What single precision resolves of the pitch loop's peaks, µrad and N·m: a motor force of
9 N is rounded to 5e-7 N, whose torque on the 0.1 m between the motors moves θ_y by
~3e-13 rad within a millisecond, and c2 (7e3 N·m/rad at high frequency) turns that into
~2e-9 N·m. The exact drive's peak θ_y error (1.4e-3 µrad, what is left of the
cancellation) and torque (6e-6 N·m) lie there: 1e-4 of them is below the floor (measured
2e-4 to 4e-4 relative, with and without FMA contraction). The motor forces, and every
number of the other drives, are held to 1e-4 relative with no floor."""


@needs_cc
@pytest.mark.parametrize(("name", "delay"),
                         [("hybrid", 0), ("fixed", 0), ("exact", 0), ("hybrid", 1)])
def test_compiled_controller_steps_like_the_simulation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, delay: int
) -> None:
    p = StageParameters()
    design = tmp_path / "tuned.toml"
    save_design(p, design, drive=DRIVES[name].resolved(p), loop=LoopSettings(delay_samples=delay))
    code, _, err = run(capsys, "export", "--stage", str(design), "--out", str(tmp_path / "c"))
    assert code == 0, err
    code, out, err = run(capsys, "step", "--stage", str(design), "--json")
    assert code == 0, err
    step = json.loads(out)
    assert step["sampled"] and step["margins_sampled"] is not None
    ref = {"theta": step["peak_theta_error_urad"], **step["peak_force_n"],
           "tau_y": step["peak_torque_nm"]}
    doc = json.loads((tmp_path / "c" / "controller.json").read_text())
    assert doc["delay_samples"] == delay and doc["sample_rate_hz"] == 10e3
    for real, tol in (("double", 1e-9), ("float", 1e-4)):
        c = _c_step(_compile(tmp_path / "c", real), p, doc["sample_rate_hz"], delay)
        for key in ("f_x1", "f_x2"):
            assert abs(c[key] / ref[key] - 1.0) < tol, (real, key, c, ref)
        for key in ("theta", "tau_y"):
            floor = FLOAT_FLOOR[key] if real == "float" and name == "exact" else 0.0
            assert abs(c[key] - ref[key]) < tol * ref[key] + floor, (real, key, c, ref)
        if delay:
            continue
        # the README's figures (its step has no delay): double to 5e-12 (1e-14 but the
        # exact drive's θ_y error), float motor forces to 1e-7, θ_y error to 2e-7 (hybrid)
        # and 2e-8 (fixed height)
        readme = {"double": {"f_x1": 5e-12, "f_x2": 5e-12,
                             "theta": 1e-14 if name != "exact" else 5e-12},
                  "float": {"f_x1": 1e-7, "f_x2": 1e-7,
                            "theta": {"hybrid": 2e-7, "fixed": 2e-8}.get(name, 2e-4)}}[real]
        for key, bound in readme.items():
            assert abs(c[key] / ref[key] - 1.0) < bound, (real, key, c, ref)
        if real == "float" and name == "exact":
            assert abs(c["theta"] - ref["theta"]) < 3e-7   # µrad: 3e-13 rad


def test_sections_are_the_simulations_tustin_parts() -> None:
    """Both forms of the sections equal the state-space Tustin maps the loop uses."""
    p, rate = StageParameters(), 10e3
    f = np.geomspace(0.1, 4999.0, 60)
    c1, c2 = design_axis_controllers(p)
    for drive in (*DRIVES.values(), Hybrid(filter_order=3), Hybrid(form="c")):
        ctrl = sampled_controller(p, drive, LoopSettings())
        pairs = ((ctrl.c1, controller_system(c1)), (ctrl.c2, controller_system(c2)))
        split = tustin(drive.split(p), 1.0 / rate).frequency_response(f)[0, 0]
        for sections, system in pairs:
            ref = tustin(system, 1.0 / rate).frequency_response(f)[0, 0]
            for form in ("sos", "delta"):
                assert np.allclose(sections.response(f, rate, form), ref, rtol=1e-9, atol=0)
        for form in ("sos", "delta"):
            assert np.allclose(ctrl.split.response(f, rate, form), split, rtol=1e-9, atol=0)


def test_integrators_stay_exact_and_sections_stay_second_order() -> None:
    ctrl = sampled_controller(StageParameters(), Hybrid(filter_order=4), LoopSettings())
    assert 2 <= ctrl.split.n_sections <= 4   # four poles: pairs or singles, never more
    integrator = [row for row in ctrl.c1.sos if row[4] == -1.0 and row[5] == 0.0]
    assert len(integrator) == 1               # 1 − z⁻¹ exactly
    assert [row for row in ctrl.c1.delta if row[5] == 0.0 and row[4] == 1.0]
    s = tustin_sections([-1.0 + 2.0j, -1.0 - 2.0j], [-3.0 + 1.0j, -3.0 - 1.0j, 0.0], 5.0, 100.0)
    assert s.n_sections == 2


def test_export_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "export", "--drive", "hybrid", "--delay-samples", "-1",
                       "--out", str(tmp_path / "x"))
    assert code == 2 and "--delay-samples" in err and err.count("\n") == 1
    with pytest.raises(InputError, match="sampled loop"):
        sampled_controller(StageParameters(), Hybrid(), LoopSettings(sample_rate_hz=None))
    code, _, err = run(capsys, "export", "--drive", "cor", "--out", str(tmp_path / "y"))
    assert code == 0
    code, _, err = run(capsys, "export", "--drive", "cor", "--out", str(tmp_path / "y"))
    assert code == 0, err  # a re-run replaces its own untouched folder
    (tmp_path / "y" / "notes.txt").write_text("mine")
    code, _, err = run(capsys, "export", "--drive", "cor", "--out", str(tmp_path / "y"),
                       "--force")
    assert code == 2 and "notes.txt" in err and (tmp_path / "y" / "notes.txt").exists()
    from stagedecouple.model.lti import StateSpace

    bad = StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), np.ones((2, 1)))
    with pytest.raises(InputError, match="f_x2"):
        split_sections(bad, 10e3)


def test_controller_json_is_self_describing(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "export", "--drive", "hybrid", "--form", "c", "--out",
                       str(tmp_path / "c"), "--json")
    assert code == 0
    summary = json.loads(out)
    assert summary["drive"]["form"] == "d"    # exported in the one-filter form of Fig. 7(d)
    doc = json.loads((tmp_path / "c" / "controller.json").read_text())
    assert [i["name"] for i in doc["inputs"]] == ["x_ref", "theta_ref", "x_m", "theta_y",
                                                  "r_fx", "r_tau"]
    assert doc["format_version"] == 2 and doc["limits"]["force_max_n"] is None
    assert [o["unit"] for o in doc["outputs"]] == ["N", "N", "N m"]
    assert doc["stage"] == StageParameters().to_dict()
    for f in doc["filters"]:
        assert all(len(row) == 6 and row[3] == 1.0 for row in f["sections"])
        assert len(f["delta_sections"]) == len(f["sections"])
    header = (tmp_path / "c" / "stagedecouple_controller.h").read_text()
    assert "#define SD_SAMPLE_RATE_HZ 10000.0" in header
    source = (tmp_path / "c" / "stagedecouple_controller.c").read_text()
    assert "malloc" not in source
    # no global state: every file-scope static is a const table or a function
    statics = [line for line in source.splitlines() if line.startswith("static ")]
    assert statics and all(line.startswith("static const ") or line.endswith(")")
                           for line in statics), statics

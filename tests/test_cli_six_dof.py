"""The command line of a 6-DOF stage (issue 23): params --six-dof, frf, step, the refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    HybridPointDrive,
    break_frequencies_hz,
    task_response,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import (
    example_stage,
    load_rigid_stage,
    rigid_stage_text,
    symmetric_stage,
)
from test_cli import COMMANDS, assert_one_line_error, run

AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
UNITS = {"x": "um", "y": "um", "z": "um", "theta_x": "urad", "theta_y": "urad",
         "theta_z": "urad"}


@pytest.fixture
def six(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    path = tmp_path / "six.toml"
    code, _, err = run(capsys, "params", "--six-dof", "--out", str(path))
    assert code == 0, err
    return path


@pytest.fixture
def symmetric(tmp_path: Path) -> Path:
    path = tmp_path / "sym.toml"
    path.write_text(rigid_stage_text(symmetric_stage(StageParameters())))
    return path


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_params_writes_the_example_stage(six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stage, example = load_rigid_stage(six), example_stage()
    assert [a.name for a in stage.actuators] == [a.name for a in example.actuators]
    assert len(stage.actuators) == 8 and len(stage.sensors) == 6
    assert np.array_equal(stage.mass(), example.mass())
    shown = _json(capsys, "params", "--stage", str(six))
    assert shown == _json(capsys, "params", "--six-dof")
    assert shown["cog_m"] == [0.003, -0.002, -0.051] and len(shown["break_frequencies_hz"]) == 3


def test_frf_prints_every_entry_by_name(six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, "frf", "--stage", str(six), "--drive", "hybrid", "--cutoff",
                 "16,16,60", "--freq", "1", "10", "100")
    assert data["outputs"] == list(AXES)
    assert data["inputs"] == ["f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z"]
    assert data["frequency_hz"] == [1.0, 10.0, 100.0]
    entries = [k for k in data if "/" in k]
    assert len(entries) == 36
    expected = task_response(example_stage(), HybridPointDrive(cutoff_hz=(16.0, 16.0, 60.0)),
                             [1.0, 10.0, 100.0])
    g = expected.entry("theta_y/f_x")
    assert data["theta_y/f_x"]["magnitude"] == pytest.approx(np.abs(g), rel=1e-14)
    assert data["theta_y/f_x"]["phase_deg"] == pytest.approx(np.degrees(np.angle(g)), rel=1e-12)


@pytest.mark.parametrize("axis", AXES)
def test_step_on_every_axis(axis: str, six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    size = ("--step-urad", "50") if axis.startswith("theta") else ("--step-um", "20")
    data = _json(capsys, "step", "--stage", str(six), "--drive", "hybrid", "--axis", axis,
                 *size, "--duration", "0.2")
    assert data["stable"] is True and data["loop"].startswith("stable")
    assert set(data["peak_deviation"]) == {f"{a}_{UNITS[a]}" for a in AXES if a != axis}
    assert set(data["peak_actuator_force_n"]) == {a.name for a in example_stage().actuators}
    assert data["drive"]["kind"] == "hybrid" and data["axis"] == axis
    # the default cutoffs shown as run: each force axis's break frequency
    assert data["drive"]["cutoff_hz"] == pytest.approx(
        break_frequencies_hz(example_stage()).tolist(), rel=1e-15)
    assert all(v > 0.0 for v in data["peak_actuator_force_n"].values()) or axis == "y"


@pytest.mark.parametrize("options", [("--drive", "cor"), ("--drive", "hybrid"),
                                     ("--drive", "exact"),
                                     ("--drive", "hybrid", "--continuous", "--pole-hz", "30"),
                                     ("--drive", "cog", "--delay-samples", "1",
                                      "--nominal-model", "rigid")])
def test_symmetric_stage_steps_as_the_two_dof_stage(options: tuple[str, ...], symmetric: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """The contract: step --axis x's theta_y_urad is the 2-DOF peak_theta_error_urad."""
    six = _json(capsys, "step", "--stage", str(symmetric), "--axis", "x", *options)
    two = _json(capsys, "step", *options)
    assert six["peak_deviation"]["theta_y_urad"] == pytest.approx(
        two["peak_theta_error_urad"], rel=1e-9, abs=1e-9)
    assert six["pole_hz"] == two["pole_hz"] and six["sampled"] == two["sampled"]


@pytest.mark.parametrize("drive", ["cor", "cog", "hybrid", "exact"])
def test_symmetric_stage_frf_is_the_two_dof_frf(drive: str, symmetric: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    freq = ("--freq", "1", "13", "100", "1000")
    six = _json(capsys, "frf", "--stage", str(symmetric), "--drive", drive, *freq)
    two = _json(capsys, "frf", "--drive", drive, *freq)
    cor = _json(capsys, "frf", "--drive", "cor", *freq)
    for entry, g in (("x/f_x", "g11"), ("x/tau_y", "g12"), ("theta_y/f_x", "g21"),
                     ("theta_y/tau_y", "g22")):
        scale = max(max(two[g]["magnitude"]), max(cor[g]["magnitude"]))
        assert np.allclose(six[entry]["magnitude"], two[g]["magnitude"], rtol=1e-12,
                           atol=1e-12 * scale), entry


REFUSING = {"bode": ("--out", "{tmp}/b"), "reproduce": ("--out", "{tmp}/r"),
            "export": ("--out", "{tmp}/e"), "excitation": ("--out", "{tmp}/x"),
            "sweep": ("--out", "{tmp}/s.csv", "--vary", "cutoff=5:30:3"),
            "identify": ("--frf", "{tmp}/m.csv"), "tune": ("--frf", "{tmp}/m.csv")}


@pytest.mark.parametrize("command", [c for c in COMMANDS
                                     if c not in ("params", "frf", "step", "sweep", "estimate")])
def test_every_other_command_refuses_a_six_dof_stage_in_one_line(
        command: str, six: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    extra = [a.format(tmp=tmp_path) for a in REFUSING.get(command, ())]
    code, out, err = run(capsys, command, "--stage", str(six), *extra)
    assert_one_line_error(code, out, err, f"{command}: 6-DOF stages are not")
    assert not any(p.name in ("b", "r", "e", "x", "s.csv") for p in tmp_path.iterdir())


def test_identify_says_it_in_the_words_of_the_issue(six: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "identify", "--stage", str(six), "--frf", str(tmp_path / "m"))
    assert_one_line_error(code, out, err, "identify: 6-DOF stages are not identified yet")


@pytest.mark.parametrize(("argv", "words"), [
    (("step", "--stage", "{six}", "--drive", "cor", "--axis", "theta_y", "--step-um", "5"),
     ("--step-um", "--step-urad")),
    (("step", "--stage", "{six}", "--drive", "cor", "--step-urad", "5"), ("--step-urad",)),
    (("step", "--stage", "{six}", "--drive", "cor", "--axis", "phi"), ("--axis",)),
    (("step", "--stage", "{six}", "--lfx", "-0.03"), ("--lfx", "--point")),
    (("step", "--stage", "{six}", "--drive", "cor", "--point", "0,0,0"), ("--point",)),
    (("step", "--stage", "{six}", "--point", "0,0"), ("--point",)),
    (("step", "--stage", "{six}", "--drive", "cor", "--cutoff", "10"), ("--cutoff", "hybrid")),
    (("step", "--stage", "{six}", "--drive", "bogus"), ("--drive", "bogus")),
    (("step", "--stage", "{six}", "--drive", "hybrid", "--cutoff", "10,20"), ("--cutoff",)),
    (("step", "--stage", "{six}", "--drive", "hybrid", "--high", "up"), ("--high",)),
    (("step", "--stage", "{six}", "--drive", "cor", "--plant", "{two}"), ("--plant", "6-DOF")),
    (("step", "--drive", "cor", "--plant", "{six}"), ("--plant", "6-DOF --stage")),
    (("frf", "--stage", "{six}", "--drive", "cor", "--freq", "1", "--out", "{tmp}/f.mat"),
     ("--out",)),
    (("step", "--drive", "cor", "--axis", "theta_y"), ("--axis", "6-DOF")),
    (("step", "--drive", "cor", "--step-urad", "3"), ("--step-urad", "6-DOF")),
    (("step", "--drive", "hybrid", "--cutoff", "10,10,10"), ("--cutoff", "6-DOF")),
    (("bode", "--drive", "hybrid", "--cutoff", "10,10,10", "--out", "{tmp}/b"), ("--cutoff",)),
    (("step", "--point", "0,0,0"), ("--point", "6-DOF")),
    (("params", "--six-dof", "--stage", "{two}"), ("--six-dof", "--stage")),
])
def test_bad_six_dof_options_are_one_line(argv: tuple[str, ...], words: tuple[str, ...],
                                          six: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    two = tmp_path / "two.toml"
    code, _, err = run(capsys, "params", "--out", str(two))
    assert code == 0, err
    args = [a.format(six=six, tmp=tmp_path, two=two) for a in argv]
    code, out, err = run(capsys, *args)
    assert_one_line_error(code, out, err, *words)


def test_a_file_in_mm_is_refused_naming_the_key_or_read_with_force_units(
        six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = six.read_text()
    mm = six.with_name("mm.toml")
    mm.write_text(text.replace("cog_m = [0.003, -0.002, -0.051]", "cog_m = [3.0, -2.0, -51.0]"))
    assert mm.read_text() != text
    code, out, err = run(capsys, "params", "--stage", str(mm))
    assert_one_line_error(code, out, err, "mm.toml: [body] cog_m x = 3 m: is it in mm? 0.003 m",
                          "--force-units")
    code, out, err = run(capsys, "params", "--stage", str(mm), "--force-units", "--json")
    assert code == 0
    assert "warning: " in err and "cog_m z = -51 m: is it in mm? -0.051 m" in err


def test_too_few_sensors_are_refused_where_the_file_is_read(
        six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = six.read_text()
    head, *sensors = text.split("[[sensor]]")
    for name, body in (("none.toml", head), ("five.toml", "[[sensor]]".join([head, *sensors[:5]]))):
        path = six.with_name(name)
        path.write_text(body)
        for argv in (("params",), ("step", "--drive", "cog"), ("frf", "--actuator-plant",
                                                              "--freq", "10")):
            code, out, err = run(capsys, *argv, "--stage", str(path))
            assert_one_line_error(code, out, err, name, "[[sensor]]", "6 degrees of freedom")


@pytest.mark.parametrize("argv, words", [
    (("step", "--point", "0,0,-51"), ("--point 0,0,-51", "-51 m", "is it in mm? -0.051 m")),
    (("step", "--drive", "hybrid", "--low", "0,0,-40"), ("--low 0,0,-40", "is it in mm?")),
    (("sweep", "--vary", "cog_z=-60:-30:3", "--out", "s.csv"),
     ("--vary cog_z", "-60 m", "is it in mm? -0.06 m")),
    (("sweep", "--vary", "actuator.x1.z=-21:0:3", "--out", "s.csv"),
     ("--vary actuator.x1.z", "-21 m")),
])
def test_lengths_in_mm_on_the_command_line_are_refused(
        argv: tuple[str, ...], words: tuple[str, ...], six: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv, "--stage", str(six))
    assert_one_line_error(code, out, err, *words)
    assert not (tmp_path / "s.csv").exists()

"""``frf --actuator-plant``: the M×N actuator plant of a 6-DOF stage through the command line,
against python-control's frequency response of the stage's plant and against the task plant
it composes to."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import control
import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    HybridPointDrive,
    PointDrive,
    distribution,
    task_response,
)
from stagedecouple.experiment.frf import read_frf
from stagedecouple.model.rigid_body import RigidStage, Sensor
from stagedecouple.model.rigid_file import example_stage, rigid_stage_text
from test_cli import assert_one_line_error, run

FREQ = (0.7, 13.0, 61.8, 400.0)


def _with_angle_sensor() -> RigidStage:
    """The example stage with its second x sensor an angle sensor about z (still rank 6)."""
    st = example_stage()
    sensors = list(st.sensors)
    sensors[1] = Sensor("theta_z_a", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "rotation")
    return dataclasses.replace(st, sensors=tuple(sensors))


@pytest.fixture
def angled(tmp_path: Path) -> tuple[RigidStage, Path]:
    st = _with_angle_sensor()
    path = tmp_path / "six.toml"
    path.write_text(rigid_stage_text(st))
    return st, path


def _complex(data: dict, name: str) -> np.ndarray:
    e = data[name]
    return np.asarray(e["magnitude"]) * np.exp(1j * np.radians(e["phase_deg"]))


def test_json_is_the_plant_by_python_control(angled: tuple[RigidStage, Path],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    st, path = angled
    code, out, err = run(capsys, "frf", "--stage", str(path), "--actuator-plant", "--freq",
                         *map(str, FREQ), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["outputs"] == [s.name for s in st.sensors]
    assert data["inputs"] == [a.name for a in st.actuators]
    assert data["output_units"] == ["m", "rad", "m", "m", "m", "m"]
    assert data["input_units"] == ["N"] * len(st.actuators)
    assert data["frequency_hz"] == list(FREQ)
    p = st.plant()
    ref = control.StateSpace(p.A, p.B, p.C, p.D).frequency_response(
        2.0 * np.pi * np.asarray(FREQ))
    g = np.asarray(ref.magnitude) * np.exp(1j * np.asarray(ref.phase))  # [M, N, F]
    assert g.shape == (len(st.sensors), len(st.actuators), len(FREQ))
    names = [k for k in data if "/" in k]
    assert len(names) == g.shape[0] * g.shape[1]
    for i, o in enumerate(data["outputs"]):
        for j, a in enumerate(data["inputs"]):
            np.testing.assert_allclose(_complex(data, f"{o}/{a}"), g[i, j], rtol=1e-10)


@pytest.mark.parametrize("drive", [PointDrive("cog"), HybridPointDrive()])
def test_out_composes_to_the_task_plant(drive: PointDrive | HybridPointDrive,
                                        angled: tuple[RigidStage, Path], tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    st, path = angled
    csv = tmp_path / "act.csv"
    code, _, err = run(capsys, "frf", "--stage", str(path), "--actuator-plant", "--freq",
                       *map(str, FREQ), "--out", str(csv))
    assert code == 0, err
    frf = read_frf(csv)
    assert frf.outputs == tuple(s.name for s in st.sensors)
    assert frf.inputs == tuple(a.name for a in st.actuators)
    assert frf.output_units == ("m", "rad", "m", "m", "m", "m")
    assert frf.input_units == ("N",) * len(st.actuators)
    g = np.moveaxis(frf.response, -1, 0)                                  # [F, M, N]
    s = 2j * np.pi * frf.frequency_hz
    composed = st.pose_map() @ g @ distribution(st, drive, s)             # [F, 6, 6]
    want = task_response(st, drive, frf.frequency_hz, through_actuators=True).response
    np.testing.assert_allclose(np.moveaxis(composed, 0, -1), want, rtol=1e-10,
                               atol=1e-12 * np.abs(want).max())


def test_text_prints_every_entry_with_its_units(angled: tuple[RigidStage, Path],
                                                capsys: pytest.CaptureFixture[str]) -> None:
    st, path = angled
    code, out, err = run(capsys, "frf", "--stage", str(path), "--actuator-plant", "--freq",
                         "10")
    assert code == 0, err
    lines = out.splitlines()
    assert "m/N" in lines[0] and "rad/N" in lines[0]
    entries = [line.split()[1] for line in lines[2:]]
    assert entries == [f"{s.name}/{a.name}" for s in st.sensors for a in st.actuators]


@pytest.mark.parametrize("extra, word", [
    (("--drive", "cor"), "--drive"), (("--point", "0,0,0"), "--point"),
    (("--cutoff", "10"), "--cutoff"), (("--lfx", "0.01"), "--lfx")])
def test_a_drive_option_is_refused(extra: tuple[str, ...], word: str,
                                   angled: tuple[RigidStage, Path],
                                   capsys: pytest.CaptureFixture[str]) -> None:
    _, path = angled
    code, out, err = run(capsys, "frf", "--stage", str(path), "--actuator-plant", "--freq",
                         "10", *extra)
    assert_one_line_error(code, out, err, "--actuator-plant", word)


def test_a_two_dof_stage_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "frf", "--actuator-plant", "--freq", "10")
    assert_one_line_error(code, out, err, "--actuator-plant", "6-DOF")
    two = tmp_path / "two.toml"
    assert run(capsys, "params", "--out", str(two))[0] == 0
    capsys.readouterr()
    code, out, err = run(capsys, "frf", "--stage", str(two), "--actuator-plant", "--freq", "10")
    assert_one_line_error(code, out, err, "--actuator-plant", "6-DOF")


def test_a_fifo_or_malformed_stage_file_is_named_not_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "six.toml"
    os.mkfifo(fifo)  # reading it would block until a writer comes
    code, out, err = run(capsys, "frf", "--stage", str(fifo), "--actuator-plant", "--freq", "10")
    assert_one_line_error(code, out, err, "--stage", "FIFO")
    bad = tmp_path / "bad.toml"
    bad.write_text("[body]\nmass_kg = \n")
    code, out, err = run(capsys, "frf", "--stage", str(bad), "--actuator-plant", "--freq", "10")
    assert_one_line_error(code, out, err, "bad.toml", "malformed TOML")

"""The 6-DOF step's margins per loop, --out of the 6-DOF step and frf, and --plant for a
6-DOF stage, through the command line."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import PointDrive, distribution_system
from stagedecouple.experiment.frf import read_frf
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.stage_loop import axis_step, loop_outputs
from stagedecouple.loop.stage_margins import (
    plant_stage_loop,
    stage_disk_margins,
    stage_margins,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import (
    example_stage,
    load_rigid_stage,
    rigid_stage_text,
    symmetric_stage,
)
from test_cli import assert_one_line_error, run

AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")


@pytest.fixture
def six(tmp_path: Path) -> Path:
    path = tmp_path / "six.toml"
    path.write_text(rigid_stage_text(example_stage()))
    return path


@pytest.fixture
def heavy(tmp_path: Path) -> Path:
    """The example stage with a 20 % heavier fine stage: a true plant off the design."""
    text = rigid_stage_text(example_stage())
    assert "\nmass_kg = 5.3\n" in text
    path = tmp_path / "heavy.toml"
    path.write_text(text.replace("\nmass_kg = 5.3\n", "\nmass_kg = 6.36\n", 1))
    return path


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_step_prints_the_margins_per_loop(six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, "step", "--stage", str(six), "--drive", "cog", "--delay-samples", "1",
                 "--duration", "0.1")
    assert data["margins_others"] == "closed"
    assert set(data["margins"]) == set(AXES) == set(data["margins_sampled"])
    st = example_stage()
    t = distribution_system(st, PointDrive("cog"))
    ref = stage_margins(st, t, loop=LoopSettings(delay_samples=1))
    disk = stage_disk_margins(st, t, loop=LoopSettings(delay_samples=1))
    for axis in AXES:
        got = data["margins_sampled"][axis]
        assert got["disk_margin"] == pytest.approx(disk[axis].disk_margin, rel=1e-12)
        assert got["disk_phase_margin_deg"] <= got["phase_margin_deg"]
        assert got["phase_margin_deg"] == pytest.approx(ref[axis].phase_margin_deg, rel=1e-12)
        assert got["gain_crossover_hz"] == pytest.approx(ref[axis].gain_crossover_hz, rel=1e-12)
        # a delay of one sample costs 360 f_c / f_s degrees at the same crossover (±closing
        # the others moves it a little): the sampled margin is below the continuous one
        assert got["phase_margin_deg"] < data["margins"][axis]["phase_margin_deg"]
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cog", "--continuous",
                         "--duration", "0.1")
    assert code == 0, err
    lines = [line for line in out.splitlines() if line.startswith("margins ")]
    assert len(lines) == 6 and all(" Hz" in line and "PM " in line for line in lines)
    assert "margins_sampled" not in out  # a continuous loop has none, as in 2-DOF


def test_symmetric_stage_margins_are_the_two_dof_ones_under_the_exact_drive(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "sym.toml"
    path.write_text(rigid_stage_text(symmetric_stage(StageParameters())))
    six = _json(capsys, "step", "--stage", str(path), "--drive", "exact", "--duration", "0.1")
    two = _json(capsys, "step", "--drive", "exact", "--duration", "0.1")
    for key in ("margins", "margins_sampled"):
        # sampled, the ZOH plant under the Tustin distribution is not exactly decoupled:
        # closing theta_y moves the x loop a little (7e-7 of the phase margin)
        rel = 1e-9 if key == "margins" else 1e-5
        for axis in ("x", "theta_y"):
            for field in ("phase_margin_deg", "gain_crossover_hz", "gain_margin_db"):
                a, b = two[key][axis][field], six[key][axis][field]
                assert (b is None) if a is None else b == pytest.approx(a, rel=rel), field
        assert two[key]["x"]["gain_crossover_hz"] is not None


def test_step_out_writes_every_named_output(six: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    data = _json(capsys, "step", "--stage", str(six), "--drive", "hybrid", "--axis", "theta_x",
                 "--step-urad", "40", "--duration", "0.2", "--out", str(folder))
    manifest = json.loads((folder / ".stagedecouple-manifest.json").read_text())
    assert sorted(manifest["files"]) == ["step.csv", "step.png"]
    assert sorted(p.name for p in folder.iterdir()) == [".stagedecouple-manifest.json",
                                                        "step.csv", "step.png"]
    with (folder / "step.csv").open() as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    st = example_stage()
    units = {**{s.name: s.unit for s in (*st.sensors, *st.axes)},
             **{a.name: "n" for a in st.actuators}}
    expected = ["time_s"]
    for name in loop_outputs(st):
        base = name.removeprefix("e_").removesuffix("_pose")
        expected.append(f"{name}_{units.get(name, units.get(base))}")
    assert header == expected
    assert values.shape == (2001, len(expected))           # 0.2 s at 10 kHz
    col = {n: values[:, k] for k, n in enumerate(header)}
    # the printed peaks are the written signals' peaks
    assert np.abs(col["e_theta_z_rad"]).max() * 1e6 == pytest.approx(
        data["peak_deviation"]["theta_z_urad"], rel=1e-12)
    assert np.abs(col["z1_n"]).max() == pytest.approx(data["peak_actuator_force_n"]["z1"],
                                                      rel=1e-12)
    # the stepped axis settles on its 40 µrad, and e = ref − pose
    assert col["theta_x_pose_rad"][-1] == pytest.approx(40e-6, rel=1e-3)
    assert np.allclose(col["e_theta_x_rad"], 40e-6 - col["theta_x_pose_rad"], rtol=0,
                       atol=1e-18)
    # a re-run replaces its own untouched folder; an edited one only with --force
    code, _, err = run(capsys, "step", "--stage", str(six), "--drive", "cor", "--out",
                       str(folder), "--duration", "0.1")
    assert code == 0, err
    assert len((folder / "step.csv").read_bytes().splitlines()) == 1002
    with (folder / "step.csv").open("a") as f:
        f.write("edited\n")
    before = (folder / "step.csv").read_bytes()
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cor",
                         "--out", str(folder))
    assert_one_line_error(code, out, err, str(folder))
    assert (folder / "step.csv").read_bytes() == before
    code, _, err = run(capsys, "step", "--stage", str(six), "--drive", "cor", "--out",
                       str(folder), "--force", "--duration", "0.2")
    assert code == 0, err
    assert len((folder / "step.csv").read_bytes().splitlines()) == 2002
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "six.toml"]


def test_step_out_refused_before_any_work(six: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cor", "--out",
                         str(tmp_path / "step.csv"))
    assert_one_line_error(code, out, err, "--out", "folder")
    assert not (tmp_path / "step.csv").exists()


def test_frf_out_writes_every_entry(six: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "six_frf.csv"
    data = _json(capsys, "frf", "--stage", str(six), "--drive", "hybrid", "--freq", "1", "13",
                 "200", "--out", str(path))
    frf = read_frf(path)
    assert frf.outputs == AXES and frf.inputs == tuple(data["inputs"])
    assert frf.output_units == ("m", "m", "m", "rad", "rad", "rad")
    assert frf.input_units == ("N", "N", "N", "N·m", "N·m", "N·m")
    assert len(frf.entry_names) == 36
    for name in frf.entry_names:
        g = frf.entry(name)
        assert np.abs(g) == pytest.approx(data[name]["magnitude"], rel=1e-14)
        assert np.degrees(np.angle(g)) == pytest.approx(data[name]["phase_deg"], rel=1e-12,
                                                         abs=1e-12)
    assert "6-DOF stage" in path.read_text().splitlines()[2]
    # an existing file needs --force; the old one stays whole
    before = path.read_bytes()
    code, out, err = run(capsys, "frf", "--stage", str(six), "--drive", "cor", "--freq", "1",
                         "--out", str(path))
    assert_one_line_error(code, out, err, str(path))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [".stagedecouple-outputs.json",
                                                          "six.toml", "six_frf.csv"]
    code, _, err = run(capsys, "frf", "--stage", str(six), "--drive", "cor", "--freq", "1",
                       "--out", str(path), "--force")
    assert code == 0, err
    assert read_frf(path).frequency_hz.tolist() == [1.0]


def test_plant_runs_the_designed_loop_on_the_true_stage(six: Path, heavy: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    argv = ("step", "--stage", str(six), "--drive", "cog", "--axis", "x", "--duration", "0.2")
    nominal = _json(capsys, *argv)
    true = _json(capsys, *argv, "--plant", str(heavy))
    assert nominal["plant"] is None and true["plant"] == str(heavy)
    st, hv = example_stage(), load_rigid_stage(heavy)
    assert hv.mass_kg == pytest.approx(1.2 * st.mass_kg)
    t = distribution_system(st, PointDrive("cog"))
    ref = axis_step(plant_stage_loop(st, t, plant=hv), "x", 1e-4,
                    test=StepTest(duration_s=0.2))
    for key, value in ref["peak_deviation"].items():
        assert true["peak_deviation"][key] == pytest.approx(value, rel=1e-12)
        assert true["peak_deviation"][key] != pytest.approx(nominal["peak_deviation"][key],
                                                            rel=1e-6)
    # the heavier true stage has less loop gain above its suspension: x crosses over lower
    assert true["margins"]["x"]["gain_crossover_hz"] < nominal["margins"]["x"][
        "gain_crossover_hz"]
    # the drive shown is the one designed on --stage
    assert true["drive"] == nominal["drive"]


def test_a_plant_with_other_sensors_is_one_line(six: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    text = rigid_stage_text(example_stage())
    assert 'name = "z_c"' in text
    other = tmp_path / "other.toml"
    other.write_text(text.replace('name = "z_c"', 'name = "z_d"'))
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cor", "--plant",
                         str(other))
    assert_one_line_error(code, out, err, "--plant", "sensors", "z_d", "z_c")
    assert os.fspath(other) in err

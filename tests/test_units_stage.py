"""Heights of a stage file in the wrong unit (issue 24): refused naming the unit that fits,
read as they are with ``--force-units`` (a warning each); heights within ±1 m unchanged."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stagedecouple.errors import InputError
from stagedecouple.loop.design_file import load_design
from stagedecouple.model.effects import load_plant
from stagedecouple.model.parameters import HEIGHT_NAMES, StageParameters, load_stage
from test_cli import assert_one_line_error, run, stage_toml

TABLE_I = StageParameters()


@pytest.mark.parametrize("name", HEIGHT_NAMES)
@pytest.mark.parametrize("command", [("params",), ("step", "--drive", "cor"),
                                     ("frf", "--drive", "cor", "--freq", "10")])
def test_a_height_in_mm_is_refused_naming_mm_and_the_metres(
        name: str, command: tuple[str, ...], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    mm = 1e3 * getattr(TABLE_I, name)
    path = stage_toml(tmp_path / "stage.toml", **{name: mm})
    code, out, err = run(capsys, *command, "--stage", str(path))
    assert_one_line_error(code, out, err, f"{name} = {mm:g} m in {path} [stage]",
                          f"is it in mm? {mm * 1e-3:g} m", "--force-units")


def test_every_height_of_a_file_in_mm_is_named_in_the_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = stage_toml(tmp_path / "mm.toml",
                      **{name: 1e3 * getattr(TABLE_I, name) for name in HEIGHT_NAMES})
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert_one_line_error(code, out, err, *HEIGHT_NAMES)


def test_the_unit_that_fits_follows_the_size(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    for value, unit, metres in ((-51e3, "µm", -0.051), (-5.1e7, "nm", -0.051)):
        path = stage_toml(tmp_path / "stage.toml", L_g2=value)
        code, out, err = run(capsys, "params", "--stage", str(path))
        assert_one_line_error(code, out, err, f"is it in {unit}? {metres:g} m")
    path = stage_toml(tmp_path / "stage.toml", L_g2=-5e12)  # no unit explains it
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert_one_line_error(code, out, err, "beyond ±1 m of the CoR")


def test_a_cog_in_mm_above_the_cor_is_told_as_units_not_as_an_unstable_pitch(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """+51 m would make the pitch statically unstable; the unit is the message."""
    with pytest.raises(InputError, match="statically unstable"):
        TABLE_I.replace(L_g2=51.0)
    path = stage_toml(tmp_path / "stage.toml", L_g2=51)
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert_one_line_error(code, out, err, "is it in mm? 0.051 m")


@pytest.mark.parametrize("value", [1.0, -1.0, 0.999, -0.078])
def test_heights_within_one_metre_are_read_as_they_are(
        value: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = stage_toml(tmp_path / "stage.toml", L_fx2=value)
    code, out, err = run(capsys, "params", "--stage", str(path), "--json")
    assert code == 0 and err == "", err
    assert json.loads(out)["L_fx2"] == value


def test_force_units_reads_the_mm_file_as_it_is_with_a_warning_each(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    heights = {name: 1e3 * getattr(TABLE_I, name) for name in HEIGHT_NAMES}
    path = stage_toml(tmp_path / "mm.toml", **heights)
    code, out, err = run(capsys, "params", "--stage", str(path), "--force-units", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert {name: data[name] for name in HEIGHT_NAMES} == heights
    lines = err.splitlines()
    assert len(lines) == len(HEIGHT_NAMES)
    for line, name in zip(lines, HEIGHT_NAMES, strict=True):
        assert line.startswith(f"warning: {name} = ") and "is it in mm?" in line, line


def test_force_units_on_a_loop_command_and_plant_warns_once_a_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """step reads --stage once and --plant twice (stage, then [plant]); one warning a file."""
    stage = stage_toml(tmp_path / "stage.toml", L_g2=-51)
    plant = stage_toml(tmp_path / "plant.toml", L_m=-28)
    code, _, err = run(capsys, "step", "--drive", "cor", "--stage", str(stage), "--plant",
                       str(plant), "--duration", "0.05", "--force-units", "--json")
    warnings = [line for line in err.splitlines() if "is it in mm?" in line]
    assert code in (0, 1), err
    assert len(warnings) == 2 and str(stage) in warnings[0] + warnings[1], err
    code, out, err = run(capsys, "step", "--drive", "cor", "--plant", str(plant),
                         "--duration", "0.05")
    assert_one_line_error(code, out, err, "L_m = -28 m", str(plant))


def test_force_units_is_on_every_command_that_reads_a_stage_file(
        capsys: pytest.CaptureFixture[str]) -> None:
    from test_cli import COMMANDS

    for command in COMMANDS:
        code, out, _ = run(capsys, command, "--help")
        assert code == 0
        assert ("--force-units" in out) == ("--stage" in out or "--plant" in out), command


def test_the_library_refuses_unless_forced(tmp_path: Path) -> None:
    path = stage_toml(tmp_path / "stage.toml", L_g2=-51)
    for load in (load_stage, load_design, load_plant):
        with pytest.raises(InputError, match=r"L_g2 = -51 m in .*: is it in mm\? -0.051 m"):
            load(path)
    assert load_stage(path, force_units=True) == TABLE_I.replace(L_g2=-51.0)
    assert load_design(path, force_units=True).stage.L_g2 == -51.0
    assert load_plant(path, force_units=True)[0].L_g2 == -51.0

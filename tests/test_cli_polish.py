"""What a new user's tryout of the 6-DOF command line found: a hybrid cutoff past the sampled
loop's Nyquist frequency, help texts the tool contradicted, a 6-DOF file with a 2-DOF file's
tables, ``--out`` into a missing folder, step sizes with their units."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stagedecouple.drive.drives import parse_drive
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import example_stage, rigid_stage_text
from test_cli import assert_one_line_error, run


@pytest.fixture
def six(tmp_path: Path) -> Path:
    path = tmp_path / "six.toml"
    path.write_text(rigid_stage_text(example_stage()))
    return path


def test_a_cutoff_past_nyquist_is_what_the_sampled_loop_cannot_hold() -> None:
    """Why it is refused: Tustin maps the filter's pole near z = -1, a badly damped loop."""
    stage = StageParameters()
    past = closed_loop(stage, parse_drive(name="hybrid", cutoff_hz=1e5), loop=LoopSettings())
    below = closed_loop(stage, parse_drive(name="hybrid", cutoff_hz=4e3), loop=LoopSettings())
    assert past.stability().badly_damped or not past.stability().stable
    assert below.stability().stable and not below.stability().badly_damped


@pytest.mark.parametrize("cutoff, typed", [("1e5", "100000"), ("1e30", "1e+30"),
                                           ("5000", "5000"), ("10,10,6kHz", "10,10,6000")])
def test_six_dof_cutoff_at_or_past_nyquist_is_one_line(
        six: Path, cutoff: str, typed: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert_one_line_error(*run(capsys, "step", "--stage", str(six), "--drive", "hybrid",
                               "--cutoff", cutoff),
                          f"--cutoff {typed} Hz", "Nyquist frequency (5000 Hz)")


@pytest.mark.parametrize("argv, nyquist", [((), "5000"), (("--sample-rate", "1kHz"), "500")])
def test_two_dof_cutoff_past_nyquist_is_one_line(
        argv: tuple[str, ...], nyquist: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert_one_line_error(*run(capsys, "step", "--drive", "hybrid", "--cutoff", "1e5", *argv),
                          "--cutoff 100000 Hz", f"Nyquist frequency ({nyquist} Hz)")


def test_the_continuous_loop_takes_any_cutoff(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "step", "--drive", "hybrid", "--cutoff", "1e5", "--continuous",
                         "--duration", "0.05", "--json")
    assert code == 0, err
    assert json.loads(out)["sampled"] is False


def test_six_dof_step_text_prints_the_disk_margin(
        six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cog",
                         "--duration", "0.05")
    assert code == 0, err
    rows = [line for line in out.splitlines() if line.startswith("margins x ")]
    assert len(rows) == 1 and ", DM " in rows[0], out
    code, data, err = run(capsys, "step", "--stage", str(six), "--drive", "cog",
                          "--duration", "0.05", "--json")
    disk = json.loads(data)["margins"]["x"]["disk_margin"]
    assert f"DM {disk:.4g} at" in rows[0]


def test_help_says_what_the_tool_takes(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "step", "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "cor|cog|combined|hybrid|exact" in text
    assert "[body] for a 6-DOF stage" in text
    assert "--out DIR holds step.png and step.csv" in text
    assert "--out step.csv" not in text


@pytest.mark.parametrize("table", ["loop", "drive", "plant"])
def test_a_six_dof_file_with_a_two_dof_table_says_so(
        six: Path, table: str, capsys: pytest.CaptureFixture[str]) -> None:
    six.write_text(six.read_text() + f"\n[{table}]\nx = 1\n")
    assert_one_line_error(*run(capsys, "step", "--stage", str(six), "--drive", "cog"),
                          str(six), f"[{table}] is a 2-DOF stage file's table", "options")


@pytest.mark.parametrize("stage", [False, True])
def test_frf_out_into_a_missing_folder_makes_it(
        six: Path, tmp_path: Path, stage: bool, capsys: pytest.CaptureFixture[str]) -> None:
    """As ``--out DIR`` and sweep do: the missing folder is made, no temporary file left."""
    target = tmp_path / "nodir" / "deeper" / "f.csv"
    code, _, err = run(capsys, "frf", *(("--stage", str(six)) if stage else ()),
                       "--drive", "cog", "--freq", "1", "--out", str(target))
    assert code == 0, err
    assert target.is_file() and "1" in target.read_text()
    assert not [p for p in target.parent.iterdir() if p.name.endswith(".tmp")]


def test_frf_out_under_a_file_is_one_line(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "afile").write_text("mine")
    target = tmp_path / "afile" / "x" / "f.csv"
    assert_one_line_error(*run(capsys, "frf", "--drive", "cog", "--freq", "1", "--out",
                               str(target)), f"--out {target}")


def test_step_sizes_take_their_units(six: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cog", "--step-um",
                         "5mm", "--duration", "0.05", "--json")
    assert code == 0, err
    assert json.loads(out)["step_um"] == pytest.approx(5000.0)
    code, out, err = run(capsys, "step", "--stage", str(six), "--drive", "cog", "--axis",
                         "theta_y", "--step-urad", "0.02mrad", "--duration", "0.05", "--json")
    assert code == 0, err
    assert json.loads(out)["step_urad"] == pytest.approx(20.0)


def test_two_dof_step_in_mm_is_the_step_in_um(capsys: pytest.CaptureFixture[str]) -> None:
    runs = [run(capsys, "step", "--drive", "cog", "--step-um", um, "--duration", "0.05",
                "--json") for um in ("250", "0.25mm")]
    assert all(code == 0 for code, _, _ in runs)
    assert json.loads(runs[0][1]) == json.loads(runs[1][1])


@pytest.mark.parametrize("option, value", [("--step-um", "5xx"), ("--step-um", "5Hz"),
                                           ("--step-urad", "5mm")])
def test_a_step_size_in_no_known_unit_is_one_line(
        six: Path, option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    axis = "theta_y" if option == "--step-urad" else "x"
    assert_one_line_error(*run(capsys, "step", "--stage", str(six), "--drive", "cog", "--axis",
                               axis, option, value), f"{option} {value}")

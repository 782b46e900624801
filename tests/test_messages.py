"""Messages that are right and also say what to do (issue: the person at the screen)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.closed import closed_loop
from stagedecouple.model.parameters import StageParameters
from test_cli import assert_one_line_error
from test_cli_identify import run


@pytest.mark.parametrize("command", ["identify", "estimate"])
def test_a_spreadsheet_csv_names_its_delimiter(tmp_path: Path, command: str) -> None:
    path = tmp_path / "semicolon.csv"
    if command == "identify":
        path.write_text("# L_fx = 0.0\nfrequency_hz;g21_mag_db;g21_phase_deg\n1;-60;180\n")
        argv = ["identify", "--frf", str(path)]
    else:
        path.write_text("# sample_rate_hz = 4\n# period_samples = 2\n"
                        "time_s;experiment;r_fx;r_tau;f_x1;f_x2;tau_y;x_m;theta_y\n"
                        "0;1;1;0;1;0;0;1;1\n")
        argv = ["estimate", "--log", str(path), "--out", str(tmp_path / "frf.csv")]
    code, out, err = run(*argv)
    assert_one_line_error(code, out, err, f"{path}:", "separated by ';'", "comma-separated")


@pytest.mark.parametrize("name", ["ctl.c", "fig.png", "table.csv"])
def test_a_folder_option_given_a_file_name_is_refused(tmp_path: Path, name: str) -> None:
    out = tmp_path / name
    for argv in (["export", "--drive", "hybrid"], ["step", "--drive", "hybrid"]):
        code, stdout, err = run(*argv, "--out", str(out))
        assert_one_line_error(code, stdout, err, f"--out {out}", "writes a folder", name)
        assert not out.exists()


def test_measure_names_every_entry_in_its_coherence_summary(tmp_path: Path) -> None:
    out = tmp_path / "frf.csv"
    code, stdout, err = run("measure", "--lfx", "0", "--f-max", "100", "--resolution", "2",
                            "--periods", "2", "--out", str(out))
    assert code == 0, err
    said = next(line for line in err.splitlines() if "lowest coherence" in line)
    shown = next(line for line in stdout.splitlines() if line.startswith("lowest_coherence"))
    for entry in ("g11", "g12", "g21", "g22"):
        assert entry in said and entry in shown, (said, shown)
    # one value, one rounding: stderr and stdout print the same digits
    values = re.findall(r"g\d\d ([0-9.e+-]+)", said)
    assert values == re.findall(r"g\d\d ([0-9.e+-]+)", shown)


def test_a_closed_loop_reads_as_one_line() -> None:
    text = repr(closed_loop(StageParameters(), Hybrid()))
    assert "\n" not in text and len(text) < 200, text
    assert "hybrid" in text and "sampled at 10000 Hz" in text


@pytest.mark.parametrize("command", ["robust", "step"])
def test_a_pole_frequency_no_design_can_hold_is_refused_before_work(command: str) -> None:
    code, out, err = run(command, "--drive", "cor", "--pole-hz", "1.21e76")
    assert_one_line_error(code, out, err, "--pole-hz", "at most 1e+74")


def test_the_loop_rate_of_a_log_takes_a_unit_and_names_the_one_it_wants(tmp_path: Path) -> None:
    code, out, err = run("estimate", "--log", str(tmp_path / "log.csv"), "--out",
                         str(tmp_path / "frf.csv"), "--loop-rate", "10mm")
    assert_one_line_error(code, out, err, "--loop-rate 10mm", "a frequency, in Hz")
    code, out, err = run("estimate", "--log", str(tmp_path / "log.csv"), "--out",
                         str(tmp_path / "frf.csv"), "--loop-rate", "10kHz")
    assert_one_line_error(code, out, err, "log file not found")  # the unit was taken

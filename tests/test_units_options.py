"""Lengths, frequencies and rates on the command line (issue 24): a unit typed is converted
(``-51mm``, ``13.4Hz``, ``10kHz``, ``84.4rad/s``) or, of another dimension, refused; a height
beyond ±1 m is refused naming metres; a frequency that looks typed in rad/s, or a sample rate
that looks typed in kHz, is a one-line warning; lists take commas."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from conftest import SECOND_STAGE
from stagedecouple import _checks
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.model.plant import break_frequency_hz
from test_cli import assert_one_line_error, run, run_json

STEP = ("step", "--duration", "0.05")


def _step(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[dict, str]:
    return run_json(capsys, *STEP, *argv)


# --------------------------------------------------------------------------- heights


@pytest.mark.parametrize("argv", [
    ("step", "--lfx", "-51"),
    ("step", "--drive", "hybrid", "--low", "-33"),
    ("step", "--drive", "hybrid", "--high", "-51"),
    ("frf", "--lfx", "-51", "--freq", "10"),
    ("bode", "--out", "{tmp}/b", "--lfx", "0", "-51"),
    ("measure", "--lfx", "-51", "--f-max", "50"),
    ("identify", "--frf", "{tmp}/frf.csv", "--lfx", "-51"),
])
def test_a_height_beyond_one_metre_is_refused_naming_metres_and_the_unit_that_fits(
        argv: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    words = [a.format(tmp=tmp_path) for a in argv]
    option = next(a for a in words if a in ("--lfx", "--low", "--high"))
    typed = "-33" if "-33" in words else "-51"
    code, out, err = run(capsys, *words)
    assert_one_line_error(code, out, err, f"{option} {typed}", "metres", "±1 m",
                          f"is it in mm? {float(typed) * 1e-3:g} m")
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("typed", ["-33mm", "-0.033m", "-3.3cm", "-33000um", "-33000µm",
                                   "-3.3e7nm", "-33 mm"])
def test_a_height_with_its_unit_is_the_same_height_in_metres(
        typed: str, capsys: pytest.CaptureFixture[str]) -> None:
    want, _ = _step(capsys, "--lfx", "-0.033")
    got, err = _step(capsys, "--lfx", typed)
    assert err == ""
    assert got["drive"]["lfx_m"] == pytest.approx(-0.033, rel=1e-12)
    assert got["peak_theta_error_urad"] == pytest.approx(want["peak_theta_error_urad"],
                                                         rel=1e-9)
    hybrid, _ = _step(capsys, "--drive", "hybrid", "--high", typed)
    assert hybrid["drive"]["high_m"] == pytest.approx(-0.033, rel=1e-12)


@pytest.mark.parametrize(("option", "typed", "words"), [
    ("--lfx", "5Hz", ("--lfx 5Hz", "metres", "not a frequency")),
    ("--lfx", "5ft", ("--lfx 5ft", "metres", "'ft'")),
    ("--cutoff", "5mm", ("--cutoff 5mm", "Hz", "not a length")),
    ("--cutoff", "5furlong", ("--cutoff 5furlong", "Hz")),
    ("--pole-hz", "20m", ("--pole-hz 20m", "Hz", "not a length")),
    ("--sample-rate", "10km", ("--sample-rate 10km", "Hz", "not a length")),
])
def test_a_unit_of_another_dimension_is_refused_naming_the_unit_wanted(
        option: str, typed: str, words: tuple[str, ...],
        capsys: pytest.CaptureFixture[str]) -> None:
    drive = ("--lfx", "0") if option != "--lfx" and option != "--cutoff" else (
        ("--drive", "hybrid") if option == "--cutoff" else ())
    code, out, err = run(capsys, *STEP, *drive, option, typed)
    assert_one_line_error(code, out, err, *words)


# --------------------------------------------------------------------------- frequencies


@pytest.mark.parametrize(("option", "key"), [("--cutoff", None), ("--pole-hz", "pole_hz")])
def test_a_frequency_with_its_unit_is_the_same_frequency_in_hz(
        option: str, key: str | None, capsys: pytest.CaptureFixture[str]) -> None:
    want, _ = _step(capsys, "--drive", "hybrid", option, "16")
    for typed in ("16Hz", "16 Hz", "0.016kHz", f"{32 * math.pi!r}rad/s"):
        got, err = _step(capsys, "--drive", "hybrid", option, typed)
        assert "warning" not in err, err
        value = got["drive"]["cutoff_hz"] if key is None else got[key]
        assert value == pytest.approx(16.0, rel=1e-12)
        assert got["peak_theta_error_urad"] == pytest.approx(want["peak_theta_error_urad"],
                                                             rel=1e-9)


def _warnings(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("warning: ")]


@pytest.mark.parametrize("stage_file", [False, True])
@pytest.mark.parametrize("option", ["--cutoff", "--pole-hz"])
def test_two_pi_times_the_break_frequency_warns_naming_rad_per_s_and_changes_nothing(
        option: str, stage_file: bool, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The band is 2 % wide around 2π f_b, f_b the break frequency of the stage given."""
    stage: tuple[str, ...] = ()
    f_b = break_frequency_hz(StageParameters())
    if stage_file:
        save_stage(SECOND_STAGE, tmp_path / "second.toml")
        stage = ("--stage", str(tmp_path / "second.toml"))
        f_b = break_frequency_hz(SECOND_STAGE)
    typed = f"{2 * math.pi * f_b:.4g}"
    got, err = _step(capsys, *stage, "--drive", "hybrid", option, typed)
    lines = _warnings(err)
    assert len(lines) == 1, err
    assert f"{option} {float(typed):g} Hz" in lines[0] and "rad/s" in lines[0]
    assert f"{float(typed) / (2 * math.pi):.4g} Hz" in lines[0]
    plain, _ = _step(capsys, *stage, "--drive", "hybrid", option, f"{float(typed)}Hz")
    assert got == plain  # the value is used as given
    for off in (0.97, 1.03):  # outside the band: no warning
        _, err = _step(capsys, *stage, "--drive", "hybrid", option,
                       f"{2 * math.pi * f_b * off:.4g}")
        assert _warnings(err) == [], err


@pytest.mark.parametrize("value", ["1", "5", "10", "13.4", "16", "20", "30", "50", "100", "150",
                                   "200", "300", "1000"])
@pytest.mark.parametrize("option", ["--cutoff", "--pole-hz"])
def test_ordinary_frequencies_warn_of_nothing(option: str, value: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, *STEP, "--drive", "hybrid", option, value, "--json")
    assert code in (0, 1), err  # 1000 Hz poles on 10 kHz may be unstable: another matter
    assert not [line for line in _warnings(err) if "rad/s" in line], err


def test_two_pi_times_the_paper_pole_warns_on_pole_hz(capsys: pytest.CaptureFixture[str]) -> None:
    _, err = _step(capsys, "--drive", "cor", "--pole-hz", "125.7")
    lines = _warnings(err)
    assert len(lines) == 1 and "rad/s" in lines[0] and "20.01 Hz" in lines[0], err


def test_the_rule_is_two_percent_of_the_plausible_frequency() -> None:
    f = 13.437
    assert _checks.rad_per_s_doubt(2 * math.pi * f * 1.0199, [f]) is not None
    assert _checks.rad_per_s_doubt(2 * math.pi * f * 0.9801, [f]) is not None
    assert _checks.rad_per_s_doubt(2 * math.pi * f * 1.021, [f]) is None
    assert _checks.rad_per_s_doubt(f, [f]) is None


# --------------------------------------------------------------------------- sample rates


def test_a_sample_rate_under_100_hz_warns_naming_khz(capsys: pytest.CaptureFixture[str]) -> None:
    """10 Hz is below twice the 20 Hz poles: the warning says so, and the loop runs to the
    documented outcome of an unstable loop (exit 1), as any loop too slow for its poles."""
    code, out, err = run(capsys, *STEP, "--drive", "cor", "--sample-rate", "10", "--json")
    lines = _warnings(err)
    assert "--sample-rate 10 Hz: is it in kHz? 10000 Hz" in lines[0], err
    assert "twice the 20 Hz poles" in lines[0]
    assert code == 1 and json.loads(out)["stable"] is False
    code, _, err = run(capsys, *STEP, "--drive", "cor", "--sample-rate", "50", "--pole-hz", "5",
                       "--json")
    lines = _warnings(err)
    assert len(lines) == 1 and "is it in kHz? 50000 Hz" in lines[0] and "twice" not in lines[0]
    assert code == 0, err
    for rate in ("100", "1000", "10000"):
        _, _, err = run(capsys, *STEP, "--drive", "cor", "--sample-rate", rate, "--json")
        assert not [line for line in _warnings(err) if "kHz" in line], err


def test_a_stage_files_slow_sample_rate_warns_naming_the_file_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "design.toml"
    save_stage(SECOND_STAGE, path)
    path.write_text(path.read_text() + "\n[loop]\nsample_rate_hz = 50\npole_hz = 5\n")
    _, err = _step(capsys, "--stage", str(path), "--drive", "cor")
    lines = _warnings(err)
    assert len(lines) == 1 and "[loop] sample_rate_hz = 50" in lines[0] and "kHz" in lines[0]


def test_a_sample_rate_with_its_unit_is_the_same_rate(capsys: pytest.CaptureFixture[str]) -> None:
    want, _ = _step(capsys, "--drive", "cor", "--sample-rate", "5000")
    got, err = _step(capsys, "--drive", "cor", "--sample-rate", "5kHz")
    assert got == want and err == ""


# --------------------------------------------------------------------------- lists


def test_freq_takes_a_comma_list_as_it_takes_a_list(capsys: pytest.CaptureFixture[str]) -> None:
    spaced, _ = run_json(capsys, "frf", "--drive", "cor", "--freq", "1", "10", "100")
    repeated, _ = run_json(capsys, "frf", "--drive", "cor", "--freq", "1", "--freq", "10",
                           "--freq", "100")
    commas, _ = run_json(capsys, "frf", "--drive", "cor", "--freq", "1,10,100")
    units, _ = run_json(capsys, "frf", "--drive", "cor", "--freq", "1Hz,10", "0.1kHz")
    assert commas == spaced == repeated == units
    assert commas["frequency_hz"] == [1.0, 10.0, 100.0]


@pytest.mark.parametrize(("typed", "words"), [("1,10,abc", ("--freq", "'abc'")),
                                              ("1,5mm", ("--freq", "not a length")),
                                              ("1,0", ("--freq 0.0", "positive"))])
def test_a_bad_item_of_a_comma_list_is_named(typed: str, words: tuple[str, ...],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "frf", "--drive", "cor", "--freq", typed)
    assert_one_line_error(code, out, err, *words)


def test_bode_lists_take_commas(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spaced, _ = run_json(capsys, "bode", "--out", str(tmp_path / "a"), "--drive", "cor", "cog",
                         "--lfx", "0", "-0.02", "--points", "20")
    commas, _ = run_json(capsys, "bode", "--out", str(tmp_path / "b"), "--drive", "cor,cog",
                         "--lfx", "0,-20mm", "--points", "20")
    assert commas["drives"] == spaced["drives"] and len(commas["drives"]) == 4


def test_repeated_options_take_comma_lists(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ("robust", "--lfx", "-0.03", "--tolerance", "0", "--payload-shift", "0",
            "--samples", "4", "--json")
    code, out, err = run(capsys, *argv, "--tol", "L_g2=0.1,K_y=0.05")
    assert code == 0, err
    code, twice, err = run(capsys, *argv, "--tol", "L_g2=0.1", "--tol", "K_y=0.05")
    assert json.loads(out) == json.loads(twice)
    assert json.loads(out)["uncertainty"]["relative"] == {"L_g2": 0.1, "K_y": 0.05}


@pytest.mark.parametrize(("typed", "unit", "metres"), [("-51", "mm", -0.051),
                                                       ("51000", "um", 0.051)])
def test_the_height_refused_says_how_to_write_it_and_that_works(
        typed: str, unit: str, metres: float, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, *STEP, "--lfx", typed)
    assert_one_line_error(code, out, err, f"(write {metres:g} or {typed}{unit})")
    written, _ = _step(capsys, "--lfx", f"{typed}{unit}")
    assert written["drive"]["lfx_m"] == pytest.approx(metres, rel=1e-12)

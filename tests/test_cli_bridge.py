"""``stagedecouple excitation``, ``estimate`` and ``measure --log-out`` (issue 12, items 1-2).

The virtual stage stands in for a real one: ``measure --log-out`` writes the records a
target would log; ``estimate`` on them must give ``measure``'s FRF, and every way a log
can be wrong is one line naming the file and the line, column or variable.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat, savemat

from stagedecouple.experiment.frf import read_frf
from stagedecouple.experiment.measurement import MeasurementSettings
from test_cli import assert_one_line_error
from test_cli_identify import run

BAND = ("--f-max", "50", "--resolution", "5", "--periods", "2")
"""2000 samples a period, 10 lines."""


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bridge")
    paths = {"frf": folder / "measured.csv", "log": folder / "log.csv",
             "mat": folder / "log.mat", "folder": folder}
    code, _, err = run("measure", "--lfx", "-0.033", *BAND, "--out", str(paths["frf"]),
                       "--log-out", str(paths["log"]))
    assert code == 0, err
    code, _, err = run("measure", "--lfx", "-0.033", *BAND, "--log-out", str(paths["mat"]))
    assert code == 0, err
    return paths


@pytest.mark.parametrize("log", ["log", "mat"])
def test_estimate_reproduces_measure(measured: dict[str, Path], log: str) -> None:
    out = measured["folder"] / f"estimated-{log}.csv"
    code, stdout, err = run("estimate", "--log", str(measured[log]), "--out", str(out),
                            "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["lines"] == 10 and summary["periods_averaged"] == [2, 2]
    want, got = read_frf(measured["frf"]), read_frf(out)
    assert np.array_equal(got.frequency_hz, want.frequency_hz)
    assert np.max(np.abs(got.response - want.response) / np.abs(want.response)) <= 1e-10
    assert got.coherence is not None and want.coherence is not None
    assert np.max(np.abs(got.coherence - want.coherence)) <= 1e-10
    assert got.L_fx == want.L_fx == -0.033 and got.sample_rate_hz == 10e3


def test_estimate_writes_a_mat_frf(measured: dict[str, Path], tmp_path: Path) -> None:
    code, _, err = run("estimate", "--log", str(measured["log"]), "--out",
                       str(tmp_path / "frf.mat"))
    assert code == 0, err
    assert read_frf(tmp_path / "frf.mat").response.tobytes() == read_frf(
        measured["frf"]).response.tobytes()


def test_the_log_has_the_documented_format(measured: dict[str, Path]) -> None:
    lines = measured["log"].read_text().splitlines()
    assert lines[:3] == ["# sample_rate_hz = 10000.0", "# period_samples = 2000",
                         "# L_fx = -0.033"]
    header = next(line for line in lines if not line.startswith("#"))
    assert header == "time_s,experiment,r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y"
    assert len(lines) - lines.index(header) - 1 == 2 * 3 * 2000  # 2 experiments, 3 periods
    mat = loadmat(measured["mat"])
    assert mat["x_m"].shape == (12000, 1) and float(mat["period_samples"][0, 0]) == 2000


def test_excitation_writes_the_signals_measure_uses(measured: dict[str, Path],
                                                    tmp_path: Path) -> None:
    code, stdout, err = run("excitation", *BAND, "--out", str(tmp_path / "exc"), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["period_samples"] == 2000 and summary["periods"] == 3
    names = sorted(p.name for p in (tmp_path / "exc").iterdir())
    assert names == [".stagedecouple-manifest.json", "excitation.csv", "excitation.mat",
                     "excitation.toml"]
    table = np.loadtxt(tmp_path / "exc" / "excitation.csv", delimiter=",", comments="#",
                       skiprows=5)
    log = np.loadtxt(measured["log"], delimiter=",", comments="#", skiprows=6)
    assert np.array_equal(table, log[:, :4])  # time_s, experiment, r_fx, r_tau: bit for bit
    cfg = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=2)
    (r_fx, _), (_, r_tau) = cfg.excitations()
    assert np.array_equal(table[table[:, 1] == 1, 2], r_fx)
    assert np.array_equal(table[table[:, 1] == 2, 3], r_tau)
    # a re-run replaces its own folder; an edited one needs --force, and is replaced whole
    code, out, err = run("excitation", *BAND, "--out", str(tmp_path / "exc"))
    assert code == 0, err
    (tmp_path / "exc" / "excitation.toml").write_text("# edited\n")
    code, out, err = run("excitation", *BAND, "--out", str(tmp_path / "exc"))
    assert_one_line_error(code, out, err, "excitation.toml", "--force")
    code, _, err = run("excitation", *BAND, "--seed", "3", "--out", str(tmp_path / "exc"),
                       "--force")
    assert code == 0, err
    (tmp_path / "exc" / "mine.txt").write_text("not the tool's")
    code, out, err = run("excitation", *BAND, "--out", str(tmp_path / "exc"), "--force")
    assert_one_line_error(code, out, err, "mine.txt")


def test_excitation_options_are_measure_options(tmp_path: Path) -> None:
    code, _, err = run("excitation", "--f-max", "6000", "--out", str(tmp_path / "e"))
    assert_one_line_error(code, "", err, "--f-max", "Nyquist")
    code, _, err = run("excitation", "--resolution", "0.3", "--out", str(tmp_path / "e"))
    assert_one_line_error(code, "", err, "--resolution")
    code, _, err = run("excitation", *BAND, "--sample-rate", "5000", "--force-rms", "2",
                       "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    head = (tmp_path / "e" / "excitation.csv").read_text().splitlines()[:2]
    assert head == ["# sample_rate_hz = 5000.0", "# period_samples = 1000"]


def test_excitation_and_measure_bound_the_experiment_before_any_array(tmp_path: Path) -> None:
    """A fine resolution is refused by line count and by memory, one line, before any work
    (it once reached np.arange of 1e12 lines in excitation: a MemoryError traceback)."""
    for command in (("excitation", "--out", "e"), ("measure", "--lfx", "0", "--out", "m.csv")):
        *argv, target = command
        code, out, err = run(*argv, str(tmp_path / target), "--resolution", "1e-9")
        assert_one_line_error(code, out, err, "--resolution", "lines")
        code, out, err = run(*argv, str(tmp_path / target), "--resolution", "0.001",
                             "--f-max", "5")
        assert_one_line_error(code, out, err, "--resolution", "memory")
    assert list(tmp_path.iterdir()) == []


def test_estimate_and_log_out_take_their_format_from_the_extension(tmp_path: Path) -> None:
    code, out, err = run("estimate", "--log", str(tmp_path / "log.csv"),
                         "--out", str(tmp_path / "f.xlsx"))
    assert_one_line_error(code, out, err, "--out", ".xlsx", ".csv, .mat")
    code, out, err = run("measure", "--lfx", "0", *BAND, "--log-out", str(tmp_path / "l.xlsx"))
    assert_one_line_error(code, out, err, "--log-out", ".xlsx", ".csv, .mat")
    assert list(tmp_path.iterdir()) == []


def test_a_multisine_period_is_bounded() -> None:
    from stagedecouple.errors import InputError
    from stagedecouple.experiment.excitation import MAX_PERIOD_SAMPLES, Multisine

    with pytest.raises(InputError, match="samples a period"):
        Multisine(f_min_hz=0.5, f_max_hz=1.0, resolution_hz=1e-9)
    assert Multisine(f_min_hz=0.5, f_max_hz=1.0,
                     resolution_hz=1e4 / MAX_PERIOD_SAMPLES).lines.size == 501


def test_measure_needs_an_output(tmp_path: Path) -> None:
    code, out, err = run("measure", "--lfx", "0", *BAND)
    assert_one_line_error(code, out, err, "--out", "--log-out")


def test_log_lfx_contradicted_only_with_force_lfx(measured: dict[str, Path],
                                                  tmp_path: Path) -> None:
    out = tmp_path / "frf.csv"
    code, stdout, err = run("estimate", "--log", str(measured["log"]), "--lfx", "0",
                            "--out", str(out))
    assert_one_line_error(code, stdout, err, "--lfx", "contradicts", "--force-lfx")
    code, _, err = run("estimate", "--log", str(measured["log"]), "--lfx", "0", "--force-lfx",
                       "--out", str(out))
    assert code == 0, err
    assert read_frf(out).L_fx == 0.0


def edited_log(measured: dict[str, Path], tmp_path: Path, edit: object) -> Path:
    """The measured CSV log with ``edit(lines)`` applied to its list of lines."""
    lines = measured["log"].read_text().splitlines()
    edit(lines)  # type: ignore[operator]
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _set_cell(lines: list[str], line: int, column: int, value: str) -> None:
    cells = lines[line - 1].split(",")
    cells[column] = value
    lines[line - 1] = ",".join(cells)


HEADER = 6  # the header's line number in measure's log (5 comment lines)
FIRST = HEADER + 1


def _drop_experiment_2(lines: list[str]) -> None:
    del lines[FIRST - 1 + 6000:]


def _short_period(lines: list[str]) -> None:
    del lines[FIRST - 1 + 5990: FIRST - 1 + 6000]


def _clip_x(lines: list[str]) -> None:
    values = [float(lines[k].split(",")[7]) for k in range(FIRST - 1, FIRST - 1 + 6000)]
    top = sorted(values)[-300]
    for k in range(FIRST - 1, FIRST - 1 + 6000):
        if float(lines[k].split(",")[7]) > top:
            _set_cell(lines, k + 1, 7, repr(top))


def _constant_theta(lines: list[str]) -> None:
    for k in range(FIRST - 1 + 6000, FIRST - 1 + 12000):
        _set_cell(lines, k + 1, 8, "0.0")


BAD_LOGS = [
    ("missing column", lambda ls: ls.__setitem__(HEADER - 1, ls[HEADER - 1].replace(
        "theta_y", "theta")), ("bad.csv:6", "missing column theta_y", "'theta'")),
    ("no experiment 2", _drop_experiment_2, ("bad.csv", "no rows of experiment 2")),
    ("partial period", _short_period, ("bad.csv", "experiment 1", "5990 samples",
                                       "whole number of periods")),
    ("wrong rate", lambda ls: ls.__setitem__(0, "# sample_rate_hz = 5000"),
     ("bad.csv:8", "time_s", "sample rate disagrees")),
    ("lost sample", lambda ls: ls.__delitem__(FIRST + 100),
     ("bad.csv:108", "time_s", "lost sample")),
    ("clipped", _clip_x, ("bad.csv", "column x_m is clipped", "experiment 1", "lines 7-6006")),
    ("constant", _constant_theta, ("bad.csv", "column theta_y is constant", "experiment 2")),
    ("bad cell", lambda ls: _set_cell(ls, 50, 5, "abc"), ("bad.csv:50", "f_x2", "'abc'")),
    ("bad experiment", lambda ls: _set_cell(ls, 60, 1, "3"), ("bad.csv:60", "experiment",
                                                               "3.0")),
    ("no period", lambda ls: ls.__delitem__(1), ("bad.csv", "period_samples")),
    ("misspelt key", lambda ls: ls.__setitem__(1, "# period_sample = 2000"),
     ("bad.csv:2", "'period_sample'", "period_samples")),
]


@pytest.mark.parametrize(("edit", "words"), [(e, w) for _, e, w in BAD_LOGS],
                         ids=[name for name, _, _ in BAD_LOGS])
def test_a_bad_log_is_one_line_naming_file_and_place(
    measured: dict[str, Path], tmp_path: Path, edit: object, words: tuple[str, ...]
) -> None:
    path = edited_log(measured, tmp_path, edit)
    code, out, err = run("estimate", "--log", str(path), "--out", str(tmp_path / "f.csv"))
    assert_one_line_error(code, out, err, *words)
    assert not (tmp_path / "f.csv").exists()


def test_a_bad_mat_log(measured: dict[str, Path], tmp_path: Path) -> None:
    variables = {k: v for k, v in loadmat(measured["mat"]).items() if not k.startswith("__")}
    del variables["tau_y"]
    savemat(tmp_path / "bad.mat", variables)
    code, out, err = run("estimate", "--log", str(tmp_path / "bad.mat"), "--out",
                         str(tmp_path / "f.csv"))
    assert_one_line_error(code, out, err, "bad.mat", "missing column tau_y")
    (tmp_path / "junk.mat").write_bytes(b"MATLAB 5.0 but not really")
    code, out, err = run("estimate", "--log", str(tmp_path / "junk.mat"), "--out",
                         str(tmp_path / "f.csv"))
    assert_one_line_error(code, out, err, "junk.mat", "cannot read MATLAB file")


def test_skip_periods(measured: dict[str, Path], tmp_path: Path) -> None:
    code, out, err = run("estimate", "--log", str(measured["log"]), "--skip-periods", "3",
                         "--out", str(tmp_path / "f.csv"))
    assert_one_line_error(code, out, err, "--skip-periods 3", "no period")
    code, out, err = run("estimate", "--log", str(measured["log"]), "--skip-periods", "-1",
                         "--out", str(tmp_path / "f.csv"))
    assert_one_line_error(code, out, err, "--skip-periods")
    code, out, err = run("estimate", "--log", str(measured["log"]), "--skip-periods", "2",
                         "--out", str(tmp_path / "f.csv"), "--json")
    assert code == 0, err
    assert json.loads(out)["periods_averaged"] == [1, 1]


# ------------------------------------------------ excitation sized to the stage (issue 21)

SIZED = ("--f-max", "100", "--resolution", "2", "--periods", "2", "--max-force", "5")
"""5000 samples a period, 50 lines, sized to 5 N a motor."""


def csv_signals(path: Path, skip: int) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", comments="#", skiprows=skip)


def test_a_sized_excitation_is_the_one_measure_adds(tmp_path: Path) -> None:
    code, stdout, err = run("excitation", *SIZED, "--drive", "hybrid", "--lines", "odd-odd",
                            "--out", str(tmp_path / "exc"), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    code, out, err = run("measure", *SIZED, "--drive", "hybrid", "--lines", "odd-odd",
                         "--log-out", str(tmp_path / "log.csv"), "--json")
    assert code == 0, err
    measured = json.loads(out)
    table = csv_signals(tmp_path / "exc" / "excitation.csv", 5)
    log = csv_signals(tmp_path / "log.csv", 5)
    assert np.array_equal(table, log[:, :4])  # bit for bit
    for key in ("rms", "crest_factor", "limited_by", "predicted_peaks", "line_set"):
        assert summary[key] == measured[key]
    # the model's peaks at the sized RMS are the limit; the noisy record's are within noise
    assert max(summary["predicted_peaks"]["r_fx"][m] for m in ("f_x1", "f_x2")) == (
        pytest.approx(5.0, rel=1e-9))
    assert np.abs(log[:, 4:6]).max() == pytest.approx(5.0, rel=1e-2)
    # the crest factor is that of the signal written; RMS as reported
    for j, column in ((1, "r_fx"), (2, "r_tau")):
        signal = table[table[:, 1] == j, 2 if j == 1 else 3][:5000]
        rms = float(np.sqrt(np.mean(signal**2)))
        assert rms == pytest.approx(summary["rms"][column], rel=1e-12)
        assert np.abs(signal).max() / rms == pytest.approx(summary["crest_factor"][column],
                                                           rel=1e-12)
    spec = tomllib.loads((tmp_path / "exc" / "excitation.toml").read_text())
    assert spec["excitation"]["line_set"] == "odd-odd"
    assert spec["sizing"]["limits"] == {"force_n": 5.0}
    assert spec["sizing"]["experiment_1"]["limited_by"] == summary["limited_by"]["r_fx"]
    assert spec["experiment_1"]["crest_factor"] == summary["crest_factor"]["r_fx"]
    assert all(k % 4 == 1 for k in spec["experiment_1"]["lines"])
    assert all(k % 2 == 0 for k in spec["detection"]["even_lines"])
    assert all(k % 4 == 3 for k in spec["detection"]["odd_lines"])


def test_a_given_rms_is_checked_against_the_limits(tmp_path: Path) -> None:
    code, stdout, err = run("excitation", *SIZED, "--lfx", "0", "--out", str(tmp_path / "a"),
                            "--json")
    assert code == 0, err
    allowed = json.loads(stdout)["rms"]
    below = f"{0.5 * allowed['r_fx']:.6g}"
    code, stdout, err = run("excitation", *SIZED, "--lfx", "0", "--force-rms", below,
                            "--out", str(tmp_path / "b"), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["rms"] == {"r_fx": float(below), "r_tau": allowed["r_tau"]}
    above = f"{1.01 * allowed['r_fx']:.6g}"
    code, out, err = run("excitation", *SIZED, "--lfx", "0", "--force-rms", above,
                         "--out", str(tmp_path / "c"))
    assert_one_line_error(code, out, err, f"--force-rms {above}", "--max-force 5",
                          f"at most {allowed['r_fx']:.4g} N RMS")
    code, out, err = run("measure", *SIZED, "--lfx", "0", "--force-rms", above,
                         "--out", str(tmp_path / "c.csv"))
    assert_one_line_error(code, out, err, f"--force-rms {above}", "--max-force 5")
    assert not (tmp_path / "c").exists() and not (tmp_path / "c.csv").exists()


def test_sizing_needs_a_drive_and_checks_its_options(tmp_path: Path) -> None:
    code, out, err = run("excitation", *SIZED, "--out", str(tmp_path / "e"))
    assert_one_line_error(code, out, err, "--max-force", "--drive or --lfx")
    for option in ("--max-force", "--max-torque", "--max-x", "--max-theta"):
        code, out, err = run("excitation", "--lfx", "0", option, "-1", "--out",
                             str(tmp_path / "e"))
        assert_one_line_error(code, out, err, option)
    code, out, err = run("excitation", "--lines", "even", "--out", str(tmp_path / "e"))
    assert code == 2 and "--lines" in err and "Traceback" not in err
    assert not (tmp_path / "e").exists()


def test_without_limits_the_excitation_is_the_default_one(tmp_path: Path) -> None:
    """1 N and 1 N·m RMS, every line, the crest factor minimized; --phases random is the
    excitation of before (seeded random phases)."""
    code, stdout, err = run("excitation", *BAND, "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["rms"] == {"r_fx": 1.0, "r_tau": 1.0} and summary["limited_by"] is None
    code, stdout, err = run("excitation", *BAND, "--phases", "random", "--out",
                            str(tmp_path / "r"), "--json")
    assert code == 0, err
    random = json.loads(stdout)
    assert random["crest_factor"]["r_fx"] > summary["crest_factor"]["r_fx"]
    table = csv_signals(tmp_path / "r" / "excitation.csv", 5)
    cfg = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=2, phases="random")
    assert np.array_equal(table[table[:, 1] == 1, 2], cfg.excitations()[0][0])


def test_sizing_on_an_unstable_loop_is_exit_1(tmp_path: Path) -> None:
    for command, target in (("excitation", "e"), ("measure", "m.csv")):
        code, _, err = run(command, *SIZED, "--lfx", "1", "--out", str(tmp_path / target))
        assert code == 1, (code, err)
        assert "cannot size the excitation: the closed loop is UNSTABLE" in err
        assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []

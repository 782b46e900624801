"""Reading the logs real targets write (issue 21, item 5).

A field test of ``estimate --log`` on target logs found four things the README promised
or a target needs: extra text columns (``mode`` = run), ``time_s`` since boot in float32,
logs that start or stop mid-period (``--trim``), MATLAB 7.3 files. Each is read here the
way a target writes it, and must give the records (or the FRF) of the log it came from;
every broken log is still one line naming the file and the place.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from stagedecouple.drive.drives import FixedHeight
from stagedecouple.errors import InputError
from stagedecouple.experiment.estimate import estimate_frf
from stagedecouple.experiment.logs import (
    LOG_SIGNALS,
    ExperimentLog,
    check_time,
    load_log,
    log_mat_variables,
    read_log,
    write_log,
)
from stagedecouple.experiment.measurement import (
    MeasurementSettings,
    noiseless,
    run_experiment,
    sampled_model_frf,
)
from stagedecouple.model.parameters import StageParameters
from test_cli import assert_one_line_error
from test_cli_identify import run

SMALL = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=2)
"""2000 samples a period at 10 kHz, 3 periods an experiment."""
BOOT_S = 12345.678
"""A time since boot: float32 rounds it to 2**-10 s (0.98 ms, 9.8 sample periods at 10 kHz)."""


@pytest.fixture(scope="module")
def log() -> ExperimentLog:
    return run_experiment(StageParameters(), FixedHeight(-0.033), settings=SMALL)


def write_csv(path: Path, log: ExperimentLog, columns: Mapping[str, Sequence[str]] | None = None,
              time: Callable[[np.ndarray], Sequence[str]] | None = None,
              order: Sequence[str] | None = None, rows: Mapping[int, slice] | None = None,
              ) -> Path:
    """A CSV log as a target writes it: ``time(n)`` the time_s cells of an experiment's
    samples ``n`` (default ``repr(n / rate)``), extra ``columns`` of text, the columns in
    ``order``, each experiment cut to ``rows[j]``."""
    cells: dict[str, list[str]] = {name: [] for name in ("time_s", "experiment", *LOG_SIGNALS)}
    for j in (1, 2):
        n = np.arange(log.records[j - 1].shape[1])[(rows or {}).get(j, slice(None))]
        stamps = time(n) if time else [repr(v) for v in (n / log.sample_rate_hz).tolist()]
        cells["time_s"].extend(stamps)
        cells["experiment"].extend([str(j)] * n.size)
        for name in LOG_SIGNALS:
            cells[name].extend(repr(v) for v in log.signal(j, name)[n].tolist())
    for name, values in (columns or {}).items():
        cells[name] = list(values)
    names = list(order or cells)
    head = [f"# sample_rate_hz = {log.sample_rate_hz!r}",
            f"# period_samples = {log.period_samples}", "# L_fx = -0.033", ",".join(names)]
    body = [",".join(row) for row in zip(*(cells[name] for name in names), strict=True)]
    path.write_text("\n".join(head + body) + "\n")
    return path


def float32_since_boot(rate: float, digits: str = "repr") -> Callable[[np.ndarray], list[str]]:
    """time_s cells of a float32 clock since boot: ``repr`` of the float32 (shortest digits)
    or ``%.9g`` of it (a C target's printf)."""
    def stamps(n: np.ndarray) -> list[str]:
        t = (BOOT_S + n / rate).astype(np.float32)
        if digits == "repr":
            return [str(v) for v in t]
        return [f"{float(v):.9g}" for v in t]
    return stamps


def assert_same_records(got: ExperimentLog, want: ExperimentLog) -> None:
    for j in (0, 1):
        assert np.array_equal(got.records[j], want.records[j])
    assert got.sample_rate_hz == want.sample_rate_hz and got.L_fx == want.L_fx


# --------------------------------------------------------------------------- extra columns


def test_text_columns_are_ignored_in_any_order(log: ExperimentLog, tmp_path: Path) -> None:
    rows = 2 * log.records[0].shape[1]
    extra = {"mode": ["run"] * rows, "note": [""] * (rows - 1) + ["stopped; saved"],
             "state": ["nan", "inf", "x"] * (rows // 3)}
    order = ["mode", "theta_y", "x_m", "note", "experiment", "r_tau", "time_s", "r_fx",
             "tau_y", "state", "f_x2", "f_x1"]
    path = write_csv(tmp_path / "log.csv", log, extra, order=order)
    assert_same_records(read_log(path), log)


def test_a_bad_cell_in_a_required_column_is_still_refused(log: ExperimentLog,
                                                          tmp_path: Path) -> None:
    rows = 2 * log.records[0].shape[1]
    path = write_csv(tmp_path / "log.csv", log, {"mode": ["run"] * rows})
    lines = path.read_text().splitlines()
    cells = lines[100].split(",")
    cells[7] = "run"  # x_m, line 101
    lines[100] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"log.csv:101: column x_m: 'run' is not a number"):
        read_log(path)
    lines[100] = lines[100] + ",one cell too many"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"log.csv:101: 11 cells, but the header has 10"):
        read_log(path)


def test_blank_lines_hash_marks_and_non_finite_numbers(log: ExperimentLog,
                                                       tmp_path: Path) -> None:
    rows = 2 * log.records[0].shape[1]
    path = write_csv(tmp_path / "log.csv", log, {"tag": ["#1"] * rows})  # '#' in a text cell
    lines = path.read_text().splitlines()
    lines[2000:2000] = ["", "   "]  # blank lines are skipped; the line numbers stay the file's
    path.write_text("\n".join(lines) + "\n")
    assert_same_records(read_log(path), log)
    cells = lines[4999].split(",")
    cells[8] = "nan"  # theta_y on line 5000
    lines[4999] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"log.csv:5000: column theta_y: nan is not a finite"):
        read_log(path)
    lines[5000] = "# a note"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"log.csv:5001: comment lines must come before the "
                                         r"header \(line 4\)"):
        read_log(path)


# --------------------------------------------------------------------------- time_s


@pytest.mark.parametrize("rate", [5e3, 10e3, 20e3])
@pytest.mark.parametrize("digits", ["repr", "%.9g"])
def test_float32_time_since_boot_is_read(log: ExperimentLog, tmp_path: Path, rate: float,
                                         digits: str) -> None:
    at_rate = ExperimentLog(rate, log.period_samples, log.records, L_fx=log.L_fx)
    path = write_csv(tmp_path / "log.csv", at_rate, time=float32_since_boot(rate, digits))
    assert_same_records(read_log(path), at_rate)


@pytest.mark.parametrize("rate", [5e3, 20e3])
def test_a_lost_sample_in_float32_time_is_refused_near_its_line(
        log: ExperimentLog, tmp_path: Path, rate: float) -> None:
    """The float32 steps are 0 or 0.98 ms, yet a lost sample (one step of 2 periods) is
    found: averaged over windows, time_s jumps by one period there."""
    at_rate = ExperimentLog(rate, log.period_samples, log.records, L_fx=log.L_fx)
    path = write_csv(tmp_path / "log.csv", at_rate, time=float32_since_boot(rate))
    lines = path.read_text().splitlines()
    del lines[3000]  # sample 2996 of experiment 1; the next sample is line 3001
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="lost sample") as err:
        read_log(path)
    line = int(str(err.value).split(":")[1])
    quantum = float(np.spacing(np.float32(BOOT_S))) * rate  # samples one float32 step spans
    assert abs(line - 3001) <= quantum, err.value  # as near as the clock can tell


def test_a_lost_sample_in_double_time_since_boot_is_named_exactly(log: ExperimentLog,
                                                                  tmp_path: Path) -> None:
    def since_boot(n: np.ndarray) -> list[str]:
        return [repr(v) for v in (BOOT_S + n / 1e4).tolist()]
    path = write_csv(tmp_path / "log.csv", log, time=since_boot)
    assert_same_records(read_log(path), log)
    lines = path.read_text().splitlines()
    del lines[1000]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"log.csv:1001: column time_s: .* lost sample"):
        read_log(path)


def test_clean_float32_clocks_pass_the_windowed_test() -> None:
    """The windows are wide enough that float32 rounding never looks like a lost sample
    (at 5-20 kHz, 300 s to 70000 s since boot, any start), and a lost sample always shows."""
    rng = np.random.default_rng(5)
    for rate in (5e3, 10e3, 20e3):
        for boot in (300.0, 1234.5, BOOT_S, 40000.0, 70000.0):
            start = boot * (1.0 - 0.3 * rng.random())
            t = (start + np.arange(100_000) / rate).astype(np.float32).astype(float)
            check_time("log.csv", t, rate, 1, str)
            with pytest.raises(InputError, match="lost sample"):
                check_time("log.csv", np.delete(t, 60_000), rate, 1, str)


def test_time_too_coarse_to_check(log: ExperimentLog, tmp_path: Path) -> None:
    def week(n: np.ndarray) -> list[str]:  # float32 at 6e5 s: steps of 62.5 ms
        return [str(v) for v in (6e5 + n / 1e4).astype(np.float32)]
    path = write_csv(tmp_path / "log.csv", log, time=week)
    with pytest.raises(InputError, match=r"too coarse .* estimate --ignore-time"):
        read_log(path)
    assert_same_records(read_log(path, ignore_time=True), log)


def test_a_wrong_rate_and_a_repeated_sample(log: ExperimentLog, tmp_path: Path) -> None:
    path = write_csv(tmp_path / "log.csv", log,
                     time=lambda n: [repr(v) for v in (n / 9e3).tolist()])
    with pytest.raises(InputError, match=r"log.csv:6: column time_s: the sample rate disagrees"
                                         r".* \(9000 Hz\)"):
        read_log(path)
    stamps = [repr(v) for v in (np.arange(6000) / 1e4).tolist()]
    stamps[501] = stamps[500]
    path = write_csv(tmp_path / "log.csv", log, time=lambda n: stamps[: n.size])
    with pytest.raises(InputError, match=r"log.csv:506: .* a repeated sample\?"):
        read_log(path)


def test_ignore_time_reads_logs_without_a_usable_time_s(log: ExperimentLog,
                                                        tmp_path: Path) -> None:
    order = ["experiment", *LOG_SIGNALS]
    path = write_csv(tmp_path / "log.csv", log, order=order)
    with pytest.raises(InputError, match=r"missing column time_s.*estimate --ignore-time"):
        read_log(path)
    assert_same_records(read_log(path, ignore_time=True), log)
    clock = write_csv(tmp_path / "clock.csv", log, time=lambda n: ["12:00:01.5"] * n.size)
    with pytest.raises(InputError, match=r"column time_s: '12:00:01\.5' is not a number"):
        read_log(clock)
    assert_same_records(read_log(clock, ignore_time=True), log)


# --------------------------------------------------------------------------- --trim


def test_trim_keeps_the_last_whole_periods_and_the_estimate(tmp_path: Path) -> None:
    """A log starting 700 samples late in experiment 1 and stopping 300 early in experiment
    2: refused without --trim; with it, the windows of experiment 2 start 300 samples into a
    period and the FRF is still the sampled model's (the periods' phase cancels)."""
    cfg = noiseless(MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=3))
    p, drive = StageParameters(), FixedHeight(-0.033)
    full = run_experiment(p, drive, settings=cfg)
    path = write_csv(tmp_path / "late.csv", full, rows={1: slice(700, None),
                                                        2: slice(None, 8000 - 300)})
    with pytest.raises(InputError, match=r"7300 samples, not a whole number of periods .* "
                                         r"estimate --trim"):
        read_log(path)
    reading = load_log(path, trim=True)
    assert reading.trimmed == (1300, 1700)
    assert reading.log.periods(1) == reading.log.periods(2) == 3
    assert np.array_equal(reading.log.signal(2, "x_m"), full.signal(2, "x_m")[1700:7700])
    frf = estimate_frf(reading.log, skip_periods=1)
    model = sampled_model_frf(p, drive, frf.frequency_hz, cfg.sample_rate_hz)
    # windows misaligned by 300 samples would be O(1) wrong if the phase did not cancel
    assert np.max(np.abs(frf.response - model) / np.abs(model)) < 1e-8


def test_trim_refuses_less_than_a_period(log: ExperimentLog, tmp_path: Path) -> None:
    path = write_csv(tmp_path / "log.csv", log, rows={2: slice(0, 1500)})
    with pytest.raises(InputError, match=r"experiment 2 .* 1500 samples.*--trim needs one whole"):
        load_log(path, trim=True)


# --------------------------------------------------------------------------- MATLAB


def write_mat73(path: Path, variables: Mapping[str, object]) -> Path:
    """A MATLAB 7.3 file as MATLAB writes it: HDF5 after a 512-byte user block holding the
    MATLAB header text, each variable a dataset stored transposed, with MATLAB_class."""
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "w", userblock_size=512) as file:
        for name, value in variables.items():
            x = np.atleast_2d(np.asarray(value))
            if x.shape[0] == 1 and np.ndim(value) == 1:
                x = x.T  # MATLAB's column vector, n x 1
            data = file.create_dataset(name, data=x.T)  # column-major: stored 1 x n
            data.attrs["MATLAB_class"] = np.bytes_("single" if x.dtype == np.float32
                                                   else "double")
    header = (b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Dec 24 12:00:00 2026 "
              b"HDF5 schema 1.00 .").ljust(116) + b"\0" * 8 + b"\x00\x02IM"
    with path.open("r+b") as handle:
        handle.write(header.ljust(512, b"\0"))
    return path


def test_a_mat73_log_is_read(log: ExperimentLog, tmp_path: Path) -> None:
    variables = log_mat_variables(log)
    variables["x_m"] = variables["x_m"].astype(np.float32)  # a single-precision sensor
    variables["mode"] = np.ones((3, 4))  # a matrix the log does not use
    path = write_mat73(tmp_path / "log.mat", variables)
    assert path.read_bytes()[:10] == b"MATLAB 7.3" and path.read_bytes()[512:516] == b"\x89HDF"
    got = read_log(path)
    assert np.array_equal(got.signal(1, "x_m"), log.signal(1, "x_m").astype(np.float32))
    for j in (1, 2):
        for name in ("r_fx", "tau_y", "theta_y"):
            assert np.array_equal(got.signal(j, name), log.signal(j, name))
    assert got.period_samples == log.period_samples and got.L_fx == log.L_fx
    renamed = tmp_path / "log.bin"  # found by its header, not its name
    renamed.write_bytes(path.read_bytes())
    assert np.array_equal(read_log(renamed).records[1], got.records[1])


def test_a_mat73_log_without_h5py_says_how_to_install_it(
        log: ExperimentLog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_mat73(tmp_path / "log.mat", log_mat_variables(log))
    monkeypatch.setitem(sys.modules, "h5py", None)  # import h5py raises ImportError
    with pytest.raises(InputError, match=r"log.mat: a MATLAB 7.3 \(HDF5\) file: reading it "
                                         r"needs h5py \(pip install 'stagedecouple\[mat73\]'\)"):
        read_log(path)


def test_mat5_with_float32_time_since_boot(log: ExperimentLog, tmp_path: Path) -> None:
    variables = log_mat_variables(log)
    n = np.concatenate([np.arange(r.shape[1]) for r in log.records])
    variables["time_s"] = (BOOT_S + n / 1e4).astype(np.float32)
    variables["mode"] = "run"
    savemat(tmp_path / "log.mat", variables, oned_as="column")
    assert_same_records(read_log(tmp_path / "log.mat"), log)
    del variables["time_s"]
    savemat(tmp_path / "log.mat", variables, oned_as="column")
    assert_same_records(read_log(tmp_path / "log.mat", ignore_time=True), log)


# --------------------------------------------------------------------------- the command


def test_estimate_trim_and_ignore_time(log: ExperimentLog, tmp_path: Path) -> None:
    path = write_csv(tmp_path / "late.csv", log, {"mode": ["run"] * 11000},
                     time=lambda n: ["-"] * n.size, rows={1: slice(1000, None)})
    out = tmp_path / "frf.csv"
    code, stdout, err = run("estimate", "--log", str(path), "--out", str(out))
    assert_one_line_error(code, stdout, err, "late.csv", "time_s", "'-'", "not a number")
    code, stdout, err = run("estimate", "--log", str(path), "--ignore-time", "--out", str(out))
    assert_one_line_error(code, stdout, err, "late.csv", "5000 samples", "--trim")
    code, stdout, err = run("estimate", "--log", str(path), "--ignore-time", "--trim",
                            "--json", "--out", str(out))
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["trimmed_samples"] == [1000, 0]
    assert summary["periods_averaged"] == [1, 2]
    assert "--trim: dropped the first 1000 samples of experiment 1 and 0 of experiment 2" in err
    write_log(log, tmp_path / "whole.csv")
    code, stdout, err = run("estimate", "--log", str(tmp_path / "whole.csv"), "--json",
                            "--out", str(out), "--force")
    assert code == 0, err
    assert json.loads(stdout)["trimmed_samples"] == [0, 0]

"""The one command-line contract, command by command (issue 10).

Every command: a help text ending with an example that runs as printed, ``--json``
(strict: ``null`` for a non-finite number), metavars naming the unit, ``--out`` a file
whose extension gives the table's format (refused before any work otherwise) or a
folder, exit 1 for an unstable loop and nothing else undocumented. bode takes drives
and a frequency range, frf writes an FRF file, tune writes the loop it was given, a
killed ``--jobs 2`` sweep leaves no worker, and the README's session runs as printed.
"""

from __future__ import annotations

import csv
import json
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.cli.common import print_json
from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.experiment.frf import read_frf
from stagedecouple.loop.design_file import LoopSettings, load_design
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.model.parameters import StageParameters, load_stage
from test_cli import COMMANDS, assert_one_line_error, run

ROOT = Path(__file__).resolve().parents[1]
LOOP_COMMANDS = ("step", "scan", "measure", "tune", "robust", "optimize", "sweep")
"""The commands that close a loop: each takes the loop options or says why not."""
SLOW_EXAMPLES = {"reproduce", "optimize"}
SERVERS = {"explore"}
"""Commands that serve until Ctrl-C: their example is not run, and they print no JSON."""


def _help(capsys: pytest.CaptureFixture[str], *command: str) -> str:
    code, out, err = run(capsys, *command, "--help")
    assert code == 0, err
    return out


def _examples(text: str) -> list[list[str]]:
    """The commands of the "Example:" paragraph that ends a help text's description."""
    description = text.split("\nOptions:")[0].rstrip()
    _, sep, tail = description.rpartition("\n  Example:\n")
    assert sep, f"no Example: paragraph in\n{text}"
    lines = [line.strip() for line in tail.strip().splitlines()]
    assert lines and all(line.startswith("stagedecouple ") for line in lines), tail
    return [shlex.split(line)[1:] for line in lines]


@pytest.mark.parametrize("command", [(), *((c,) for c in COMMANDS)],
                         ids=["top-level", *COMMANDS])
def test_every_help_ends_with_an_example(command: tuple[str, ...],
                                         capsys: pytest.CaptureFixture[str]) -> None:
    examples = _examples(_help(capsys, *command))
    assert all(e[0] == command[0] for e in examples) if command else examples


def _run_examples(names: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str],
                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for name in names:
        for argv in _examples(_help(capsys, name)):
            code, _, err = run(capsys, *argv)
            assert code == 0, (argv, err)
            assert "Traceback" not in err and "Warning" not in err, err


def test_help_examples_run_as_printed(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """measure writes the frf.csv that the identify and tune examples read."""
    first = ["measure", "identify", "tune"]
    rest = [c for c in COMMANDS if c not in first and c not in SLOW_EXAMPLES | SERVERS]
    _run_examples(first + rest, tmp_path, capsys, monkeypatch)
    code, _, err = run(capsys, *_examples(_help(capsys))[0])
    assert code == 0, err


@pytest.mark.slow
def test_slow_help_examples_run_as_printed(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    _run_examples(sorted(SLOW_EXAMPLES), tmp_path, capsys, monkeypatch)


@pytest.mark.parametrize("command", [c for c in COMMANDS if c not in SERVERS])
def test_every_command_takes_json(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert "--json" in _help(capsys, command)


def _value_options(command: str) -> list[tuple[str, str | None]]:
    import typer

    from stagedecouple.cli.app import app

    sub = typer.main.get_command(app).commands[command]  # type: ignore[attr-defined]
    return [(p.opts[0], p.metavar) for p in sub.params
            if hasattr(p, "opts") and not getattr(p, "is_flag", False)]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_value_option_has_a_metavar_naming_its_unit_or_kind(command: str) -> None:
    for option, metavar in _value_options(command):
        assert metavar is not None, option
        assert metavar not in ("FLOAT", "INTEGER", "TEXT", "PATH", "N" if "hz" in option else "")
    names = dict(_value_options(command))
    for option in ("--noise-x-nm", "--step-um", "--window-ms", "--force-limit", "--duration"):
        if option in names:
            assert names[option] in ("NANOMETRES", "MICROMETRES", "MILLISECONDS", "NEWTONS",
                                     "SECONDS"), (option, names[option])


@pytest.mark.parametrize("command", LOOP_COMMANDS)
def test_every_loop_command_takes_the_loop_options_or_says_why_not(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    text = " ".join(_help(capsys, command).split())
    options = dict(_value_options(command))
    for option in ("--pole-hz", "--sample-rate", "--nominal-model"):
        assert option in options, option
    assert "--continuous" in text.split(" Options: ")[1] or "there is no --continuous" in text
    assert "--form" in options or "there is no --form" in text


def test_reproduce_says_it_writes_both_nominal_models(capsys: pytest.CaptureFixture[str]) -> None:
    text = " ".join(_help(capsys, "reproduce").split())
    assert "both nominal models" in text and "no loop options" in text


@pytest.mark.parametrize(("argv", "name"), [
    (("sweep", "--vary", "cutoff=5:20:2"), "s.txt"),
    (("sweep", "--vary", "cutoff=5:20:2"), "s"),
    (("sweep", "--vary", "cutoff=5:20:2"), "s.CSV.gz"),
    (("measure", "--lfx", "0"), "frf.parquet"),
    (("frf", "--drive", "cor", "--freq", "1"), "frf.txt"),
    (("identify", "--frf", "missing.csv"), "fitted.csv"),
    (("tune", "--frf", "missing.csv"), "tuned.json"),
    (("params",), "stage.csv"),
])
def test_an_out_extension_that_gives_no_format_is_refused_before_any_work(
    argv: tuple[str, ...], name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / name
    code, text, err = run(capsys, *argv, "--out", str(out))
    assert_one_line_error(code, text, err, "--out", str(out), "extension")
    assert list(tmp_path.iterdir()) == []


def test_the_sweep_format_is_the_extensions(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    from stagedecouple.studies.sweep import read_table

    tables = {}
    for name in ("s.csv", "s.parquet"):
        code, out, err = run(capsys, "sweep", "--vary", "cutoff=5:20:3", "--duration", "0.05",
                             "--out", str(tmp_path / name), "--json")
        assert code == 0, err
        assert json.loads(out)["designs"] == 3
        tables[name] = read_table(tmp_path / name)
    assert (tmp_path / "s.parquet").read_bytes()[:4] == b"PAR1"
    assert (tmp_path / "s.csv").read_text().startswith('"design",')
    np.testing.assert_allclose(tables["s.csv"]["peak_theta_error_urad"],
                               tables["s.parquet"]["peak_theta_error_urad"], rtol=1e-12)
    code, out, err = run(capsys, "sweep", "--help")
    assert "--csv" not in out


def test_a_bad_plot_axes_is_refused_before_the_sweep(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "sweep", "--vary", "cutoff=5:20:3", "--out",
                         str(tmp_path / "s.csv"), "--plot", "peak_theta_error_urad",
                         "--plot-axes", "pole_hz")
    assert_one_line_error(code, out, err, "--plot-axes", "cutoff")
    assert list(tmp_path.iterdir()) == []


def test_json_is_strict_with_null_for_non_finite_numbers(
    capsys: pytest.CaptureFixture[str]
) -> None:
    print_json({"a": float("nan"), "b": [np.float64(np.inf), 1.5], "c": np.array([2.0, -np.inf])})
    out = capsys.readouterr().out
    assert json.loads(out) == {"a": None, "b": [None, 1.5], "c": [2.0, None]}
    assert "NaN" not in out and "Infinity" not in out


@pytest.mark.parametrize("argv", [
    ("step", "--drive", "cor", "--duration", "0.05"),
    ("measure", "--lfx", "0", "--f-max", "50", "--resolution", "5", "--periods", "1",
     "--out", "{tmp}/frf.csv"),
    ("scan", "--drive", "cor"),
    ("robust", "--drive", "cor", "--samples", "3"),
    ("optimize", "--samples", "3"),
])
def test_an_unstable_loop_is_exit_1_on_every_command(
    argv: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Poles at 3 kHz with a 10 kHz sample rate: the sampled loop is unstable."""
    code, _, err = run(capsys, *(a.format(tmp=tmp_path) for a in argv), "--pole-hz", "3000")
    assert code == 1, err
    assert "UNSTABLE" in err and "Traceback" not in err
    assert not (tmp_path / "frf.csv").exists()


def test_bode_takes_drives_and_a_frequency_range(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "b"
    code, text, err = run(capsys, "bode", "--drive", "cor", "hybrid", "--lfx", "-0.02",
                          "--cutoff", "16", "--f-min", "2", "--f-max", "200", "--points", "30",
                          "--out", str(out), "--json")
    assert code == 0, err
    data = json.loads(text)
    assert data["frequency_hz"] == {"min": 2.0, "max": 200.0, "points": 30}
    assert [d["kind"] for d in data["drives"]] == ["fixed", "hybrid", "fixed"]
    assert data["drives"][1]["cutoff_hz"] == 16.0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "bode.csv", "bode.png"]
    with (out / "bode.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    f = np.array([float(r["frequency_hz"]) for r in rows])
    np.testing.assert_allclose(f, np.geomspace(2.0, 200.0, 30), rtol=1e-12)
    response = drive_frequency_response(StageParameters(), [FixedHeight(-0.02)], f)
    want = np.abs(response.entry("g21")[0])
    column = next(c for c in rows[0] if c.startswith("g21_L_fx_-20.0_mm_mag"))
    np.testing.assert_allclose([float(r[column]) for r in rows], want, rtol=1e-9)
    code, text, err = run(capsys, "bode", "--drive", "cor", "--low", "0.01", "--out",
                          str(tmp_path / "c"))
    assert_one_line_error(code, text, err, "--low", "--drive hybrid")
    code, text, err = run(capsys, "bode", "--f-min", "100", "--f-max", "10", "--out",
                          str(tmp_path / "c"))
    assert_one_line_error(code, text, err, "--f-max", "--f-min")


def test_frf_writes_an_frf_file_that_identify_reads(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out, fitted = tmp_path / "model.csv", tmp_path / "fitted.toml"
    code, _, err = run(capsys, "frf", "--lfx", "-0.033", "--f-min", "1", "--f-max", "300",
                       "--points", "120", "--out", str(out))
    assert code == 0, err
    frf = read_frf(out)
    want = drive_frequency_response(StageParameters(), [FixedHeight(-0.033)], frf.frequency_hz)
    assert frf.L_fx == -0.033
    np.testing.assert_allclose(frf.response, want.response[0], rtol=1e-12)
    code, _, err = run(capsys, "identify", "--frf", str(out), "--out", str(fitted))
    assert code == 0, err
    assert load_stage(fitted).L_g2 == pytest.approx(StageParameters().L_g2, rel=1e-3)


def test_tune_writes_the_drive_and_loop_it_was_given(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    frf, tuned = tmp_path / "frf.csv", tmp_path / "tuned.toml"
    assert run(capsys, "frf", "--lfx", "0", "--f-min", "1", "--f-max", "300", "--points", "120",
               "--out", str(frf))[0] == 0
    code, out, err = run(capsys, "tune", "--frf", str(frf), "--form", "c", "--filter-order",
                         "2", "--continuous", "--pole-hz", "25", "--nominal-model", "rigid",
                         "--out", str(tuned), "--json")
    assert code == 0, err
    design = load_design(tuned)
    assert design.loop == LoopSettings(pole_hz=25.0, sample_rate_hz=None, nominal_model="rigid")
    assert isinstance(design.drive, Hybrid)
    assert (design.drive.form, design.drive.filter_order) == ("c", 2)
    assert json.loads(out)["drive"] == design.drive.to_dict()
    code, out, err = run(capsys, "step", "--stage", str(tuned), "--json")
    data = json.loads(out)
    assert (data["sampled"], data["pole_hz"], data["nominal_model"]) == (False, 25.0, "rigid")


def test_params_writes_a_stage_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mine.toml"
    code, _, err = run(capsys, "params", "--out", str(out))
    assert code == 0, err
    assert load_stage(out) == StageParameters()
    code, text, err = run(capsys, "params", "--out", str(out))
    assert_one_line_error(code, text, err, "--out", "exists")


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_killing_a_parallel_sweep_ends_its_workers(signum: int, tmp_path: Path) -> None:
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "s.parquet"
    proc = subprocess.Popen(
        [sys.executable, "-m", "stagedecouple", "sweep", "--vary", "cutoff=2:80:200",
         "--vary", "pole_hz=15:25:100", "--chunk", "20", "--duration", "0.3", "--jobs", "2",
         "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    parts = tmp_path / "s.parquet.parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(parts.glob("chunk-*.parquet"))) < 2:
        time.sleep(0.02)
    workers = parent.children(recursive=True)
    assert workers, "the sweep started no worker"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "stagedecouple: error: interrupted"
    assert "Traceback" not in err and "Warning" not in err, err
    _, alive = psutil.wait_procs(workers, timeout=30)
    for process in alive:  # do not leave them behind when the test fails
        process.kill()
    assert alive == []
    assert not out.exists()


def _readme_session() -> list[list[str]]:
    """The commands of the README's "typical session on a real stage", as printed."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("A typical session on a real stage")
    block = re.search(r"```sh\n(.*?)```", text[start:], re.S)
    assert block is not None
    joined = block.group(1).replace("\\\n", " ")
    return [shlex.split(line, comments=True)[1:] for line in joined.splitlines()
            if line.strip()]


@pytest.mark.slow
def test_the_readme_session_runs_as_printed(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """params --out → measure → identify --out → tune --out → step → robust → sweep,
    no file written by hand; the tuned design runs with no other flag."""
    session = _readme_session()
    assert [argv[0] for argv in session] == ["params", "measure", "identify", "tune", "step",
                                             "step", "robust", "sweep"]
    monkeypatch.chdir(tmp_path)
    outputs = {}
    for argv in session:
        code, out, err = run(capsys, *argv)
        assert code == 0, (argv, err)
        assert "Traceback" not in err
        outputs[" ".join(argv)] = out
    tuned = load_design(tmp_path / "mystage_tuned.toml")
    step = json.loads(outputs["step --stage mystage_tuned.toml --json"])
    assert isinstance(tuned.drive, Hybrid) and step["drive"] == tuned.drive.to_dict()
    assert step["nominal_model"] == "suspended"
    assert (tmp_path / "sweep.parquet").is_file()
    assert (tmp_path / "sweep_peak_theta_error_urad.png").is_file()

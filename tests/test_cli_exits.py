"""The command line's error contract at its edges (issue 25).

A reader that closes stdout (``| head -1``) ends the run quietly with exit 141; a full disk
(``/dev/full``) is one line naming the file, stdout included; an FRF whose coherence is the
smallest double gives no RuntimeWarning and weighs that line as a coherence of 0; the human
margins say why a margin is infinite instead of ``GM inf dB``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.cli.app import CLOSED_PIPE_EXIT
from stagedecouple.experiment.frf import FRF, read_frf, write_frf
from test_cli import assert_one_line_error, run

PROGRAM = [sys.executable, "-m", "stagedecouple"]
QUIET_ENV = {**os.environ, "PYTHONWARNINGS": "default"}
"""Python's warnings shown, as a user sees them: a RuntimeWarning reaches stderr."""
needs_dev_full = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")


def test_a_closed_stdout_ends_quietly_with_141() -> None:
    # 100,000 lines (about 9 MB) fill the pipe long before the program ends: it writes
    # after the reader has gone, every time
    process = subprocess.Popen([*PROGRAM, "frf", "--lfx", "0", "--points", "100000"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=QUIET_ENV)
    assert process.stdout is not None and process.stderr is not None
    first = process.stdout.readline()
    process.stdout.close()
    err = process.stderr.read()
    code = process.wait(timeout=120)
    assert first.startswith(b"# L_fx = 0.0 mm")
    assert code == CLOSED_PIPE_EXIT == 141, (code, err)
    assert err == b""


def test_head_in_a_shell_pipeline_sees_a_quiet_writer(tmp_path: Path) -> None:
    command = " ".join([*PROGRAM, "frf", "--lfx", "0", "--points", "100000"])
    result = subprocess.run(["bash", "-o", "pipefail", "-c",
                             f"{command} 2>{tmp_path / 'err.txt'} | head -1"],
                            capture_output=True, env=QUIET_ENV, timeout=120)
    assert result.stdout.count(b"\n") == 1
    assert result.returncode == 141  # pipefail: the writer's code, as `seq ... | head -1`
    assert (tmp_path / "err.txt").read_bytes() == b""


@needs_dev_full
def test_a_full_disk_names_the_file(capsys: pytest.CaptureFixture[str]) -> None:
    # --force: a device is written into only when asked (the io branch of issue 25)
    code, out, err = run(capsys, "frf", "--lfx", "0", "--points", "10", "--out", "/dev/full",
                         "--force")
    assert_one_line_error(code, out, err, "/dev/full: No space left on device")


@needs_dev_full
def test_a_full_stdout_is_named_stdout() -> None:
    with open("/dev/full", "wb") as full:
        result = subprocess.run([*PROGRAM, "frf", "--lfx", "0", "--points", "10"],
                                stdout=full, stderr=subprocess.PIPE, env=QUIET_ENV, timeout=120)
    assert result.returncode == 2
    assert result.stderr.decode().splitlines() == [
        "stagedecouple: error: stdout: No space left on device"]


@pytest.fixture(scope="module")
def model_frf(tmp_path_factory: pytest.TempPathFactory) -> FRF:
    path = tmp_path_factory.mktemp("coh") / "model.csv"
    code = subprocess.run([*PROGRAM, "frf", "--lfx", "0", "--points", "120", "--f-min", "2",
                           "--f-max", "600", "--out", str(path)], timeout=120).returncode
    assert code == 0
    return read_frf(path)


def _with_coherence(frf: FRF, low: float, path: Path) -> Path:
    """The FRF with 1 % noise and coherence 0.99, but ``low`` at a few lines."""
    rng = np.random.default_rng(3)
    noisy = frf.response * (1 + 0.01 * rng.standard_normal(frf.response.shape))
    coherence = np.full(frf.response.shape, 0.99)
    coherence[0, 0, 10] = coherence[1, 1, 40] = coherence[1, 0, 70] = low
    write_frf(FRF(frf.frequency_hz, noisy, coherence=coherence, L_fx=0.0), path)
    return path


def test_a_coherence_of_the_smallest_double_weighs_nothing_and_warns_nothing(
        model_frf: FRF, tmp_path: Path) -> None:
    tiny = _with_coherence(model_frf, 5e-324, tmp_path / "tiny.csv")
    assert "5e-324" in tiny.read_text()
    zero = _with_coherence(model_frf, 0.0, tmp_path / "zero.csv")
    results = {}
    for name, path in (("tiny", tiny), ("zero", zero)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning is a traceback: the test fails
            code, out, err = _run_captured("tune", "--frf", str(path), "--json")
        assert code == 0, err
        assert "Warning" not in err, err
        results[name] = json.loads(out)
    assert results["tiny"] == results["zero"]  # the line is left out as with coherence 0


def _run_captured(*argv: str) -> tuple[int, str, str]:
    import contextlib
    import io

    from stagedecouple.cli import app as cli

    out, err = io.StringIO(), io.StringIO()
    code: object = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            cli.main(list(argv))
        except SystemExit as exc:
            code = 0 if exc.code is None else exc.code
    assert isinstance(code, int)
    return code, out.getvalue(), err.getvalue()


def test_human_margins_say_why_a_margin_is_infinite(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "step", "--drive", "hybrid")
    assert code == 0
    code, text, _ = run(capsys, "step", "--drive", "hybrid", "--json")
    data = json.loads(text)
    lines = {line[:24].strip(): line[24:].strip() for line in out.splitlines()
             if line.startswith("margins")}
    assert "inf" not in out
    seen_infinite = seen_finite = False
    for key in ("margins", "margins_sampled"):
        for axis, m in data[key].items():
            line = lines[f"{key} {axis}"]
            if m["phase_crossover_hz"] is None:
                assert m["gain_margin_db"] is None
                assert "GM ∞ (no phase crossover)" in line
                seen_infinite = True
            else:
                assert f"GM {m['gain_margin_db']:.4g} dB at {m['phase_crossover_hz']:.4g} Hz" \
                    in line
                seen_finite = True
            assert f"PM {m['phase_margin_deg']:.4g}° at {m['gain_crossover_hz']:.4g} Hz" in line
    assert seen_infinite and seen_finite  # the continuous loop has no phase crossover here


def test_the_scheduler_option_says_trusted_clusters_only(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "sweep", "--help")
    assert code == 0
    assert "trusted" in " ".join(out.split()[out.split().index("--scheduler"):][:20])

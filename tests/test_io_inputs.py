"""Input files: only regular files are read, and only up to a size; no traceback on odd TOML.

Class 3 of the I/O contract (stagedecouple.io.inputs, load_stage, read_frf):
a FIFO, device or folder given as ``--stage`` or ``--frf`` is refused from
os.stat alone, before it is opened (a FIFO would block forever); a stage file
above 1 MiB and an FRF file above 200 MiB are refused naming the limit; TOML
nested too deeply or with an over-long integer is a one-line error.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF_FILE_LIMIT, read_frf
from stagedecouple.model.parameters import STAGE_FILE_LIMIT, load_stage
from test_cli import assert_one_line_error, run, stage_toml


def run_guarded(capsys: pytest.CaptureFixture[str], fifo: Path | None, *argv: str) -> tuple[
        int, str, str]:
    """``run`` in a thread; if it blocks on ``fifo``, unblock it and fail."""
    result: list[tuple[int, str, str]] = []
    worker = threading.Thread(target=lambda: result.append(run(capsys, *argv)), daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive() and fifo is not None:
        with open(fifo, "wb"):  # let the blocked reader go
            pass
        worker.join(timeout=10)
        pytest.fail(f"{argv} blocked on the FIFO")
    return result[0]


@pytest.mark.parametrize("option, command", [("--stage", ["params"]),
                                             ("--frf", ["identify", "--lfx", "0"])])
@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_only_regular_files_are_read(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, option: str, command: list[str],
    kind: str,
) -> None:
    if kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
    elif kind == "device":
        path = Path(os.devnull)
    else:
        path = tmp_path
    code, out, err = run_guarded(capsys, path if kind == "fifo" else None, *command, option,
                                 str(path))
    words = {"fifo": "FIFO", "device": "character device", "folder": "folder"}[kind]
    assert_one_line_error(code, out, err, f"{option} {path}", words, "regular file")


def test_the_library_readers_refuse_a_fifo_too(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO"):
        load_stage(fifo)
    with pytest.raises(InputError, match="FIFO"):
        read_frf(fifo)


def test_a_stage_file_above_1_mib_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    big = stage_toml(tmp_path / "big.toml")
    with open(big, "a") as f:
        f.write("#" * STAGE_FILE_LIMIT + "\n")
    code, out, err = run(capsys, "params", "--stage", str(big))
    assert_one_line_error(code, out, err, "--stage", "big.toml", "1 MiB")


def test_an_frf_file_above_200_mib_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    big = tmp_path / "big.csv"
    with open(big, "wb") as f:
        f.truncate(FRF_FILE_LIMIT + 1)  # sparse: takes no disk space
    code, out, err = run(capsys, "identify", "--lfx", "0", "--frf", str(big))
    assert_one_line_error(code, out, err, "--frf", "big.csv", "200 MiB")
    with pytest.raises(InputError, match="200 MiB"):
        read_frf(big)


@pytest.mark.parametrize("text, words", [
    ("[stage]\nM_x1 = " + "[" * 5000 + "]" * 5000 + "\n", ("nested too deeply",)),
    ("[stage]\nM_x1 = 1" + "0" * 5000 + "\n", ("number is too long",)),
    ("x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", ("nested too deeply",)),
])
def test_pathological_toml_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, words: tuple[str, ...]
) -> None:
    path = tmp_path / "odd.toml"
    path.write_text(text)
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert_one_line_error(code, out, err, "odd.toml", *words)


def test_an_integer_too_large_for_a_float_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = stage_toml(tmp_path / "huge.toml", M_x1="1" + "0" * 400)
    code, out, err = run(capsys, "params", "--stage", str(path))
    assert_one_line_error(code, out, err, "huge.toml", "M_x1", "too large")

"""Output files: nothing is overwritten without --force, nothing of the user's even with it.

Class 2 of the I/O contract (stagedecouple.io.atomic): a file given with
``--out`` is replaced only with ``--force`` and only if it is a regular file the
tool wrote and nobody changed since (its folder's outputs manifest); a symbolic
link is never written through; a character device or FIFO is streamed into only
with ``--force`` (opened and written, never renamed over), a folder is refused.
The real /dev/null is never renamed over in these tests: the device test fails
on any rename before one happens.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from stagedecouple.errors import InputError
from stagedecouple.io import atomic
from stagedecouple.io.atomic import check_output_file, write_atomic
from stagedecouple.io.manifest import OUTPUTS_NAME
from test_cli import assert_one_line_error, run

MEASURE = ("measure", "--drive", "cor", "--f-min", "10", "--f-max", "40", "--resolution", "10",
           "--periods", "1")


def measure(capsys: pytest.CaptureFixture[str], out: Path | str, *more: str) -> tuple[
        int, str, str]:
    return run(capsys, *MEASURE, "--out", str(out), *more)


def test_measure_does_not_overwrite_without_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "frf.csv"
    assert measure(capsys, out)[0] == 0  # the tool's file, recorded beside it
    written = out.read_bytes()
    code, text, err = measure(capsys, out)
    assert_one_line_error(code, text, err, "--out", "frf.csv", "--force")
    assert out.read_bytes() == written
    code, _, err = measure(capsys, out, "--force")
    assert code == 0, err
    assert out.read_text().startswith("# L_fx")
    assert sorted(p.name for p in tmp_path.iterdir()) == [OUTPUTS_NAME, "frf.csv"]


@pytest.mark.parametrize("edited", [False, True])
def test_force_never_replaces_a_users_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, edited: bool
) -> None:
    out = tmp_path / "frf.csv"
    if edited:  # the tool wrote it, the user changed it since: the user's now
        assert measure(capsys, out)[0] == 0
        with out.open("a") as handle:
            handle.write("# my note\n")
    else:
        out.write_text("my measurement\n")
    before = out.read_bytes()
    for extra in ((), ("--force",)):
        code, text, err = measure(capsys, out, *extra)
        assert_one_line_error(code, text, err, "--out", "frf.csv", "did not write")
        assert out.read_bytes() == before


@pytest.mark.parametrize("points_to", ["user file", "own file", "missing"])
def test_force_never_writes_through_a_symlink(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, points_to: str
) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    real = elsewhere / "real.csv"
    if points_to == "user file":
        real.write_text("old\n")
    elif points_to == "own file":
        assert measure(capsys, real)[0] == 0
    before = {p.name: p.read_bytes() for p in elsewhere.iterdir()}
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    code, text, err = measure(capsys, link, "--force")
    assert_one_line_error(code, text, err, "--out", "link.csv", "symbolic link")
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert {p.name: p.read_bytes() for p in elsewhere.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere", "link.csv"]


def test_measure_into_a_folder_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, err = measure(capsys, tmp_path, "--force")
    assert_one_line_error(code, out, err, "--out", "is a folder")


def test_measure_streams_into_a_fifo(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    code, text, err = measure(capsys, fifo)  # a stream is written into only when asked
    assert_one_line_error(code, text, err, "--out", "FIFO", "--force")
    code, _, err = measure(capsys, fifo, "--force")  # nothing stored is replaced
    reader.join(timeout=30)
    assert code == 0, err
    assert received and received[0].startswith(b"# L_fx")
    assert fifo.is_fifo()  # still the FIFO, not a regular file renamed over it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]  # no temporary file


def test_measure_to_the_null_device_never_renames(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_temporary(*args: object, **kwargs: object) -> None:
        raise AssertionError("a temporary file was made for a device")

    def no_rename(src: object, dst: object) -> None:
        raise AssertionError(f"rename {src} -> {dst}")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", no_temporary)
    monkeypatch.setattr(atomic.os, "replace", no_rename)
    code, _, err = measure(capsys, os.devnull, "--force")
    assert code == 0, err
    assert Path(os.devnull).is_char_device()


def test_a_rename_never_replaces_a_fifo_or_a_folder(tmp_path: Path) -> None:
    folder = tmp_path / "dir"
    folder.mkdir()
    with pytest.raises(InputError, match="only a regular file"):
        write_atomic(folder, lambda h: h.write(b"x"))
    assert folder.is_dir()
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    write_atomic(fifo, lambda h: h.write(b"streamed"))
    reader.join(timeout=10)
    assert got == [b"streamed"] and fifo.is_fifo()


def test_check_output_file_kinds(tmp_path: Path) -> None:
    assert check_output_file(tmp_path / "new.csv", force=False) == tmp_path / "new.csv"
    with pytest.raises(InputError, match="character device; use --force"):
        check_output_file(os.devnull, force=False)
    assert check_output_file(os.devnull, force=True) == Path(os.devnull)
    with pytest.raises(InputError, match="writes a regular file"):
        check_output_file(os.devnull, force=True, stream=False)
    link = tmp_path / "null"
    link.symlink_to(os.devnull)  # a link to a device is that device
    assert check_output_file(link, force=True) == link
    with pytest.raises(InputError, match="is a folder"):
        check_output_file(tmp_path, force=True)


@pytest.mark.parametrize("command", [["bode"], ["step", "--drive", "cor"],
                                     ["scan", "--drive", "cor"], ["optimize"], ["measure"],
                                     ["reproduce"], ["sweep"]])
def test_every_writing_command_has_force(
    capsys: pytest.CaptureFixture[str], command: list[str]
) -> None:
    code, out, _ = run(capsys, *command, "--help")
    assert code == 0 and "--force" in out


def test_sweep_plot_is_not_overwritten_without_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "s.csv"
    png = tmp_path / "s_peak_theta_error_urad.png"
    png.write_bytes(b"my figure")
    argv = ("sweep", "--vary", "cutoff=5:20:2", "--duration", "0.05", "--out", str(out),
            "--plot", "peak_theta_error_urad")
    for extra in ((), ("--force",)):  # the user's figure: never replaced
        code, text, err = run(capsys, *argv, *extra)
        assert_one_line_error(code, text, err, "--plot", "s_peak_theta_error_urad.png",
                              "did not write")
        assert not out.exists()
        assert png.read_bytes() == b"my figure"
    png.unlink()
    assert run(capsys, *argv)[0] == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    mine = png.stat().st_mtime_ns
    code, text, err = run(capsys, *argv)  # the tool's figure: replaced only with --force
    assert_one_line_error(code, text, err, "--force")
    code, _, err = run(capsys, *argv, "--force")
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_mtime_ns != mine

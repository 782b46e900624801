"""Ctrl-C: one line ``interrupted``, exit code 130, nothing half-written, at any moment.

Class 4 of the I/O contract: a KeyboardInterrupt while the command line loads
(stagedecouple.cli.main imports the commands lazily), while a command runs
(typer turns it into exit code 130; main says so in one line) and while a file
is written (the temporary file is removed).
"""

from __future__ import annotations

import importlib.abc
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import stagedecouple.cli
from stagedecouple.cli import common as cli_common
from stagedecouple.io.atomic import write_atomic
from test_cli import run


def assert_interrupted(code: int, out: str, err: str) -> None:
    assert code == 130, (code, err)
    assert "Traceback" not in err
    assert err.splitlines()[-1] == "stagedecouple: error: interrupted"
    assert err.count("interrupted") == 1 and "" not in err.splitlines()


def _interrupt(*args: object, **kwargs: object) -> None:
    raise KeyboardInterrupt


def test_ctrl_c_in_a_command(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cli_common, "load_stage", _interrupt)
    code, out, err = run(capsys, "params", "--stage", str(tmp_path / "s.toml"))
    assert_interrupted(code, out, err)


def test_ctrl_c_while_writing_the_output_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from stagedecouple.figures import base

    real = base.save_figure

    def save_then_interrupt(fig: object, data: object, out_dir: Path, name: str) -> list[Path]:
        real(fig, data, out_dir, name)  # type: ignore[arg-type]
        raise KeyboardInterrupt

    monkeypatch.setattr(base, "save_figure", save_then_interrupt)
    code, out, err = run(capsys, "step", "--drive", "cor", "--duration", "0.05", "--out",
                         str(tmp_path / "r"))
    assert_interrupted(code, out, err)
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its staging


def test_ctrl_c_while_writing_a_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from stagedecouple.experiment import frf

    def half_then_interrupt(data: object, path: Path) -> Path:
        def write(handle: object) -> None:
            handle.write(b"frequency_hz,g11_re\n1.0,")  # type: ignore[attr-defined]
            raise KeyboardInterrupt
        return write_atomic(path, write)

    monkeypatch.setattr(frf, "write_frf", half_then_interrupt)
    code, out, err = run(capsys, "measure", "--drive", "cor", "--f-min", "10", "--f-max", "20",
                         "--resolution", "10", "--periods", "1", "--out", str(tmp_path / "frf.csv"))
    assert_interrupted(code, out, err)
    assert list(tmp_path.iterdir()) == []  # no half file, no temporary file


class _InterruptingImport(importlib.abc.MetaPathFinder):
    def find_spec(self, name: str, path: object, target: object = None) -> None:
        if name == "stagedecouple.cli.app":
            raise KeyboardInterrupt


def test_ctrl_c_while_the_command_line_loads(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delitem(sys.modules, "stagedecouple.cli.app")
    monkeypatch.delattr(stagedecouple.cli, "app", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_InterruptingImport(), *sys.meta_path])
    with pytest.raises(SystemExit) as exit_info:
        stagedecouple.cli.main(["params"])
    _, err = capsys.readouterr()
    assert_interrupted(int(exit_info.value.code or 0), "", err)


def test_importing_the_package_loads_nothing_heavy() -> None:
    code = ("import sys, stagedecouple, stagedecouple.cli; "
            "print(sorted(m for m in ('numpy', 'typer', 'scipy') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


def test_sigint_to_a_running_sweep(tmp_path: Path) -> None:
    out = tmp_path / "s.parquet"
    parts = tmp_path / "s.parquet.parts"
    proc = subprocess.Popen(
        [sys.executable, "-m", "stagedecouple", "sweep", "--vary", "cutoff=2:80:200",
         "--vary", "pole_hz=15:25:100", "--chunk", "20", "--duration", "0.3", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(parts.glob("chunk-*.parquet"))) < 2:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "stagedecouple: error: interrupted"
    assert not out.exists()
    left = os.listdir(parts)
    assert not [n for n in left if n.endswith(".tmp")]  # no half-written part
    assert [p.name for p in tmp_path.iterdir()] == ["s.parquet.parts"]

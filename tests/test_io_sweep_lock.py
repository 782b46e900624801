"""Sweeps: the parts folder is the tool's (manifest), one sweep at a time on an --out (lock).

Classes 1 and 5 of the I/O contract (stagedecouple.studies.sweep,
stagedecouple.io.lock): ``--force`` never deletes a ``<out>.parts`` folder the
toolkit did not write; a second sweep on the same ``--out`` while one runs is
a clear error naming the pid (never "interrupted"); a lock left by a dead
process is taken over.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stagedecouple.io.lock import LockHeld, release, try_lock
from stagedecouple.io.manifest import MANIFEST_NAME
from stagedecouple.studies.sweep import LOCK_NAME, parts_folder, read_table
from test_cli import assert_one_line_error, run

ARGS = ("sweep", "--vary", "cutoff=2:80:60", "--vary", "pole_hz=15:25:40", "--chunk", "20",
        "--duration", "0.3")
SMALL = ("sweep", "--vary", "cutoff=5:20:3", "--duration", "0.05")


@pytest.mark.parametrize("extra", [(), ("--force",), ("--resume",), ("--force", "--resume")])
def test_a_users_parts_folder_is_never_deleted(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, extra: tuple[str, ...]
) -> None:
    user = tmp_path / "data.csv.parts"
    user.mkdir()
    (user / "measurements.csv").write_text("mine\n")
    code, out, err = run(capsys, *SMALL, "--out", str(tmp_path / "data.csv"), *extra)
    assert_one_line_error(code, out, err, "data.csv.parts", "measurements.csv", "did not write")
    assert os.listdir(user) == ["measurements.csv"]
    assert sorted(os.listdir(tmp_path)) == ["data.csv.parts"]


def test_a_parts_folder_without_manifest_is_foreign(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    parts = parts_folder(tmp_path / "t.parquet")
    parts.mkdir()
    (parts / "spec.json").write_text("{}")
    code, out, err = run(capsys, *SMALL, "--out", str(tmp_path / "t.parquet"), "--force")
    assert_one_line_error(code, out, err, "spec.json", "did not write")
    assert (parts / "spec.json").read_text() == "{}"


def test_force_discards_an_own_interrupted_sweep(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "t.parquet"
    parts = parts_folder(out)
    run(capsys, *SMALL, "--out", str(out))
    assert not parts.exists()
    # an own parts folder of a different sweep, as a killed run leaves it
    proc = subprocess.Popen([sys.executable, "-m", "stagedecouple", *ARGS, "--out",
                             str(tmp_path / "u.parquet")])
    u_parts = parts_folder(tmp_path / "u.parquet")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(u_parts.glob("chunk-*.parquet")):
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    assert (u_parts / MANIFEST_NAME).exists() and (u_parts / LOCK_NAME).exists()
    code, text, err = run(capsys, *SMALL, "--out", str(tmp_path / "u.parquet"))
    assert_one_line_error(code, text, err, "interrupted sweep", "--resume")
    code, _, err = run(capsys, *SMALL, "--out", str(tmp_path / "u.parquet"), "--force")
    assert code == 0, err  # the dead sweep's lock is taken over, its parts discarded
    assert read_table(tmp_path / "u.parquet")["design"].tolist() == [0, 1, 2]
    assert not u_parts.exists()


def test_a_second_sweep_on_the_same_out_is_refused_while_the_first_runs(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "s.parquet"
    parts = parts_folder(out)
    proc = subprocess.Popen([sys.executable, "-m", "stagedecouple", *ARGS, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(parts.glob("chunk-*.parquet")):
            time.sleep(0.01)
        assert (parts / LOCK_NAME).read_text().strip() == str(proc.pid)
        for extra in ((), ("--resume",), ("--force",)):
            code, text, err = run(capsys, *ARGS, "--out", str(out), *extra)
            assert_one_line_error(code, text, err, "--out", "another sweep",
                                  f"pid {proc.pid}")
            assert "interrupted" not in err
        assert proc.poll() is None  # the first sweep was not disturbed
    finally:
        proc.kill()
        proc.wait()
    # its process is dead now: the stale lock is taken over and the sweep resumed
    code, _, err = run(capsys, *ARGS, "--out", str(out), "--resume")
    assert code == 0, err
    assert read_table(out)["design"].size == 60 * 40
    assert not parts.exists()


def test_the_lock_file_names_its_holder_and_a_dead_holder_is_stale(tmp_path: Path) -> None:
    lock = tmp_path / LOCK_NAME
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    lock.write_text(dead.stdout)  # a lock file left by a process that has ended
    fd = try_lock(lock)
    assert fd is not None
    assert lock.read_text().strip() == str(os.getpid())
    with pytest.raises(LockHeld) as held:
        try_lock(lock)
    assert held.value.pid == os.getpid()
    release(lock, fd, remove=True)
    assert not lock.exists()

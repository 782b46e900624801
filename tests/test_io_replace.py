"""Replacing outputs safely: devices, links, fsync, the umask, crashes, stale leftovers, re-runs.

Issues 24 and 25 of the I/O contract (stagedecouple.io.atomic): a device or FIFO
is written into only with --force and nothing is made beside it; a link given as
a folder is refused; every atomic write syncs the file before its rename and the
folder after it; outputs get the mode the umask gives; a folder is replaced in
one step (renameat2 RENAME_EXCHANGE) or, where the system lacks it, by two
renames under a journal the next run completes, and a process killed at any
moment (os._exit in a subprocess) leaves the folder whole for the next run;
what killed runs leave beside a target is removed by the next run into it; a
re-run replaces its own untouched folder without --force.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from stagedecouple.io import atomic
from stagedecouple.io.atomic import building_folder, check_output_folder, write_atomic
from stagedecouple.io.lock import lock_entry
from stagedecouple.io.manifest import MANIFEST_NAME, first_changed, first_foreign
from test_cli import assert_one_line_error, run

SWEEP = ("sweep", "--vary", "cutoff=5:20:2", "--duration", "0.05")


def tree(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def own_folder(out: Path, files: dict[str, str]) -> None:
    with building_folder(out, force=True) as folder:
        for name, text in files.items():
            (folder / name).write_text(text)


def test_sweep_never_makes_parts_beside_a_fifo_or_device(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "to-pipe"
    link.symlink_to(fifo)
    for out in (fifo, link):
        code, text, err = run(capsys, *SWEEP, "--out", str(out))
        assert_one_line_error(code, text, err, "--out", "FIFO")
        code, text, err = run(capsys, *SWEEP, "--out", str(out), "--force")
        assert_one_line_error(code, text, err, "--out", "FIFO", "regular file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", "to-pipe"]
    code, text, err = run(capsys, *SWEEP, "--out", os.devnull, "--force")
    assert_one_line_error(code, text, err, "--out", "character device", "regular file")
    assert not os.path.lexists(os.devnull + ".parts")


def test_a_link_given_as_the_folder_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    real = tmp_path / "real"
    own_folder(real, {"a.csv": "1"})
    before = tree(real)
    link = tmp_path / "results"
    link.symlink_to(real)
    code, text, err = run(capsys, "step", "--drive", "cor", "--duration", "0.05", "--out",
                          str(link), "--force")
    assert_one_line_error(code, text, err, "--out", "results", "symbolic link")
    assert tree(real) == before and link.is_symlink()


def test_every_atomic_write_syncs_the_file_then_renames_then_syncs_the_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        events.append("fsync folder" if stat.S_ISDIR(os.fstat(fd).st_mode) else "fsync file")
        real_fsync(fd)

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        events.append("rename")
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    write_atomic(tmp_path / "a.csv", lambda h: h.write(b"1"))
    assert events == ["fsync file", "rename", "fsync folder"]
    events.clear()
    with building_folder(tmp_path / "r") as folder:
        (folder / "b.csv").write_text("2")  # not through write_atomic: synced before the move
    assert events.index("fsync file") < events.index("rename")
    assert events[-1] == "fsync folder"


@pytest.mark.parametrize("mask", [0o077, 0o022])
def test_outputs_get_the_mode_the_umask_gives(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, mask: int
) -> None:
    old = os.umask(mask)
    try:
        code, _, err = run(capsys, "step", "--drive", "cor", "--duration", "0.05", "--out",
                           str(tmp_path / "r"))
        assert code == 0, err
        code, _, err = run(capsys, "params", "--out", str(tmp_path / "stage.toml"))
        assert code == 0, err
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "r").stat().st_mode) == 0o777 & ~mask
    for path in (tmp_path / "r" / "step.csv", tmp_path / "r" / MANIFEST_NAME,
                 tmp_path / "stage.toml"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path


def test_a_folder_is_replaced_by_one_exchange_where_the_system_has_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "r"
    own_folder(out, {"a.csv": "old"})
    inode = out.stat().st_ino
    calls: list[bool] = []
    real = atomic._exchange
    monkeypatch.setattr(atomic, "_exchange", lambda a, b: calls.append(real(a, b)) or calls[-1])
    own_folder(out, {"a.csv": "new"})
    if calls != [True]:
        pytest.skip("this file system has no RENAME_EXCHANGE")
    assert (out / "a.csv").read_text() == "new" and out.stat().st_ino != inode
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


KILLED = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    from stagedecouple.io import atomic
    out, moment = Path(os.path.realpath(sys.argv[1])), sys.argv[2]
    exchange = sys.argv[3] == "yes"
    real_exchange, real_replace = atomic._exchange, os.replace
    if not exchange:
        atomic._exchange = lambda a, b: False
    def exchange_then_die(a, b):
        done = real_exchange(a, b)
        if moment == "after exchange":
            os._exit(9)
        return done
    atomic._exchange = exchange_then_die if exchange else atomic._exchange
    moves = {"in": 0, "out": 0}
    def replace(src, dst):
        src, dst = Path(src), Path(dst)
        if ".partial-" in src.parent.name and dst.parent == out:
            moves["in"] += 1
            if moment == "moving in" and moves["in"] == 3:
                os._exit(9)
        if src.parent == out:
            moves["out"] += 1
            if moment == "moving out" and moves["out"] == 32:
                os._exit(9)
        if ".partial-" in src.name and dst == out and moment == "between renames":
            os._exit(9)
        real_replace(src, dst)
    atomic.os.replace = replace
    with atomic.building_folder(sys.argv[1], force=True) as folder:
        for i in range(5):
            (folder / f"new{i}.csv").write_text("new")
        if moment == "building":
            os._exit(9)
""")


def killed(out: Path | str, moment: str, exchange: bool, cwd: Path | None = None) -> None:
    proc = subprocess.run([sys.executable, "-c", KILLED, str(out), moment,
                           "yes" if exchange else "no"], cwd=cwd, capture_output=True, text=True)
    assert proc.returncode == 9, proc.stderr


OLD = {f"old{i:02d}.csv": "old" for i in range(41)}  # and its manifest: 42 entries
NEW = {f"new{i}.csv": b"new" for i in range(5)}


@pytest.mark.parametrize(("moment", "exchange", "after"), [
    ("building", True, OLD), ("after exchange", True, NEW),
    ("building", False, OLD), ("between renames", False, NEW),
])
def test_a_kill_at_any_moment_leaves_the_folder_whole_for_the_next_run(
    tmp_path: Path, moment: str, exchange: bool, after: dict[str, object]
) -> None:
    out = tmp_path / "r"
    own_folder(out, OLD)
    killed(out, moment, exchange)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "r")  # left behind
    check_output_folder(out, force=False)  # the next run: completes, then cleans
    assert [p.name for p in tmp_path.iterdir()] == ["r"]
    assert tree(out).keys() == {*after, MANIFEST_NAME}
    assert first_foreign(out) is None and first_changed(out) is None


def test_a_journal_whose_build_is_lost_brings_the_previous_folder_back(tmp_path: Path) -> None:
    out = tmp_path / "r"
    own_folder(out, OLD)
    killed(out, "between renames", exchange=False)
    assert not out.exists()
    (staging,) = tmp_path.glob(".r.partial-*")
    (staging / MANIFEST_NAME).unlink()  # not a complete build: rolled back, not forward
    check_output_folder(out, force=False)
    assert tree(out).keys() == {*OLD, MANIFEST_NAME}
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


@pytest.mark.parametrize("moment", ["moving out", "moving in"])
def test_a_kill_in_the_middle_of_an_in_place_swap_never_leaves_a_mix(
    tmp_path: Path, moment: str
) -> None:
    here = tmp_path / "here"
    own_folder(here, OLD)
    inode = here.stat().st_ino
    killed(".", moment, exchange=True, cwd=here)
    names = set(os.listdir(here))
    assert names and names != {*OLD, MANIFEST_NAME}  # a mix, until the next run
    check_output_folder(here, force=False)
    assert tree(here).keys() == {*NEW, MANIFEST_NAME}
    assert first_foreign(here) is None and first_changed(here) is None
    assert here.stat().st_ino == inode
    assert [p.name for p in tmp_path.iterdir()] == ["here"]


def test_stale_leftovers_are_cleaned_but_not_those_in_use(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    for name in (".r.partial-ab12cd34", ".r.old-ab12cd34", ".r.partial-inuse_00"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "fig.csv").write_bytes(b"x" * 2_000_000)  # a killed build's 2 MB
    (tmp_path / ".f.csv.ab12cd34.tmp").write_text("half")
    (tmp_path / ".rr.partial-ab12cd34").mkdir()  # another folder's: not r's
    in_use = lock_entry(tmp_path / ".r.partial-inuse_00")
    try:
        code, _, err = run(capsys, "step", "--drive", "cor", "--duration", "0.05", "--out",
                           str(tmp_path / "r"))
        assert code == 0, err
    finally:
        assert in_use is not None
        os.close(in_use)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == [
        ".f.csv.ab12cd34.tmp", ".r.partial-inuse_00", ".rr.partial-ab12cd34"]
    code, _, err = run(capsys, "frf", "--drive", "cor", "--freq", "10", "--out",
                       str(tmp_path / "f.csv"))
    assert code == 0, err
    assert not (tmp_path / ".f.csv.ab12cd34.tmp").exists()


def test_a_rerun_replaces_its_own_folder_without_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results"
    for _ in range(2):
        code, _, err = run(capsys, "bode", "--out", str(out))
        assert code == 0, err
    assert sorted(os.listdir(out)) == [MANIFEST_NAME, "fig6.csv", "fig6.png", "fig8.csv",
                                       "fig8.png"]
    (out / "fig6.csv").unlink()  # a file gone: nothing of the user's is lost
    assert run(capsys, "bode", "--out", str(out))[0] == 0
    (out / "notes.md").write_text("mine")  # anything else: refused, whatever --force
    for extra in ((), ("--force",)):
        code, text, err = run(capsys, "bode", "--out", str(out), *extra)
        assert_one_line_error(code, text, err, "--out", "notes.md", "did not write")
    assert (out / "notes.md").read_text() == "mine"
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    for _ in range(2):  # in place too
        code, _, err = run(capsys, "bode", "--out", ".")
        assert code == 0, err
    assert [p.name for p in tmp_path.iterdir()] == ["here", "results"]


def _two_renames_with(monkeypatch: pytest.MonkeyPatch, between: object) -> None:
    """No RENAME_EXCHANGE, and ``between()`` run right after the old folder is moved aside."""
    monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    real = os.replace

    def replace(src: object, dst: object) -> None:
        real(src, dst)  # type: ignore[arg-type]
        if str(dst).endswith("previous"):
            between()  # type: ignore[operator]

    monkeypatch.setattr(atomic.os, "replace", replace)


def test_ctrl_c_between_the_renames_waits_for_the_new_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A real SIGINT while the old folder is aside is held back until the new one is in."""
    import signal

    own_folder(tmp_path / "r", {"old.csv": "previous results"})
    _two_renames_with(monkeypatch, lambda: os.kill(os.getpid(), signal.SIGINT))
    with pytest.raises(KeyboardInterrupt), building_folder(tmp_path / "r") as folder:
        (folder / "new.csv").write_text("new results")
    monkeypatch.undo()
    assert tree(tmp_path / "r") == {MANIFEST_NAME: (tmp_path / "r" / MANIFEST_NAME).read_bytes(),
                                    "new.csv": b"new results"}
    assert sorted(os.listdir(tmp_path)) == ["r"]


def test_an_error_between_the_renames_keeps_the_previous_results_for_the_next_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An exception where no signal is involved: the holder and its journal stay, and the next
    run into the folder puts the previous results back."""
    own_folder(tmp_path / "r", {"old.csv": "previous results"})

    def fail() -> None:
        raise KeyboardInterrupt

    _two_renames_with(monkeypatch, fail)
    with pytest.raises(KeyboardInterrupt), building_folder(tmp_path / "r") as folder:
        (folder / "new.csv").write_text("new results")
    monkeypatch.undo()
    atomic.clean_stale(tmp_path / "r")
    assert (tmp_path / "r" / "old.csv").read_text() == "previous results"

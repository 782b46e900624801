"""A `sweep --jobs 2` whose parent is killed leaves no process behind; a killed worker is one line.

The sweep runs as a real command (a subprocess); its descendants (the pool's two workers,
and the resource tracker where they are spawned) are taken with psutil while it runs. kill -9
of the parent (what the OOM killer does too) and SIGHUP must leave none of them alive: the
workers die with their parent (``prctl(PR_SET_PDEATHSIG)``) and a tracker ends when
nothing holds its pipe. A worker killed mid-sweep is one line on stderr and exit 1, the
parts kept, and ``--resume`` finishes the same table as a clean run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import psutil
import pytest

from stagedecouple.cli import main
from stagedecouple.studies.sweep import WORKER_DIED

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the kernel's parent-death signal is Linux's")

LONG = ["--vary", "cutoff=2:80:400", "--vary", "pole_hz=15:25:500", "--chunk", "2000",
        "--duration", "0.3", "--jobs", "2"]
"""200,000 designs in 100 chunks: seconds of work, killed after its first chunk."""

GONE_WITHIN_S = 60.0
"""How long a test waits for processes to end before it fails (a bound on a failure, not on
speed: they end within a second on an idle machine)."""


def alive(procs: Sequence[psutil.Process]) -> list[psutil.Process]:
    """The processes still running (a zombie has ended: only its exit status is left)."""
    left = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                left.append(p)
        except psutil.NoSuchProcess:
            pass
    return left


def wait_gone(procs: Sequence[psutil.Process]) -> list[psutil.Process]:
    """Poll until none of ``procs`` runs, or :data:`GONE_WITHIN_S`; those left."""
    deadline = time.monotonic() + GONE_WITHIN_S
    while alive(procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive(procs)


def wait_for(condition: Callable[[], object], what: str) -> None:
    """Poll ``condition()`` until it holds (fail after a generous while)."""
    deadline = time.monotonic() + 300
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


@contextmanager
def tree(proc: subprocess.Popen[str]) -> Iterator[list[psutil.Process]]:
    """The descendants of ``proc``, filled by the caller; whatever is left is killed after."""
    found: list[psutil.Process] = []
    parent = psutil.Process(proc.pid)
    try:
        yield found
    finally:
        for p in alive([parent, *found]):  # a failed test leaves nothing
            p.kill()
        proc.wait()


def workers(procs: Sequence[psutil.Process]) -> list[psutil.Process]:
    """The pool's worker processes among ``procs`` (the sweep's descendants): all but
    multiprocessing's resource tracker, which a pool of spawned workers starts."""
    return [p for p in procs if "multiprocessing.resource_tracker" not in " ".join(p.cmdline())]


def start_sweep(out: Path, args: Sequence[str], stderr: Path) -> subprocess.Popen[str]:
    with stderr.open("w") as err:  # a file, not a pipe: a process left holding it hangs nothing
        return subprocess.Popen([sys.executable, "-m", "stagedecouple", "sweep", *args,
                                 "--out", str(out)], stdout=subprocess.DEVNULL, stderr=err,
                                text=True)


def running_with_workers(proc: subprocess.Popen[str], parts: Path,
                         found: list[psutil.Process]) -> None:
    """Wait until a chunk is written (the workers compute), then take the descendants."""
    wait_for(lambda: list(parts.glob("chunk-*.parquet")) or proc.poll() is not None,
             "no chunk written")
    assert proc.poll() is None, "the sweep ended before it was killed"
    found += psutil.Process(proc.pid).children(recursive=True)
    assert len(workers(found)) == 2, [p.cmdline() for p in found]


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGHUP], ids=["kill-9", "sighup"])
def test_killing_the_parent_leaves_no_process(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "s.parquet"
    err = tmp_path / "stderr"
    proc = start_sweep(out, LONG, err)
    with tree(proc) as found:
        running_with_workers(proc, Path(f"{out}.parts"), found)
        proc.send_signal(signum)
        proc.wait(timeout=GONE_WITHIN_S)
        assert wait_gone(found) == []
    if signum == signal.SIGHUP:  # as SIGTERM and Ctrl-C (tests/test_cli_contract.py): exit 130
        text = err.read_text()
        assert proc.returncode == 130, text
        assert "Traceback" not in text and "Warning" not in text, text
        assert text.strip().splitlines()[-1] == "stagedecouple: error: interrupted"
    assert not out.exists()


@pytest.mark.slow
def test_a_killed_worker_is_one_line_and_resume_finishes_the_table(tmp_path: Path) -> None:
    args = ["--vary", "cutoff=2:80:40", "--vary", "pole_hz=15:25:250", "--chunk", "250",
            "--duration", "0.3"]
    clean = tmp_path / "clean.parquet"
    main(["sweep", *args, "--out", str(clean)])
    out = tmp_path / "s.parquet"
    parts = Path(f"{out}.parts")
    err = tmp_path / "stderr"
    proc = start_sweep(out, [*args, "--jobs", "2"], err)
    with tree(proc) as found:
        running_with_workers(proc, parts, found)
        os.kill(workers(found)[0].pid, signal.SIGKILL)
        proc.wait(timeout=GONE_WITHIN_S)
        assert wait_gone(found) == []  # the other worker and the trackers end too
    text = err.read_text()
    assert proc.returncode == 1, text
    assert "Traceback" not in text and "Warning" not in text, text
    said = [line for line in text.splitlines() if "stagedecouple:" in line]
    assert said == [f"stagedecouple: error: {WORKER_DIED}"]
    done = len(list(parts.glob("chunk-*.parquet")))
    assert 1 <= done < 40  # the parts written are kept, and it did not finish
    assert not out.exists()
    main(["sweep", *args, "--jobs", "2", "--out", str(out), "--resume"])
    assert out.read_bytes() == clean.read_bytes()
    assert not parts.exists()


NOHUP = ("import os, signal, sys; signal.signal(signal.SIGHUP, signal.SIG_IGN); "
         "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")
"""``nohup``'s part, for any platform: SIGHUP ignored, then the command exec'd (an ignored
signal stays ignored across ``exec``)."""


def test_a_sweep_started_under_nohup_outlives_a_hangup(tmp_path: Path) -> None:
    """``nohup stagedecouple sweep --jobs 2 &`` then a SIGHUP to its whole process group (as
    when the terminal closes): neither the command nor its workers end; it writes the table."""
    out = tmp_path / "s.parquet"
    err = tmp_path / "stderr"
    with err.open("w") as stderr:
        proc = subprocess.Popen([sys.executable, "-c", NOHUP, "-m", "stagedecouple", "sweep",
                                 *LONG, "--out", str(out)], stdout=subprocess.DEVNULL,
                                stderr=stderr, text=True, start_new_session=True)
    with tree(proc) as found:
        running_with_workers(proc, Path(f"{out}.parts"), found)
        os.killpg(proc.pid, signal.SIGHUP)
        proc.wait(timeout=300)
    text = err.read_text()
    assert proc.returncode == 0, text
    assert "interrupted" not in text and "Traceback" not in text, text
    assert out.exists() and not Path(f"{out}.parts").exists()

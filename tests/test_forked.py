"""_forked.forked_map: the plain loop's results, from forked children where it may fork.

Run in a fresh interpreter, whose threads the script controls (a test process may have
threads of its own, and there the map runs every item in this process, as it must).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

_SCRIPT = """
import json, os, sys, threading, time
from stagedecouple._forked import forked_map

def square(x):
    if x == int(sys.argv[2]):
        raise ValueError(f"item {x}")
    return x * x, os.getpid()

if sys.argv[1] == "thread":  # another thread running: no fork
    threading.Thread(target=time.sleep, args=(2,), daemon=True).start()
if sys.argv[1] == "refused":  # the second fork fails, as at a process limit (EAGAIN)
    forks, real_fork = [], os.fork
    def fork():
        forks.append(1)
        if len(forks) == 2:
            raise BlockingIOError(11, "Resource temporarily unavailable")
        return real_fork()
    os.fork = fork
    fds = len(os.listdir("/proc/self/fd"))
    try:
        forked_map(lambda x: bytes(200_000), list(range(6)), jobs=3)  # more than a pipe holds
    except BlockingIOError:
        try:
            os.waitpid(-1, os.WNOHANG)
            left = True
        except ChildProcessError:  # no child left, not even a zombie
            left = False
        print(json.dumps({"left": left, "fds": len(os.listdir("/proc/self/fd")) - fds}))
    sys.exit(0)
try:
    out = forked_map(square, list(range(7)), jobs=int(sys.argv[3]))
    print(json.dumps({"values": [v for v, _ in out], "pids": [p for _, p in out],
                      "me": os.getpid()}))
except ValueError as e:
    print(json.dumps({"error": str(e), "me": os.getpid()}))
"""


def _run(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _SCRIPT, *args], capture_output=True,
                         text=True, check=True, timeout=60)
    return json.loads(out.stdout)


def test_items_are_shared_between_this_process_and_children_in_order() -> None:
    r = _run("plain", "-1", "3")
    assert r["values"] == [x * x for x in range(7)]
    pids = r["pids"]
    assert pids[:3] == [r["me"]] * 3  # the first run of items here
    assert len(set(pids)) == 3 and pids[3] == pids[4] == pids[5] != pids[6]


def test_a_failing_child_has_its_items_run_here_and_raises_as_the_loop_would() -> None:
    r = _run("plain", "5", "2")
    assert r == {"error": "item 5", "me": r["me"]}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/fd")
def test_a_refused_fork_ends_the_children_started_and_closes_their_pipes() -> None:
    assert _run("refused", "-1", "3") == {"left": False, "fds": 0}


def test_with_another_thread_or_one_job_every_item_runs_here() -> None:
    for args in (("thread", "-1", "3"), ("plain", "-1", "1")):
        r = _run(*args)
        assert r["values"] == [x * x for x in range(7)] and set(r["pids"]) == {r["me"]}



_ORPHAN_SCRIPT = """
import sys, time
from stagedecouple import _forked

if sys.argv[1] == "watchdog":  # as where the kernel cannot send the signal
    _forked._kernel_kills_with = lambda parent: False
_forked.forked_map(lambda x: time.sleep(600), list(range(3)), jobs=3)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks; the kernel's signal")
@pytest.mark.parametrize("how", ["kernel", "watchdog"])
def test_children_die_with_a_killed_parent(how: str) -> None:
    from test_workers_sweep import wait_for, wait_gone

    psutil = pytest.importorskip("psutil")
    proc = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT, how])
    parent = psutil.Process(proc.pid)
    children: list = []
    try:
        wait_for(lambda: len(parent.children()) == 2, "the children were not started")
        children += parent.children()
        proc.kill()
        proc.wait()
        assert wait_gone(children) == []
    finally:
        for p in children:
            if p.is_running():
                p.kill()


def test_a_worker_whose_parent_died_already_ends_itself() -> None:
    """The race: the parent died before the worker asked the kernel to kill it with it
    (the worker's parent is someone else by then): it kills itself at once."""
    code = ("import os\nfrom stagedecouple._forked import die_with_parent\n"
            "die_with_parent(os.getppid() + 1)\nprint('still alive')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == -9 and r.stdout == ""


_DEATH_SCRIPT = """
import json, os, signal, sys
from stagedecouple._forked import WorkerDied, forked_map

me = os.getpid()

def fn(x):
    if x == 5 and os.getpid() != me:  # in the child; run again here, it would kill this one
        os.kill(os.getpid(), getattr(signal, sys.argv[1]))
    return x * x

try:
    print(json.dumps({"values": forked_map(fn, list(range(7)), jobs=2)}))
except WorkerDied as err:
    print(json.dumps({"died": str(err)}))
"""


@pytest.mark.parametrize("signame", ["SIGKILL", "SIGSEGV"])
def test_a_child_killed_by_a_signal_is_worker_died_not_run_again_here(signame: str) -> None:
    """The OOM killer's SIGKILL (or a crash) in a child: its run is not done again in the
    parent, which the same memory (or the same crash) would kill too."""
    r = subprocess.run([sys.executable, "-c", _DEATH_SCRIPT, signame], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    died = json.loads(r.stdout)["died"]
    assert died.startswith("a worker process died") and f"killed by {signame}" in died
    assert "\n" not in died


_SIGCHLD_SCRIPT = """
import json, os, signal, sys, time
from stagedecouple._forked import forked_map

signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the system reaps each child as it ends
me, kills, real_kill = os.getpid(), [], os.kill
os.kill = lambda pid, signum: (kills.append(pid), real_kill(pid, signum))

def fn(x):
    if os.getpid() == me and sys.argv[1] == "raise":
        while True:  # until the child has ended (and been reaped): no child left
            try:
                os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            time.sleep(0.01)
        raise ValueError("here")
    return x * x

try:
    out = forked_map(fn, [0, 1], jobs=2)
except ValueError as err:
    out = str(err)
print(json.dumps({"out": out, "kills": kills}))
"""


@pytest.mark.parametrize("how", ["collected", "raise"])
def test_with_sigchld_ignored_an_ended_child_is_never_signalled(how: str) -> None:
    """The system reaps a child as it ends when SIGCHLD is ignored, and its pid may be
    another process's at once: the map sends no signal to a child that ended, whether it
    collected its results or an error here ends the map."""
    r = subprocess.run([sys.executable, "-c", _SIGCHLD_SCRIPT, how], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {"out": [0, 1] if how == "collected" else "here",
                                    "kills": []}


_NOHUP_SCRIPT = """
import json, os, signal, sys, time
from stagedecouple._forked import forked_map

signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as nohup starts it
go, ready = sys.argv[1], sys.argv[2]

def fn(x):
    open(f"{ready}.{x}", "w").close()
    while not os.path.exists(go):  # until the test has sent SIGHUP
        time.sleep(0.01)
    return x * x, os.getpid()

out = forked_map(fn, [0, 1, 2], jobs=3)
print(json.dumps({"values": [v for v, _ in out], "processes": len({p for _, p in out})}))
"""


@pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="no SIGHUP")
def test_children_of_a_run_that_ignores_sighup_keep_it_ignored(tmp_path: Path) -> None:
    """Under nohup a hang-up (to the whole process group, as the terminal sends it) ends
    neither the run nor its children."""
    go, ready = tmp_path / "go", tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-c", _NOHUP_SCRIPT, str(go), str(ready)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(tmp_path.glob("ready.*"))) < 3 and proc.poll() is None:
            assert time.monotonic() < deadline, "the children were not started"
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGHUP)
        go.touch()
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert json.loads(out) == {"values": [0, 1, 4], "processes": 3}  # none run again here

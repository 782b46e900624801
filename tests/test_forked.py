"""_forked.forked_map: the plain loop's results, from forked children where it may fork.

Run in a fresh interpreter, whose threads the script controls (a test process may have
threads of its own, and there the map runs every item in this process, as it must).
"""

from __future__ import annotations

import json
import subprocess
import sys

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

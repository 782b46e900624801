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
import warnings
from pathlib import Path

import pytest

from stagedecouple._forked import TRACKER_WARNINGS, quiet_resource_tracker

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


@pytest.mark.parametrize("quiet", [True, False], ids=["quieted", "as-multiprocessing-has-it"])
def test_the_resource_tracker_does_not_warn_after_the_last_line(quiet: bool) -> None:
    """Interrupted, the spawned workers of the pool die holding what multiprocessing's
    resource tracker tracks; the tracker, which shares the command's stderr and outlives
    it, cleans up and warns after the command's last line. A process that dies so (here:
    a tracked semaphore that is already gone) leaves nothing on stderr once the pool's
    filter is set; without it the tracker's warnings show."""
    code = "\n".join([
        "import os",
        "from stagedecouple._forked import quiet_resource_tracker",
        "quiet_resource_tracker()" if quiet else "",
        "from multiprocessing import resource_tracker",
        "resource_tracker.ensure_running()",
        "resource_tracker.register('/stagedecouple-nonexistent', 'semaphore')",
        "os._exit(0)",
    ])
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=60)  # the tracker holds stderr open until it is done
    assert child.returncode == 0
    if quiet:
        assert child.stderr == ""
    else:
        assert "resource_tracker: There appear to be 1 leaked semaphore" in child.stderr


def test_the_tracker_filter_is_added_once_and_only_for_children(monkeypatch) -> None:
    monkeypatch.setattr(sys, "warnoptions", list(sys.warnoptions))
    quiet_resource_tracker()
    quiet_resource_tracker()
    assert sys.warnoptions.count(TRACKER_WARNINGS) == 1
    with pytest.warns(UserWarning, match="resource_tracker"):  # this process: as it was
        warnings.warn("resource_tracker: a warning of this process", stacklevel=1)


_POOL_SCRIPT = """
import json, multiprocessing, os, signal, sys, threading, time
from stagedecouple._forked import WorkerDied, pooled

def work(x):
    if x == 3 and sys.argv[2] == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if x == 3 and sys.argv[2] == "raise":
        raise ValueError("item 3")
    if sys.argv[2] == "interrupt":
        open(os.path.join(sys.argv[3], str(os.getpid())), "w").close()
        time.sleep(600)
    return x * x, os.getpid(), multiprocessing.get_start_method()

if __name__ == "__main__":
    if sys.argv[1] == "spawn":  # another thread running: the pool spawns its workers
        threading.Thread(target=time.sleep, args=(600,), daemon=True).start()
    try:
        out = dict(pooled(work, list(range(6)), jobs=2))
        print(json.dumps({"values": [out[i][0] for i in range(6)],
                          "here": any(p == os.getpid() for _, p, _ in out.values()),
                          "start": sorted({s for _, _, s in out.values()})}))
    except (WorkerDied, ValueError) as err:
        print(json.dumps({"error": type(err).__name__, "text": str(err)}))
    except KeyboardInterrupt:
        pids = [int(name) for name in os.listdir(sys.argv[3])]
        def running(pid):
            try:
                os.kill(pid, 0)
                return True
            except ProcessLookupError:
                return False
        # the pool's children are ended and reaped: none is left running (a grace of 10 s
        # for one still exiting: a CI run once counted a child here; its pid and exit code
        # go to stderr, for whoever meets it again)
        deadline = time.monotonic() + 10.0
        while multiprocessing.active_children() and time.monotonic() < deadline:
            time.sleep(0.05)
        left = multiprocessing.active_children()
        for child in left:
            print(f"left: {child.name} pid {child.pid} exitcode {child.exitcode}", file=sys.stderr)
        print(json.dumps({"interrupted": len(pids), "running": [p for p in pids if running(p)],
                          "children": len(left)}))
"""


def _pool_run(tmp_path: Path, start: str, how: str) -> dict:
    script = tmp_path / "pool_script.py"  # a file: a spawned worker imports it for ``work``
    script.write_text(_POOL_SCRIPT)
    r = subprocess.run([sys.executable, str(script), start, how, str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_the_pool_gives_every_result_from_its_workers(tmp_path: Path, start: str) -> None:
    r = _pool_run(tmp_path, start, "plain")
    assert r == {"values": [x * x for x in range(6)], "here": False, "start": [start]}


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_a_killed_pool_worker_is_worker_died_and_an_error_is_raised_here(
    tmp_path: Path, start: str
) -> None:
    from stagedecouple._forked import WORKER_DIED

    assert _pool_run(tmp_path, start, "kill") == {"error": "WorkerDied", "text": WORKER_DIED}
    assert _pool_run(tmp_path, start, "raise") == {"error": "ValueError", "text": "item 3"}


@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="no SIGINT")
@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_ctrl_c_ends_and_reaps_the_pool_workers(tmp_path: Path, start: str) -> None:
    script = tmp_path / "pool_script.py"
    script.write_text(_POOL_SCRIPT)
    ready = tmp_path / "ready"
    ready.mkdir()
    proc = subprocess.Popen([sys.executable, str(script), start, "interrupt", str(ready)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(ready.iterdir())) < 2 and proc.poll() is None:
            assert time.monotonic() < deadline, "the workers were not started"
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert json.loads(out) == {"interrupted": 2, "running": [], "children": 0}, err


@pytest.mark.skipif(not hasattr(signal, "raise_signal"), reason="no signal.raise_signal")
def test_a_second_ctrl_c_while_the_pool_shuts_down_waits_for_the_shutdown(monkeypatch) -> None:
    # the interrupt lands inside pooled's own finally, between the two shutdowns: it must
    # not leave the executor to concurrent.futures' exit hook (whose wakeup races its close)
    from concurrent.futures import ProcessPoolExecutor

    from stagedecouple._forked import pooled

    real, waits = ProcessPoolExecutor.shutdown, []

    def shutdown(self, wait=True, *, cancel_futures=False):  # type: ignore[no-untyped-def]
        waits.append(wait)
        if not wait:
            signal.raise_signal(signal.SIGINT)  # delivered here, at once, in this thread
        real(self, wait=wait, cancel_futures=cancel_futures)

    monkeypatch.setattr(ProcessPoolExecutor, "shutdown", shutdown)
    results = pooled(abs, [-1, -2, -3, -4], jobs=1)
    assert next(results)[1] in (1, 2, 3, 4)
    with pytest.raises(KeyboardInterrupt):
        results.close()  # the caller leaves early: the workers are ended, then Ctrl-C
    assert waits == [False, True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

"""reproduce's section workers: they die with a killed parent, and a killed one is an error.

The sections here are stand-ins (module-level functions of the script, which the forked
workers have): one sleeps, so that the parent can be killed while its workers run; one
kills its own worker, which multiprocessing's pool would replace, waiting for ever for
the result of the task it lost.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from stagedecouple._forked import WORKER_DIED
from test_workers_sweep import wait_for, wait_gone

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="forks; the kernel's parent-death signal is Linux's")

_SCRIPT = """
import os, signal, sys, threading, time
from stagedecouple._forked import WorkerDied
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.reproduce import _computed
from stagedecouple.report.sections import Section, SectionOutput

def quick(params):
    return SectionOutput()

def slow(params):
    time.sleep(600)
    return SectionOutput()

def killed(params):
    time.sleep(0.2)  # the other section has started
    os.kill(os.getpid(), signal.SIGKILL)

def waiting(params):  # says it runs, then waits for the test's word
    open(os.environ["READY"] + str(os.getpid()), "w").close()
    while not os.path.exists(os.environ["GO"]):
        time.sleep(0.01)
    return SectionOutput()

if __name__ == "__main__":
    if sys.argv[2] == "spawn":  # another thread: the pool spawns its workers
        threading.Thread(target=time.sleep, args=(600,), daemon=True).start()
    if sys.argv[1] == "hup":  # as nohup starts it
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    build = {"sleep": slow, "kill": killed, "hup": waiting}[sys.argv[1]]
    last = waiting if sys.argv[1] == "hup" else slow
    sections = [Section(k, k, b, k) for k, b in (("a", quick), ("b", build), ("c", last))]
    try:
        _computed(StageParameters(), sections, 2, lambda i, out: None)
        print("done")
    except WorkerDied as err:
        print(err)
"""


def _script(tmp_path: Path) -> str:
    """The script as a file (a spawned worker imports it to find the sections)."""
    path = tmp_path / "sections_script.py"
    path.write_text(_SCRIPT)
    return str(path)


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_the_section_workers_die_with_a_killed_parent(tmp_path: Path, start: str) -> None:
    proc = subprocess.Popen([sys.executable, _script(tmp_path), "sleep", start])
    parent = psutil.Process(proc.pid)
    children: list[psutil.Process] = []
    try:
        started = 3 if start == "spawn" else 2  # spawned: and multiprocessing's tracker
        wait_for(lambda: len(parent.children()) == started, "the workers were not started")
        children += parent.children()
        proc.kill()
        proc.wait()
        assert wait_gone(children) == []
    finally:
        for p in children:
            if p.is_running():
                p.kill()
        proc.kill()
        proc.wait()


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_a_killed_section_worker_is_an_error_not_a_hang(tmp_path: Path, start: str) -> None:
    r = subprocess.run([sys.executable, _script(tmp_path), "kill", start], capture_output=True,
                       text=True, timeout=120)  # without the check: it waits for ever
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == WORKER_DIED


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_section_workers_of_a_run_that_ignores_sighup_outlive_a_hangup(
    tmp_path: Path, start: str
) -> None:
    """Under nohup a hang-up to the whole process group (as the terminal sends it) leaves
    the workers running: the sections end and the run finishes."""
    go, ready = tmp_path / "go", tmp_path / "ready-"
    env = {**os.environ, "GO": str(go), "READY": str(ready)}
    proc = subprocess.Popen([sys.executable, _script(tmp_path), "hup", start], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:  # both workers in a waiting section
        wait_for(lambda: len(list(tmp_path.glob("ready-*"))) == 2 or proc.poll() is not None,
                 "the workers were not started")
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGHUP)
        go.touch()
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert out.strip() == "done"

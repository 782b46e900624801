"""reproduce's section workers: they die with a killed parent, and a killed one is an error.

The sections here are stand-ins (module-level functions of the script, which the forked
workers have): one sleeps, so that the parent can be killed while its workers run; one
kills its own worker, which multiprocessing's pool would replace, waiting for ever for
the result of the task it lost.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from stagedecouple.report.reproduce import WORKER_DIED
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

if __name__ == "__main__":
    if sys.argv[2] == "spawn":  # another thread: the pool spawns its workers
        threading.Thread(target=time.sleep, args=(600,), daemon=True).start()
    build = {"sleep": slow, "kill": killed}[sys.argv[1]]
    sections = [Section(k, k, b, k) for k, b in (("a", quick), ("b", build), ("c", slow))]
    try:
        _computed(StageParameters(), sections, 2, lambda i, out: None)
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

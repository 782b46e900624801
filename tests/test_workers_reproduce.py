"""reproduce's section workers: they die with a killed parent, and a killed one is an error.

The sections here are stand-ins (module-level functions of the script, which the forked
workers have): one sleeps, so that the parent can be killed while its workers run; one
kills its own worker, which multiprocessing's pool would replace, waiting for ever for
the result of the task it lost.
"""

from __future__ import annotations

import subprocess
import sys

import psutil
import pytest

from stagedecouple.report.reproduce import WORKER_DIED
from test_workers_sweep import wait_for, wait_gone

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="forks; the kernel's parent-death signal is Linux's")

_SCRIPT = """
import os, signal, sys, time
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

build = {"sleep": slow, "kill": killed}[sys.argv[1]]
sections = [Section(k, k, b, k) for k, b in (("a", quick), ("b", build), ("c", slow))]
try:
    _computed(StageParameters(), sections, 2, lambda i, out: None)
except WorkerDied as err:
    print(err)
"""


def test_the_section_workers_die_with_a_killed_parent() -> None:
    proc = subprocess.Popen([sys.executable, "-c", _SCRIPT, "sleep"])
    parent = psutil.Process(proc.pid)
    children: list[psutil.Process] = []
    try:
        wait_for(lambda: len(parent.children()) == 2, "the workers were not started")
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


def test_a_killed_section_worker_is_an_error_not_a_hang() -> None:
    r = subprocess.run([sys.executable, "-c", _SCRIPT, "kill"], capture_output=True,
                       text=True, timeout=120)  # without the check: it waits for ever
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == WORKER_DIED

"""Benchmark: ``stagedecouple reproduce`` (issue 11, goal 5), per section and whole.

Three parts, in one run:

1. **Each section on one core.** For each section of
   :data:`stagedecouple.report.reproduce.SECTIONS`, ``--repeat`` times, a process
   forked from one that has imported only the command line (as the command's
   workers are) imports the section's module and runs its data function (with the
   worker's ``gc.freeze`` after the import); the
   median CPU seconds of the import and of the data function are printed, and the
   longest-first (LPT) schedule of the medians on ``--jobs`` workers.
2. **The critical path of a real run.** :func:`~stagedecouple.report.reproduce.reproduce`
   with ``--jobs`` workers, each section timed in its worker (CPU seconds, its
   imports included): the CPU each worker spent, and the critical path — the
   command's start-up CPU plus the busiest worker's CPU plus the parent's CPU after
   the workers — which is what the wall time would be on idle cores.
3. **The whole command**: ``stagedecouple reproduce --out DIR`` as a separate
   process, ``--repeat`` times; the median wall time and CPU (user + system, the
   workers included).

The load average is printed before and after: on a busy machine the wall times are
the machine's, and the CPU seconds and the critical path are the figures to compare.
No time is asserted. Run by hand, not in CI (about 1 min)::

    python benchmarks/bench_reproduce.py
    python benchmarks/bench_reproduce.py --repeat 5
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the command line sets them

import argparse  # noqa: E402
import gc  # noqa: E402
import heapq  # noqa: E402
import importlib  # noqa: E402
import pickle  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from pathlib import Path  # noqa: E402

import stagedecouple.cli.app  # noqa: E402, F401  (what the command has imported at the fork)
from stagedecouple.model.parameters import StageParameters  # noqa: E402
from stagedecouple.report import reproduce as rep  # noqa: E402
from stagedecouple.report import sections as _sections  # noqa: E402
from stagedecouple.report.sections import Build, Section, SectionOutput  # noqa: E402

_DEFERRED: type | tuple[()] = getattr(_sections, "Deferred", ())
"""Deferred data functions (none before they existed: the benchmark runs on older trees too)."""


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


_PARTS: type | tuple[()] = getattr(_sections, "Parts", ())


def _tasks(section: Section) -> list[tuple[str, Build]]:
    """A section's tasks as the command runs them: a ``Parts`` section's parts one each."""
    if isinstance(section.build, _PARTS):
        return [(f"{section.key}/{j}", part)
                for j, part in enumerate(section.build.parts)]  # type: ignore[attr-defined]
    return [(section.key, section.build)]


def _in_child(build: Build) -> tuple[float, float]:
    """(import CPU s, data function CPU s) of one task, in a forked process."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        os.close(read)
        gc.freeze()  # as the command's worker does (report.reproduce._worker_start, _run)
        t0 = time.process_time()
        if isinstance(build, _DEFERRED):
            build = getattr(importlib.import_module(build.module), build.name)  # type: ignore[attr-defined]
            gc.collect()
            gc.freeze()
        t1 = time.process_time()
        build(StageParameters())
        t2 = time.process_time()
        os.write(write, pickle.dumps((t1 - t0, t2 - t1)))
        os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as handle:
        data = handle.read()
    os.waitpid(pid, 0)
    result: tuple[float, float] = pickle.loads(data)
    return result


def _lpt(costs: dict[str, float], workers: int) -> list[tuple[float, list[str]]]:
    """Longest first onto the least loaded worker: (load, sections) of each worker."""
    bins: list[tuple[float, int, list[str]]] = [(0.0, i, []) for i in range(workers)]
    for key in sorted(costs, key=lambda k: -costs[k]):
        load, i, keys = heapq.heappop(bins)
        heapq.heappush(bins, (load + costs[key], i, [*keys, key]))
    return [(load, keys) for load, _, keys in sorted(bins, key=lambda b: b[1])]


def per_section(repeat: int, jobs: int) -> dict[str, float]:
    print(f"1. each section on one core, median of {repeat} (CPU s; {_load()})")
    tasks = [task for s in rep.SECTIONS for task in _tasks(s)]
    runs: dict[str, list[tuple[float, float]]] = {key: [] for key, _ in tasks}
    for _ in range(repeat):
        for key, task in tasks:
            runs[key].append(_in_child(task))
    medians = {}
    print(f"   {'section':15s} {'import':>7s} {'build':>7s}")
    for key, values in runs.items():
        imp = statistics.median(v[0] for v in values)
        build = statistics.median(v[1] for v in values)
        medians[key] = build
        print(f"   {key:15s} {imp:7.2f} {build:7.2f}")
    print(f"   {'sum':15s} {'':7s} {sum(medians.values()):7.2f}")
    for i, (load, keys) in enumerate(_lpt(medians, jobs)):
        print(f"   LPT worker {i + 1}: {load:.2f} s  ({', '.join(keys)})")
    return medians


@dataclass(frozen=True)
class _Timed:
    """A data function that also returns its CPU seconds and its process id."""

    name: str
    build: Build

    def __call__(self, params: StageParameters) -> SectionOutput:
        t0 = time.process_time()
        out = self.build(params)
        cpu = time.process_time() - t0
        return replace(out, context={**out.context,
                                     f"_bench:{self.name}": (os.getpid(), cpu)})


def _timed(section: Section) -> Section:
    tasks = [_Timed(key, build) for key, build in _tasks(section)]
    if isinstance(section.build, _PARTS):
        return replace(section, build=_PARTS(tuple(tasks)))  # type: ignore[operator]
    return replace(section, build=tasks[0])


def critical_path(jobs: int) -> None:
    print(f"2. a real run with --jobs {jobs}, each section timed in its worker ({_load()})")
    start = subprocess.run(  # the command's start-up: Python, the command line, the report
        [sys.executable, "-c", "import time, stagedecouple.cli.app, stagedecouple.cli.report, "
         "stagedecouple.report.reproduce; print(time.process_time())"],
        capture_output=True, text=True, check=True)
    startup = float(start.stdout)
    timed = [_timed(s) for s in rep.SECTIONS]
    seen: dict[str, tuple[int, float]] = {}
    done_at: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        parent0 = time.process_time()

        # the timed copies report their CPU through the context; read them as they come
        result_outputs: dict[str, SectionOutput] = {}
        original = rep._computed

        def spy(params: StageParameters, sections: Sequence[Section], jobs: int,
                done: Callable[[int, SectionOutput], None]) -> None:
            def on_done(i: int, out: SectionOutput) -> None:
                result_outputs[sections[i].key] = out
                done(i, out)
            original(params, sections, jobs, on_done)
            done_at.append(time.process_time())

        rep._computed = spy
        try:
            rep.reproduce(StageParameters(), Path(tmp) / "out", jobs=jobs, sections=timed)
        finally:
            rep._computed = original
        wall = time.perf_counter() - t0
        parent_after = time.process_time() - done_at[-1]
        parent_total = time.process_time() - parent0
    for out in result_outputs.values():
        for name, value in out.context.items():
            if name.startswith("_bench:"):
                seen[name.removeprefix("_bench:")] = value
    workers: dict[int, list[tuple[str, float]]] = {}
    for key, (pid, cpu) in seen.items():
        workers.setdefault(pid, []).append((key, cpu))
    busiest = 0.0
    for i, items in enumerate(workers.values()):
        load = sum(c for _, c in items)
        busiest = max(busiest, load)
        print(f"   worker {i + 1}: {load:.2f} s CPU  "
              f"({', '.join(f'{k} {c:.2f}' for k, c in items)})")
    print(f"   start-up (python, command line, report modules): {startup:.2f} s CPU")
    print(f"   parent after the workers (report.html, writing): {parent_after:.2f} s CPU; "
          f"parent in all {parent_total:.2f} s CPU")
    print(f"   critical path: {startup + busiest + parent_after:.2f} s "
          f"(this run's wall in-process: {wall:.2f} s)")


def whole_command(repeat: int) -> None:
    print(f"3. stagedecouple reproduce --out DIR, median of {repeat} ({_load()})")
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeat):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "from stagedecouple.cli import main; main()",
                            "reproduce", "--out", str(Path(tmp) / f"r{r}")],
                           check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    runs = ", ".join(f"{w:.2f}" for w in walls)
    print(f"   wall {statistics.median(walls):.2f} s (runs {runs}), "
          f"CPU {statistics.median(cpus):.2f} s")
    print(f"   {_load()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each part (median)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (the default 2)")
    args = parser.parse_args()
    per_section(args.repeat, args.jobs)
    critical_path(args.jobs)
    whole_command(args.repeat)


if __name__ == "__main__":
    main()

"""Benchmark: start-up of the command line against ``python -c "import numpy"``.

Issue 11, goal 3: ``stagedecouple --help`` and ``stagedecouple params`` within 3× the
time of ``python -c "import numpy"`` on the same machine. Each of

* ``python -c "import numpy"`` (the yardstick), and the same with one BLAS thread
  (``OPENBLAS_NUM_THREADS=1`` and its kin, as the command line sets them before it
  imports numpy: the default BLAS thread pool costs its start-up, the stricter
  yardstick is the one-thread import),
* ``python -c "import stagedecouple"``,
* ``stagedecouple --help``, ``stagedecouple params``, ``stagedecouple --version``

runs ``--runs`` times (15) as a fresh process, **interleaved** (round by round, the
order rotated each round, after one warm-up round that is not counted), so that a
change of the machine's load falls on all of them alike. Printed: the median and
the smallest wall-clock time, the median CPU time (user + system of the child), and
the ratios of the medians to the medians of the two ``import numpy``, with the load average
(what ``uptime`` shows) before and after. The interpreter is this one
(``sys.executable``), the command line its ``stagedecouple`` script (``python -m
stagedecouple`` where there is none), the environment as it is. Run by hand, not in
CI (about 15 s on an idle machine)::

    python benchmarks/bench_startup.py
    python benchmarks/bench_startup.py --runs 31
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from stagedecouple._threads import BLAS_VARIABLES


def _command_line() -> list[str]:
    """The ``stagedecouple`` script beside this interpreter, else ``python -m stagedecouple``."""
    script = shutil.which("stagedecouple", path=os.path.dirname(sys.executable))
    return [script] if script else [sys.executable, "-m", "stagedecouple"]


NUMPY = 'python -c "import numpy"'
NUMPY_ONE_THREAD = "  the same, one BLAS thread"


def _source_folder() -> str:
    """The folder this ``stagedecouple`` is imported from (its ``src``)."""
    import stagedecouple

    return str(Path(stagedecouple.__file__).resolve().parents[1])


def commands(against: str | None = None) -> dict[str, tuple[list[str], dict[str, str]]]:
    """The command lines timed and their environments, by label (``against``: see above)."""
    default = dict(os.environ)
    one_thread = default | dict.fromkeys(BLAS_VARIABLES, "1")
    todo = {
        NUMPY: ([sys.executable, "-c", "import numpy"], default),
        NUMPY_ONE_THREAD: ([sys.executable, "-c", "import numpy"], one_thread),
        'python -c "import stagedecouple"': ([sys.executable, "-c", "import stagedecouple"],
                                             default),
    }
    if against is None:
        cli = _command_line()
        for argv in (["--help"], ["params"], ["--version"]):
            todo[f"stagedecouple {argv[0]}"] = ([*cli, *argv], default)
        return todo
    module = [sys.executable, "-m", "stagedecouple"]
    for name, folder in (("", _source_folder()), (" (against)", against)):
        env = default | {"PYTHONPATH": folder}
        for argv in (["--help"], ["params"], ["--version"]):
            todo[f"stagedecouple {argv[0]}{name}"] = ([*module, *argv], env)
    return todo


def run_once(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall-clock and CPU time (user + system) of one run of ``argv``, s."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                   env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(runs: int, against: str | None = None
            ) -> dict[str, tuple[list[float], list[float]]]:
    """``runs`` interleaved runs of every command: ``{label: (walls, cpus)}``."""
    todo = commands(against)
    labels = list(todo)
    times: dict[str, tuple[list[float], list[float]]] = {label: ([], []) for label in labels}
    for label in labels:  # warm-up: file cache, .pyc files
        run_once(*todo[label])
    for round_ in range(runs):
        shift = round_ % len(labels)
        for label in labels[shift:] + labels[:shift]:
            wall, cpu = run_once(*todo[label])
            times[label][0].append(wall)
            times[label][1].append(cpu)
    return times


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="runs of each command (15)")
    parser.add_argument("--against", metavar="SRC",
                        help="also time the package in this source folder (its src)")
    args = parser.parse_args()
    if args.against is not None:
        print(f"this: {_source_folder()}; against: {args.against}; python -m stagedecouple")
    print(f"before: {_load()}")
    times = measure(args.runs, args.against)
    print(f"after:  {_load()}")
    numpy = statistics.median(times[NUMPY][0])
    numpy_one = statistics.median(times[NUMPY_ONE_THREAD][0])
    print(f"{args.runs} interleaved runs each; ratio = median / median of import numpy, "
          f"default and one BLAS thread (goal for --help and params: <= 3)")
    print(f"  {'command':<36} {'median':>9} {'min':>9} {'CPU med.':>9} {'ratio':>6} "
          f"{'1 thr.':>6}")
    for label, (walls, cpus) in times.items():
        median = statistics.median(walls)
        print(f"  {label:<36} {median * 1e3:6.0f} ms {min(walls) * 1e3:6.0f} ms "
              f"{statistics.median(cpus) * 1e3:6.0f} ms {median / numpy:5.2f}x "
              f"{median / numpy_one:5.2f}x")


if __name__ == "__main__":
    main()

"""What the benchmarks share: medians of repeated runs, interleaved pairs, the machine's matmul."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def measure(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    """Median wall-clock and CPU seconds of ``repeat`` runs, and the last result."""
    wall, cpu = [], []
    result = None
    for _ in range(max(1, repeat)):
        result = None
        w0, c0 = time.perf_counter(), time.process_time()
        result = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(wall), statistics.median(cpu), result


def measure_interleaved(
    fns: dict[str, Callable[[], Any]], repeat: int, block: int = 1
) -> dict[str, tuple[float, float]]:
    """Median wall-clock and CPU seconds of each of ``fns``, run in turn ``repeat`` times.

    A, B, C, A, B, C, ...: a change of load or of the CPU's clock falls on all of them alike,
    so their ratios (and a marginal cost, the difference of N and N/2) are those of one moment.
    With ``block`` > 1 each runs ``block`` times in a row a turn (A A A, B B B, ...), each run
    timed: a short call then finds its code and data in the caches, as in a loop of calls,
    where one call after another's leaves them cold.
    """
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeat)):
        for name, fn in fns.items():
            for _ in range(max(1, block)):
                w0, c0 = time.perf_counter(), time.process_time()
                fn()
                cpu[name].append(time.process_time() - c0)
                wall[name].append(time.perf_counter() - w0)
    return {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in fns}


def matmul_gflops(repeat: int) -> float:
    """GFLOP/s of a 2000×2000 matrix product (the median run) with this process's BLAS."""
    a = np.random.default_rng(0).standard_normal((2000, 2000))
    wall, _, _ = measure(lambda: a @ a, repeat)
    return 2 * 2000**3 / wall / 1e9


CORETYPES = ("", "Haswell", "SkylakeX", "SapphireRapids", "Zen")
"""OpenBLAS's kernels to try (``OPENBLAS_CORETYPE``; "" its own choice): OpenBLAS picks one
by the CPU's name, not always its widest (an AVX-512 EPYC may get the AVX2 Haswell kernel)."""

_PROBE = """
import sys, time
import numpy as np
from threadpoolctl import threadpool_info
best = 0.0
for n in (2000, 3000):
    a = np.random.default_rng(0).standard_normal((n, n))
    a @ a
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        a @ a
        best = max(best, 2 * n**3 / (time.perf_counter() - t0) / 1e9)
names = [i.get("architecture") or i["internal_api"] for i in threadpool_info()
         if i["user_api"] == "blas"]
print(best, names[0] if names else "?")
"""


def best_matmul_gflops(repeat: int) -> tuple[float, str]:
    """The machine's best one-thread matmul rate, GFLOP/s, and the BLAS kernel that gave it.

    Each of :data:`CORETYPES` in a fresh process (one thread), the best run of ``repeat`` at
    2000 and 3000: the floor of a computation is its arithmetic at the best rate the machine
    shows, not at the rate of the kernel this numpy happens to pick.
    """
    best, name = 0.0, "?"
    for coretype in CORETYPES:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
               "MKL_NUM_THREADS": "1", "OPENBLAS_CORETYPE": coretype}
        run = subprocess.run([sys.executable, "-c", _PROBE, str(max(1, repeat))], env=env,
                             capture_output=True, text=True, check=False)
        if run.returncode != 0 or not run.stdout.strip():
            continue
        rate, kernel = run.stdout.split()
        if float(rate) > best:
            best, name = float(rate), kernel
    return best, name

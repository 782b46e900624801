"""What the benchmarks share: medians of repeated runs, and the machine's matmul rate."""

from __future__ import annotations

import statistics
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


def matmul_gflops(repeat: int) -> float:
    """GFLOP/s of a 2000×2000 matrix product (the median run): what the machine can do."""
    a = np.random.default_rng(0).standard_normal((2000, 2000))
    wall, _, _ = measure(lambda: a @ a, repeat)
    return 2 * 2000**3 / wall / 1e9

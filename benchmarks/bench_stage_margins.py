"""Benchmark: the 6-DOF loop's disk margins, the six searches side by side against one at a time.

``stage_loop_margins`` (what ``step --stage six.toml`` prints) refines each task axis's disk
margin by a golden-section search in log f. The searches run side by side
(:func:`stagedecouple.loop.stage_margins._disk_margins` of the six loop gains: every axis's
two points of a step in one evaluation of the loop's shared parts); the baseline is the same
function given one loop gain at a time (the search as it ran before, a new evaluation of the
parts for every axis's every step). Both run interleaved ``--repeat`` times on the example
stage's sampled loop (the hybrid drive, the default loop); medians of the CPU times, their
ratio, and a check that both give the same numbers bit for bit. The whole
``stage_loop_margins`` is timed beside them for scale. Print ``uptime`` with the figures.

    .venv/bin/python benchmarks/bench_stage_margins.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.stage_loop import axis_controllers, sampled_loop_parts
from stagedecouple.loop.stage_margins import (
    _block_diagonal,
    _ComposedLoop,
    _disk_margins,
    _grid,
    axis_loop_gains,
    stage_loop_margins,
)
from stagedecouple.model.rigid_file import example_stage


def composed_gains(loop: LoopSettings) -> list[Any]:
    """The six loop gains of the example stage's hybrid loop as ``_margins`` builds them."""
    st = example_stage()
    t = distribution_system(st, HybridPointDrive())
    controllers = axis_controllers(st, loop)
    gains = axis_loop_gains(st, t, controllers=controllers, loop=loop)
    true, sampled, parts = sampled_loop_parts(st, t, controllers, loop)
    delay = 0 if loop.sample_rate_hz is None else loop.delay_samples
    pose = np.asarray(st.pose_map(), dtype=float)
    block = _block_diagonal(parts)
    cache: dict[bytes, Any] = {}
    return [_ComposedLoop(g.A, g.B, g.C, g.D, dt=g.dt,
                          parts=(true, sampled, delay, block, pose, k, "closed", cache))
            for k, g in enumerate(gains.values())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    loop = LoopSettings()
    composed = composed_gains(loop)
    grids = [_grid(c) for c in composed]
    st = example_stage()
    t = distribution_system(st, HybridPointDrive())
    side, alone, whole = [], [], []
    same = True
    for _ in range(args.repeat):
        a = time.process_time()
        together = _disk_margins(composed, grids)
        b = time.process_time()
        one_by_one = [_disk_margins([c], [g])[0] for c, g in zip(composed, grids, strict=True)]
        c = time.process_time()
        stage_loop_margins(st, t, loop=loop)
        d = time.process_time()
        side.append(b - a)
        alone.append(c - b)
        whole.append(d - c)
        same = same and together == one_by_one
    ms, ma = statistics.median(side), statistics.median(alone)
    print(f"six disk-margin searches, CPU medians of {args.repeat} interleaved runs: side by "
          f"side {ms * 1e3:.1f} ms, one at a time {ma * 1e3:.1f} ms, ratio {ms / ma:.2f}; "
          f"the same numbers: {same}")
    print(f"stage_loop_margins (continuous and sampled, 12 loops) for scale: "
          f"{statistics.median(whole) * 1e3:.1f} ms CPU")


if __name__ == "__main__":
    main()

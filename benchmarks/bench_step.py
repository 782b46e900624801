"""Benchmark: the batched step test against python-control's forced_response.

Builds a sweep of closed loops of Fig. 9 for the stage of Table I: CoR/CoG-style
hybrid drives ``Hybrid(low="cor", high=h, cutoff_hz=fc)`` with ``--cutoffs``
log-spaced cutoffs from 2 to 100 Hz times ``--heights`` high-frequency virtual
heights ``h`` from L_fx2 to L_fx1 (40 × 25 = 1,000 loops by default), all with
the default pole-assignment controllers (every pole at 20 Hz). Then it times

* building the loops (:func:`stagedecouple.loop.closed.closed_loop`), separately;
* the engine: the 100 µm step test of Sec. V-B for 0.4 s on a 10 kHz grid for
  all loops in one call of :func:`stagedecouple.loop.timeresp.step_responses`
  (best of ``--repeat`` runs);
* the baseline: ``control.forced_response`` of ``loop.to_control()`` on the same
  time grid with the same input, one loop at a time (the ``to_control()``
  conversion is timed apart and not included). If all loops would take longer
  than ``--budget`` seconds (judged from a few), a random sample of
  ``--sample`` loops is timed and the total is extrapolated to all of them; the
  output says so;

checks that both agree (the largest difference of θ_y relative to its peak,
over the loops the baseline ran) and prints the times and their ratio. The same
is repeated for the sampled loops (controllers by Tustin, plant by ZOH at
``--rate`` Hz), which the engine runs as their own recursion.

Run by hand, not in CI::

    python benchmarks/bench_step.py                       # 40 cutoffs x 25 heights
    python benchmarks/bench_step.py --cutoffs 10 --heights 10 --sample 20

Memory: the engine holds the states of all loops of one size at once,
about N × n × K × 8 bytes (1,000 × 9 × 4,001 × 8 ≈ 0.3 GB) plus the outputs;
``--chunk`` simulates the loops in blocks instead.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np

from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.closed import ClosedLoop, closed_loop
from stagedecouple.loop.timeresp import StepResponse, step_responses
from stagedecouple.model.parameters import StageParameters

STEP_M = 100e-6


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def make_drives(params: StageParameters, n_cutoffs: int, n_heights: int) -> list[Hybrid]:
    """Hybrids (CoR below the cutoff, h above it): cutoffs 2-100 Hz x heights L_fx2..L_fx1."""
    cutoffs = np.logspace(np.log10(2.0), np.log10(100.0), n_cutoffs)
    heights = np.linspace(params.L_fx2, params.L_fx1, n_heights)
    return [Hybrid(low="cor", high=float(h), cutoff_hz=float(fc))
            for fc in cutoffs for h in heights]


def engine(loops: Sequence[ClosedLoop], duration: float, rate: float,
           chunk: int) -> list[StepResponse]:
    if chunk <= 0 or chunk >= len(loops):
        return step_responses(loops, STEP_M, duration, rate)
    out: list[StepResponse] = []
    for start in range(0, len(loops), chunk):
        out += step_responses(loops[start:start + chunk], STEP_M, duration, rate)
    return out


def run_case(name: str, loops: list[ClosedLoop], t_build: float,
             args: argparse.Namespace, rng: np.random.Generator) -> None:
    n = len(loops)
    print(f"\n=== {name}: {n} loops ({loops[0].system.A.shape[0]} states each)")
    print(f"build (closed_loop x {n}):             {t_build:8.3f} s "
          f"({t_build / n * 1e3:.3f} ms per loop)")

    # --- engine --------------------------------------------------------------------------
    times = []
    results: list[StepResponse] = []
    for _ in range(max(1, args.repeat)):
        results = []  # free the previous run
        dt, results = timed(lambda: engine(loops, args.duration, args.rate, args.chunk))
        times.append(dt)
    t_engine = min(times)
    n_stable = sum(r.metrics.stable for r in results)
    n_samples = results[0].time_s.size
    print(f"timeresp.step_responses (batched):    {t_engine:8.3f} s, best of {len(times)} "
          f"(all: {', '.join(f'{t:.3f}' for t in times)} s); {n_samples} samples, "
          f"{n_stable}/{n} stable")
    best = min((r for r in results if r.metrics.stable),
               key=lambda r: r.metrics.peak_theta_error_urad or np.inf)
    print(f"  smallest peak theta_y error: {best.metrics.peak_theta_error_urad:.2f} urad "
          f"({best.label})")
    if args.no_baseline:
        return

    # --- baseline: python-control, one loop at a time ---------------------------------------
    stable = [i for i, r in enumerate(results) if r.metrics.stable]
    t_conv, systems = timed(lambda: {i: loops[i].to_control() for i in stable})
    print(f"loop.to_control() x {len(stable)} (not in the baseline time): {t_conv:8.3f} s")
    t_grid = results[0].time_s
    u = np.vstack([np.full(t_grid.size, STEP_M), np.zeros(t_grid.size)])
    per_loop: list[float] = []
    diffs: list[float] = []

    def run(i: int) -> None:
        dt, resp = timed(lambda: control.forced_response(systems[i], T=t_grid, U=u))
        per_loop.append(dt)
        ref = np.asarray(resp.outputs)[1]  # theta_y
        got = results[i].signals["theta_y"]
        diffs.append(float(np.max(np.abs(got - ref)) / np.max(np.abs(ref))))

    probe = min(3, len(stable))
    order = [int(i) for i in rng.permutation(stable)]
    for i in order[:probe]:
        run(i)
    estimate = float(np.mean(per_loop)) * len(stable)
    sampled = estimate > args.budget
    rest = order[probe:]
    if sampled:
        rest = rest[:max(0, args.sample - probe)]
    for i in rest:
        run(i)
    mean = float(np.mean(per_loop))
    t_base = mean * n
    if sampled:
        note = (f"EXTRAPOLATED to {n} loops from a random sample of {len(per_loop)} "
                f"(all of them would take about {estimate:.0f} s > budget {args.budget:g} s)")
    else:
        note = f"measured on all {len(per_loop)} stable loops" + (
            f", scaled to {n}" if len(per_loop) != n else "")
    print(f"control.forced_response:              {t_base:8.3f} s "
          f"({mean * 1e3:.2f} ms per loop; {note})")
    print(f"agreement on theta_y ({len(diffs)} loops, {t_grid.size} samples): "
          f"max |diff| / peak = {max(diffs):.3e}")
    print(f"ratio forced_response / step_responses: {t_base / t_engine:.0f}x"
          + (" (baseline extrapolated)" if sampled else ""))
    print(f"ratio incl. build, (build + forced_response) / (build + step_responses): "
          f"{(t_build + t_base) / (t_build + t_engine):.1f}x")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cutoffs", type=int, default=40, help="number of hybrid cutoffs")
    parser.add_argument("--heights", type=int, default=25, help="number of high heights")
    parser.add_argument("--duration", type=float, default=0.4, help="step test length, s")
    parser.add_argument("--rate", type=float, default=10e3,
                        help="output grid of the continuous loops and sample rate of the "
                        "sampled ones, Hz")
    parser.add_argument("--repeat", type=int, default=5, help="engine runs (best is kept)")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="seconds allowed for the baseline before sampling loops")
    parser.add_argument("--sample", type=int, default=50,
                        help="loops timed by the baseline when over budget")
    parser.add_argument("--seed", type=int, default=0, help="seed for the sample")
    parser.add_argument("--chunk", type=int, default=0,
                        help="loops per step_responses call (0: all in one call)")
    parser.add_argument("--no-baseline", action="store_true", help="time the engine only")
    parser.add_argument("--no-sampled", action="store_true", help="skip the sampled loops")
    args = parser.parse_args(argv)

    params = StageParameters()
    drives = make_drives(params, args.cutoffs, args.heights)
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"python-control {control.__version__}; {os.cpu_count()} CPUs, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} (wall-clock times below)")
    print(f"Table I stage; {len(drives)} hybrid drives ({args.cutoffs} cutoffs 2-100 Hz x "
          f"{args.heights} high heights {params.L_fx2:g}..{params.L_fx1:g} m); "
          f"{STEP_M * 1e6:g} um step, {args.duration:g} s at {args.rate:g} Hz")
    rng = np.random.default_rng(args.seed)

    t_build, loops = timed(lambda: [closed_loop(params, d) for d in drives])
    run_case("continuous loops", loops, t_build, args, rng)
    if not args.no_sampled:
        del loops
        t_build, loops = timed(
            lambda: [closed_loop(params, d, sample_rate_hz=args.rate) for d in drives])
        run_case(f"sampled loops ({args.rate:g} Hz)", loops, t_build, args, rng)


if __name__ == "__main__":
    main()

"""Benchmark: the batched sampled step test, medians against medians, with competent baselines.

One process, one BLAS thread ("one core"), wall-clock and CPU time of each
thing measured ``--repeat`` times; **medians** are compared with **medians**.

* The machine: its best one-thread matmul rate (2000×2000 and 3000×3000 products with each
  of OpenBLAS's kernels the CPU runs, the best run: :func:`_timing.best_matmul_gflops`) and
  the floor of a step test, the arithmetic of what the kernel computes, 4,001 samples × the
  5 outputs of ``STEP_SIGNALS`` × a dot product of n + 1 terms (the augmented state of the
  9-state loop: 10) a design, 2 flops a term, at that rate.
* The engine on ``--designs`` (10,000) hybrid designs of Table I, a grid of
  cutoff (2–100 Hz, log) × high-frequency height (L_fx2..L_fx1), the sampled
  10 kHz loop of Fig. 9 with the 100 µm step test of 0.4 s:
  :func:`stagedecouple.loop.batch.evaluate` end to end, and its **marginal
  cost** a design (the difference between N and N/2 designs, so that fixed
  costs drop out; the N and N/2 runs interleaved, so that both see the same load),
  beside the kernel's parts (building the loops, the fused
  step metrics with the compiled kernel and with the pure-numpy one, which is
  what the engine ran before the compiled kernel) and the reference path
  (``step_signals`` keeping every sample, then ``step_metrics``).
* The batched numpy baseline, what a competent numpy user writes for many designs: the
  loops of ``--batched`` designs (chunks of 500, as the engine) stacked, one stacked matmul
  ``[[Φ], [C]] x`` a sample for all of a chunk's designs at once (4,001 of them), the
  outputs kept and the same metrics taken of them (``step_metrics``), unstable loops found
  by their eigenvalues first (they would overflow); timed interleaved with the engine on
  the same designs.
* Baselines, design by design on a random ``--sample`` of the same loops, each
  the outputs of the step test and then the same metrics
  (:func:`stagedecouple.loop.timeresp.step_metrics`):

  - ``control.forced_response`` of the sampled loop (``to_control()`` timed
    apart, not charged);
  - ``scipy.signal.dlsim`` of ``(A, B, C, D, dt)``;
  - a numpy modal closed form, what a competent numpy user writes:
    ``x[k] = V diag((1 − λ^k)/(1 − λ)) V⁻¹ γ``, evaluated for all k at once.

  Each baseline's peak θ_y error is checked against the engine's.
* The peak memory (tracemalloc: what numpy allocated) of a 10,000-design sweep
  through :func:`stagedecouple.studies.sweep.run_chunk`, and the process's peak RSS.

Run by hand, not in CI (about 40 s; ``--quick`` about 15 s)::

    python benchmarks/bench_step.py
    python benchmarks/bench_step.py --quick
    python benchmarks/bench_step.py --profile     # and where a 10,000-design sweep spends it
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # "one core" means one BLAS thread too

import argparse  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from _timing import (  # noqa: E402
    best_matmul_gflops,
    matmul_gflops,
    measure,
    measure_interleaved,
)
from scipy import signal  # noqa: E402

from stagedecouple.drive.hybrid import HybridBatch  # noqa: E402
from stagedecouple.loop import batch as engine  # noqa: E402
from stagedecouple.loop.closed import LOOP_OUTPUTS  # noqa: E402
from stagedecouple.loop.timeresp import (  # noqa: E402
    COMPILED_BLOCK,
    STEP_NEEDS,
    STEP_SIGNALS,
    _extremes_compiled,
    _step_recursion,
    compiled_kernel,
    step_metrics,
    step_signals,
    step_test_metrics,
)
from stagedecouple.model.lti import StateSpace, is_stable  # noqa: E402
from stagedecouple.model.parameters import StageParameters, parameter_names  # noqa: E402
from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk  # noqa: E402

STEP_M = 100e-6
RATE_HZ = 10e3
DURATION_S = 0.4
N_SAMPLES = round(DURATION_S * RATE_HZ) + 1


def floor_flop(n_states: int) -> int:
    """The kernel's arithmetic a design: samples × outputs × (n + 1) terms × (multiply + add)."""
    return N_SAMPLES * len(STEP_SIGNALS) * (n_states + 1) * 2


def grid_designs(n: int) -> engine.Designs:
    """About n hybrid designs: cutoff 2–100 Hz (log) × high height L_fx2..L_fx1."""
    p = StageParameters()
    n_cut = max(1, round(np.sqrt(n)))
    n_h = max(1, n // n_cut)
    cut, high = np.meshgrid(np.geomspace(2.0, 100.0, n_cut),
                            np.linspace(p.L_fx2, p.L_fx1, n_h), indexing="ij")
    size = cut.size
    stage = {k: np.full(size, getattr(p, k)) for k in parameter_names()}
    return engine.Designs(stage, HybridBatch(np.zeros(size), high.ravel(), cut.ravel()),
                          np.full(size, 20.0))


def reference_metrics(loops: StateSpace) -> dict[str, np.ndarray]:
    t, y, ok = step_signals(loops, STEP_M, DURATION_S, outputs=STEP_SIGNALS)
    return step_metrics(t, y, ok, STEP_M)


def batched_numpy(loops: StateSpace) -> dict[str, np.ndarray]:
    """A competent numpy user's step test of a stack of loops: one stacked matmul a sample.

    ``z = [[Φ], [C]] x[k]`` for all loops at once gives ``x[k+1] = z[:n] + γ`` and the outputs
    ``y[k] = z[n:] + δ``; the outputs of every sample are kept and the toolkit's metric
    function takes them (the same metrics as the engine's). Unstable loops (eigenvalues) are
    zeroed first, as they would overflow.
    """
    rows = [LOOP_OUTPUTS.index(name) for name in STEP_SIGNALS]
    reference = np.array([STEP_M, 0.0])
    ok = is_stable(loops)
    n = loops.n_states
    stacked = np.concatenate([loops.A, loops.C[:, rows]], axis=1)  # [N, n + p, n]
    stacked[~ok] = 0.0
    gamma = (loops.B[..., :2] @ reference)[..., None]  # [N, n, 1]
    delta = (loops.D[..., :2] @ reference)[:, rows, None]  # [N, p, 1]
    x = np.zeros((loops.A.shape[0], n, 1))
    y = np.empty((len(rows), N_SAMPLES, loops.A.shape[0]))  # [p, K, N]: a sample's outputs
    for k in range(N_SAMPLES):
        z = stacked @ x
        y[:, k, :] = (z[:, n:] + delta)[..., 0].T
        x = z[:, :n] + gamma
    t = np.arange(N_SAMPLES) / RATE_HZ
    return step_metrics(t, {name: y[i].T for i, name in enumerate(STEP_SIGNALS)}, ok, STEP_M)


def outputs_to_metrics(t: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """Metrics of one design's ``[7, K]`` loop outputs (the toolkit's metric function)."""
    sig = {k: y[LOOP_OUTPUTS.index(k)][None] for k in STEP_SIGNALS}
    return step_metrics(t, sig, np.array([True]), STEP_M)


def modal_closed_form(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                      n_samples: int) -> np.ndarray:
    """A numpy user's step response of x[k+1] = A x + B r: eigen-decomposition, all k at once."""
    r = np.array([STEP_M, 0.0])
    gamma = b[:, :2] @ r
    lam, v = np.linalg.eig(a)
    w = np.linalg.solve(v, gamma) / (1.0 - lam)
    k = np.arange(n_samples)
    modes = 1.0 - lam[:, None] ** k[None, :]  # [n, K]
    y = ((c @ v) * w[None, :]) @ modes
    return np.asarray(y.real + (d[:, :2] @ r)[:, None])


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each measurement")
    parser.add_argument("--sample", type=int, default=20, help="designs run by each baseline")
    parser.add_argument("--batched", type=int, default=1000,
                        help="designs run by the batched numpy baseline (chunks of 500)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true",
                        help="4,000 designs, 3 runs, 5 baseline designs")
    parser.add_argument("--profile", action="store_true",
                        help="also profile a 10,000-design sweep (cProfile, by function)")
    args = parser.parse_args(argv)
    if args.quick:
        args.designs, args.repeat, args.sample, args.batched = 4000, 3, 5, 500
    from threadpoolctl import threadpool_info

    blas = [(i["internal_api"], i["num_threads"]) for i in threadpool_info()
            if i["user_api"] == "blas"]
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}, python-control {control.__version__}; {os.cpu_count()} CPUs; "
          f"BLAS {blas}; load average at start "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"medians of {args.repeat} runs (wall-clock; CPU time of this process in brackets)")

    own = matmul_gflops(args.repeat)
    gflops, blas_kernel = best_matmul_gflops(args.repeat)
    designs = grid_designs(args.designs)
    n_states = engine.closed_loops(designs.select(slice(0, 1))).n_states
    flop = floor_flop(n_states)
    floor_us = flop / (gflops * 1e9) * 1e6
    print(f"\nmachine: matmul {gflops:.1f} GFLOP/s on one thread, the best of OpenBLAS's "
          f"kernels ({blas_kernel}; this process's BLAS {own:.1f}, median); floor of a step "
          f"test {N_SAMPLES} samples x {len(STEP_SIGNALS)} outputs x {n_states + 1} terms x 2 "
          f"= {flop / 1e3:.0f} kflop = {floor_us:.2f} us a design")

    n = designs.n
    half = designs.select(slice(0, n // 2))
    metrics = ("peak_theta_error_urad", "x_final_um", "x_overshoot_percent", "settling_time_s",
               "peak_motor_force_n", "peak_torque_nm")
    print(f"\n=== engine: {n} sampled hybrid loops, {N_SAMPLES} samples, one process")
    chunk = 500
    chunks = [designs.select(slice(i, min(i + chunk, n))) for i in range(0, n, chunk)]

    def run_all() -> dict[str, np.ndarray]:
        parts = [engine.evaluate(c, metrics=metrics) for c in chunks]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    got = run_all()
    half_chunks = [half.select(slice(i, min(i + chunk, half.n))) for i in range(0, half.n, chunk)]
    pair = measure_interleaved(
        {"all": run_all, "half": lambda: [engine.evaluate(c,
                                                          metrics=metrics) for c in half_chunks]},
        args.repeat)
    (w_all, c_all), (w_half, c_half) = pair["all"], pair["half"]
    marginal_w = (w_all - w_half) / (n - half.n) * 1e6
    marginal_c = (c_all - c_half) / (n - half.n) * 1e6
    print(f"evaluate, chunks of {chunk}:   {w_all:8.3f} s [{c_all:.3f}] = "
          f"{w_all / n * 1e6:6.1f} us a design [{c_all / n * 1e6:.1f}]")
    print(f"  marginal cost a design:  {marginal_w:6.1f} us [{marginal_c:.1f}] "
          f"(N = {n} vs {half.n}, interleaved); {marginal_w / floor_us:.1f}x the floor "
          f"[{marginal_c / floor_us:.1f}x in CPU time]")
    loops_of = [engine.closed_loops(c) for c in chunks]
    w_build, c_build, _ = measure(lambda: [engine.closed_loops(c) for c in chunks], args.repeat)
    w_fused, c_fused, _ = measure(
        lambda: [step_test_metrics(lp, STEP_M, DURATION_S, kernel="auto") for lp in loops_of],
        args.repeat)
    w_np, c_np, np_parts = measure(
        lambda: [step_test_metrics(lp, STEP_M, DURATION_S, kernel="numpy") for lp in loops_of],
        args.repeat)
    w_ref, c_ref, ref_parts = measure(lambda: [reference_metrics(lp) for lp in loops_of],
                                      max(1, args.repeat // 2))
    print(f"  closed_loops:            {w_build / n * 1e6:6.1f} us a design "
          f"[{c_build / n * 1e6:.1f}]")
    module = compiled_kernel()
    built = (f"compiled kernel, {module.target() if hasattr(module, 'target') else 'one unit'}"
             if module is not None else "NOT BUILT: numpy kernel")
    print(f"  step_test_metrics:       {w_fused / n * 1e6:6.1f} us a design "
          f"[{c_fused / n * 1e6:.1f}] (fused, {built})")
    if module is not None:
        rows = [LOOP_OUTPUTS.index(name) for name in STEP_SIGNALS]
        recursions = [_step_recursion(lp, STEP_M, DURATION_S, RATE_HZ, rows, stability=False)
                      for lp in loops_of]

        def kernel_alone(need: str | None) -> list[object]:
            return [_extremes_compiled(module, phi, gamma, c, d, k, STEP_M, COMPILED_BLOCK, need)
                    for phi, gamma, c, d, k, _, _ in recursions]

        w_every, _, _ = measure(lambda: kernel_alone(None), args.repeat)
        w_early, _, _ = measure(lambda: kernel_alone(STEP_NEEDS), args.repeat)
        print(f"    the kernel alone:      {w_early / n * 1e6:6.1f} us a design; forming every "
              f"sample {w_every / n * 1e6:.1f} us = {w_every / n * 1e6 / floor_us:.1f}x the "
              f"floor (the early end skips samples the floor counts)")
    print(f"  step_test_metrics numpy: {w_np / n * 1e6:6.1f} us a design "
          f"[{c_np / n * 1e6:.1f}] (the pure-numpy kernel, the engine before the C kernel; "
          f"{w_np / w_fused:.1f}x the compiled)")
    print(f"  step_signals+step_metrics:{w_ref / n * 1e6:6.1f} us a design "
          f"[{c_ref / n * 1e6:.1f}] (the reference path, every sample kept)")
    ref = {k: np.concatenate([p[k] for p in ref_parts]) for k in ref_parts[0]}
    rel = max(float(np.nanmax(np.abs(got[k] - ref[k]) / np.maximum(np.abs(ref[k]), 1e-300)))
              for k in ("peak_theta_error_urad", "peak_motor_force_n", "peak_torque_nm",
                        "x_final_um"))
    same_settling = np.array_equal(got["settling_time_s"], ref["settling_time_s"],
                                   equal_nan=True)
    print(f"  fused vs reference: max relative difference {rel:.1e}; settling times "
          f"{'identical' if same_settling else 'DIFFER'}")
    np_all = {k: np.concatenate([p[k] for p in np_parts]) for k in np_parts[0]}
    rel_np = max(float(np.nanmax(np.abs(got[k] - np_all[k])
                                 / np.maximum(np.abs(np_all[k]), 1e-300)))
                 for k in ("peak_theta_error_urad", "peak_motor_force_n", "x_final_um"))
    print(f"  compiled vs numpy kernel: max relative difference {rel_np:.1e}; load "
          f"{os.getloadavg()[0]:.2f}")

    # --- the batched numpy baseline, interleaved with the engine on the same designs --------
    some = designs.select(slice(0, min(args.batched, n)))
    some_chunks = [some.select(slice(i, min(i + chunk, some.n))) for i in range(0, some.n, chunk)]

    def batched_all() -> list[dict[str, np.ndarray]]:
        return [batched_numpy(engine.closed_loops(c)) for c in some_chunks]

    batched = batched_all()
    pair = measure_interleaved(
        {"numpy": batched_all, "engine": lambda: [engine.evaluate(c, metrics=metrics)
                                                  for c in some_chunks]},
        max(1, args.repeat // 2))
    w_b, c_b = pair["numpy"]
    w_e, _ = pair["engine"]
    peak_b = np.concatenate([b["peak_theta_error_urad"] for b in batched])
    peak_e = got["peak_theta_error_urad"][:some.n]
    fine = np.isfinite(peak_e)
    agree = float(np.max(np.abs(peak_b[fine] - peak_e[fine]) / peak_e[fine]))
    print(f"\n=== batched numpy, {some.n} designs in chunks of {chunk}: one stacked matmul a "
          f"sample for all designs of a chunk")
    print(f"batched numpy:             {w_b / some.n * 1e6:8.1f} us a design "
          f"[{c_b / some.n * 1e6:.1f}]; the engine on the same designs "
          f"{w_e / some.n * 1e6:.1f} us a design, {w_b / w_e:.1f}x less (interleaved, "
          f"medians of {max(1, args.repeat // 2)}); {w_b / some.n * 1e6 / floor_us:.0f}x the "
          f"floor [{c_b / some.n * 1e6 / floor_us:.0f}x in CPU time]; peak theta error agrees "
          f"to {agree:.1e}")

    # --- baselines, design by design -------------------------------------------------------
    rng = np.random.default_rng(args.seed)
    stable = np.flatnonzero(got["stable"] > 0)
    pick = rng.choice(stable, size=min(args.sample, stable.size), replace=False)
    loops = engine.closed_loops(designs.select(pick))
    a, b, c, d = loops.A, loops.B, loops.C, loops.D
    t = np.arange(N_SAMPLES) / RATE_HZ
    u = np.zeros((N_SAMPLES, b.shape[-1]))
    u[:, 0] = STEP_M
    print(f"\n=== baselines, one design at a time, {pick.size} random stable designs")
    t_conv, _, systems = measure(
        lambda: [loops[i].to_control() for i in range(pick.size)], 1)
    print(f"(to_control x {pick.size}: {t_conv / pick.size * 1e3:.2f} ms a design, not charged)")

    def per_design(fn: Callable[[int], np.ndarray]) -> tuple[float, float, list[float]]:
        walls, cpus, peaks = [], [], []
        for i in range(pick.size):
            w, cpu, y = measure(lambda i=i: outputs_to_metrics(t, fn(i)), args.repeat)
            walls.append(w)
            cpus.append(cpu)
            peaks.append(float(y["peak_theta_error_urad"][0]))
        return statistics.median(walls), statistics.median(cpus), peaks

    mine = got["peak_theta_error_urad"][pick]
    cases = {
        "control.forced_response": lambda i: np.asarray(
            control.forced_response(systems[i], T=t, U=u.T).outputs),
        "scipy.signal.dlsim": lambda i: signal.dlsim((a[i], b[i], c[i], d[i], 1 / RATE_HZ), u,
                                                     t)[1].T,
        "numpy modal closed form": lambda i: modal_closed_form(a[i], b[i], c[i], d[i],
                                                               N_SAMPLES),
    }
    engine_us = marginal_w
    for name, fn in cases.items():
        w, cpu, peaks = per_design(fn)
        diff = float(np.max(np.abs(np.array(peaks) - mine) / mine))
        print(f"{name:26s} {w * 1e6:9.0f} us a design [{cpu * 1e6:.0f}]; "
              f"engine's marginal cost is {w * 1e6 / engine_us:6.0f}x less; "
              f"peak theta error agrees to {diff:.1e}")

    # --- peak memory of a sweep ------------------------------------------------------------
    spec = SweepSpec((parse_axis("cutoff=2:100:100"), parse_axis("high=-0.078:0.021:100")),
                     metrics=metrics)
    tracemalloc.start()
    w_sweep = time.perf_counter()
    for chunk_i in range(spec.n_chunks):
        run_chunk(spec, chunk_i)
    w_sweep = time.perf_counter() - w_sweep
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nsweep of {spec.size} designs (run_chunk x {spec.n_chunks}, chunks of "
          f"{spec.chunk_size}): {w_sweep:.2f} s under tracemalloc; peak traced memory "
          f"{peak / 2**20:.0f} MiB; peak RSS of this process {rss:.0f} MiB")
    if args.profile:
        profile_sweep(spec)
    print(f"load average at end {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


def profile_sweep(spec: SweepSpec) -> None:
    """Where a sweep's time goes: cProfile's own time by function, the top ten."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    for chunk_i in range(spec.n_chunks):
        run_chunk(spec, chunk_i)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = sum(v[2] for v in stats.stats.values())  # type: ignore[attr-defined]
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])  # type: ignore[attr-defined]
    print(f"\nprofile of the {spec.size}-design sweep (own time, {total:.2f} s in all):")
    for (file, line, name), (_, calls, own, _, _) in rows[:10]:
        where = f"{Path(file).name}:{line}" if line else "built-in"
        print(f"  {own / total * 100:5.1f} %  {own:6.3f} s  {calls:6d} calls  {name} ({where})")


if __name__ == "__main__":
    main()

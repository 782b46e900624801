"""Benchmark: sampled systems from rest (``simulate_from_rest``), medians against medians.

One process, one BLAS thread. For the shapes the toolkit simulates (systems × states,
inputs, outputs × samples: the adaptive hybrid's 192 target-search loops of one output,
the scan's and moves' stacks of the loop's seven outputs of six inputs, the virtual
experiment's one loop over 50,000 samples), on random stable systems of those sizes
(spectral radius 0.9995, as slow as the loops' poles):

* the compiled sample loop (``stagedecouple.model._simkernel``), each unit this CPU runs;
* the numpy blocks (``simulation._blocks``), what runs where the loop is not built;
* what a competent numpy user writes: the loop over the samples, each sample one
  stacked product for all systems (``x = A @ x + B @ u``);
* ``scipy.signal.dlsim`` system by system (on a few systems, scaled to the stack).

The machine's floor: the ``2 (n + p)(n + m)`` flops of a sample at the measured matmul
rate (a sample's matrix–vector product loads each matrix entry once, so a matmul's rate
is out of its reach: the loop is bound by the loads, one an entry, at best about half of it).
Run by hand, not in CI (about 30 s)::

    python benchmarks/bench_simulation.py
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
from collections.abc import Sequence  # noqa: E402

import numpy as np  # noqa: E402
from _timing import matmul_gflops, measure  # noqa: E402
from scipy import signal  # noqa: E402

from stagedecouple.model.simulation import _blocks, _sample_loop, compiled_loop  # noqa: E402

SHAPES = {  # (systems, states, inputs, outputs, samples)
    "adaptive target search": (192, 9, 2, 1, 2151),
    "moves of the scan": (32, 9, 6, 7, 4001),
    "virtual experiment": (1, 8, 6, 7, 50000),
}


def random_systems(rng: np.random.Generator, n_sys: int, n: int, m: int, p: int,
                   k: int) -> tuple[np.ndarray, ...]:
    a = rng.normal(size=(n_sys, n, n))
    a *= 0.9995 / np.max(np.abs(np.linalg.eigvals(a)), axis=1)[:, None, None]
    return (a, rng.normal(size=(n_sys, n, m)), rng.normal(size=(n_sys, p, n)),
            rng.normal(size=(n_sys, p, m)), rng.normal(size=(n_sys, m, k)))


def stacked_sample_loop(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                        u: np.ndarray) -> np.ndarray:
    """The loop over samples, each one product for the whole stack."""
    x = np.zeros((a.shape[0], a.shape[1], 1))
    y = np.empty((a.shape[0], c.shape[1], u.shape[-1]))
    for k in range(u.shape[-1]):
        uk = u[:, :, k:k + 1]
        y[:, :, k:k + 1] = c @ x + d @ uk
        x = a @ x + b @ uk
    return y


def run_shape(name: str, systems: tuple[np.ndarray, ...], units: list[str], gflops: float,
              repeat: int) -> None:
    """Time every path on one shape and print its lines."""
    a, b, c, d, u = systems
    (n_sys, n, m), (p, k) = b.shape, (c.shape[1], u.shape[-1])
    module = compiled_loop()
    per = n_sys * k / 1e9
    floor_ns = 2 * (n + p) * (n + m) / (gflops * 1e9) * 1e9
    ref = stacked_sample_loop(a, b, c, d, u)
    w_ref, _, _ = measure(lambda: stacked_sample_loop(a, b, c, d, u), max(1, repeat // 2))
    w_blk, _, y_blk = measure(lambda: _blocks(a, b, c, d, u, n, m, p, k), repeat)
    few = min(n_sys, 4)
    w_dl, _, _ = measure(lambda: [signal.dlsim((a[i], b[i], c[i], d[i], 1.0), u[i].T)
                                  for i in range(few)], max(1, repeat // 2))
    peak = np.max(np.abs(ref))
    print(f"\n{name}: {n_sys} systems x {n} states, {m} inputs, {p} outputs x {k} "
          f"samples; floor {floor_ns:.2f} ns")
    for unit in units:
        w, _, y = measure(lambda unit=unit: _sample_loop(module, a, b, c, d, u, unit), repeat)
        print(f"  compiled loop, {unit:8s}  {w / per:8.2f} ns  ({w / per / floor_ns:.1f}x "
              f"the floor; {w_blk / w:.1f}x faster than the blocks); off the stacked "
              f"loop by {np.max(np.abs(y - ref)) / peak:.1e} of the peak")
    print(f"  numpy blocks             {w_blk / per:8.2f} ns  off by "
          f"{np.max(np.abs(y_blk - ref)) / peak:.1e}")
    print(f"  stacked sample loop      {w_ref / per:8.2f} ns  (numpy, one product a "
          f"sample for the stack)")
    print(f"  scipy.signal.dlsim       {w_dl / (few * k / 1e9):8.2f} ns  (system by "
          f"system, {few} of them)")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each measurement")
    args = parser.parse_args(argv)
    gflops = matmul_gflops(args.repeat)
    print(f"machine: matmul {gflops:.1f} GFLOP/s on one thread; load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"medians of {args.repeat} runs, ns a system-sample (wall-clock)")
    module = compiled_loop()
    units = [] if module is None else sorted({"baseline", module.target()},
                                             key=["baseline", "avx2"].index)
    rng = np.random.default_rng(0)
    for name, shape in SHAPES.items():
        run_shape(name, random_systems(rng, *shape), units, gflops, args.repeat)

if __name__ == "__main__":
    main()

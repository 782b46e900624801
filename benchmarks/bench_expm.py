"""Benchmark: the batched matrix exponential against scipy's loop, medians against medians.

One process, one BLAS thread ("one core"), every measurement ``--repeat`` times,
**medians** compared with **medians** (wall-clock; CPU time of the process in brackets).

* The machine: its measured matmul rate (a 2000×2000 product, GFLOP/s).
* For stacks of ``--batch`` (10,000) random n×n matrices, n = 4, 9, 12, 20, with 1-norms
  log-uniform in [1e-2, 10] (Padé orders 3 to 13, a few squarings):
  :func:`scipy.linalg.expm` on the stack (scipy 1.17 loops over it in Python) against
  :func:`stagedecouple.model.expm.expm`, µs a matrix and the ratio; the largest relative
  Frobenius difference; the time of ``numpy.linalg.solve`` alone on the same stack (the
  one LAPACK call per slice both need); and the **floor**: the arithmetic of the
  algorithm itself at the measured matmul rate — for every slice the paper's products
  (m = 3, 5, 7, 9, 13: 2, 3, 4, 5, 6 of 2n³ flops), the solve (LU 2n³/3 and two
  triangular solves with n right-hand sides, 2n³) and s squarings (2n³ each).
* The project's case: zero-order hold of ``--batch`` perturbed Table I plants
  (:func:`stagedecouple.model.lti.zoh` at 10 kHz, 7×7 augmented matrices) with the
  batched exponential against the same with scipy's.

Run by hand, not in CI (about a minute; ``--quick`` about 15 s)::

    python benchmarks/bench_expm.py
    python benchmarks/bench_expm.py --quick
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # "one core" means one BLAS thread too

import argparse  # noqa: E402
import platform  # noqa: E402
from collections.abc import Sequence  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from _timing import matmul_gflops, measure  # noqa: E402
from scipy import linalg  # noqa: E402

from stagedecouple.model import expm as expm_module  # noqa: E402
from stagedecouple.model.expm import expm  # noqa: E402
from stagedecouple.model.lti import StateSpace  # noqa: E402
from stagedecouple.model.parameters import StageParameters, parameter_names  # noqa: E402
from stagedecouple.model.plant import plant_system  # noqa: E402

SIZES = (4, 9, 12, 20)
PRODUCTS = {3: 2, 5: 3, 7: 4, 9: 5, 13: 6}
"""Matrix products of the Padé evaluation of order m (A², …, then U and V), the paper's count."""


def random_stack(rng: np.random.Generator, k: int, n: int) -> np.ndarray:
    a = rng.standard_normal((k, n, n))
    norms = 10.0 ** rng.uniform(-2.0, 1.0, k)
    return a * (norms / np.linalg.norm(a, 1, axis=(1, 2)))[:, None, None]


def floor_flop(a: np.ndarray) -> tuple[float, dict[int, int], float]:
    """Mean flops a matrix of the algorithm's own arithmetic, the orders, the mean s."""
    n = a.shape[-1]
    order, s = expm_module._structure(a, np.empty((a.shape[0], 4, n, n)))
    m = np.array(expm_module._ORDERS)[order]
    products = np.vectorize(PRODUCTS.get)(m)
    flop = 2.0 * n**3 * (products + s) + (2.0 / 3.0 + 2.0) * n**3
    counts = {int(k): int(v) for k, v in zip(*np.unique(m, return_counts=True), strict=True)}
    return float(flop.mean()), counts, float(s.mean())


def rel_err(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(got - want, axis=(-2, -1))
                        / np.linalg.norm(want, axis=(-2, -1))))


def perturbed_plants(rng: np.random.Generator, k: int) -> StateSpace:
    p = StageParameters().to_dict()
    stage = {name: np.full(k, p[name]) * (rng.uniform(0.8, 1.2, k) if name != "g" else 1.0)
             for name in parameter_names()}
    return plant_system(stage)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each measurement")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="2,000 matrices, 3 runs")
    args = parser.parse_args(argv)
    if args.quick:
        args.batch, args.repeat = 2000, 3
    from threadpoolctl import threadpool_info

    blas = [(i["internal_api"], i["num_threads"]) for i in threadpool_info()
            if i["user_api"] == "blas"]
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}; {os.cpu_count()} CPUs; BLAS {blas}; load average at start "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"medians of {args.repeat} runs (wall-clock; CPU time of this process in brackets)")
    gflops = matmul_gflops(args.repeat)
    print(f"\nmachine: matmul {gflops:.1f} GFLOP/s on one thread")

    rng = np.random.default_rng(args.seed)
    k = args.batch
    print(f"\n=== stacks of {k} random n×n, 1-norms log-uniform in [1e-2, 10]; us a matrix")
    print(f"{'n':>3} {'scipy loop':>14} {'batched':>14} {'ratio':>6} {'solve alone':>12} "
          f"{'floor':>7} {'x floor':>7}  {'max rel diff':>12}  orders (mean s)")
    for n in SIZES:
        a = random_stack(rng, k, n)
        w_s, c_s, want = measure(lambda a=a: linalg.expm(a), args.repeat)
        w_b, c_b, got = measure(lambda a=a: expm(a), args.repeat)
        shifted = a + 3 * np.eye(n)  # the solve's matrix: well conditioned, like V − U
        w_v, _, _ = measure(lambda a=a, q=shifted: np.linalg.solve(q, a), args.repeat)
        flop, counts, s_mean = floor_flop(a)
        floor_us = flop / (gflops * 1e9) * 1e6
        print(f"{n:3d} {w_s / k * 1e6:8.2f} [{c_s / k * 1e6:4.1f}] "
              f"{w_b / k * 1e6:8.2f} [{c_b / k * 1e6:4.1f}] {w_s / w_b:6.1f} "
              f"{w_v / k * 1e6:12.2f} {floor_us:7.2f} {w_b / k * 1e6 / floor_us:7.1f}  "
              f"{rel_err(got, want):12.1e}  {counts} ({s_mean:.2f})")

    print(f"\n=== the project's case: zoh of {k} perturbed Table I plants at 10 kHz")
    plants = perturbed_plants(rng, k)
    n_aug = sum(plants.B.shape[-2:])
    dt = 1e-4
    aug = np.zeros((k, n_aug, n_aug))
    n_st = plants.A.shape[-1]
    aug[:, :n_st, :n_st] = plants.A * dt
    aug[:, :n_st, n_st:] = plants.B * dt
    w_s, c_s, want = measure(lambda: linalg.expm(aug), args.repeat)
    w_b, c_b, got = measure(lambda: expm(aug), args.repeat)
    flop, counts, s_mean = floor_flop(aug)
    print(f"{n_aug}x{n_aug} augmented: scipy {w_s / k * 1e6:.2f} us [{c_s / k * 1e6:.1f}], "
          f"batched {w_b / k * 1e6:.2f} us [{c_b / k * 1e6:.1f}], {w_s / w_b:.1f}x; floor "
          f"{flop / (gflops * 1e9) * 1e6:.2f} us; max rel diff {rel_err(got, want):.1e}; "
          f"orders {counts}")
    print(f"\nload average at the end {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

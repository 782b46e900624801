"""Benchmark: batched sweeps (issue 6) against python-control, workers, and a 1M-design sweep.

Three parts, in one run:

1. **Engine vs python-control, one core.** ``--designs`` (10,000) hybrid
   designs of Table I, a grid of cutoff (2–100 Hz, log) × high-frequency height
   (L_fx2..L_fx1), each the sampled 10 kHz loop of Fig. 9 with its own
   controllers, run through the sweep engine (:func:`stagedecouple.studies.sweep.run_chunk`,
   every chunk in this process, BLAS held to one thread) for the 100 µm step
   test of 0.4 s (4,001 samples) and its metrics. Beside it the baseline:
   ``control.forced_response`` of ``closed_loop(...).to_control()`` on the
   same grid, for a random ``--sample`` of the same designs, extrapolated to all
   of them (**stated as extrapolated**; the conversion to python-control is
   timed apart and not charged). Both give the peak θ_y error; their largest
   relative difference over the sample is printed.
2. **1 vs 2 workers, the toolkit's pool vs dask**:
   :func:`stagedecouple.studies.sweep.run_sweep` of the same sweep with ``jobs=1`` and
   ``jobs=2`` (the pool's processes, started by each run and charged to it, after a
   warm-up run timed apart), and on a ``dask.distributed.LocalCluster``
   of 2 single-threaded worker processes (its start-up timed apart), wall time and
   speed-up (medians of ``--repeat`` runs).
3. **1,000,000 designs** (``--million``, default on; ``--no-million`` skips it):
   ``stagedecouple sweep`` as a separate process with ``--jobs 2``, a 1000 ×
   1000 grid of cutoff × height, Parquet. The resident memory of the whole
   process tree (the command and its workers, summed) is sampled every 0.1 s
   with psutil; its peak and the wall time are printed.

4. **Building the designs of a one-axis sweep** (issue 22, item 7; ``--axis-only``
   runs only this part, about 20 s): 10⁶ and 10⁷ designs of ``--vary
   cutoff=2:100:N:log`` and of ``--vary high=0:0.093:N`` in chunks of 500, each
   chunk's axis values and stage arrays built (``sweep._stage_of``, the designs not
   evaluated), before (each chunk computing the whole axis, ``Axis.values[g]``, the
   code until this item) and after (``Axis.at``, its own values only). After is
   timed over every chunk in interleaved pairs (10⁶ ten times over, 10⁷ once;
   ``--repeat`` pairs, at least 5: best times, median ratio); before on
   ``--axis-sample`` chunks spread over the grid, **extrapolated** to all of them (at
   10⁷ it would take 400 to 3,000 s). Printed side by side with the ratios 10⁷ / 10⁶
   (linear: about 10; goal at most 11) and before / after.

5. **Building the closed loops** (issue 22, item 7; ``--loops-only`` runs only this part):
   the grid of part 1 (``--designs``, chunks of 500; only the split differs between its
   designs), the loops built by main's ``closed_loops`` (before the interconnect: a copy
   kept in ``benchmarks/_baseline_loops.py``) and by today's (wired by name, the shared
   parts joined once), timed in interleaved pairs (``--repeat`` pairs, at least 5;
   medians): the build alone, and the whole sweep (``run_chunk`` of every chunk: build,
   step test, metrics) with either builder. Prints both ratios (goal: the sweep's marginal
   cost a design at most 0.6x main's).

6. **The whole sweep against the base tree** (issue 22, item 7; ``--base DIR`` runs it,
   ``--base-only`` only it): the code before issue 22 checked out in DIR (a worktree at
   a88e1ef with its own ``.venv``), each tree in a worker process of its own interpreter,
   both started and warmed up first, then timed in turn (ABBA, ``--repeat`` pairs, at least
   5): :func:`~stagedecouple.studies.sweep.run_chunk` of every chunk of the grid of part 1
   (``--designs``, chunks of 500) and of its half (half the cutoffs), wall and CPU time.
   The marginal cost a design is (T(N) − T(N/2)) / (N/2), of the medians; the ratio
   today / base is printed with the load (goal: at most 0.6). The two trees' metrics are
   compared: the largest relative difference and whether the settling times are identical.
   Twice: with the metrics of part 1, and with the sweep's default (the peak θ_y error).

Run by hand, not in CI (about 1 min with the million; ``--quick``: 2,000 designs,
no million, about 15 s)::

    python benchmarks/bench_sweep.py
    python benchmarks/bench_sweep.py --quick
    python benchmarks/bench_sweep.py --axis-only
    python benchmarks/bench_sweep.py --loops-only
    python benchmarks/bench_sweep.py --base-only --base /work/base
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # "one core" means one BLAS thread too

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402
import psutil  # noqa: E402
from _baseline_loops import main_closed_loops  # noqa: E402

from stagedecouple.drive.drives import Hybrid  # noqa: E402
from stagedecouple.loop import batch as engine  # noqa: E402
from stagedecouple.loop.closed import closed_loop  # noqa: E402
from stagedecouple.loop.settings import LoopSettings  # noqa: E402
from stagedecouple.model.parameters import StageParameters  # noqa: E402
from stagedecouple.studies import sweep as sweep_module  # noqa: E402
from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk, run_sweep  # noqa: E402

STEP_M = 100e-6
RATE_HZ = 10e3
DURATION_S = 0.4


def grid_spec(params: StageParameters, n_cutoffs: int, n_heights: int,
              chunk: int = 500) -> SweepSpec:
    """Hybrids (CoR low, height h high), cutoff 2–100 Hz (log) × h from L_fx2 to L_fx1."""
    axes = (parse_axis(f"cutoff=2:100:{n_cutoffs}:log"),
            parse_axis(f"high={params.L_fx2}:{params.L_fx1}:{n_heights}"))
    metrics = ("peak_theta_error_urad", "settling_time_s", "peak_motor_force_n")
    return SweepSpec(axes, metrics=metrics,
                     stage=params, chunk_size=chunk)


def engine_all(spec: SweepSpec) -> tuple[float, dict[str, np.ndarray]]:
    t0 = time.perf_counter()
    parts = [run_chunk(spec, c) for c in range(spec.n_chunks)]
    elapsed = time.perf_counter() - t0
    return elapsed, {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def baseline(params: StageParameters, rows: dict[str, np.ndarray],
             picks: np.ndarray) -> tuple[float, float, np.ndarray]:
    """python-control on the picked designs: (forced_response time, conversion time, peaks)."""
    n = round(DURATION_S * RATE_HZ) + 1
    t = np.arange(n) / RATE_HZ
    t_sim = t_convert = 0.0
    peaks = np.empty(picks.size)
    for k, i in enumerate(picks):
        drive = Hybrid(low=0.0, high=float(rows["high"][i]), cutoff_hz=float(rows["cutoff"][i]))
        loop = closed_loop(params, drive, loop=LoopSettings(sample_rate_hz=RATE_HZ))
        t0 = time.perf_counter()
        system = loop.to_control()
        t1 = time.perf_counter()
        u = np.zeros((system.ninputs, n))
        u[0] = STEP_M  # x* steps, θ* = 0
        response = control.forced_response(system, t, u)
        t2 = time.perf_counter()
        t_convert += t1 - t0
        t_sim += t2 - t1
        theta = np.asarray(response.outputs)[list(system.output_labels).index("e_theta")]
        peaks[k] = np.max(np.abs(theta)) * 1e6
    return t_sim, t_convert, peaks


def tree_rss(process: psutil.Process) -> int:
    """Resident bytes of a process and all its descendants."""
    total = 0
    for p in [process, *process.children(recursive=True)]:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total


def million(params: StageParameters, folder: Path, jobs: int) -> tuple[float, int, int]:
    """The 1000 × 1000 sweep as a separate process: (wall time, peak tree RSS, rows)."""
    out = folder / "million.parquet"
    command = [sys.executable, "-m", "stagedecouple", "sweep", "--out", str(out),
               "--vary", "cutoff=2:100:1000:log",
               "--vary", f"high={params.L_fx2}:{params.L_fx1}:1000",
               "--jobs", str(jobs), "--chunk", "500"]
    t0 = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True)
    watched = psutil.Process(child.pid)
    peak = 0
    while child.poll() is None:
        try:
            peak = max(peak, tree_rss(watched))
        except psutil.NoSuchProcess:
            break
        time.sleep(0.1)
    elapsed = time.perf_counter() - t0
    _, err = child.communicate()
    if child.returncode != 0:
        raise SystemExit(f"the 1M sweep failed ({child.returncode}): {err.strip()[-500:]}")
    import pyarrow.parquet as pq

    n_rows = pq.ParquetFile(out).metadata.num_rows
    return elapsed, peak, n_rows


def dask_sweep(spec: SweepSpec, folder: Path, repeat: int, joblib_2: float) -> None:
    """The same sweep on a LocalCluster of 2 worker processes, start-up timed apart."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        print("    dask.distributed not installed: skipped (pip install 'stagedecouple[cluster]')")
        return
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    client.run(lambda: None)  # the workers are up and answer
    start_up = time.perf_counter() - t0
    try:
        run_sweep(grid_spec(StageParameters(), 2, 2, chunk=1), folder / "dask-warm.parquet",
                  scheduler=cluster.scheduler_address)  # imports in the workers
        walls = []
        for r in range(repeat):
            t0 = time.perf_counter()
            run_sweep(spec, folder / f"dask-{r}.parquet", scheduler=cluster.scheduler_address)
            walls.append(time.perf_counter() - t0)
    finally:
        client.close()
        cluster.close()
    wall = statistics.median(walls)
    print(f"    dask LocalCluster, 2 worker processes: start-up {start_up:.2f} s (not charged), "
          f"sweep {wall:.2f} s (median), {wall / joblib_2:.2f}x the pool's 2 workers")


def build_chunks(spec: SweepSpec, chunks: np.ndarray) -> float:
    """Seconds to build the axis values and stage arrays of ``chunks`` (not evaluated)."""
    t0 = time.perf_counter()
    for c in chunks:
        first = int(c) * spec.chunk_size
        index = np.arange(first, min(first + spec.chunk_size, spec.size), dtype=np.int64)
        sweep_module._stage_of(spec, index)
    return time.perf_counter() - t0


def whole_axis(self: sweep_module.Axis, index: np.ndarray) -> np.ndarray:
    """The code before issue 22 item 7: every chunk computes its axis' COUNT values."""
    return self.values[index]


def axis_building(repeat: int, sample: int) -> None:
    """Part 4: the designs-building step of a 10⁶ and a 10⁷ one-axis sweep, before/after."""
    print("[4] building the designs of a one-axis sweep (chunks of 500; axis values + stage "
          "arrays, not evaluated)")
    print(f"    {'--vary':>24}  {'before (whole axis a chunk)':>36}  "
          f"{'after (own values)':>20}  {'before/after':>12}")
    sizes = (10**6, 10**7)
    for pattern in ("cutoff=2:100:{n}:log", "high=0:0.093:{n}"):
        specs = {n: SweepSpec((parse_axis(pattern.format(n=n)),), chunk_size=500) for n in sizes}
        every = {n: np.arange(spec.n_chunks) for n, spec in specs.items()}
        for n in sizes:
            build_chunks(specs[n], every[n][:3])  # warm up
        # interleaved pairs, 10⁶ ten times over (both about as long): the load of a shared
        # machine hits both of a pair alike; best times, and the median of the pairs' ratios
        after: dict[int, list[float]] = {n: [] for n in sizes}
        for _ in range(max(repeat, 5)):
            after[sizes[0]].append(build_chunks(specs[sizes[0]], np.tile(every[sizes[0]], 10))
                                   / 10)
            after[sizes[1]].append(build_chunks(specs[sizes[1]], every[sizes[1]]))
        pairs = statistics.median(b / a for a, b in zip(after[sizes[0]], after[sizes[1]],
                                                        strict=True))
        before = {}
        own = sweep_module.Axis.at
        sweep_module.Axis.at = whole_axis  # type: ignore[method-assign]
        try:
            for n, spec in specs.items():
                spread = np.unique(np.linspace(0, spec.n_chunks - 1, min(sample, spec.n_chunks))
                                   .round().astype(np.int64))
                before[n] = build_chunks(spec, spread) / spread.size * spec.n_chunks
        finally:
            sweep_module.Axis.at = own  # type: ignore[method-assign]
        for n in sizes:
            best = min(after[n])
            print(f"    {pattern.format(n=n):>24}  {before[n]:>11.2f} s (EXTRAPOLATED from "
                  f"{min(sample, specs[n].n_chunks):>4} chunks)  {best:>18.2f} s  "
                  f"{before[n] / best:>11.0f}x")
        print(f"    {'10^7 / 10^6':>24}  {before[sizes[1]] / before[sizes[0]]:>35.1f}x  "
              f"{pairs:>19.1f}x  (linear: 10; goal <= 11; after: median of "
              f"{len(after[sizes[0]])} interleaved pairs)")
    print(f"    load {os.getloadavg()[0]:.2f}")


def loop_building(params: StageParameters, n_designs: int, repeat: int) -> None:
    """Part 5: main's closed_loops against today's, the build alone and the whole sweep."""
    spec = grid_spec(params, n_designs // 100, 100)
    chunks = range(spec.n_chunks)
    captured: list[engine.Designs] = []
    built = engine.closed_loops

    def capture(designs: engine.Designs, **keywords: object) -> object:
        captured.append(designs)
        return built(designs, **keywords)  # type: ignore[arg-type]

    engine.closed_loops = capture  # type: ignore[assignment]
    try:
        for c in chunks:
            run_chunk(spec, c)
    finally:
        engine.closed_loops = built
    loop = LoopSettings(sample_rate_hz=RATE_HZ)

    def main_builder(designs: engine.Designs, *, loop: LoopSettings = loop) -> object:
        return main_closed_loops(designs, loop.sample_rate_hz, loop.delay_samples)

    builders = {"main": main_builder, "today": built}

    def relative(d: engine.Designs) -> float:
        ref = main_closed_loops(d, RATE_HZ).frequency_response([3.0, 300.0])
        got = built(d, loop=loop).frequency_response([3.0, 300.0])
        scale = np.max(np.abs(ref), axis=(0, -1), keepdims=True)  # each output/input pair
        return float(np.max(np.abs(got - ref) / np.where(scale > 0, scale, 1.0)))

    worst = max(relative(d) for d in captured[:3])

    def build(name: str) -> float:
        fn = builders[name]
        t0 = time.perf_counter()
        for d in captured:
            fn(d, loop=loop)
        return time.perf_counter() - t0

    def sweep(name: str) -> float:
        engine.closed_loops = builders[name]  # type: ignore[assignment]
        try:
            t0 = time.perf_counter()
            for c in chunks:
                run_chunk(spec, c)
            return time.perf_counter() - t0
        finally:
            engine.closed_loops = built

    n = spec.size
    print(f"[5] building the closed loops: {n} hybrid designs (cutoff x high height, chunks of "
          f"{spec.chunk_size}), sampled at {RATE_HZ / 1e3:.0f} kHz; main's closed_loops vs "
          f"today's, interleaved pairs")
    for label, fn in (("closed_loops alone", build), ("whole sweep (run_chunk)", sweep)):
        fn("main"), fn("today")  # warm up
        times: dict[str, list[float]] = {"main": [], "today": []}
        ratios = []
        for _ in range(max(repeat, 5)):
            for name in ("main", "today"):
                times[name].append(fn(name))
            ratios.append(times["today"][-1] / times["main"][-1])
        med = {k: statistics.median(v) / n * 1e6 for k, v in times.items()}
        print(f"    {label:>24}: main {med['main']:6.2f} µs a design, today {med['today']:6.2f} "
              f"µs a design, today / main {statistics.median(ratios):.2f} (median of "
              f"{len(ratios)} pairs)")
    print(f"    the loops' responses, today vs main (3 chunks, at 3 and 300 Hz): largest "
          f"difference {worst:.1e} of each output/input pair's largest; load "
          f"{os.getloadavg()[0]:.2f}")


_WORKER = """
import os, sys, time
import numpy as np
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk

def spec_of(n_cutoffs, metrics):
    p = StageParameters()
    axes = (parse_axis(f"cutoff=2:100:{n_cutoffs}:log"),
            parse_axis(f"high={p.L_fx2}:{p.L_fx1}:100"))
    return SweepSpec(axes, metrics=metrics, stage=p, chunk_size=500)

metrics = tuple(sys.argv[2].split(","))
specs = [spec_of(int(sys.argv[1]), metrics), spec_of(int(sys.argv[1]) // 2, metrics)]

def sweep(spec):
    return [run_chunk(spec, c) for c in range(spec.n_chunks)]

for spec in specs:
    sweep(spec)  # warm up: imports, caches
print("ready", flush=True)
for line in sys.stdin:
    word, _, arg = line.strip().partition(" ")
    if word == "run":
        times = []
        for spec in specs:
            w0, c0 = time.perf_counter(), time.process_time()
            sweep(spec)
            times += [time.perf_counter() - w0, time.process_time() - c0]
        print(*times, flush=True)
    elif word == "dump":
        parts = sweep(specs[0])
        np.savez(arg, **{k: np.concatenate([q[k] for q in parts]) for k in parts[0]})
        print("dumped", flush=True)
    else:
        break
"""
"""The sweep in a worker of either tree: ``run`` times the N and N/2 grids (wall, CPU, wall,
CPU), ``dump PATH`` saves the N grid's rows."""


BASE_METRICS = (("peak_theta_error_urad", "settling_time_s", "peak_motor_force_n"),
                ("peak_theta_error_urad",))
"""Part 6's metrics: those of part 1, and the sweep's default (the peak θ_y error alone)."""


def base_sweep(base: Path, n_designs: int, repeat: int) -> None:
    """Part 6: the whole sweep of today's tree against the base tree's, in workers, ABBA."""
    for metrics in BASE_METRICS:
        base_sweep_of(base, n_designs, repeat, metrics)


def base_sweep_of(base: Path, n_designs: int, repeat: int, metrics: tuple[str, ...]) -> None:
    """Part 6 for one set of metrics."""
    python = base / ".venv" / "bin" / "python"
    if not python.exists():
        raise SystemExit(f"--base {base}: no {python} (a checkout with its own .venv)")
    if n_designs < 200 or n_designs % 200:
        raise SystemExit("--designs must be a multiple of 200 for part 6 (N and N/2)")
    n = n_designs
    with tempfile.TemporaryDirectory() as tmp:
        workers = {}
        for name, exe in (("base", str(python)), ("today", sys.executable)):
            workers[name] = subprocess.Popen([exe, "-c", _WORKER, str(n // 100),
                                              ",".join(metrics)], cwd=tmp,
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             text=True)
        try:
            for w in workers.values():  # both warm before any timing
                if w.stdout is None or w.stdout.readline().strip() != "ready":
                    raise SystemExit("part 6: a worker did not start")

            def ask(name: str, line: str) -> str:
                w = workers[name]
                assert w.stdin is not None and w.stdout is not None
                w.stdin.write(line + "\n")
                w.stdin.flush()
                return w.stdout.readline()

            times: dict[str, list[list[float]]] = {"base": [], "today": []}
            for r in range(max(repeat, 5)):
                for name in (("base", "today") if r % 2 == 0 else ("today", "base")):
                    times[name].append([float(v) for v in ask(name, "run").split()])
            rows = {}
            for name in workers:
                ask(name, f"dump {tmp}/{name}.npz")
                rows[name] = dict(np.load(f"{tmp}/{name}.npz"))
        finally:
            for w in workers.values():
                if w.stdin is not None:
                    w.stdin.close()
                w.wait()
    load = os.getloadavg()[0]
    med = {k: [statistics.median(t[i] for t in v) for i in range(4)] for k, v in times.items()}
    print(f"[6] the whole sweep (run_chunk of every chunk: build, step test, metrics), today's "
          f"tree against the base tree ({base}), each in its own worker, {max(repeat, 5)} "
          f"pairs in turn (ABBA), medians; {n} and {n // 2} hybrid designs, chunks of 500; "
          f"metrics {', '.join(metrics)}")
    marginal = {}
    for k in ("wall", "CPU"):
        i = 0 if k == "wall" else 1
        for name in ("base", "today"):
            whole = med[name][i] / n * 1e6
            marginal[name, k] = (med[name][i] - med[name][i + 2]) / (n / 2) * 1e6
            print(f"    {name:>5} {k:>4}: {whole:6.2f} µs a design at N = {n}, marginal "
                  f"{marginal[name, k]:6.2f} µs a design")
        own = [(t[i] - t[i + 2]) / (b[i] - b[i + 2])
               for t, b in zip(times["today"], times["base"], strict=True)]
        quart = statistics.quantiles(own, n=4)
        print(f"    today / base ({k}): marginal cost a design "
              f"{marginal['today', k] / marginal['base', k]:.2f} (goal <= 0.6; the pairs' own: "
              f"median {statistics.median(own):.2f}, quartiles {quart[0]:.2f}–{quart[2]:.2f}), "
              f"a design at N {med['today'][i] / med['base'][i]:.2f}")
    worst = 0.0
    for key in metrics:
        if key == "settling_time_s":
            continue
        a, b = rows["today"][key], rows["base"][key]
        worst = max(worst, float(np.nanmax(np.abs(a - b) / np.abs(b))))
    settle = ""
    if "settling_time_s" in metrics:
        same = np.array_equal(rows["today"]["settling_time_s"],
                              rows["base"]["settling_time_s"], equal_nan=True)
        settle = f", settling times {'identical' if same else 'DIFFERENT'}"
    print(f"    metrics today vs base: largest relative difference {worst:.1e}{settle}; load "
          f"{load:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=10_000, help="designs of part 1 and 2")
    parser.add_argument("--sample", type=int, default=30, help="designs run by python-control")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each; medians")
    parser.add_argument("--million", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--dask", action=argparse.BooleanOptionalAction, default=True,
                        help="also run the sweep on a dask LocalCluster")
    parser.add_argument("--quick", action="store_true", help="2,000 designs, no million")
    parser.add_argument("--axis", action=argparse.BooleanOptionalAction, default=True,
                        help="part 4: building the designs of a 10^6 and 10^7 one-axis sweep")
    parser.add_argument("--axis-only", action="store_true", help="run part 4 only")
    parser.add_argument("--loops-only", action="store_true",
                        help="run part 5 only (main's closed_loops vs today's)")
    parser.add_argument("--axis-sample", type=int, default=40,
                        help="chunks timed with the whole-axis code of part 4 (extrapolated)")
    parser.add_argument("--base", type=Path, default=None,
                        help="part 6: a checkout of the code before issue 22 with its .venv")
    parser.add_argument("--base-only", action="store_true",
                        help="run part 6 only (needs --base)")
    args = parser.parse_args()
    if args.base_only:
        if args.base is None:
            parser.error("--base-only needs --base DIR")
        base_sweep(args.base, 2000 if args.quick else args.designs, args.repeat)
        return
    if args.axis_only:
        axis_building(args.repeat, args.axis_sample)
        return
    if args.quick:
        args.designs, args.sample, args.million = 2000, 5, False
    if args.loops_only:
        loop_building(StageParameters(), args.designs, args.repeat)
        return

    params = StageParameters()
    if args.designs < 100 or args.designs % 100:
        parser.error("--designs must be a multiple of 100 (cutoffs x 100 heights)")
    spec = grid_spec(params, args.designs // 100, 100)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}, "
          f"control {control.__version__}")
    print(f"step test: {STEP_M * 1e6:.0f} µm, {DURATION_S} s at {RATE_HZ / 1e3:.0f} kHz "
          f"({round(DURATION_S * RATE_HZ) + 1} samples), sampled loops of Fig. 9\n")

    run_chunk(grid_spec(params, 2, 2), 0)  # warm up imports and caches
    runs = [engine_all(spec) for _ in range(args.repeat)]
    t_engine, rows = statistics.median(r[0] for r in runs), runs[-1][1]
    n = spec.size
    print(f"[1] engine, one core: {n} designs in {t_engine:.2f} s (median of {args.repeat}) "
          f"({t_engine / n * 1e6:.0f} µs a design, build + simulate + metrics); load "
          f"{os.getloadavg()[0]:.2f}")

    rng = np.random.default_rng(args.seed)
    picks = rng.choice(n, size=min(args.sample, n), replace=False)
    t_sim, t_convert, peaks = baseline(params, rows, picks)
    per = t_sim / picks.size
    extrapolated = per * n
    mismatch = np.max(np.abs(peaks - rows["peak_theta_error_urad"][picks])
                      / np.abs(peaks))
    print(f"    control.forced_response: {picks.size} of the designs in {t_sim:.2f} s "
          f"({per * 1e3:.1f} ms a design; to_control() {t_convert / picks.size * 1e3:.1f} ms "
          f"a design, not charged)")
    print(f"    EXTRAPOLATED to {n} designs: {extrapolated:.0f} s "
          f"= {extrapolated / 60:.1f} min")
    print(f"    ratio (python-control / engine, per design): {extrapolated / t_engine:.0f}x")
    print(f"    peak θ_y error, engine vs python-control: largest relative difference "
          f"{mismatch:.1e}\n")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        times = {}
        t0 = time.perf_counter()
        run_sweep(grid_spec(params, 2, 2, chunk=1), folder / "warm.parquet", jobs=2)
        print(f"[2] a warm-up run on 2 workers (not charged): "
              f"{time.perf_counter() - t0:.2f} s")
        for jobs in (1, 2):
            walls = []
            for r in range(args.repeat):
                t0 = time.perf_counter()
                run_sweep(spec, folder / f"jobs{jobs}-{r}.parquet", jobs=jobs)
                walls.append(time.perf_counter() - t0)
            times[jobs] = statistics.median(walls)
        print(f"    run_sweep of the {n} designs (the pool, medians): 1 worker {times[1]:.2f} s, "
              f"2 workers {times[2]:.2f} s, speed-up {times[1] / times[2]:.2f}x; load "
              f"{os.getloadavg()[0]:.2f}")
        if args.dask:
            dask_sweep(spec, folder, args.repeat, times[2])
        print()
        if args.million:
            elapsed, peak, n_rows = million(params, folder, jobs=2)
            print(f"[3] 1,000,000 designs (stagedecouple sweep --jobs 2, chunks of 500): "
                  f"{n_rows} rows in {elapsed:.0f} s ({elapsed / n_rows * 1e6:.0f} µs a design "
                  f"wall), peak memory of the process tree {peak / 2**20:.0f} MiB")
    if args.axis:
        print()
        axis_building(args.repeat, args.axis_sample)
    print()
    loop_building(params, args.designs, args.repeat)
    if args.base is not None:
        print()
        base_sweep(args.base, args.designs, args.repeat)


if __name__ == "__main__":
    main()

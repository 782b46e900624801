"""Benchmark: frequency responses and step tests of batches of 6-DOF designs, against baselines.

The task plant (virtual wrench f_x … tau_z → control-point pose x … theta_z, 6 × 6) of N
drives on :func:`~stagedecouple.model.rigid_file.example_stage` (8 actuators, 6 sensors, 12
states) at F log-spaced frequencies, three ways, interleaved (A, B, C, A, B, C, …; medians of
``--repeat`` runs, so a change of load falls on all alike):

* **fast**: :func:`stagedecouple.drive.virtual_point.task_responses`, the library's batch
  path: ``W(s) = [I, −[r_c]×; 0, I] Z(s)⁻¹`` once, then each drive's ``W P(R(s))`` as two
  6 × 3 products a frequency; beside it :func:`~stagedecouple.drive.virtual_point.
  task_response` a drive (a solve a drive) and the same through the actuators and sensors
  (``through_actuators=True``: ``pose_map · C_s Z(s)⁻¹ B · T(s)``, the chain python-control
  evaluates);
* **python-control**, what a competent user writes: the plant built once as a
  ``control.StateSpace`` (:meth:`RigidStage.plant`, 12 states, actuators → sensors), then per
  drive the thrust distribution's state space (:func:`~stagedecouple.drive.virtual_point.
  distribution_system`: 0 states for a fixed point, 3 for a hybrid of Fig. 7(d) or the exact
  drive, up to 12 for order 4), the chain ``pose_map ∘ plant ∘ distribution`` by
  ``control.series`` and ``control.frequency_response`` of it (without slycot, python-control
  solves ``(sI − A) x = B`` a frequency; ``control.ss2tf`` of a MIMO system needs slycot and
  would be the worse path anyway);
* **batched numpy** state-space evaluation (no transfer functions): the chain's matrices of
  each drive formed with numpy, the drives of one state count stacked, and
  ``C (sI − A)⁻¹ B + D`` of all of them at all frequencies by one batched
  ``np.linalg.solve`` (:meth:`stagedecouple.model.lti.StateSpace.evaluate`), in blocks of
  ``--block`` drives.

The drives: fixed points (the CoR, the CoG, the combined CoG and points along the z axis from
−80 to +20 mm), hybrids CoR/CoG with cutoffs from 2 to 100 Hz and orders 1–4, and the exact
drive. It checks that all three agree (the largest difference relative to each column's
diagonal entry) and prints the medians and the ratios; issue 23's goal is ≥ 10× against
python-control.

The step test (issue 23's Speed: ≤ 3× the floor, ≥ 100× ``control.forced_response``, ≥ 5×
batched numpy): ``--designs`` (1,000) hybrid drives (CoR/CoG, cutoffs 2–100 Hz, log) on the
example stage, the sampled 10 kHz loop (27 states), 100 µm on x for 0.4 s (4,001 samples),
the peaks of the 5 other axes' errors and the 8 actuator forces:

* **the library**: :func:`~stagedecouple.loop.stage_loop.axis_steps` (the loops built as one
  batch, the step test in the compiled kernel, one call of ≤ 16 outputs), its **marginal
  cost** a design (N against N/2 designs, interleaved, so fixed costs drop out), beside its
  parts (building the loops, :func:`~stagedecouple.loop.timeresp.step_peaks`);
* **the floor**: 4,001 samples × 13 outputs × (n + 1) terms × 2 flops (what the kernel
  forms, counted as ``bench_step.py`` counts the 2-DOF kernel's) at the best one-thread
  matmul rate of OpenBLAS's kernels in fresh processes (:func:`_timing.best_matmul_gflops`);
* **batched numpy**: the same loops (built by ``stage_loops``), one stacked matmul
  ``[[Φ], [C]] x`` a sample for all designs of a chunk, every sample's outputs kept, then
  ``max |y|``; interleaved with the library on the same ``--batched`` designs;
* **control.forced_response** of ``--sample`` designs one by one, the loop cut to the x step
  and the 13 outputs (``to_control`` not charged).

Every path runs with the command line's one BLAS thread
(:func:`stagedecouple._threads.limit_blas_threads`; ``STAGEDECOUPLE_THREADS`` changes it). Run
by hand, not in CI (about two minutes; ``--quick`` some seconds)::

    python benchmarks/bench_six_dof.py               # 60 drives × 1000 frequencies, 1000 steps
    python benchmarks/bench_six_dof.py --quick       # 20 drives × 300 frequencies, 200 steps
    python benchmarks/bench_six_dof.py --only step   # the step test alone
"""

from __future__ import annotations

import argparse
import os
import platform
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
from _timing import best_matmul_gflops, measure_interleaved

from stagedecouple._threads import limit_blas_threads
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    PointDriveLike,
    distribution_system,
    task_response,
    task_responses,
)
from stagedecouple.loop.settings import StepTest
from stagedecouple.loop.stage_loop import axis_steps, stage_loops
from stagedecouple.loop.timeresp import MAX_KERNEL_OUTPUTS, compiled_kernel, step_peaks
from stagedecouple.model.lti import StateSpace, is_stable
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import example_stage


def make_drives(n: int) -> list[PointDriveLike]:
    """About a third fixed points, the rest hybrids of orders 1–4, and the exact drive."""
    n_fixed = max(3, n // 3)
    n_hybrid = max(0, n - n_fixed - 1)
    drives: list[PointDriveLike] = [PointDrive("cor"), PointDrive("cog"), PointDrive("combined")]
    drives += [PointDrive((0.0, 0.0, float(z)))
               for z in np.linspace(-0.08, 0.02, max(0, n_fixed - 3))]
    drives += [HybridPointDrive(cutoff_hz=float(fc), order=1 + k % 4)
               for k, fc in enumerate(np.geomspace(2.0, 100.0, n_hybrid))]
    drives.append(ExactPointDrive())
    return drives[:n] if n >= 4 else drives


def fast(stage: RigidStage, drives: Sequence[PointDriveLike], f: np.ndarray) -> np.ndarray:
    """The library's batch path, ``[N, 6, 6, F]``."""
    return np.stack([r.response for r in task_responses(stage, drives, f)])


def one_by_one(stage: RigidStage, drives: Sequence[PointDriveLike], f: np.ndarray,
               through_actuators: bool = False) -> np.ndarray:
    """:func:`task_response` a drive, ``[N, 6, 6, F]``."""
    return np.stack([task_response(stage, d, f, through_actuators=through_actuators).response
                     for d in drives])


def control_chain(stage: RigidStage, plant: Any, pose: Any, drive: PointDriveLike) -> Any:
    """``pose_map ∘ plant ∘ distribution`` as one ``control.StateSpace``."""
    dist = distribution_system(stage, drive).to_control()
    return control.series(dist, plant, pose)


def python_control(stage: RigidStage, drives: Sequence[PointDriveLike],
                   f: np.ndarray) -> np.ndarray:
    """python-control a drive (the plant and the pose map built once), ``[N, 6, 6, F]``."""
    plant = stage.plant().to_control()
    pose = control.ss(np.zeros((0, 0)), np.zeros((0, len(stage.sensors))),
                      np.zeros((6, 0)), stage.pose_map())
    omega = 2 * np.pi * f
    out = []
    for d in drives:
        resp = control.frequency_response(control_chain(stage, plant, pose, d), omega)
        out.append(np.asarray(resp.complex, dtype=complex).reshape(6, 6, f.size))
    return np.stack(out)


def chain_system(stage: RigidStage, drive: PointDriveLike) -> StateSpace:
    """The chain's matrices with numpy: the distribution's states first, then the plant's."""
    plant, dist = stage.plant(), distribution_system(stage, drive)
    pose = stage.pose_map()
    nd, npl = dist.n_states, plant.n_states
    a = np.zeros((nd + npl, nd + npl))
    a[:nd, :nd] = dist.A
    a[nd:, :nd] = plant.B @ dist.C
    a[nd:, nd:] = plant.A
    b = np.vstack([dist.B, plant.B @ dist.D])
    c = np.hstack([pose @ plant.D @ dist.C, pose @ plant.C])
    d = pose @ plant.D @ dist.D
    return StateSpace(a, b, c, d)


def batched_numpy(stage: RigidStage, drives: Sequence[PointDriveLike], f: np.ndarray,
                  block: int) -> np.ndarray:
    """One batched solve a block of drives of one state count, ``[N, 6, 6, F]``."""
    systems = [chain_system(stage, d) for d in drives]
    out = np.empty((len(drives), 6, 6, f.size), dtype=complex)
    groups: dict[int, list[int]] = {}
    for i, sys in enumerate(systems):
        groups.setdefault(sys.n_states, []).append(i)
    s = 2j * np.pi * f
    for members in groups.values():
        for start in range(0, len(members), block):
            idx = members[start:start + block]
            stacked = StateSpace(*(np.stack([getattr(systems[i], m) for i in idx])
                                   for m in "ABCD"))
            out[idx] = stacked.evaluate(s)
    return out


def worst_difference(got: np.ndarray, want: np.ndarray) -> float:
    """The largest ``|got − want|`` relative to its column's diagonal entry ``|want_jj|``."""
    diag = np.abs(np.einsum("njjf->njf", want))[:, None, :, :]
    return float(np.max(np.abs(got - want) / diag))



# --- the step test of 6-DOF designs (issue 23's Speed: the step goals) ---------------------

STEP_M = 100e-6
STEP_TEST = StepTest()  # 0.4 s; the sampled loop's own 10 kHz


def step_designs(stage: RigidStage, n: int) -> list[StateSpace]:
    """n hybrid drives (CoR low, CoG high, order 1, form d) with cutoffs 2–100 Hz (log)."""
    return [distribution_system(stage, HybridPointDrive(cutoff_hz=float(fc)))
            for fc in np.geomspace(2.0, 100.0, n)]


def step_outputs(stage: RigidStage, axis: str = "x") -> list[str]:
    """What the step test takes the peak of: every other axis's error, every actuator."""
    return ([f"e_{a.name}" for a in stage.axes if a.name != axis]
            + [a.name for a in stage.actuators])


def engine_steps(stage: RigidStage, ts: Sequence[StateSpace]) -> list[dict[str, Any]]:
    """The library: :func:`~stagedecouple.loop.stage_loop.axis_steps` (built and run batched)."""
    return axis_steps([stage] * len(ts), ts, axis="x", step=STEP_M, test=STEP_TEST)


def numpy_recursion(loops: StateSpace, rows: Sequence[int], n_samples: int) -> np.ndarray:
    """A competent numpy user's step test of a stack: one stacked matmul a sample.

    ``z = [[Φ], [C]] x[k]`` for all loops at once gives ``x[k+1] = z[:n] + γ`` and the
    outputs ``y[k] = z[n:] + δ``; every sample's outputs kept, then ``max |y|``. Unstable
    loops (eigenvalues) are zeroed first (they would overflow) and reported NaN.
    """
    ok = is_stable(loops)
    n = loops.n_states
    stacked = np.concatenate([loops.A, loops.C[:, rows]], axis=1)  # [N, n + p, n]
    stacked[~ok] = 0.0
    gamma = loops.B[:, :, 0] * STEP_M
    delta = loops.D[:, rows, 0] * STEP_M
    x = np.zeros((loops.batch_shape[0], n, 1))
    y = np.empty((n_samples, loops.batch_shape[0], len(rows)))
    for k in range(n_samples):
        z = stacked @ x
        y[k] = z[:, n:, 0] + delta
        x = z[:, :n] + gamma[:, :, None]
    peaks = np.max(np.abs(y), axis=0)
    peaks[~ok] = np.nan
    return peaks


def batched_numpy_steps(stage: RigidStage, ts: Sequence[StateSpace], chunk: int) -> np.ndarray:
    """The loops built as the library builds them (:func:`stage_loops`, chunks of ``chunk``),
    the step test by :func:`numpy_recursion`: ``[N, outputs]`` peaks in SI units."""
    outputs = step_outputs(stage)
    n_samples = round(STEP_TEST.duration_s * 10e3) + 1
    out = np.empty((len(ts), len(outputs)))
    for s0 in range(0, len(ts), chunk):
        part = ts[s0:s0 + chunk]
        for batch in stage_loops([stage] * len(part), part):
            system = batch.system
            rows = [system.outputs.index(o) for o in outputs]
            out[s0 + np.asarray(batch.indices)] = numpy_recursion(system, rows, n_samples)
    return out


def engine_peaks(stage: RigidStage, results: Sequence[dict[str, Any]]) -> np.ndarray:
    """axis_steps' dicts as ``[N, outputs]`` peaks in SI units (m, rad, N)."""
    rows = []
    for r in results:
        dev = [v * 1e-6 for v in r["peak_deviation"].values()]
        rows.append(dev + list(r["peak_actuator_force_n"].values()))
    return np.array(rows, dtype=float)


def step_main(args: argparse.Namespace) -> None:
    """The step benchmark: the marginal step test against its floor, forced_response and
    batched numpy, all timed in one interleaved loop (medians), so that the ratios are of
    one moment of the machine's load."""
    stage = example_stage()
    n = args.designs
    ts = step_designs(stage, n)
    half = ts[: n // 2]
    outputs = step_outputs(stage)
    (probe,) = stage_loops([stage], ts[:1])
    n_states = probe.system.n_states
    n_samples = round(STEP_TEST.duration_s * 10e3) + 1
    flop = n_samples * len(outputs) * (n_states + 1) * 2
    gflops, blas_kernel = best_matmul_gflops(args.repeat)
    floor_us = flop / (gflops * 1e9) * 1e6
    module = compiled_kernel()
    print(f"\n=== step test: {n} hybrid designs (cutoff 2–100 Hz) on the example stage, sampled "
          f"at 10 kHz, {n_states} states, {STEP_M * 1e6:g} um on x for {STEP_TEST.duration_s} s "
          f"({n_samples} samples); peaks of {len(outputs)} outputs ({', '.join(outputs)}); "
          f"kernel {module.target() if module is not None else 'NOT BUILT (numpy)'}")

    got = engine_steps(stage, ts)
    mine = engine_peaks(stage, got)
    (loops_all,) = stage_loops([stage] * n, ts)
    (loops_half,) = stage_loops([stage] * len(half), half)
    step_only = {"all": loops_all.system, "half": loops_half.system}

    def peaks_of(key: str) -> object:
        return step_peaks(step_only[key], STEP_M, STEP_TEST.duration_s, step_input="x_ref",
                          outputs=outputs)

    some = ts[: min(args.batched, n)]
    theirs = batched_numpy_steps(stage, some, args.chunk)
    agree_numpy = float(np.max(np.abs(theirs - mine[: len(some)]) / mine[: len(some)]))
    rows = [loops_all.system.outputs.index(o) for o in outputs]
    pick = np.linspace(0, n - 1, min(args.sample, n)).round().astype(int)
    systems = [StateSpace(loops_all.system.A[i], loops_all.system.B[i][:, :1],
                          loops_all.system.C[i][rows], loops_all.system.D[i][rows][:, :1],
                          dt=loops_all.system.dt).to_control() for i in pick]  # not charged
    t = np.arange(n_samples) / 10e3
    u = np.full(n_samples, STEP_M)

    def forced_all() -> np.ndarray:
        return np.stack([np.max(np.abs(np.asarray(
            control.forced_response(s, T=t, U=u).outputs)), axis=-1) for s in systems])

    agree_forced = float(np.max(np.abs(forced_all() - mine[pick]) / mine[pick]))
    square = np.random.default_rng(0).standard_normal((1000, 1000))
    times = measure_interleaved({
        "all": lambda: engine_steps(stage, ts),
        "half": lambda: engine_steps(stage, half),
        "peaks_all": lambda: peaks_of("all"),
        "peaks_half": lambda: peaks_of("half"),
        "build_all": lambda: stage_loops([stage] * n, ts),
        "build_half": lambda: stage_loops([stage] * len(half), half),
        "numpy": lambda: batched_numpy_steps(stage, some, args.chunk),
        "engine_some": lambda: engine_steps(stage, some),
        "forced": forced_all,
        "matmul": lambda: square @ square,
    }, args.repeat)

    def marginal(key: str) -> tuple[float, float]:
        (wa, ca), (wh, ch) = times[f"{key}all"], times[f"{key}half"]
        return (wa - wh) / (n - len(half)) * 1e6, (ca - ch) / (n - len(half)) * 1e6

    m_w, m_c = marginal("")
    p_w, p_c = marginal("peaks_")
    b_w, b_c = marginal("build_")
    own = 2 * 1000**3 / times["matmul"][0] / 1e9
    own_floor_us = flop / (own * 1e9) * 1e6
    print(f"machine: matmul {gflops:.1f} GFLOP/s on one thread, the best of OpenBLAS's kernels "
          f"in fresh processes ({blas_kernel}); floor of a step test {n_samples} samples x "
          f"{len(outputs)} outputs x {n_states + 1} terms x 2 = {flop / 1e3:.0f} kflop = "
          f"{floor_us:.1f} us a design. This process's one-thread 1000x1000 matmul, "
          f"interleaved with the rest: {own:.1f} GFLOP/s (median), a floor of "
          f"{own_floor_us:.1f} us")
    w_all, c_all = times["all"]
    print(f"axis_steps, {n} designs:      {w_all * 1e3:8.1f} ms [{c_all * 1e3:.1f} CPU] = "
          f"{w_all / n * 1e6:.1f} us a design")
    print(f"  marginal step test a design: {m_w:6.1f} us [{m_c:.1f} CPU] (N = {n} vs "
          f"{len(half)}) = {m_w / floor_us:.2f}x the floor [{m_c / floor_us:.2f}x in CPU "
          f"time]; {m_w / own_floor_us:.2f}x the interleaved matmul's floor")
    print(f"    of it building the loops (stage_loops): {b_w:6.1f} us [{b_c:.1f}]; the step "
          f"kernel (step_peaks, {-(-len(outputs) // MAX_KERNEL_OUTPUTS)} call(s) of "
          f"<= {MAX_KERNEL_OUTPUTS} outputs): "
          f"{p_w:6.1f} us [{p_c:.1f}] = {p_w / floor_us:.2f}x the floor")
    w_b, c_b = times["numpy"]
    w_e, c_e = times["engine_some"]
    vs_numpy = w_b / w_e
    print(f"batched numpy ({len(some)} designs, chunks of {args.chunk}, the same loops, one "
          f"stacked matmul a sample): {w_b / len(some) * 1e6:.0f} us a design "
          f"[{c_b / len(some) * 1e6:.0f}]; axis_steps on the same {w_e / len(some) * 1e6:.0f} "
          f"us [{c_e / len(some) * 1e6:.0f}]: {vs_numpy:.1f}x; peaks agree to "
          f"{agree_numpy:.1e}")
    w_f, c_f = (x / pick.size for x in times["forced"])
    vs_forced = w_f * 1e6 / m_w
    print(f"control.forced_response ({pick.size} designs, the loop cut to the x step and the "
          f"{len(outputs)} outputs, to_control not charged): {w_f * 1e3:.1f} ms a design "
          f"[{c_f * 1e3:.1f}]; {vs_forced:.0f}x the marginal step test; peaks agree to "
          f"{agree_forced:.1e}")
    floor_ratio = m_w / floor_us
    print(f"\nissue 23's step goals (medians of {args.repeat} interleaved runs): marginal "
          f"{floor_ratio:.2f}x the floor (goal <= 3x: {'met' if floor_ratio <= 3 else 'NOT met'}"
          f"; CPU time {m_c / floor_us:.2f}x; {m_w / own_floor_us:.2f}x the interleaved "
          f"matmul's), {vs_forced:.0f}x forced_response (goal >= 100x: "
          f"{'met' if vs_forced >= 100 else 'NOT met'}), {vs_numpy:.1f}x batched numpy "
          f"(goal >= 5x: {'met' if vs_numpy >= 5 else 'NOT met'}); load at end "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--drives", type=int, default=60, help="number of drives")
    parser.add_argument("--frequencies", type=int, default=1000, help="number of frequencies")
    parser.add_argument("--fmin", type=float, default=0.1, help="lowest frequency, Hz")
    parser.add_argument("--fmax", type=float, default=3000.0, help="highest frequency, Hz")
    parser.add_argument("--repeat", type=int, default=5, help="interleaved runs (median)")
    parser.add_argument("--block", type=int, default=20, help="drives a batched numpy solve")
    parser.add_argument("--quick", action="store_true",
                        help="20 drives, 300 frequencies; 200 step designs")
    parser.add_argument("--only", choices=("frf", "step"), default=None,
                        help="only the frequency responses or only the step test")
    parser.add_argument("--designs", type=int, default=1000, help="step designs (N vs N/2)")
    parser.add_argument("--batched", type=int, default=500,
                        help="step designs of the batched numpy baseline")
    parser.add_argument("--chunk", type=int, default=500,
                        help="designs a chunk of the batched numpy baseline")
    parser.add_argument("--sample", type=int, default=5,
                        help="step designs run through control.forced_response")
    args = parser.parse_args(argv)
    threads = limit_blas_threads()  # the command line's one BLAS thread, for every path
    if args.quick:
        args.drives, args.frequencies, args.repeat = 20, 300, 3
        args.designs, args.batched, args.sample = 200, 200, 3

    print(f"python {platform.python_version()}, numpy {np.__version__}, control "
          f"{control.__version__}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}, "
          f"BLAS threads {threads or 'default'}")
    if args.only != "step":
        frf_main(args)
    if args.only != "frf":
        step_main(args)


def frf_main(args: argparse.Namespace) -> None:
    """The frequency-response benchmark (task_responses against python-control)."""
    stage = example_stage()
    drives = make_drives(args.drives)
    f = np.geomspace(args.fmin, args.fmax, args.frequencies)
    states = sorted({distribution_system(stage, d).n_states for d in drives})
    print(f"{len(drives)} drives (distribution states {states}) × {f.size} frequencies "
          f"{args.fmin:g}–{args.fmax:g} Hz on the example stage (12 plant states, "
          f"{len(stage.actuators)} actuators, {len(stage.sensors)} sensors)")

    ref = python_control(stage, drives, f)
    for name, got in (("task_responses", fast(stage, drives, f)),
                      ("task_response a drive", one_by_one(stage, drives, f)),
                      ("through the actuators", one_by_one(stage, drives, f, True)),
                      ("batched numpy", batched_numpy(stage, drives, f, args.block))):
        print(f"agreement with python-control, {name}: {worst_difference(got, ref):.1e} "
              f"(relative to each column's diagonal)")

    times = measure_interleaved({
        "fast": lambda: fast(stage, drives, f),
        "one_by_one": lambda: one_by_one(stage, drives, f),
        "fast_chain": lambda: one_by_one(stage, drives, f, True),
        "python_control": lambda: python_control(stage, drives, f),
        "batched_numpy": lambda: batched_numpy(stage, drives, f, args.block),
    }, args.repeat)
    base = times["python_control"][0]
    print(f"\n{'path':<44} {'median [ms]':>12} {'per drive [ms]':>15} {'vs python-control':>18}")
    for key, label in (("fast", "task_responses (the batch)"),
                       ("one_by_one", "task_response a drive"),
                       ("fast_chain", "task_response(through_actuators=True)"),
                       ("batched_numpy", f"batched numpy (blocks of {args.block})"),
                       ("python_control", "python-control (series, frequency_response)")):
        wall = times[key][0]
        print(f"{label:<44} {1e3 * wall:>12.1f} {1e3 * wall / len(drives):>15.3f} "
              f"{base / wall:>17.1f}×")
    ratio = base / times["fast"][0]
    print(f"\nfast vs python-control: {ratio:.1f}× (issue 23's goal ≥ 10×: "
          f"{'met' if ratio >= 10 else 'NOT met'}); vs batched numpy: "
          f"{times['batched_numpy'][0] / times['fast'][0]:.1f}×")


if __name__ == "__main__":
    main()

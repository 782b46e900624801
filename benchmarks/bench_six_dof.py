"""Benchmark: frequency responses of a batch of drives on a 6-DOF stage, against python-control.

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
python-control. Every path runs with the command line's one BLAS thread
(:func:`stagedecouple._threads.limit_blas_threads`; ``STAGEDECOUPLE_THREADS`` changes it). Run
by hand, not in CI (about a minute; ``--quick`` some seconds)::

    python benchmarks/bench_six_dof.py               # 60 drives × 1000 frequencies
    python benchmarks/bench_six_dof.py --quick       # 20 drives × 300 frequencies
"""

from __future__ import annotations

import argparse
import os
import platform
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
from _timing import measure_interleaved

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
from stagedecouple.model.lti import StateSpace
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


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--drives", type=int, default=60, help="number of drives")
    parser.add_argument("--frequencies", type=int, default=1000, help="number of frequencies")
    parser.add_argument("--fmin", type=float, default=0.1, help="lowest frequency, Hz")
    parser.add_argument("--fmax", type=float, default=3000.0, help="highest frequency, Hz")
    parser.add_argument("--repeat", type=int, default=5, help="interleaved runs (median)")
    parser.add_argument("--block", type=int, default=20, help="drives a batched numpy solve")
    parser.add_argument("--quick", action="store_true", help="20 drives, 300 frequencies")
    args = parser.parse_args(argv)
    threads = limit_blas_threads()  # the command line's one BLAS thread, for every path
    if args.quick:
        args.drives, args.frequencies, args.repeat = 20, 300, 3

    stage = example_stage()
    drives = make_drives(args.drives)
    f = np.geomspace(args.fmin, args.fmax, args.frequencies)
    print(f"python {platform.python_version()}, numpy {np.__version__}, control "
          f"{control.__version__}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}, "
          f"BLAS threads {threads or 'default'}")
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

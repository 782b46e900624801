"""Benchmark: batched frequency responses against python-control, design by design.

Evaluates N drive settings (fixed virtual heights from -0.078 to 0.021 m, plus
CoR/CoG hybrids with cutoffs from 1 to 100 Hz) at F log-spaced frequencies
(0.1 Hz to 10 kHz by default) twice:

* fast: one call of :func:`stagedecouple.loop.frequency.drive_frequency_response` for all
  designs (the **median** of ``--repeat`` runs);
* baseline: python-control, one design at a time, building the system from
  the parameters and evaluating it with ``sys(s)`` at the same frequencies:
  for a fixed height the 2×2 ``control.TransferFunction`` of
  ``plant.closed_form(params, L_fx).to_control()``; for a hybrid the
  interconnection ``plant ∘ (split ⊕ 1)`` of the plant state space (inputs
  f_x1, f_x2, τ_y) with the drive's force-split state space (f_x → f_x1, f_x2)
  and a pass-through of τ_y, built with ``control.append`` and
  ``control.series`` (per-design times: medians);
* the batched numpy baseline, what a competent numpy user writes for many designs: each
  design's state space ``plant ∘ (split ⊕ 1)`` formed as matrices, the designs of one
  state count stacked, and ``C (sI − A)⁻¹ B + D`` of all of them at all frequencies by one
  batched ``np.linalg.solve`` (:meth:`stagedecouple.model.lti.StateSpace.evaluate`), in
  blocks of ``--batched-block`` designs (the ``[N, F, n, n]`` pencils are large);
* the competent per-design baseline beside it: the same system converted once with
  ``control.ss2tf`` and the transfer function evaluated at the frequencies,
  what a python-control user who cares about speed writes (for a fixed height
  the closed form already is a transfer function: the same path).

Then **one design a call** (``--single-repeat`` runs of each, interleaved call by call, and
in blocks of 20 calls a turn, as in a loop of calls, where the caches stay warm; medians): a
fixed height and a hybrid, ``drive_frequency_response(params, [drive], f)`` beside the ss2tf path
(build the system, ``control.ss2tf``, evaluate) and beside evaluating a transfer function
built beforehand (``sys(s)`` alone), the same design as a new drive each call (4,096 in turn,
more than the labels' cache holds: what a design not seen before costs), and, for how far it
is from the machine, the compiled
unit alone against the floor of its arithmetic (:data:`FRF_FLOP` a frequency at the best
one-thread matmul rate of :func:`_timing.best_matmul_gflops`) and the numpy path the
package runs where the unit is not built.

It checks that both agree (maximum relative difference over all designs,
entries and frequencies) and prints both times and their ratio. If the
baseline over all designs would take longer than ``--budget`` seconds (judged
from a few designs of each kind), a random sample of designs of each kind is
timed instead and the total extrapolated; the output says so.

Run by hand, not in CI (about a minute; ``--quick`` about 20 s)::

    python benchmarks/bench_frequency.py                 # 500 designs × 1000 frequencies
    python benchmarks/bench_frequency.py --quick         # 100 designs
    python benchmarks/bench_frequency.py --frequencies 10000   # memory-bound, see below
    python benchmarks/bench_frequency.py --single-only   # one design a call (any tree: A/B)

Memory: the fast path holds the whole ``[N, 2, 2, F]`` complex result
(8 MB for the defaults, 80 MB at 10,000 frequencies) plus temporaries;
``--chunk`` evaluates the designs in blocks instead. At 10,000 frequencies a
design's result is 640 kB and the fast path is bound by writing it (and by the
kernel zeroing fresh pages for it): about 20 ns a frequency a design.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np
from _timing import best_matmul_gflops, measure_interleaved

from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid, resolve_height
from stagedecouple.loop.frequency import drive_frequency_response, virtual_heights
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form, plant_state_space

try:  # the compiled unit and the numpy path, where the tree has them (not before issue 22)
    from stagedecouple.loop.frequency import _entries, _kernel, _response
except ImportError:  # an older tree: --single-only measures its call against the same paths
    _entries = _kernel = _response = None  # type: ignore[assignment]

FRF_FLOP = 66
"""The compiled unit's arithmetic a frequency for one real height (loop/_freqkernel.c): s² 6,
M s² + C s + K 11, det 8, the shared Smith ratio and scale 4 (2 of them divisions), the three
quotients 21, E A⁻¹ 8, the design's two columns 8."""


def make_drives(n_designs: int, hybrid_fraction: float) -> list[Drive]:
    """Fixed heights over [-0.078, 0.021] m, then hybrids (CoR, CoG) with cutoffs 1-100 Hz."""
    n_hybrid = round(n_designs * hybrid_fraction)
    n_fixed = n_designs - n_hybrid
    drives: list[Drive] = [FixedHeight(float(h)) for h in np.linspace(-0.078, 0.021, n_fixed)]
    drives += [Hybrid(low="cor", high="cog", cutoff_hz=float(fc))
               for fc in np.logspace(0.0, 2.0, n_hybrid)]
    return drives


def fast_response(
    params: StageParameters, drives: Sequence[Drive], f: np.ndarray, chunk: int
) -> np.ndarray:
    """All designs at once (or in blocks of ``chunk``), ``[N, 2, 2, F]``."""
    if chunk <= 0 or chunk >= len(drives):
        return drive_frequency_response(params, drives, f).response
    out = np.empty((len(drives), 2, 2, f.size), dtype=complex)
    for start in range(0, len(drives), chunk):
        block = drives[start:start + chunk]
        out[start:start + len(block)] = drive_frequency_response(params, block, f).response
    return out


def control_system(params: StageParameters, drive: Drive) -> Any:
    """The python-control system from (f_x, τ_y) to (x_m, θ_y) for one drive."""
    if isinstance(drive, FixedHeight):
        return closed_form(params, resolve_height(params, drive.height)).to_control()
    plant = plant_state_space(params).to_control()
    split = drive.split(params).to_control()
    passthrough = control.ss([], [], [], [[1.0]])
    return control.series(control.append(split, passthrough), plant)


def baseline_one(params: StageParameters, drive: Drive, s: np.ndarray) -> np.ndarray:
    """Build the python-control system and evaluate it at ``s``: ``[2, 2, F]``."""
    return np.asarray(control_system(params, drive)(s), dtype=complex)


def baseline_tf(params: StageParameters, drive: Drive, s: np.ndarray) -> np.ndarray:
    """The competent path: ``control.ss2tf`` of the system once, then the TF at ``s``."""
    system = control_system(params, drive)
    if not isinstance(system, control.TransferFunction):
        system = control.ss2tf(system)
    return np.asarray(system(s), dtype=complex)


def stacked_systems(params: StageParameters, drives: Sequence[Drive]) -> StateSpace:
    """The systems ``plant ∘ (split ⊕ 1)`` of drives with splits of one state count, stacked.

    Plant ``(A_p, B_p, C_p, 0)`` with inputs (f_x1, f_x2, τ_y), split ``(A_s, B_s, C_s, D_s)``
    from f_x to (f_x1, f_x2): ``A = [[A_s, 0], [B_f C_s, A_p]]``, ``B = [[B_s, 0], [B_f D_s,
    B_τ]]``, ``C = [0, C_p]``, with ``B_f`` the plant's force columns and ``B_τ`` its torque's.
    """
    plant = plant_state_space(params)
    splits = [d.split(params) for d in drives]
    ns, npl = splits[0].n_states, plant.n_states
    n = ns + npl
    a = np.zeros((len(drives), n, n))
    b = np.zeros((len(drives), n, 2))
    bf, bt = plant.B[:, :2], plant.B[:, 2:]
    for i, sp in enumerate(splits):
        a[i, :ns, :ns] = sp.A
        a[i, ns:, :ns] = bf @ sp.C
        b[i, :ns, :1] = sp.B
        b[i, ns:, :1] = bf @ sp.D
    a[:, ns:, ns:] = plant.A
    b[:, ns:, 1:] = bt
    c = np.zeros((len(drives), 2, n))
    c[:, :, ns:] = plant.C
    return StateSpace(a, b, c, np.zeros((len(drives), 2, 2)))


def batched_numpy(params: StageParameters, drives: Sequence[Drive], s: np.ndarray,
                  block: int) -> np.ndarray:
    """The batched numpy baseline: one batched solve a block of designs, ``[N, 2, 2, F]``."""
    out = np.empty((len(drives), 2, 2, s.size), dtype=complex)
    groups: dict[int, list[int]] = {}
    for i, d in enumerate(drives):
        groups.setdefault(d.split(params).n_states, []).append(i)
    for members in groups.values():
        for start in range(0, len(members), block):
            idx = members[start:start + block]
            out[idx] = stacked_systems(params, [drives[i] for i in idx]).evaluate(s)
    return out


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=500, help="number of drive settings")
    parser.add_argument("--frequencies", type=int, default=1000, help="number of frequencies")
    parser.add_argument("--fmin", type=float, default=0.1, help="lowest frequency, Hz")
    parser.add_argument("--fmax", type=float, default=10_000.0, help="highest frequency, Hz")
    parser.add_argument("--hybrid-fraction", type=float, default=0.2,
                        help="share of the designs that are hybrids (default 0.2)")
    parser.add_argument("--repeat", type=int, default=5, help="runs of the fast path (median)")
    parser.add_argument("--quick", action="store_true", help="100 designs, 3 runs, budget 5 s")
    parser.add_argument("--budget", type=float, default=15.0,
                        help="seconds allowed for the baseline before sampling designs")
    parser.add_argument("--seed", type=int, default=0, help="seed for the design sample")
    parser.add_argument("--chunk", type=int, default=0,
                        help="designs per fast call (0: all in one call)")
    parser.add_argument("--batched-block", type=int, default=20,
                        help="designs a batched numpy solve (the batched baseline)")
    parser.add_argument("--single-only", action="store_true",
                        help="only the single-design calls (runs on trees before issue 22)")
    parser.add_argument("--single-repeat", type=int, default=400,
                        help="runs of each single-design call (interleaved, median)")
    args = parser.parse_args(argv)
    if args.quick:
        args.designs, args.repeat, args.budget, args.single_repeat = 100, 3, 5.0, 200

    params = StageParameters()
    f = np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.frequencies)
    s = 2j * np.pi * f
    if args.single_only:
        single_design(params, f, args.single_repeat, args.repeat)
        return
    drives = make_drives(args.designs, args.hybrid_fraction)
    kinds = {
        "fixed": [i for i, d in enumerate(drives) if isinstance(d, FixedHeight)],
        "hybrid": [i for i, d in enumerate(drives) if isinstance(d, Hybrid)],
    }
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"python-control {control.__version__}; load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}; medians throughout")
    print(f"{len(drives)} designs ({len(kinds['fixed'])} fixed heights, "
          f"{len(kinds['hybrid'])} hybrids) x {f.size} frequencies "
          f"({args.fmin:g} Hz to {args.fmax:g} Hz)")

    # --- fast: one batched call ------------------------------------------------------------
    fast_times = []
    fast: np.ndarray | None = None
    for _ in range(max(1, args.repeat)):
        fast = None  # free the previous result before the next run
        dt, fast = timed(lambda: fast_response(params, drives, f, args.chunk))
        fast_times.append(dt)
    assert fast is not None
    t_fast = statistics.median(fast_times)
    print(f"stagedecouple.drive_frequency_response: median {t_fast:.3f} s of "
          f"{len(fast_times)} runs "
          f"(all runs: {', '.join(f'{t:.3f}' for t in fast_times)} s)")

    # --- baseline: python-control, one design at a time ------------------------------------
    rng = np.random.default_rng(args.seed)
    per_design: dict[str, list[float]] = {"fixed": [], "hybrid": []}
    per_design_tf: dict[str, list[float]] = {"fixed": [], "hybrid": []}
    evaluated: dict[int, np.ndarray] = {}
    evaluated_tf: dict[int, np.ndarray] = {}

    cpu_tf: dict[str, list[float]] = {"fixed": [], "hybrid": []}

    def run(index: int, kind: str) -> None:
        dt, g = timed(lambda: baseline_one(params, drives[index], s))
        per_design[kind].append(dt)
        evaluated[index] = g
        c0 = time.process_time()
        dt, g = timed(lambda: baseline_tf(params, drives[index], s))
        cpu_tf[kind].append(time.process_time() - c0)
        per_design_tf[kind].append(dt)
        evaluated_tf[index] = g

    probe = 3
    for kind, indices in kinds.items():
        for index in indices[:probe]:
            run(index, kind)
    estimate = sum(
        float(np.mean(per_design[k])) * len(kinds[k]) for k in kinds if per_design[k]
    )
    sampled = estimate > args.budget
    if not sampled:
        for kind, indices in kinds.items():
            for index in indices[probe:]:
                run(index, kind)
    else:
        # spend about the budget, split between the kinds by their estimated share
        for kind, indices in kinds.items():
            rest = indices[probe:]
            if not rest or not per_design[kind]:
                continue
            mean = float(np.mean(per_design[kind]))
            share = mean * len(indices) / estimate
            n = int(np.clip(args.budget * share / mean - probe, 5, len(rest)))
            for index in rng.choice(rest, size=n, replace=False):
                run(int(index), kind)

    t_base = 0.0
    for kind, indices in kinds.items():
        times = per_design[kind]
        if not times:
            continue
        mean = statistics.median(times)
        total = mean * len(indices)
        t_base += total
        note = (f"measured on all {len(times)}" if len(times) == len(indices)
                else f"EXTRAPOLATED from a random sample of {len(times)} of {len(indices)}")
        print(f"python-control, {kind:6s}: {mean * 1e3:8.2f} ms per design (median), "
              f"{total:8.2f} s for {len(indices)} designs ({note})")
        tf = statistics.median(per_design_tf[kind])
        print(f"  competent ss2tf + TF evaluation: {tf * 1e3:8.2f} ms per design (median)")
    label = "extrapolated" if sampled else "measured"
    print(f"python-control total ({label}): {t_base:.2f} s")

    # --- agreement ---------------------------------------------------------------------------
    for kind, indices in kinds.items():
        idx = [i for i in indices if i in evaluated]
        if not idx:
            continue
        ref = np.stack([evaluated[i] for i in idx])
        diff = np.abs(fast[idx] - ref) / np.abs(ref)
        ref_tf = np.stack([evaluated_tf[i] for i in idx])
        diff_tf = np.abs(fast[idx] - ref_tf) / np.abs(ref_tf)
        print(f"max relative difference, {kind:6s} ({len(idx)} designs x 4 entries x "
              f"{f.size} frequencies): {float(np.max(diff)):.3e} (state space), "
              f"{float(np.max(diff_tf)):.3e} (ss2tf)")

    print(f"ratio python-control / stagedecouple: {t_base / t_fast:.0f}x"
          + (" (baseline extrapolated)" if sampled else ""))

    # --- the same ratio for each kind alone (the hybrids dominate the baseline) -------------
    del fast
    for kind, indices in kinds.items():
        if not indices or not per_design[kind]:
            continue
        subset = [drives[i] for i in indices]

        def run_subset(sub: list[Drive] = subset) -> np.ndarray:
            return fast_response(params, sub, f, args.chunk)

        def run_batched(sub: list[Drive] = subset) -> np.ndarray:
            return batched_numpy(params, sub, s, args.batched_block)

        pair = measure_interleaved({"ours": run_subset, "numpy": run_batched},
                                   max(1, args.repeat))
        best, best_cpu = pair["ours"]
        t_np, c_np = pair["numpy"]
        ref_np = run_batched()
        agree_np = float(np.max(np.abs(run_subset() - ref_np) / np.abs(ref_np)))
        base = statistics.median(per_design[kind]) * len(indices)
        base_tf = statistics.median(per_design_tf[kind]) * len(indices)
        base_tf_cpu = statistics.median(cpu_tf[kind]) * len(indices)
        print(f"  {kind:6s} only: stagedecouple {best:.4f} s (median; "
              f"{best / len(indices) * 1e6:.1f} us a design), python-control state space "
              f"{base:.2f} s (ratio {base / best:.0f}x), competent ss2tf + TF {base_tf:.3f} s "
              f"(ratio {base_tf / best:.1f}x; goal 10x); load {os.getloadavg()[0]:.2f}")
        print(f"          CPU time: stagedecouple {best_cpu / len(indices) * 1e6:.1f} us a design,"
              f" ss2tf + TF {base_tf_cpu / len(indices) * 1e6:.1f} us a design "
              f"(ratio {base_tf_cpu / best_cpu:.1f}x)")
        print(f"          batched numpy (one solve a block of {args.batched_block}): "
              f"{t_np / len(indices) * 1e6:.1f} us a design [CPU {c_np / len(indices) * 1e6:.1f}]"
              f", ratio {t_np / best:.1f}x (interleaved with stagedecouple); agrees to "
              f"{agree_np:.1e}")

    single_design(params, f, args.single_repeat, args.repeat)


def single_design(params: StageParameters, f: np.ndarray, repeat: int, blas_repeat: int) -> None:
    """One design a call against the ss2tf path and a prebuilt TF, interleaved; the floor."""
    s = np.asarray(2j * np.pi * f, dtype=complex)
    gflops, blas = best_matmul_gflops(blas_repeat)
    floor_us = FRF_FLOP * f.size / (gflops * 1e9) * 1e6
    kernel, fused = _kernel() if _kernel is not None else (None, False)
    print(f"\n=== one design a call, {f.size} frequencies ({repeat} runs of each, interleaved, "
          f"medians); load {os.getloadavg()[0]:.2f}")
    for kind, drive in (("fixed", FixedHeight(-0.033)),
                        ("hybrid", Hybrid(low="cor", high="cog", cutoff_hz=10.0))):
        prebuilt = control_system(params, drive)
        if not isinstance(prebuilt, control.TransferFunction):
            prebuilt = control.ss2tf(prebuilt)
        heights = virtual_heights(params, [drive], s)
        # the same design as a new drive each call, 4,096 in turn (its numbers moved by 1e-12
        # relative): nothing the call may cache for a design it has seen serves it
        fresh = itertools.cycle([dataclasses.replace(drive, **{
            field: getattr(drive, field) * (1.0 + 1e-12 * k)}) for k in range(1, 4097)
            for field in (("height",) if isinstance(drive, FixedHeight) else ("cutoff_hz",))])
        fns: dict[str, Callable[[], Any]] = {
            "ours": lambda d=drive: drive_frequency_response(params, [d], f),
            "ss2tf": lambda d=drive: baseline_tf(params, d, s),
            "prebuilt": lambda sys=prebuilt: sys(s),
        }
        if _response is not None:
            fns["numpy path"] = lambda h=heights: _response(params, h, s, compiled=False)
        if kernel is not None:
            out = np.empty((1, 2, 2, f.size), dtype=complex)
            h_k = np.ascontiguousarray(heights)
            complex_h = not np.isrealobj(h_k)
            fns["kernel"] = lambda h=h_k, c=complex_h, o=out: kernel.response(
                _entries(params), s, h, o, 1, f.size, h.shape[1], c, fused)
        warm = measure_interleaved(fns, max(1, repeat // 20), block=20)
        timings = measure_interleaved(fns, repeat)
        # apart, each new-drive call after an ss2tf one (after "ours" it would find it warm)
        pair: dict[str, Callable[[], Any]] = {
            "ss2tf": fns["ss2tf"],
            "new": lambda it=fresh: drive_frequency_response(params, [next(it)], f)}
        new_pair, new_warm_pair = measure_interleaved(pair, repeat), measure_interleaved(
            pair, max(1, repeat // 20), block=20)
        t = {k: v[0] * 1e6 for k, v in timings.items()}
        cpu = {k: v[1] * 1e6 for k, v in timings.items()}
        ours = t["ours"]
        agree = float(np.max(np.abs(fns["ours"]().response[0] - np.asarray(prebuilt(s)))
                             / np.abs(np.asarray(prebuilt(s)))))
        w = {k: v[0] * 1e6 for k, v in warm.items()}
        print(f"{kind:6s} {drive.label}: drive_frequency_response {ours:7.1f} us; ss2tf path "
              f"{t['ss2tf']:7.1f} us (ratio {t['ss2tf'] / ours:.1f}x; goal 10x); prebuilt TF "
              f"{t['prebuilt']:6.1f} us (ratio {t['prebuilt'] / ours:.2f}x); agree to "
              f"{agree:.1e}")
        (new, new_cpu), (tf2, tf2_cpu) = new_pair["new"], new_pair["ss2tf"]
        new_warm, tf2_warm = new_warm_pair["new"][0], new_warm_pair["ss2tf"][0]
        print(f"       a new drive each call (the same numbers to 1e-12; with the ss2tf path "
              f"alone): {new * 1e6:.1f} us, ss2tf path {tf2 * 1e6:.1f} us (ratio "
              f"{tf2 / new:.1f}x, CPU {tf2_cpu / new_cpu:.1f}x); in blocks of 20 calls "
              f"{new_warm * 1e6:.1f} us ({tf2_warm / new_warm:.1f}x)")
        print(f"       CPU time: drive_frequency_response {cpu['ours']:.1f} us, ss2tf path "
              f"{cpu['ss2tf']:.1f} us (ratio {cpu['ss2tf'] / cpu['ours']:.1f}x), prebuilt TF "
              f"{cpu['prebuilt']:.1f} us (ratio {cpu['prebuilt'] / cpu['ours']:.2f}x)")
        print(f"       in blocks of 20 calls (warm caches, as in a loop of calls): "
              f"drive_frequency_response {w['ours']:.1f} us, ss2tf path {w['ss2tf']:.1f} us (ratio "
              f"{w['ss2tf'] / w['ours']:.1f}x), prebuilt TF {w['prebuilt']:.1f} us (ratio "
              f"{w['prebuilt'] / w['ours']:.2f}x)")
        if "numpy path" not in t:
            continue
        line = f"       numpy path (no compiled unit) {t['numpy path']:6.1f} us"
        if "kernel" in t:
            line += (f"; the compiled unit alone {t['kernel']:5.1f} us = "
                     f"{t['kernel'] * 1e3 / f.size:.1f} ns a frequency, "
                     f"{t['kernel'] / floor_us:.1f}x its floor ({FRF_FLOP} flop a frequency at "
                     f"{gflops:.1f} GFLOP/s, {blas}: "
                     f"{floor_us:.2f} us); the rest of the call {ours - t['kernel']:.1f} us")
        print(line)


if __name__ == "__main__":
    main()

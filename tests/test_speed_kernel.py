"""The fast paths equal the reference paths: fused step metrics, loops built once per part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.batch import (
    closed_loops,
    controllers_of,
    designs_from,
    evaluate,
    split_of,
)
from stagedecouple.loop.closed import LOOP_OUTPUTS, assemble_loop
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.timeresp import (
    STEP_METRICS,
    STEP_SIGNALS,
    _extremes_compiled,
    _step_recursion,
    compiled_kernel,
    fused_step_metrics,
    step_metrics,
    step_peaks,
    step_signals,
    step_test_metrics,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_system
from test_engine import random_drives, random_stages

TOLERANCE = 1e-12


def assert_same_metrics(got: dict[str, np.ndarray], ref: dict[str, np.ndarray],
                        near_zero: tuple[str, ...] = ()) -> None:
    """Settling times and stability exactly; the rest to 1e-12 relative."""
    assert set(got) == set(ref) == set(STEP_METRICS)
    assert np.array_equal(got["stable"], ref["stable"])
    assert np.array_equal(got["settling_time_s"], ref["settling_time_s"], equal_nan=True)
    for key in STEP_METRICS:
        a, b = got[key], ref[key]
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        finite = ~np.isnan(b)
        if key == "x_overshoot_percent":  # a difference: relative to the peak ratio (100 + o)
            scale = 100.0 + np.abs(b[finite])
        elif key in near_zero:  # numerically zero signals: on the scale of the motor forces
            scale = np.full(finite.sum(), np.max(ref["peak_motor_force_n"][finite]) * 1e6)
        else:
            scale = np.abs(b[finite])
        assert np.all(np.abs(a[finite] - b[finite]) <= TOLERANCE * scale), key


def wild_designs(n: int, seed: int):
    """Hybrids with heights far above the CoG and stiff or soft stages: some loops unstable,
    some slow to settle."""
    rng = np.random.default_rng(seed)
    drives = [Hybrid(cutoff_hz=float(c), high=float(h))
              for c, h in zip(rng.uniform(2.0, 300.0, n), rng.uniform(-0.1, 0.2, n), strict=True)]
    stages = [StageParameters(K_x1=float(k)) for k in rng.uniform(1e4, 1e6, n)]
    return designs_from(stages, drives, pole_hz=rng.uniform(5.0, 80.0, n))


def reference_metrics(loops, step_m: float, duration_s: float) -> dict[str, np.ndarray]:
    t, signals, ok = step_signals(loops, step_m, duration_s, outputs=STEP_SIGNALS)
    return step_metrics(t, signals, ok, step_m)


@pytest.mark.parametrize("kind", ["fixed", "hybrid1", "hybrid3", "exact"])
@pytest.mark.parametrize("rate", [10e3, None], ids=["sampled", "continuous"])
@pytest.mark.parametrize("step_m", [100e-6, -30e-6])
def test_fused_metrics_equal_the_metrics_of_the_signals(kind: str, rate: float | None,
                                                        step_m: float) -> None:
    designs = designs_from(random_stages(40, seed=3), random_drives(kind, 40, seed=3),
                           pole_hz=np.linspace(8.0, 60.0, 40))
    loops = closed_loops(designs, loop=LoopSettings(sample_rate_hz=rate))
    near = ("peak_theta_error_urad", "peak_torque_nm") if kind == "exact" else ()
    assert_same_metrics(step_test_metrics(loops, step_m, 0.3), reference_metrics(loops, step_m,
                                                                                 0.3), near)


def test_fused_metrics_with_unstable_and_unsettled_designs() -> None:
    """Heights far above the CoG: some loops unstable, some never settle within 0.05 s."""
    n = 200
    loops = closed_loops(wild_designs(n, seed=1))
    ref = reference_metrics(loops, 100e-6, 0.05)
    assert 0 < ref["stable"].sum() < n
    assert np.isnan(ref["settling_time_s"][ref["stable"] > 0]).any()
    assert_same_metrics(step_test_metrics(loops, 100e-6, 0.05), ref)


@pytest.mark.parametrize("block", [1, 7, 64, 500])
@pytest.mark.parametrize("at_once", [1, 3, None])
def test_fused_metrics_whatever_the_blocking(block: int, at_once: int | None) -> None:
    designs = designs_from(random_stages(9, seed=8), random_drives("hybrid2", 9, seed=8),
                           pole_hz=20.0)
    loops = closed_loops(designs)
    rows = [LOOP_OUTPUTS.index(name) for name in STEP_SIGNALS]
    phi, gamma, c, delta, k, dt, ok = _step_recursion(loops, 100e-6, 0.2, 10e3, rows)
    for kernel in ("numpy", "auto"):
        got = fused_step_metrics(phi, gamma, c, delta, k, dt, ok, 100e-6, block=block,
                                 designs_at_once=at_once,
                                 kernel=kernel)
        assert_same_metrics(got, reference_metrics(loops, 100e-6, 0.2))


@pytest.mark.parametrize("kind", ["fixed", "hybrid1", "exact"])
@pytest.mark.parametrize("rate", [10e3, 2e3, None])
def test_loops_built_once_per_part_are_the_loops_built_per_design(kind: str,
                                                                  rate: float | None) -> None:
    """Repeated stages and poles (a sweep over the drive): the same loops, bit for bit."""
    stages = random_stages(3, seed=2) * 5
    poles = np.tile([15.0, 15.0, 30.0], 5)
    designs = designs_from(stages, random_drives(kind, 15, seed=2), pole_hz=poles)
    c1, c2 = controllers_of(designs)
    ref = assemble_loop(plant_system(designs.stage), c1, c2, split_of(designs), rate)
    got = closed_loops(designs, loop=LoopSettings(sample_rate_hz=rate))
    assert got.dt == ref.dt and got.inputs == ref.inputs and got.outputs == ref.outputs
    for name in "ABCD":
        assert np.array_equal(getattr(got, name), getattr(ref, name)), name


def test_evaluate_is_the_reference_path() -> None:
    designs = designs_from(random_stages(12, seed=4), random_drives("hybrid1", 12, seed=4),
                           pole_hz=20.0)
    got = evaluate(designs, metrics=STEP_METRICS[1:])
    assert_same_metrics(got, reference_metrics(closed_loops(designs), 100e-6, 0.4))


compiled = pytest.mark.skipif(compiled_kernel() is None, reason="the C kernel is not built")


@compiled
@pytest.mark.parametrize("kind", ["fixed", "hybrid1", "hybrid3", "exact"])
@pytest.mark.parametrize("rate", [10e3, 2e3, None], ids=["10k", "2k", "continuous"])
def test_compiled_and_numpy_kernels_agree(kind: str, rate: float | None) -> None:
    designs = designs_from(random_stages(30, seed=5), random_drives(kind, 30, seed=5),
                           pole_hz=np.linspace(8.0, 60.0, 30))
    loops = closed_loops(designs, loop=LoopSettings(sample_rate_hz=rate))
    near = ("peak_theta_error_urad", "peak_torque_nm") if kind == "exact" else ()
    assert_same_metrics(step_test_metrics(loops, 100e-6, 0.3, kernel="c"),
                        step_test_metrics(loops, 100e-6, 0.3, kernel="numpy"), near)


@compiled
@pytest.mark.parametrize("duration_s", [1e-4, 6.3e-3, 6.4e-3, 0.05])
def test_compiled_kernel_on_unstable_unsettled_and_short_tests(duration_s: float) -> None:
    """Unstable loops (proven by eigenvalues), never settling, one block or a partial one."""
    n = 120
    loops = closed_loops(wild_designs(n, seed=7))
    ref = reference_metrics(loops, -50e-6, duration_s)
    assert 0 < ref["stable"].sum() < n
    assert_same_metrics(step_test_metrics(loops, -50e-6, duration_s, kernel="c"), ref)


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    return set(next((line.split(":", 1)[1].split() for line in text.splitlines()
                     if line.startswith("flags")), []))


@compiled
def test_the_kernel_runs_the_widest_unit_the_cpu_has() -> None:
    """8-wide vectors on an AVX2 machine ran 17x slower than 4-wide: the width must fit."""
    module = compiled_kernel()
    assert module is not None
    built = module.targets()
    assert built[0] == "baseline" and set(built) <= {"baseline", "avx2", "avx512"}
    flags = _cpu_flags()
    runs = {"baseline": True, "avx2": {"avx2", "fma"} <= flags,
            "avx512": {"avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl"} <= flags}
    if not flags:  # no /proc/cpuinfo to read the CPU's features from
        assert module.target() in built
    else:
        assert module.target() == [t for t in built if runs[t]][-1]


@compiled
@pytest.mark.parametrize("outputs", [1, 3, 5, 7])
@pytest.mark.parametrize(("rate", "duration_s"), [(10e3, 0.3), (10e3, 0.0071), (None, 0.05)],
                         ids=["10k", "10k-few-blocks", "continuous"])
def test_every_unit_of_the_compiled_kernel_gives_the_same_numbers(
        outputs: int, rate: float | None, duration_s: float) -> None:
    """Every unit this CPU runs against the baseline: each tile (one output, three, five, any
    other count) and a test of a few blocks, one of them partial."""
    module = compiled_kernel()
    designs = designs_from(random_stages(24, seed=8), random_drives("hybrid2", 24, seed=8),
                           pole_hz=np.linspace(8.0, 60.0, 24))
    loops = closed_loops(designs, loop=LoopSettings(sample_rate_hz=rate))
    rows = range(outputs)
    phi, gamma, c, delta, n_samples, _, _ = _step_recursion(loops, 100e-6, duration_s, 10e3,
                                                            rows, stability=False)
    built = list(module.targets())
    runnable = built[:built.index(module.target()) + 1]
    results = [_extremes_compiled(module, phi, gamma, c, delta, n_samples, 100e-6, 64,
                                  target=t)
               for t in runnable]
    hi, lo, x_final, last, certain = results[0]
    scale = np.maximum(np.abs(hi), np.abs(lo))  # an output's extremes, to its peak
    for target, (hi2, lo2, x2, last2, certain2) in zip(runnable[1:], results[1:], strict=True):
        assert np.all(np.abs(hi2 - hi) <= 1e-12 * scale), target
        assert np.all(np.abs(lo2 - lo) <= 1e-12 * scale), target
        assert np.allclose(x2, x_final, rtol=1e-12, atol=0.0), target
        assert np.array_equal(last2, last) and np.array_equal(certain2, certain), target
    with pytest.raises(ValueError, match="target"):
        _extremes_compiled(module, phi, gamma, c, delta, n_samples, 100e-6, 64,
                           target="mmx")


@compiled
@pytest.mark.parametrize("outputs", [9, 13, 16])
@pytest.mark.parametrize("need", [None, "a", "x"])
def test_more_outputs_than_the_tiles_hold_give_the_numbers_of_fewer_at_once(
        outputs: int, need: str | None) -> None:
    """9 to 16 outputs in one call (the tile code on groups of them, as the outputs left of an
    early end) give, on every unit, the very numbers of the same outputs a few at a time:
    a 6-DOF loop (27 states), distinct outputs, the test ended early or not."""
    from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
    from stagedecouple.loop.stage_loop import stage_loops
    from stagedecouple.model.rigid_file import example_stage

    module = compiled_kernel()
    st = example_stage()
    ts = [distribution_system(st, HybridPointDrive(cutoff_hz=f)) for f in (2.0, 9.0, 60.0)]
    (batch,) = stage_loops([st] * 3, ts)
    rows = [i for i, o in enumerate(batch.system.outputs) if o != "x"][:outputs]
    assert len(rows) == outputs
    phi, gamma, c, delta, n_samples, _, _ = _step_recursion(batch.system, 1e-4, 0.2, 10e3, rows,
                                                            stability=False)
    codes = None if need is None else need + "a" * (outputs - 1)
    built = list(module.targets())
    for target in built[:built.index(module.target()) + 1]:
        hi, lo, x_final, last, certain = _extremes_compiled(
            module, phi, gamma, c, delta, n_samples, 1e-4, 32, codes, target=target)
        assert certain.all()
        for g0 in range(0, outputs, 3):  # three at a time: the tile of three outputs
            part = slice(g0, g0 + 3)
            sub = None if codes is None else codes[part]
            hi3, lo3, x3, last3, _ = _extremes_compiled(
                module, phi, gamma, c[:, part], delta[:, part], n_samples, 1e-4, 32, sub,
                target=target)
            assert np.array_equal(hi3, hi[:, part]) and np.array_equal(lo3, lo[:, part]), target
            if g0 == 0:
                assert np.array_equal(x3, x_final) and np.array_equal(last3, last), target
    with pytest.raises(ValueError, match="sizes out of range"):
        wide = [*rows] * 2
        _, _, c2, d2, _, _, _ = _step_recursion(batch.system, 1e-4, 0.2, 10e3, wide[:17],
                                                stability=False)
        _extremes_compiled(module, phi, gamma, c2, d2, n_samples, 1e-4, 32)


@compiled
def test_step_peaks_are_the_peaks_of_the_signals() -> None:
    designs = designs_from(random_stages(20, seed=6), random_drives("hybrid2", 20, seed=6),
                           pole_hz=20.0)
    loops = closed_loops(designs)
    names = ("e_theta", "f_x1", "f_x2")
    _, y, ok = step_signals(loops, 100e-6, 0.2, outputs=names)
    for kernel in ("c", "numpy"):
        peaks, got_ok = step_peaks(loops, 100e-6, 0.2, outputs=names, kernel=kernel)
        assert np.array_equal(got_ok, ok)
        for name in names:
            ref = np.max(np.abs(y[name]), axis=1)
            assert np.allclose(peaks[name], ref, rtol=TOLERANCE, atol=0.0), (kernel, name)


def test_unknown_kernel_is_refused() -> None:
    loops = closed_loops(designs_from(random_stages(1, seed=1), random_drives("fixed", 1, seed=1),
                                      pole_hz=20.0))
    with pytest.raises(InputError, match="kernel"):
        step_test_metrics(loops, 100e-6, 0.01, kernel="fortran")  # type: ignore[arg-type]

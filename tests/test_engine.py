"""The batched engine equals the one-at-a-time path (loop.closed_loop + timeresp)."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.loop.batch import (
    closed_loops,
    designs_from,
    evaluate,
    peak_g21,
    pid_polynomials,
    step_signals,
)
from stagedecouple.loop.closed import LOOP_OUTPUTS, closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import loop_step_responses
from stagedecouple.model.parameters import StageParameters

RNG_SEED = 7


def random_stages(n: int, seed: int = RNG_SEED) -> list[StageParameters]:
    rng = np.random.default_rng(seed)
    base = StageParameters()
    out = []
    for _ in range(n):
        scale = 1.0 + 0.15 * rng.uniform(-1.0, 1.0, 6)
        out.append(base.replace(M_x2=base.M_x2 * scale[0], L_g2=base.L_g2 * scale[1],
                                C_x1=base.C_x1 * scale[2], J_y=base.J_y * scale[3],
                                K_x1=base.K_x1 * scale[4], L_m=base.L_m * scale[5]))
    return out


def random_drives(kind: str, n: int, seed: int = RNG_SEED) -> list[Drive]:
    rng = np.random.default_rng(seed + 1)
    if kind == "fixed":
        return [FixedHeight(float(h)) for h in rng.uniform(-0.078, 0.021, n)]
    if kind == "exact":
        return [ExactDecoupling()] * n
    order = int(kind[-1])
    return [Hybrid(low=float(lo), high=float(hi), cutoff_hz=float(fc), filter_order=order)
            for lo, hi, fc in zip(rng.uniform(-0.01, 0.01, n), rng.uniform(-0.07, -0.03, n),
                                  rng.uniform(3.0, 60.0, n), strict=True)]


KINDS = ["fixed", "hybrid1", "hybrid2", "hybrid4", "exact"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("rate", [10e3, None], ids=["sampled", "continuous"])
def test_step_signals_equal_the_one_at_a_time_path(kind: str, rate: float | None) -> None:
    stages = random_stages(6)
    drives = random_drives(kind, 6)
    designs = designs_from(stages, drives, pole_hz=20.0)
    t, batched, ok = step_signals(closed_loops(designs,
                                               loop=LoopSettings(sample_rate_hz=rate)), 100e-6, 0.2)
    reference = loop_step_responses([closed_loop(p, d, loop=LoopSettings(sample_rate_hz=rate))
                                for p, d in zip(stages, drives, strict=True)],
                               test=StepTest(duration_s=0.2))
    assert ok.all()
    for j, r in enumerate(reference):
        assert np.array_equal(t, r.time_s)
        for name in LOOP_OUTPUTS:
            ref = r.signals[name]
            # the exact drive's θ_y and τ_y are numerically zero: compare them on the scale
            # of x_m and of the motor forces
            near_zero = kind == "exact" and name in ("theta_y", "e_theta", "tau_y")
            companion = "f_x1" if name == "tau_y" else "x_m"
            scale = np.max(np.abs(r.signals[companion] if near_zero else ref))
            assert np.max(np.abs(batched[name][j] - ref)) <= 1e-9 * scale, name


@pytest.mark.parametrize("kind", ["fixed", "hybrid1", "hybrid3"])
def test_metrics_equal_the_one_at_a_time_metrics(kind: str) -> None:
    stages = random_stages(5, seed=11)
    drives = random_drives(kind, 5, seed=11)
    got = evaluate(designs_from(stages, drives, pole_hz=25.0), metrics=["peak_theta_error_urad",
                                                                        "x_final_um",
                   "x_overshoot_percent", "settling_time_s", "peak_motor_force_n"])
    loops = [closed_loop(p, d, loop=LoopSettings(pole_hz=25.0))
             for p, d in zip(stages, drives, strict=True)]
    for j, r in enumerate(loop_step_responses(loops)):
        m = r.metrics
        assert m.peak_theta_error_urad is not None and m.peak_force_n is not None
        assert got["peak_theta_error_urad"][j] == pytest.approx(m.peak_theta_error_urad, rel=1e-9)
        assert got["x_final_um"][j] == pytest.approx(m.x_final_um, rel=1e-9)
        assert got["x_overshoot_percent"][j] == pytest.approx(m.x_overshoot_percent, rel=1e-7)
        assert got["settling_time_s"][j] == m.settling_time_s
        assert got["peak_motor_force_n"][j] == pytest.approx(max(m.peak_force_n.values()), rel=1e-9)


def test_pid_closed_form_equals_pole_assignment() -> None:
    stages = random_stages(4, seed=3)
    for p in stages:
        c1, c2 = design_axis_controllers(p, pole_hz=17.0)
        mt = p.total_mass
        num, den = pid_polynomials(np.array([mt]), np.array([p.C_x1]), np.array([p.K_x1]),
                                   np.array([17.0]))
        assert np.allclose(num[0], c1.numerator, rtol=1e-9)
        assert np.allclose(den[0], c1.denominator, rtol=1e-9, atol=0.0)
        j_hf = p.J_y + p.M_x1 * p.M_x2 / mt * p.L_g2**2
        num, den = pid_polynomials(np.array([j_hf]), np.array([p.C_y]),
                                   np.array([p.pitch_stiffness]), np.array([17.0]))
        assert np.allclose(num[0], c2.numerator, rtol=1e-9)


@pytest.mark.parametrize("kind", ["fixed", "hybrid2", "exact"])
def test_peak_g21_equals_the_frequency_response(kind: str) -> None:
    stages = random_stages(4, seed=5)
    drives = random_drives(kind, 4, seed=5)
    got = peak_g21(designs_from(stages, drives, pole_hz=20.0), band_hz=(1.0, 1000.0), points=50)
    f = np.geomspace(1.0, 1000.0, 50)
    for j, (p, d) in enumerate(zip(stages, drives, strict=True)):
        want = np.max(np.abs(drive_frequency_response(p, [d], f).entry("g21")[0]))
        if kind == "exact":
            cor = np.max(np.abs(drive_frequency_response(p, [FixedHeight("cor")], f).entry("g21")))
            assert got[j] < 1e-6 * cor
        else:
            assert got[j] == pytest.approx(want, rel=1e-9)


def test_an_unstable_design_is_a_row_not_a_crash() -> None:
    stages = [StageParameters()] * 3
    drives: list[Drive] = [Hybrid(cutoff_hz=10.0), Hybrid(cutoff_hz=20.0), Hybrid(cutoff_hz=30.0)]
    designs = designs_from(stages, drives, pole_hz=[20.0, 2000.0,
                                                    20.0])  # 2 kHz poles at 10 kHz: unstable
    got = evaluate(designs, metrics=["peak_theta_error_urad"],
                   loop=LoopSettings(sample_rate_hz=1e3))
    assert list(got["stable"]) == [1.0, 0.0, 1.0]
    assert np.isnan(got["peak_theta_error_urad"][1])
    assert np.all(np.isfinite(got["peak_theta_error_urad"][[0, 2]]))

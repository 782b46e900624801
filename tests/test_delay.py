"""The computation delay of the sampled loop (``--delay-samples``) and the sampled margins.

A delay of N samples is ``z^-N`` between the controller block and the plant:
N = 0 is the loop as before, bit for bit; N ≥ 1 leaves |L| and so the gain
crossover alone and takes ``360 f_c N T`` degrees of phase margin.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop import batch
from stagedecouple.loop.closed import closed_loop, delayed, sampled_parts
from stagedecouple.loop.design_file import load_design, save_design
from stagedecouple.loop.gains import sampled_loop_systems
from stagedecouple.loop.margins import (
    loop_margins,
    margins_from_response,
    margins_from_sampled,
    sampled_margins,
)
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.loop.timeresp import loop_step_response, loop_step_responses
from stagedecouple.model.lti import realize, tustin
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.robust import EvaluationSettings
from test_cli import run

RATE = 10e3


def test_delay_zero_is_the_loop_as_before() -> None:
    p = StageParameters()
    k = sampled_parts(realize([2e4, 1e4], [1.0, 0.0]), realize([1e2], [1.0]),
                      Hybrid().split(p), RATE)
    assert delayed(k, 0) is k
    before = closed_loop(p, Hybrid(), loop=LoopSettings(sample_rate_hz=RATE))
    after = closed_loop(p, Hybrid(), loop=LoopSettings(sample_rate_hz=RATE, delay_samples=0))
    for m in "ABCD":
        assert np.array_equal(getattr(before.system, m), getattr(after.system, m))
    d = batch.designs_from([p], [Hybrid()], pole_hz=20.0)
    assert np.array_equal(batch.closed_loops(d, loop=LoopSettings(sample_rate_hz=RATE)).A,
                          batch.closed_loops(d, loop=LoopSettings(sample_rate_hz=RATE,
                                                                  delay_samples=0)).A)


def test_delayed_block_is_z_to_the_minus_n() -> None:
    k = tustin(realize([3.0, 2.0], [1.0, 5.0]), 1.0 / RATE)
    f = np.array([1.0, 37.0, 1234.0])
    z = np.exp(2j * np.pi * f / RATE)
    for n in (1, 2, 5):
        kd = delayed(k, n)
        assert kd.n_states == k.n_states + n
        assert np.allclose(kd.frequency_response(f), k.frequency_response(f) * z**-n,
                           rtol=1e-12, atol=0)
    with pytest.raises(InputError, match="sampled"):
        delayed(realize([1.0], [1.0, 1.0]), 1)


@pytest.mark.parametrize("drive", [Hybrid(), FixedHeight("cog"), ExactDecoupling()])
def test_delayed_step_is_the_plant_input_shifted(drive: Drive) -> None:
    """With delay N the plant inputs start N samples late; the loop stays stable and slower."""
    p = StageParameters()
    r0 = loop_step_response(closed_loop(p, drive, loop=LoopSettings(sample_rate_hz=RATE)))
    r1 = loop_step_response(closed_loop(p, drive,
                                   loop=LoopSettings(sample_rate_hz=RATE, delay_samples=2)))
    assert r1.metrics.stable
    for name in ("f_x1", "f_x2"):
        assert r0.signals[name][0] != 0.0
        assert r1.signals[name][0] == 0.0 and r1.signals[name][1] == 0.0
        # the first output of the controller is the undelayed loop's first one
        assert r1.signals[name][2] == pytest.approx(r0.signals[name][0], rel=1e-12)
    assert r1.metrics.x_overshoot_percent > r0.metrics.x_overshoot_percent


def test_batch_face_and_robust_tester_carry_the_delay() -> None:
    p = StageParameters()
    drives = [Hybrid(), Hybrid(cutoff_hz=16.0)]
    d = batch.designs_from([p] * 2, drives, pole_hz=20.0)
    metrics = batch.evaluate(d, metrics=("peak_theta_error_urad",),
                             loop=LoopSettings(delay_samples=1))
    objects = loop_step_responses([closed_loop(p, dr,
                                          loop=LoopSettings(sample_rate_hz=RATE, delay_samples=1))
                              for dr in drives])
    assert np.allclose(metrics["peak_theta_error_urad"],
                       [r.metrics.peak_theta_error_urad for r in objects], rtol=1e-9)
    tester = StepTester(p, loop=LoopSettings(delay_samples=1))
    peaks = tester.run(Hybrid(), [p])
    assert peaks.theta_urad[0] == pytest.approx(objects[0].metrics.peak_theta_error_urad,
                                                rel=1e-9)
    with pytest.raises(InputError, match="delay"):
        EvaluationSettings(loop=LoopSettings(delay_samples=-1))


@pytest.mark.parametrize("drive", [Hybrid(), FixedHeight("cor"), ExactDecoupling()])
def test_delay_costs_360_fc_n_t_of_phase_margin(drive: Drive) -> None:
    p = StageParameters()
    base = sampled_margins(p, drive, loop=LoopSettings(sample_rate_hz=RATE))
    for n in (1, 3):
        delayed_m = sampled_margins(p, drive,
                                    loop=LoopSettings(sample_rate_hz=RATE, delay_samples=n))
        for m0, m1 in zip(base, delayed_m, strict=True):
            assert m1.gain_crossover_hz == pytest.approx(m0.gain_crossover_hz, rel=1e-10)
            drop = 360.0 * m0.gain_crossover_hz * n / RATE
            assert m0.phase_margin_deg - m1.phase_margin_deg == pytest.approx(drop, rel=1e-8)
            assert m1.gain_margin < m0.gain_margin and m1.modulus_margin < m0.modulus_margin


def test_sampled_margins_tend_to_the_continuous_ones_and_agree_with_a_grid() -> None:
    p = StageParameters()
    m = loop_margins(closed_loop(p, Hybrid(), loop=LoopSettings(sample_rate_hz=1e6)))
    for axis in ("x", "theta_y"):
        c, s = m["margins"][axis], m["margins_sampled"][axis]
        assert s["gain_crossover_hz"] == pytest.approx(c["gain_crossover_hz"], rel=1e-4)
        assert s["phase_margin_deg"] == pytest.approx(c["phase_margin_deg"], abs=0.05)
    lx, _ = sampled_loop_systems(p, Hybrid(), loop=LoopSettings(sample_rate_hz=RATE,
                                                                delay_samples=1))
    f = np.geomspace(1.0, RATE / 2, 20001)
    grid = margins_from_response(f, lx.frequency_response(f)[0, 0])
    exact = margins_from_sampled(lx)
    assert exact.gain_crossover_hz == pytest.approx(grid.gain_crossover_hz, rel=1e-6)
    assert exact.phase_margin_deg == pytest.approx(grid.phase_margin_deg, abs=1e-4)
    assert exact.gain_margin == pytest.approx(grid.gain_margin, rel=1e-5)
    assert exact.method == "sampled"


def test_step_json_has_sampled_margins(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "step", "--drive", "hybrid", "--json")
    zero = json.loads(out)
    code1, out1, _ = run(capsys, "step", "--drive", "hybrid", "--json", "--delay-samples", "1")
    one = json.loads(out1)
    assert code == code1 == 0
    assert zero["delay_samples"] == 0 and one["delay_samples"] == 1
    assert zero["margins"] == one["margins"]               # the continuous loop has no delay
    pm0 = zero["margins_sampled"]["x"]["phase_margin_deg"]
    pm1 = one["margins_sampled"]["x"]["phase_margin_deg"]
    fc = zero["margins_sampled"]["x"]["gain_crossover_hz"]
    assert pm0 - pm1 == pytest.approx(360.0 * fc / RATE, rel=1e-8)
    code, out, _ = run(capsys, "step", "--drive", "hybrid", "--json", "--continuous")
    assert json.loads(out)["margins_sampled"] is None
    code, _, err = run(capsys, "step", "--drive", "hybrid", "--continuous",
                       "--delay-samples", "1")
    assert code == 2 and "--delay-samples" in err


@pytest.mark.parametrize("command", ["step", "scan", "measure", "sweep", "robust", "optimize",
                                     "tune", "export"])
def test_every_loop_closing_command_takes_the_delay(
    capsys: pytest.CaptureFixture[str], command: str
) -> None:
    code, out, _ = run(capsys, command, "--help")
    assert code == 0 and "--delay-samples" in out
    code, _, err = run(capsys, command, "--delay-samples", "1.5")
    assert code == 2 and "--delay-samples" in err and err.count("\n") == 1


def test_design_file_delay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "d.toml"
    save_design(StageParameters(), f, drive=Hybrid().resolved(StageParameters()),
                loop=LoopSettings(delay_samples=2))
    assert load_design(f).loop == LoopSettings(delay_samples=2)
    _, out, _ = run(capsys, "step", "--stage", str(f), "--json")
    assert json.loads(out)["delay_samples"] == 2
    _, out, _ = run(capsys, "step", "--stage", str(f), "--json", "--delay-samples", "0")
    assert json.loads(out)["delay_samples"] == 0
    save_design(StageParameters(), f, drive=None, loop=LoopSettings())
    assert "delay_samples" not in f.read_text()
    bad = f.read_text().replace("[loop]", "[loop]\ndelay_samples = -3")
    f.write_text(bad)
    with pytest.raises(InputError, match=r"\[loop\] delay_samples"):
        load_design(f)
    f.write_text(bad.replace("delay_samples = -3", "delay_samples = 1\ncontinuous = true")
                 .replace("sample_rate_hz = 10000.0\n", ""))
    with pytest.raises(InputError, match="continuous"):
        load_design(f)


@pytest.mark.parametrize("drive", [Hybrid(), ExactDecoupling(), FixedHeight("cog")])
def test_state_space_margins_equal_python_control(drive: Drive) -> None:
    """The control-free margins of step --json against the polynomial method of control."""
    from conftest import SECOND_STAGE
    from stagedecouple.loop.gains import loop_systems
    from stagedecouple.loop.margins import margins_from_system

    for p in (StageParameters(), SECOND_STAGE):
        loop = closed_loop(p, drive, loop=CONTINUOUS)
        ours = loop_margins(loop)["margins"]
        theirs = loop_systems(p, drive, controllers=(loop.c1, loop.c2))
        for axis, system in zip(("x", "theta_y"), theirs, strict=True):
            ref = margins_from_system(system)
            m = ours[axis]
            assert m["method"] == "state_space"
            assert m["phase_margins_deg"] == pytest.approx(list(ref.phase_margins_deg), abs=1e-9)
            assert m["gain_crossovers_hz"] == pytest.approx(list(ref.gain_crossovers_hz),
                                                            rel=1e-10)
            assert m["modulus_margin"] == pytest.approx(ref.modulus_margin, rel=1e-10)
            assert (m["gain_margin"] is None) == np.isinf(ref.gain_margin)


def test_measured_plant_does_not_contain_the_delay() -> None:
    """G = Y U⁻¹ from the plant inputs: the controller's delay changes the loop, not G
    (noise-free, the transient left to decay: with one transient period the two loops'
    leftovers differ by 1e-6)."""
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf

    cfg = MeasurementSettings(f_max_hz=200.0, resolution_hz=4.0, periods=2, noise_x_m=0.0,
                              noise_theta_rad=0.0, transient_periods=3)
    g0 = measure_frf(StageParameters(), FixedHeight(-0.033), settings=cfg)
    g2 = measure_frf(StageParameters(), FixedHeight(-0.033), settings=cfg,
                     loop=LoopSettings(delay_samples=2))
    assert np.allclose(g2.response, g0.response, rtol=1e-11, atol=0)

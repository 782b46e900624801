"""The adaptive hybrid and its scenario (studies/adaptation.py, adaptive_scenario.py,
adaptive_uncertainty.py, batched_moves.py; issue 14).

The update law projects onto the physical bounds and freezes; the scenario
tracks a payload change; over extreme stages of the uncertainty set, with 10×
the default noise, the adaptation never destabilizes the loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.drive.split import hybrid_split
from stagedecouple.errors import InputError
from stagedecouple.experiment.measurement import simulate
from stagedecouple.loop.closed import DISTURBED_INPUTS, LOOP_OUTPUTS, close_loop, closed_loop
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.model.simulation import simulate_from_rest
from stagedecouple.studies.adaptation import AdaptationSettings, adapted_drive, optimal_targets
from stagedecouple.studies.adaptive_scenario import (
    PayloadChange,
    ScenarioSettings,
    move_records,
    parse_payload_change,
    run_scenario,
    true_tuned,
)
from stagedecouple.studies.adaptive_uncertainty import AdaptiveTester
from stagedecouple.studies.batched_moves import (
    hybrid_splits,
    peak_responses,
    run_move,
    sampled_plants,
    stack_blocks,
)
from stagedecouple.studies.uncertainty import default_uncertainty

NOMINAL = StageParameters()


def test_update_is_projected_onto_the_motors_and_the_cutoff_range() -> None:
    start = Hybrid().resolved(NOMINAL)
    law = AdaptationSettings(gain=1.0)
    d, moved = adapted_drive(start, (1.7, -0.4, 500.0), 1e-4, NOMINAL, settings=law)
    assert moved
    assert d.constant_ratios(NOMINAL) == pytest.approx((1.0, 0.0))  # between the motors
    assert d.low == pytest.approx(NOMINAL.L_fx1) and d.high == pytest.approx(NOMINAL.L_fx2)
    assert d.cutoff(NOMINAL) == pytest.approx(2.0 * break_frequency_hz(NOMINAL))
    half, _ = adapted_drive(start, (0.7879, 0.2, 13.44), 1e-4, NOMINAL,
                            settings=AdaptationSettings(gain=0.5))
    a_g = half.constant_ratios(NOMINAL)[1]
    assert a_g == pytest.approx(0.5 * (0.2 + start.constant_ratios(NOMINAL)[1]))


@pytest.mark.parametrize(("std", "force", "target"), [
    (0.5, 0.0, (0.8, 0.2, 13.0)),           # not excited enough
    (1e-4, 80.0, (0.8, 0.2, 13.0)),         # the last move exceeded the force limit
    (1e-4, 0.0, (0.8, float("nan"), 13.0)),  # no estimate
])
def test_update_freezes(std: float, force: float, target: tuple[float, float, float]) -> None:
    start = Hybrid().resolved(NOMINAL)
    d, moved = adapted_drive(start, target, std, NOMINAL, settings=None, last_peak_force_n=force)
    assert not moved and d == start


@pytest.mark.parametrize("text", ["10:1.0", "a:1:0.0", "3:-1:0.0", "3:1:5", "-1:1:0"])
def test_payload_option_is_checked(text: str) -> None:
    with pytest.raises(InputError, match="--payload-at"):
        parse_payload_change(text)


def test_a_stack_of_loops_simulates_as_each_loop_alone() -> None:
    """Stacked or alone: the same outputs to rounding."""
    loops = [closed_loop(NOMINAL.replace(L_g2=-0.04 - 0.01 * i), Hybrid()).disturbed
             for i in range(40)]
    w = np.random.default_rng(0).normal(size=(40, 6, 300))
    stack = stack_blocks(loops)
    many = simulate_from_rest(stack, w)
    for i in (0, 17, 39):
        one = simulate(loops[i], w[i])
        peak = np.max(np.abs(one), axis=-1, keepdims=True)
        assert np.all(np.abs(many[i] - one) <= 1e-13 * peak)


@pytest.mark.parametrize("loop", [{"delay_samples": 1}, {"nominal_model": "rigid"},
                                  {"pole_hz": 25.0, "sample_rate_hz": 5e3}])
def test_the_tester_runs_the_scenario_loop(loop: dict[str, object]) -> None:
    """The uncertainty study's step test is the scenario's loop (rate, poles, model, delay)."""
    cfg = ScenarioSettings(moves=1, loop=LoopSettings(**loop))  # type: ignore[arg-type]
    stage = NOMINAL.replace(L_g2=-0.06)
    tested = AdaptiveTester(NOMINAL, scenario=cfg, mode="true-tuned").run(Hybrid(), [stage])
    expected = StepTester(NOMINAL, loop=cfg.loop, test=cfg.test).run(true_tuned(stage), [stage])
    assert tested.theta_urad == pytest.approx(expected.theta_urad, rel=1e-12)
    default = StepTester(NOMINAL).run(true_tuned(stage), [stage])
    assert tested.theta_urad != pytest.approx(default.theta_urad, rel=1e-4)


def test_scenario_loop_is_checked() -> None:
    """The scenario's loop is a LoopSettings (checked there); the scenario needs it sampled."""
    with pytest.raises(InputError, match="sampled loop"):
        ScenarioSettings(loop=CONTINUOUS)
    with pytest.raises(InputError, match="duration_s"):
        ScenarioSettings(test=StepTest(duration_s=101.0))


@pytest.mark.slow
def test_the_drive_follows_a_payload() -> None:
    plant = NOMINAL.replace(L_g2=-0.058, L_fx1=0.023)
    cfg = ScenarioSettings(moves=10, payloads=(PayloadChange(4, 1.0, 0.05),))
    run = run_scenario(NOMINAL, plant, settings=cfg, retune=False)
    assert run.converged_after_moves is not None and run.converged_after_moves <= 4
    last = slice(8, 10)
    assert run.L_g2_estimate_m[-1] == pytest.approx(run.true_L_g2_m[-1], rel=2e-3)
    steps = [m for m in range(8, 10) if cfg.kind(m) == "step"]
    for m in steps:
        assert run.peak_theta_error_urad["adaptive"][m] <= 1.1 * run.peak_theta_error_urad[
            "true-optimal"][m]
        assert run.peak_theta_error_urad["adaptive"][m] < run.peak_theta_error_urad[
            "paper rule"][m] / 2
    assert np.all(np.isfinite(run.peak_theta_error_urad["adaptive"][last]))
    data = run.to_dict()
    assert len(data["peak_theta_error_urad"]) == 10 and data["drive"]["kind"] == "hybrid"


def test_peak_responses_are_the_simulated_peaks() -> None:
    """The FFT convolution of the impulse responses gives the recursion's peaks, with a
    computation delay, on a scan record (feedforward and reference) and a step."""
    cfg = ScenarioSettings(loop=LoopSettings(delay_samples=2))
    stages = [NOMINAL.replace(L_g2=-0.04 - 0.005 * i) for i in range(3)]
    k = cfg.blocks(hybrid_splits(NOMINAL, [Hybrid().resolved(NOMINAL)] * 3),
                   cfg.controllers(NOMINAL))
    loops = close_loop(sampled_plants(stages, cfg.dt), k)
    for w in move_records(cfg, NOMINAL):
        y = simulate_from_rest(loops, np.repeat(w[None], 3, axis=0))
        for name in ("e_theta", "f_x1"):
            i = LOOP_OUTPUTS.index(name)
            np.testing.assert_allclose(peak_responses(loops, w, i),
                                       np.max(np.abs(y[:, i]), axis=1), rtol=1e-10)


def test_move_records_are_the_noiseless_moves() -> None:
    step, scan = move_records(ScenarioSettings(noise_scale=5.0), NOMINAL)
    i = DISTURBED_INPUTS.index
    assert np.all(step[i("x_ref")] == 100e-6) and not step[i("d_fx")].any()
    assert scan[i("x_ref")][-1] == pytest.approx(2e-3) and scan[i("d_fx")].any()
    for w in (step, scan):
        assert not w[i("n_x")].any() and not w[i("n_theta")].any()


def test_target_on_the_moves_is_never_worse_than_the_start_on_any() -> None:
    """The search on records refuses any trial worse than the start on one of them; on the
    step record alone it finds what the step-test search finds."""
    stage = NOMINAL.replace(L_g2=-0.0416, M_x2=6.6)
    cfg = ScenarioSettings()
    ctrl = cfg.controllers(NOMINAL)
    start = np.array([[*Hybrid().constant_ratios(stage), break_frequency_hz(stage)]])
    records = move_records(cfg, NOMINAL)
    both, value = optimal_targets([stage], start, ctrl, NOMINAL, test=cfg.step_test,
                                  records=records, iterations=6)
    assert 1.0 < value[0] < 2.0                       # better on the sum, from 2 at the start
    plants = sampled_plants([stage] * 2, cfg.dt)
    k = cfg.blocks(hybrid_split(*np.vstack([start, both]).T), ctrl)
    for w in records:
        ran = run_move(plants, k, np.repeat(w[None], 2, axis=0)).peak_theta_urad
        assert ran[1] <= ran[0]                       # no move worse than the paper rule's
    on_step, _ = optimal_targets([stage], start, ctrl, NOMINAL, test=cfg.step_test,
                                 records=records[:1], iterations=6)
    by_test, _ = optimal_targets([stage], start, ctrl, NOMINAL, test=cfg.step_test,
                                 iterations=6)
    np.testing.assert_allclose(on_step, by_test, rtol=1e-9)


@pytest.mark.slow
def test_on_the_moves_the_scans_are_no_worse_than_the_paper_rule() -> None:
    """The known weakness of the step criterion, and its fix: after a payload change the
    step-optimal target's scan moves were worse than the fixed paper rule's (66 against
    46 µrad); tuned on the moves the stage runs, they are not, and the steps stay within
    1.25× of the step optimum's."""
    from stagedecouple.figures.adaptive import DEMO_PAYLOAD, DEMO_PLANT

    cfg = ScenarioSettings(payloads=(DEMO_PAYLOAD,))
    plant = NOMINAL.replace(**DEMO_PLANT)
    runs = {c: run_scenario(NOMINAL, plant, settings=cfg, adaptation=AdaptationSettings(criterion=c,
                                                                   supervise=False),
                            retune=False).peak_theta_error_urad for c in ("step", "moves")}
    settled = range(15, 20)                           # from the sixth move after the payload
    scans = [m for m in settled if cfg.kind(m) == "scan"]
    steps = [m for m in settled if cfg.kind(m) == "step"]
    rule = runs["moves"]["paper rule"]
    assert all(runs["step"]["adaptive"][m] > 1.3 * rule[m] for m in scans)   # the weakness
    assert all(runs["moves"]["adaptive"][m] <= 1.01 * rule[m] for m in scans)
    assert all(runs["moves"]["adaptive"][m] <= 1.25 * runs["step"]["adaptive"][m]
               for m in steps)
    assert all(runs["moves"]["adaptive"][m] < rule[m] / 2 for m in steps)
    # the supervisor (issue 21) catches the weakness: it drops a design worse than the rule
    guarded = run_scenario(NOMINAL, plant, settings=cfg,
                           adaptation=AdaptationSettings(criterion="step"),
                           retune=False).peak_theta_error_urad
    assert all(guarded["adaptive"][m] <= 1.05 * guarded["paper rule"][m] for m in scans)


@pytest.mark.slow
def test_never_destabilizes_on_extreme_stages_with_ten_times_the_noise() -> None:
    box = default_uncertainty(NOMINAL)
    rng = np.random.default_rng(5)
    corners = np.sign(rng.uniform(-1, 1, size=(6, box.dimension)))
    stages = []
    for z in corners:
        try:
            stages.append(box.stage(NOMINAL, z))
        except InputError:
            continue
    tester = AdaptiveTester(NOMINAL, scenario=ScenarioSettings(moves=6, noise_scale=10.0))
    peaks = tester.run(Hybrid(), stages)
    assert peaks.stable.all()
    for d in tester.final_drives:
        a_r, a_g = d.constant_ratios(NOMINAL)
        assert 0.0 <= a_r <= 1.0 and 0.0 <= a_g <= 1.0
    assert np.all(peaks.theta_urad < 40.0)


"""The online CoG estimator (studies/cog_estimator.py, issue 14): exactness, noise, rest.

Stated here, measured by these tests:

* the regression is exact in continuous time, and so is its sampling: noiseless, one
  100 µm step at the loop's 10 kHz gives L_g2 to 1e-6 relative (1.5e-9 measured, the
  prior's pull of 1.5 × prior_weight; 1.3e-11 with a prior weight of 1e-12), with the
  sensors' motion between samples taken from the model learnt so far and refined once
  from the window's own estimate. Taken linear between samples instead (first-order
  hold, O((ωT)²)) the sensors leave a bias of 1.2e-5 relative (0.7 µm), which falls by
  about 4× per doubling of the rate; the correction with the nominal model (some entries
  25 % off) alone leaves 2.4e-6. On an open-loop record whose forces jump at the first
  sample, the true model's correction makes the filtered sensors exact to 8e-13 of their
  range (9.9e-6 linear, 1.7e-6 with the nominal model). At slower loops (not tested
  here: 1, 2, 5 kHz) the estimate is 1.4e-7, 1.5e-8, 3.2e-9 from the truth (linear:
  1.3e-3, 3.0e-4, 4.7e-5);
* with the virtual experiment's sensor noise (1 nm, 0.1 µrad), after 4 step moves,
  over 8 noise draws: bias and standard deviation below 1e-3 relative (measured over
  16 draws: bias −3.3e-5, standard deviation 2.7e-4; with 10× the noise −8.3e-4 and
  2.7e-3, the bias of noise in the filtered regressors; the sensors linear between
  samples give the same to two digits, so the correction adds no noise); the standard
  error the estimator reports (the sandwich R⁻¹ S R⁻¹ with S the Newey–West sum over
  the filtered error's correlation length) is 1.6–1.9× below that spread over 16 and 24
  draws (σ² R⁻¹, which takes the filtered error as white, was 6.5–10× below): the
  residual is that of the estimate fitted to the same smooth window;
* at rest (noise only) nothing is learnt, the estimate stays where it was.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.drive.implemented import implemented
from stagedecouple.experiment.measurement import simulate
from stagedecouple.loop.closed import LOOP_OUTPUTS, closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects, effects_plant
from stagedecouple.model.lti import StateSpace, zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space
from stagedecouple.studies.adaptive_scenario import ScenarioSettings, move_inputs
from stagedecouple.studies.band_filter import (
    BandLimit,
    _compiled_lag,
    filter_bank,
    intersample_correction,
    lag,
    lagged_filter_bank,
)
from stagedecouple.studies.batched_moves import (
    controller_blocks,
    measured_signals,
    run_move,
    sampled_plants,
)
from stagedecouple.studies.cog_estimator import (
    CoGEstimator,
    EstimatedEffects,
    EstimatorSettings,
    estimated_stage,
    long_run_score,
    regressors,
    rls_init,
    rls_step,
    rls_update,
    true_coefficients,
)

NOMINAL = StageParameters()
TRUE = NOMINAL.replace(L_fx1=0.023, M_x2=5.6, L_g2=-0.058)


def _step_signals(rate: float, noise: tuple[float, float] = (0.0, 0.0), seed: int = 0,
                  sign: float = 1.0) -> dict[str, np.ndarray]:
    loop = closed_loop(TRUE, implemented(Hybrid(), NOMINAL),
                       controllers=design_axis_controllers(NOMINAL, pole_hz=20.0),
                       loop=LoopSettings(sample_rate_hz=rate))
    n = round(0.4 * rate) + 1
    w = np.zeros((6, n))
    w[0] = sign * 100e-6
    rng = np.random.default_rng(seed)
    w[4] = rng.normal(0.0, noise[0], n)
    w[5] = rng.normal(0.0, noise[1], n)
    s = dict(zip(LOOP_OUTPUTS, simulate(loop.disturbed, w), strict=True))
    s["x_meas"], s["theta_meas"] = s["x_m"] + w[4], s["theta_y"] + w[5]
    return s


def _estimate(rate: float, **settings: object) -> CoGEstimator:
    s = _step_signals(rate)
    cfg = EstimatorSettings(move_samples=round(0.4 * rate) + 1, **settings)  # type: ignore[arg-type]
    est = CoGEstimator.start(NOMINAL, settings=cfg)
    return est.update(s["x_meas"], s["theta_meas"], s["f_x1"], s["f_x2"], s["tau_y"], 1 / rate)


def _relative(e: object, name: str) -> float:
    return abs(float(getattr(e, name)) / getattr(TRUE, name) - 1.0)


def test_noiseless_at_10_khz_the_true_cog_to_1e_8() -> None:
    e = _estimate(10e3).estimate()
    assert _relative(e, "L_g2") < 1e-8          # 1.5e-9: the prior's pull, 1.5 × prior_weight
    assert _relative(e, "L_fx1") < 1e-9
    assert _relative(e, "L_fx2") < 1e-9


def test_the_prior_pulls_by_its_weight_and_nothing_else_is_left() -> None:
    bias = [float(_estimate(10e3, prior_weight=w).estimate().L_g2) / TRUE.L_g2 - 1.0
            for w in (1e-7, 1e-8)]
    assert bias[0] == pytest.approx(10.0 * bias[1], rel=0.05)   # linear in the weight
    assert 1e-8 < bias[0] < 1e-6


def test_linear_between_samples_leaves_the_sampling_bias_and_it_falls_with_the_rate() -> None:
    bias = [_relative(_estimate(r, intersample="linear").estimate(), "L_g2")
            for r in (10e3, 20e3)]
    assert 3e-6 < bias[0] < 3e-5            # 1.2e-5
    assert bias[1] < bias[0] / 3.0          # O(T²): → 2.9e-6


def test_one_refinement_takes_the_nominal_models_correction_to_the_true_ones() -> None:
    alone = _relative(_estimate(10e3, refinements=0).estimate(), "L_g2")
    assert 3e-7 < alone < 5e-6              # the nominal model's correction: 2.4e-6
    refined = _relative(_estimate(10e3, refinements=1).estimate(), "L_g2")
    assert refined < alone / 100.0


def _open_loop_motion(rate: float, seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensors, held commands and the exactly filtered sensors of TRUE moved open loop."""
    dt = 1.0 / rate
    k = np.arange(round(seconds * rate) + 1)
    rng = np.random.default_rng(5)
    smooth = np.cumsum(rng.normal(size=(3, k.size)), axis=-1) * np.sqrt(dt)
    u = smooth * np.array([[1.0], [0.8], [0.01]]) * np.sin(np.pi * k / k[-1])
    u[:2] += 0.5                # forces that jump at k = 0: the first samples count too
    plant = plant_state_space(TRUE)
    band = BandLimit(30.0)
    a_f, b_f = band.chain()
    # the plant then one filter on each sensor, sampled with the commands' zero-order hold
    a = np.block([[plant.A, np.zeros((4, 8))],
                  [b_f[:, None] * plant.C[0], a_f, np.zeros((4, 4))],
                  [b_f[:, None] * plant.C[1], np.zeros((4, 4)), a_f]])
    b = np.vstack([plant.B, np.zeros((8, 3))])
    outs = np.zeros((8, 12))
    outs[:2, :4] = plant.C
    outs[2:5, 4:8] = band.outputs()
    outs[5:8, 8:12] = band.outputs()
    series = zoh(StateSpace(a, b, outs, np.zeros((8, 3))), dt)
    states = np.zeros((k.size, 12))
    for i in range(k.size - 1):
        states[i + 1] = series.A @ states[i] + series.B @ u[:, i]
    y = states @ outs.T
    return y[:, :2].T, u, y[:, 2:].T.reshape(2, 3, k.size)


def test_the_correction_makes_the_sensors_filter_the_continuous_motion() -> None:
    rate = 10e3
    sensors, commands, exact = _open_loop_motion(rate, 0.4)
    band = BandLimit(30.0)
    linear = filter_bank(sensors, 1 / rate, band, "foh")
    scale = np.max(np.abs(exact), axis=-1, keepdims=True)
    err_linear = np.max(np.abs(linear - exact) / scale)
    true = intersample_correction(plant_state_space(TRUE), sensors, commands, 1 / rate, band)
    err_true = np.max(np.abs(linear + true - exact) / scale)
    wrong = intersample_correction(plant_state_space(NOMINAL), sensors, commands, 1 / rate, band)
    err_wrong = np.max(np.abs(linear + wrong - exact) / scale)
    assert 3e-6 < err_linear < 1e-3          # the first-order hold's O((ωT)²)
    assert err_true < 1e-11                  # the true model: exact
    assert err_true < err_wrong < 0.3 * err_linear   # the nominal model: most of it


@pytest.mark.slow
def test_noiseless_at_100_khz_the_linear_sensors_are_enough() -> None:
    e = _estimate(100e3, intersample="linear").estimate()
    assert _relative(e, "L_g2") < 1e-6
    assert _relative(e, "L_fx1") < 1e-5


def test_the_regression_coefficients_are_the_stage_and_the_stage_comes_back() -> None:
    est = _estimate(10e3)
    pitch, x = true_coefficients(TRUE)
    np.testing.assert_allclose(est.pitch.coefficients, pitch, rtol=1e-6)
    np.testing.assert_allclose(est.x.coefficients[[0, 2, 4]], x[[0, 2, 4]], rtol=1e-6)
    back = estimated_stage(pitch, x, NOMINAL)
    assert back is not None
    for name, value in TRUE.to_dict().items():
        assert getattr(back, name) == pytest.approx(value, rel=1e-12, abs=1e-15), name


def test_long_run_score_is_the_bartlett_weighted_double_sum() -> None:
    g = np.random.default_rng(0).normal(size=(50, 3))
    lags = 7
    direct = sum((1.0 - abs(a - b) / (lags + 1)) * np.outer(g[a], g[b])
                 for a in range(50) for b in range(50) if abs(a - b) <= lags)
    np.testing.assert_allclose(long_run_score(g, lags), direct, atol=1e-12)
    np.testing.assert_allclose(long_run_score(g, 0), g.T @ g, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(long_run_score(g, 40)) > -1e-12)   # never negative


def test_window_update_is_the_sample_by_sample_rls() -> None:
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(200, 3))
    y = phi @ np.array([1.5, -2.0, 0.5]) + 0.1 * rng.normal(size=200)
    lam = 0.97
    state = rls_update(rls_init([1.0, 1.0, 1.0], 1.0, prior_weight=1e-8), phi, y, lam)
    theta, p = np.ones(3), np.eye(3) / 1e-8
    for k in range(200):
        theta, p = rls_step(theta, p, phi[k], float(y[k]), lam)
    np.testing.assert_allclose(state.coefficients, theta, rtol=1e-6)


def test_filter_bank_is_exact_for_a_held_signal_and_its_derivatives() -> None:
    cfg = EstimatorSettings(filter_hz=30.0)
    dt = 1e-4
    t = np.arange(20001) * dt
    ramp = filter_bank(t, dt, cfg.band, "foh")   # a ramp is linear between samples: FOH exact
    # F(s) t → t − n/λ after the transient; s F → 1; s² F → 0
    lam = 2 * np.pi * 30.0
    assert ramp[0, -1] == pytest.approx(t[-1] - 4 / lam, rel=1e-9)
    assert ramp[1, -1] == pytest.approx(1.0, rel=1e-9)
    assert abs(ramp[2, -1]) < 1e-9


@pytest.mark.parametrize("p", [0.5, 0.99, 0.99999, -0.3])
def test_the_lag_is_lfilters_first_order_section(p: float) -> None:
    """The compiled lag gives lfilter's very numbers; the numpy blocks to a few ulps."""
    from scipy import signal

    v = np.random.default_rng(3).standard_normal((2, 5, 1001))  # a partial last block
    want = signal.lfilter([0.0, 1.0], [1.0, -p], v, axis=-1)
    if _compiled_lag() is not None:
        assert np.array_equal(lag(v, p), want)
    scale = np.max(np.abs(want), axis=-1, keepdims=True)
    assert np.all(np.abs(lag(v, p, compiled=False) - want) <= 1e-13 * scale)
    assert lag(np.zeros((3, 0)), p).shape == (3, 0)
    long = np.random.default_rng(4).standard_normal(200_000)  # blocks of blocks of blocks
    want_long = signal.lfilter([0.0, 1.0], [1.0, -p], long)
    assert np.all(np.abs(lag(long, p, compiled=False) - want_long)
                  <= 1e-13 * np.max(np.abs(want_long)))
    assert np.array_equal(lag(v[..., :1], p, compiled=False), np.zeros((2, 5, 1)))


@pytest.mark.slow
def test_noise_bias_and_variance_over_draws() -> None:
    cfg = ScenarioSettings(moves=4, pattern=("step",))
    ctrl = design_axis_controllers(NOMINAL, pole_hz=20.0)
    n = 8
    k = controller_blocks(implemented(Hybrid(), NOMINAL).split(NOMINAL), ctrl)
    k = type(k)(*(np.repeat(m[None], n, 0) for m in (k.A, k.B, k.C, k.D)), dt=k.dt)
    plants = sampled_plants([TRUE] * n, cfg.dt)
    est = CoGEstimator.start(NOMINAL, batch=(n,))
    rng = np.random.default_rng(7)
    for m in range(cfg.moves):
        w = move_inputs(cfg, NOMINAL, m, rng, n)
        r = run_move(plants, k, w)
        est = est.update(*measured_signals(r.signals, w), cfg.dt)
    e = est.estimate()
    rel = e.L_g2 / TRUE.L_g2 - 1.0
    assert abs(rel.mean()) < 1e-3
    assert rel.std() < 1e-3
    reported = np.median(e.std_L_g2) / abs(TRUE.L_g2)
    assert 0.45 < reported / rel.std(ddof=1) < 1.2   # the sandwich: 0.53-0.63 measured
    assert np.all(est.changes == 0)                 # no change detected on a fixed stage


def test_at_rest_nothing_is_learnt_and_the_estimate_stays_bounded() -> None:
    s = _step_signals(10e3, noise=(1e-9, 1e-7))
    est = CoGEstimator.start(NOMINAL)
    est = est.update(s["x_meas"], s["theta_meas"], s["f_x1"], s["f_x2"], s["tau_y"], 1e-4)
    before = est.estimate()
    rng = np.random.default_rng(1)
    for _ in range(10):  # at rest: the noise of the sensors, 10× the default, fed back
        n = 4001
        est = est.update(rng.normal(0, 1e-8, n), rng.normal(0, 1e-6, n),
                         rng.normal(0, 1e-4, n), rng.normal(0, 1e-4, n),
                         rng.normal(0, 1e-5, n), 1e-4)
    after = est.estimate()
    assert float(est.windows) == 1.0
    assert float(after.L_g2) == float(before.L_g2)


def test_a_wild_estimate_is_not_used_for_the_motion_between_samples() -> None:
    wild = NOMINAL.replace(J_y=1e-7)            # pitch at 1.7e4 Hz: faster than 10 kHz sampling
    est = CoGEstimator.start(NOMINAL)
    pitch, _ = true_coefficients(wild)
    est = replace(est, pitch=rls_init(pitch, 1.0, prior_weight=1e-9))
    assert estimated_stage(est.pitch.coefficients, est.x.coefficients, NOMINAL).J_y == (
        pytest.approx(1e-7))
    np.testing.assert_allclose(est.model().A, plant_state_space(wild).A, rtol=1e-6)
    np.testing.assert_array_equal(est.model(1e-4).A, plant_state_space(NOMINAL).A)


def test_a_stack_of_estimators_takes_one_record_for_all() -> None:
    s = _step_signals(10e3)
    signals = [s[k] for k in ("x_meas", "theta_meas", "f_x1", "f_x2", "tau_y")]
    one = CoGEstimator.start(NOMINAL).update(*signals, 1e-4).estimate()
    many = CoGEstimator.start(NOMINAL, batch=(3,)).update(*signals, 1e-4).estimate()
    np.testing.assert_allclose(many.L_g2, np.full(3, float(one.L_g2)), rtol=1e-12)
    np.testing.assert_allclose(many.std_L_g2, np.full(3, float(one.std_L_g2)), rtol=1e-9)


def test_before_any_move_the_standard_errors_are_infinite() -> None:
    est = CoGEstimator.start(NOMINAL)
    assert np.isinf(est.estimate().std_ratio_cog)
    z = np.zeros(4001)
    assert np.isinf(est.update(z, z, z, z, z, 1e-4).estimate().std_L_g2)   # at rest: still


# --- the effects the model lacks (issue 21, item 8): a cable, an actuator lag, a delay ---

CABLED = NOMINAL.replace(M_x2=5.6, L_g2=-0.058, K_y=1250.0)   # the model's motor heights


def _effect_step(effects: PlantEffects, rate: float = 10e3) -> dict[str, np.ndarray]:
    loop = closed_loop(CABLED, implemented(Hybrid(), NOMINAL), effects=effects,
                       controllers=design_axis_controllers(NOMINAL, pole_hz=20.0),
                       loop=LoopSettings(sample_rate_hz=rate))
    w = np.zeros((6, round(0.4 * rate) + 1))
    w[0] = 100e-6
    return dict(zip(LOOP_OUTPUTS, simulate(loop.disturbed, w), strict=True))


def _effect_estimate(effects: PlantEffects) -> CoGEstimator:
    s = _effect_step(effects)
    return CoGEstimator.start(NOMINAL).update(s["x_m"], s["theta_y"], s["f_x1"], s["f_x2"],
                                              s["tau_y"], 1e-4)


def test_the_lagged_filter_bank_filters_what_a_lag_delivers_exactly() -> None:
    dt, band, lag_hz = 1e-4, BandLimit(30.0), 150.0
    k = np.arange(4001)
    u = np.sin(2 * np.pi * 7 * k * dt) + (k > 100)
    w = 2 * np.pi * lag_hz
    a_f, b_f = band.chain()
    a = np.zeros((5, 5))
    a[0, 0], a[1:, 0], a[1:, 1:] = -w, b_f, a_f
    b = np.zeros((5, 1))
    b[0, 0] = w
    series = zoh(StateSpace(a, b, np.eye(5), np.zeros((5, 1))), dt)
    z, states = np.zeros(5), []
    for v in u:
        states.append(z.copy())
        z = series.A @ z + series.B[:, 0] * v
    exact = band.outputs() @ np.array(states).T[1:]
    got = lagged_filter_bank(u, dt, band, lag_hz)
    assert np.max(np.abs(got - exact) / np.max(np.abs(exact), axis=-1, keepdims=True)) < 1e-12
    held = filter_bank(u, dt, band, "zoh")
    assert np.max(np.abs(lagged_filter_bank(u, dt, band, 1e5) - held)) < 1e-3 * np.max(held)


def test_a_cable_makes_l_fx2_collinear_and_with_it_from_the_model_it_is_identifiable() -> None:
    cable = PlantEffects(cable_stiffness_n_per_m=2000.0, cable_height_m=0.05)
    s = _effect_step(cable)
    cfg = EstimatorSettings()
    args = (s["x_m"], s["theta_y"], s["f_x1"], s["f_x2"], s["tau_y"], 1e-4, cfg)
    reg = regressors(*args, effects=EstimatedEffects(cable=True), l_fx2=NOMINAL.L_fx2)
    fixed = reg.pitch_phi[:, [0, 1, 2, 3, 5, 6, 7]]
    free = reg.pitch_phi.copy()
    free[:, 4] = regressors(*args).pitch_phi[:, 4]             # −F f_x: L_fx2 left free

    def cond(phi: np.ndarray) -> float:
        unit = phi / np.linalg.norm(phi, axis=0)
        return float(np.linalg.cond(unit.T @ unit))

    assert cond(free) > 1e4 * cond(fixed)
    assert cond(fixed) < 1e10


def test_a_cable_is_found_and_estimated_noiseless() -> None:
    cable = PlantEffects(cable_stiffness_n_per_m=2000.0, cable_height_m=0.05)
    est = _effect_estimate(cable)
    assert est.effects == EstimatedEffects(cable=True)
    assert np.all(est.model_valid(1.0))
    pitch, x = true_coefficients(CABLED, cable)
    got = est.pitch.coefficients
    np.testing.assert_allclose(np.delete(got, 6), np.delete(pitch, 6), rtol=1e-5)
    assert abs(got[6]) < 1e-6 * NOMINAL.C_x1                   # c h: no damping
    np.testing.assert_allclose(est.x.coefficients, x, rtol=1e-5)
    stage, found = est.estimated_plants()[0] or (None, None)
    assert stage is not None and found is not None
    assert found.cable_stiffness_n_per_m * found.cable_height_m == pytest.approx(100.0, rel=1e-5)
    # the stage it rebuilds, cable included, moves as the true one (other k, h, K_x1 alike)
    true_p = effects_plant(CABLED.to_dict(), cable)
    est_p = effects_plant(stage.to_dict(), found)
    points = 2j * np.pi * np.array([1.0, 10.0, 40.0])

    def frf(p: StateSpace) -> np.ndarray:
        return np.stack([p.C @ np.linalg.solve(si * np.eye(4) - p.A, p.B) for si in points])

    np.testing.assert_allclose(frf(est_p), frf(true_p), rtol=1e-4, atol=1e-12)


@pytest.mark.parametrize("effects", [PlantEffects(sensor_delay_samples=2),
                                     PlantEffects(actuator_lag_hz=120.0),
                                     PlantEffects(actuator_lag_hz=250.0, sensor_delay_samples=1)])
def test_a_lag_and_a_delay_are_found_noiseless(effects: PlantEffects) -> None:
    est = _effect_estimate(effects)
    assert est.effects.delay_samples == effects.sensor_delay_samples
    assert not est.effects.cable
    if effects.actuator_lag_hz is None:
        assert est.effects.lag_hz is None
    else:
        assert est.effects.lag_hz == pytest.approx(effects.actuator_lag_hz, rel=1e-3)
    assert np.all(est.model_valid(1.0))
    assert _relative_to(est, "L_g2") < 1e-4


def test_motor_gains_are_not_an_effect_it_finds() -> None:
    est = _effect_estimate(PlantEffects(motor_gain=(0.9, 1.1)))
    assert est.effects.none and not np.all(est.model_valid(3.0))


def _relative_to(est: CoGEstimator, name: str) -> float:
    return abs(float(np.reshape(getattr(est.estimate(), name), -1)[0]) / getattr(CABLED, name)
               - 1.0)

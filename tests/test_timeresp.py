"""The step test of Fig. 9/10 and Table II: the batched recursion, the signals, the metrics.

A 100 µm step in x* with θ_y* = 0. The engine (:mod:`stagedecouple.loop.timeresp`) is checked
against a plain Python recursion, python-control's ``forced_response`` and scipy's
``lsim``/``dlsim``; the physics against what the loop must do (reach the step, keep the
split summing to the controller output, the hybrid drive beating every fixed height).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid, design_label
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import LOOP_OUTPUTS, ClosedLoop, closed_loop
from stagedecouple.loop.design import PIDController, design_axis_controllers
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
from stagedecouple.loop.timeresp import (
    SETTLING_BAND,
    StepMetrics,
    loop_step_response,
    loop_step_responses,
    recursion_response,
)
from stagedecouple.model.parameters import StageParameters

STEP = 100e-6
"""Sec. V-B: a 100 µm step in x*."""

FS = 10e3

PAPER_DRIVES = [
    FixedHeight("cor"),
    FixedHeight("cog"),
    FixedHeight(-0.015),
    FixedHeight(-0.033),
    Hybrid(),
]
PAPER_IDS = ["cor", "cog", "-0.015", "-0.033", "hybrid"]


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)))


def _rel_to_peak(got: np.ndarray, want: np.ndarray) -> float:
    """Largest difference relative to the reference signal's peak (signals start at 0)."""
    return float(np.max(np.abs(got - want)) / _peak(want))


def _negated(c: PIDController) -> PIDController:
    return PIDController(b2=-c.b2, b1=-c.b1, b0=-c.b0, a1=c.a1)


def _unstable_loop(params: StageParameters) -> ClosedLoop:
    c1, c2 = design_axis_controllers(params)
    return closed_loop(params, Hybrid(), controllers=(_negated(c1), _negated(c2)), loop=CONTINUOUS)


# --------------------------------------------------------------------------- the recursion


@pytest.mark.parametrize("n_samples", [1, 2, 64, 777])
def test_recursion_equals_a_plain_python_loop(n_samples: int) -> None:
    """x[k+1] = Φ x[k] + γ, x[0] = 0, for a batch of random stable systems."""
    rng = np.random.default_rng(7)
    n_sys, n = 5, 6
    phi = rng.normal(size=(n_sys, n, n))
    radius = np.max(np.abs(np.linalg.eigvals(phi)), axis=1)
    phi *= (rng.uniform(0.5, 0.995, n_sys) / radius)[:, None, None]  # spectral radius < 1
    gamma = rng.normal(size=(n_sys, n))
    got = recursion_response(phi, gamma, n_samples)
    assert got.shape == (n_sys, n, n_samples)
    want = np.zeros((n_sys, n, n_samples))
    for i in range(n_sys):
        x = np.zeros(n)
        for k in range(n_samples):
            want[i, :, k] = x
            x = phi[i] @ x + gamma[i]
    scale = max(_peak(want), 1e-300)
    assert np.max(np.abs(got - want)) / scale < 1e-12
    np.testing.assert_array_equal(got[:, :, 0], 0.0)


def test_recursion_steady_state_of_a_stable_system() -> None:
    """After many samples x → (I − Φ)⁻¹ γ."""
    phi = np.array([[[0.9, 0.05], [-0.05, 0.8]]])
    gamma = np.array([[1.0, -2.0]])
    x = recursion_response(phi, gamma, 2000)
    np.testing.assert_allclose(x[0, :, -1], np.linalg.solve(np.eye(2) - phi[0], gamma[0]),
                               rtol=1e-12)


# --------------------------------------------------------------------------- the step test


def test_step_grid_and_final_value(stage: StageParameters) -> None:
    """0.4 s at 10 kHz: 4001 samples; x_m ends at the 100 µm step, θ_y and e_x back at 0."""
    r = loop_step_response(closed_loop(stage, Hybrid(), loop=CONTINUOUS))
    assert r.time_s.size == 4001
    assert r.time_s[0] == 0.0
    assert r.time_s[-1] == pytest.approx(0.4, rel=1e-12)
    assert set(r.signals) == set(LOOP_OUTPUTS)
    m = r.metrics
    assert m.stable
    assert m.x_final_um is not None
    assert abs(m.x_final_um - 100.0) < 1e-3
    assert r.signals["x_m"][-1] == pytest.approx(STEP, rel=1e-5)
    # integrators in c1 and c2: no steady-state error on either axis
    assert abs(r.signals["e_x"][-1]) < 1e-5 * STEP
    assert abs(r.signals["theta_y"][-1]) < 1e-4 * _peak(r.signals["theta_y"])
    # the loop starts at rest: no output before the controller acts
    assert r.signals["x_m"][0] == 0.0
    assert r.signals["theta_y"][0] == 0.0


@pytest.mark.parametrize("drive", [FixedHeight("cor"), Hybrid()], ids=["cor", "hybrid"])
def test_continuous_step_equals_control_forced_response(
    stage: StageParameters, drive: Drive
) -> None:
    loop = closed_loop(stage, drive, loop=CONTINUOUS)
    r = loop_step_response(loop)
    t = r.time_s
    u = np.vstack([np.full(t.size, STEP), np.zeros(t.size)])
    ref = control.forced_response(loop.to_control(), T=t, U=u)
    y = np.asarray(ref.outputs)
    for k, name in enumerate(LOOP_OUTPUTS):
        if name in ("x_m", "theta_y"):
            assert _rel_to_peak(r.signals[name], y[k]) < 1e-9, name


def test_sampled_step_equals_control_forced_response(stage: StageParameters) -> None:
    loop = closed_loop(stage, Hybrid(), loop=LoopSettings(sample_rate_hz=FS))
    r = loop_step_response(loop)
    t = r.time_s
    u = np.vstack([np.full(t.size, STEP), np.zeros(t.size)])
    y = np.asarray(control.forced_response(loop.to_control(), T=t, U=u).outputs)
    for k, name in enumerate(LOOP_OUTPUTS):
        assert _rel_to_peak(r.signals[name], y[k]) < 1e-9, name


@pytest.mark.parametrize("drive", PAPER_DRIVES, ids=PAPER_IDS)
def test_continuous_and_sampled_agree_on_peak_theta_error(
    stage: StageParameters, drive: Drive
) -> None:
    """At 10 kHz (500 × the 20 Hz loop) sampling changes the Table II number by < 2 %."""
    cont, samp = loop_step_responses(
        [closed_loop(stage, drive, loop=CONTINUOUS),
         closed_loop(stage, drive, loop=LoopSettings(sample_rate_hz=FS))]
    )
    assert samp.time_s[1] == pytest.approx(1.0 / FS, rel=1e-12)
    a, b = cont.metrics.peak_theta_error_urad, samp.metrics.peak_theta_error_urad
    assert a is not None and b is not None
    assert abs(b - a) / a < 0.02


def test_sampled_loop_is_returned_at_its_own_rate(table1: StageParameters) -> None:
    r = loop_step_response(closed_loop(table1, FixedHeight("cor"),
                                  loop=LoopSettings(sample_rate_hz=5e3)))
    assert r.time_s[1] == pytest.approx(2e-4, rel=1e-12)
    assert r.time_s.size == 2001


def test_hybrid_beats_every_fixed_height(stage: StageParameters) -> None:
    """The requirement of the paper (Table II): the CoR/CoG hybrid at the break frequency of
    g21 has a smaller peak θ_y error than any fixed virtual height, here a sweep of 25
    heights from L_fx2 to L_fx1 plus the paper's own heights and the CoG."""
    heights = np.r_[np.linspace(stage.L_fx2, stage.L_fx1, 25), 0.0, -0.015, -0.033, -0.051,
                    stage.L_g2]
    loops = [closed_loop(stage, FixedHeight(float(h)), loop=CONTINUOUS) for h in heights]
    loops.append(closed_loop(stage, Hybrid(low=0.0, high="cog"), loop=CONTINUOUS))
    results = loop_step_responses(loops)
    peaks = np.array([r.metrics.peak_theta_error_urad for r in results], dtype=float)
    hybrid, fixed = peaks[-1], peaks[:-1]
    assert np.all(np.isfinite(peaks))
    assert hybrid < np.min(fixed), (hybrid, heights[np.argmin(fixed)], np.min(fixed))


def test_step_is_linear(table1: StageParameters) -> None:
    """Half the step: half the θ_y error and the forces, the same overshoot and settling."""
    loop = closed_loop(table1, Hybrid(), loop=CONTINUOUS)
    full = loop_step_responses([loop], test=StepTest(step_m=STEP))
    half = loop_step_responses([loop], test=StepTest(step_m=STEP / 2))
    f, h = full[0].metrics, half[0].metrics
    assert f.peak_theta_error_urad is not None and f.peak_force_n is not None
    assert h.peak_force_n is not None
    assert h.peak_theta_error_urad == pytest.approx(f.peak_theta_error_urad / 2, rel=1e-12)
    assert h.x_overshoot_percent == pytest.approx(f.x_overshoot_percent, rel=1e-9)
    assert h.settling_time_s == f.settling_time_s
    assert h.peak_force_n["f_x1"] == pytest.approx(f.peak_force_n["f_x1"] / 2, rel=1e-12)


def test_negative_step_overshoots_like_a_positive_one(table1: StageParameters) -> None:
    loop = closed_loop(table1, FixedHeight("cor"), loop=CONTINUOUS)
    up = loop_step_responses([loop], test=StepTest(step_m=STEP))[0]
    down = loop_step_responses([loop], test=StepTest(step_m=-STEP))[0]
    np.testing.assert_allclose(down.signals["x_m"], -up.signals["x_m"], rtol=0, atol=1e-18)
    assert up.metrics.x_overshoot_percent is not None
    assert up.metrics.x_overshoot_percent > 10.0
    assert down.metrics.x_overshoot_percent == pytest.approx(
        up.metrics.x_overshoot_percent, rel=1e-9
    )


# --------------------------------------------------------------------------- signals


@pytest.mark.parametrize("drive", [FixedHeight("cor"), FixedHeight(-0.033), Hybrid(),
                                   Hybrid(form="c")], ids=["cor", "fixed", "hyb-d", "hyb-c"])
def test_split_sums_to_the_x_controller_output(stage: StageParameters, drive: Drive) -> None:
    """f_x1 + f_x2 = c1 e_x (eq. 1 sums to f_x for any a(s)), c1 simulated by scipy.

    lsim interpolates e_x linearly between the samples, an O(dt²) error: 1.3e-5 to 2.1e-5
    of the peak force at 10 kHz, 100 × less at 100 kHz (checked below), so 1e-4.
    """
    loop = closed_loop(stage, drive, loop=CONTINUOUS)
    for rate, duration, tol in ((10e3, 0.2, 1e-4), (100e3, 0.05, 1e-6)):
        r = loop_step_response(loop, test=StepTest(duration_s=duration, output_rate_hz=rate))
        total = r.signals["f_x1"] + r.signals["f_x2"]
        _, c1_out, _ = signal.lsim((loop.c1.numerator, loop.c1.denominator),
                                   r.signals["e_x"], r.time_s)
        assert _rel_to_peak(total, c1_out) < tol
    # and the sampled loop against the Tustin c1 driven by its own samples: exact
    samp = closed_loop(stage, drive, loop=LoopSettings(sample_rate_hz=FS))
    r = loop_step_response(samp)
    num, den, dt = signal.cont2discrete((samp.c1.numerator, samp.c1.denominator), 1.0 / FS,
                                        "bilinear")
    _, c1_out_d = signal.dlsim((num, den, dt), r.signals["e_x"])
    total = r.signals["f_x1"] + r.signals["f_x2"]
    assert _rel_to_peak(total, c1_out_d[:, 0]) < 1e-9


@pytest.mark.parametrize("height", ["cor", "cog", -0.033])
def test_fixed_height_forces_keep_the_ratio(stage: StageParameters, height: str | float) -> None:
    """Eq. (1) in time: f_x1 = a f_x, f_x2 = (1 − a) f_x at every sample, and the first
    sample is the controller's high-frequency gain times the step, b2 · 100 µm."""
    drive = FixedHeight(height)  # type: ignore[arg-type]
    (a,) = drive.constant_ratios(stage)
    loop = closed_loop(stage, drive, loop=CONTINUOUS)
    r = loop_step_response(loop)
    total = r.signals["f_x1"] + r.signals["f_x2"]
    np.testing.assert_allclose(r.signals["f_x1"], a * total, rtol=0, atol=1e-12 * _peak(total))
    assert total[0] == pytest.approx(loop.c1.numerator[0] * STEP, rel=1e-12)
    # θ* = 0: the first torque is zero and the θ error is −θ_y
    assert r.signals["tau_y"][0] == 0.0
    np.testing.assert_array_equal(r.signals["e_theta"], -r.signals["theta_y"])


def test_hybrid_forms_give_the_same_step_response(stage: StageParameters) -> None:
    rc, rd = loop_step_responses([closed_loop(stage, Hybrid(form="c"), loop=CONTINUOUS),
                             closed_loop(stage, Hybrid(form="d"), loop=CONTINUOUS)])
    for name in LOOP_OUTPUTS:
        assert _rel_to_peak(rc.signals[name], rd.signals[name]) < 1e-9, name


def test_batch_of_mixed_loops_keeps_order_and_values(table1: StageParameters) -> None:
    """Different state counts and time bases in one call: results in input order, each equal
    to the loop simulated alone."""
    loops = [
        closed_loop(table1, Hybrid(form="c"), loop=CONTINUOUS),               # 12 states
        closed_loop(table1, FixedHeight("cor"), loop=CONTINUOUS),             # 8 states
        closed_loop(table1, Hybrid(), loop=LoopSettings(sample_rate_hz=FS)),    # 9 states, sampled
        closed_loop(table1, Hybrid(), loop=CONTINUOUS),                       # 9 states
        _unstable_loop(table1),                              # 9 states, unstable
        closed_loop(table1, FixedHeight(-0.033), loop=CONTINUOUS),            # 8 states
    ]
    batch = loop_step_responses(loops)
    assert [r.label for r in batch] == [design_label(lp.drive, lp.params) for lp in loops]
    for lp, r in zip(loops, batch, strict=True):
        alone = loop_step_response(lp)
        got, want = r.metrics.to_dict(), alone.metrics.to_dict()
        forces_got, forces_want = got.pop("peak_force_n"), want.pop("peak_force_n")
        assert {k for k, v in got.items() if v is None} == {k for k, v in want.items() if v is None}
        numbers = {k: v for k, v in want.items() if v is not None}
        assert {k: got[k] for k in numbers} == pytest.approx(numbers, rel=1e-12)
        assert (forces_got is None) == (forces_want is None)
        if forces_got is not None:
            assert forces_got == pytest.approx(forces_want, rel=1e-12)
        if r.metrics.stable:
            for name in LOOP_OUTPUTS:
                assert _rel_to_peak(r.signals[name], alone.signals[name]) < 1e-12
    assert not batch[4].metrics.stable
    assert batch[3].metrics.stable  # its unstable neighbour in the group did not spoil it


# --------------------------------------------------------------------------- metrics


def test_metrics_of_the_signals(stage: StageParameters) -> None:
    r = loop_step_response(closed_loop(stage, Hybrid(), loop=CONTINUOUS))
    m, s = r.metrics, r.signals
    assert m.peak_force_n == {"f_x1": _peak(s["f_x1"]), "f_x2": _peak(s["f_x2"])}
    assert m.peak_torque_nm == _peak(s["tau_y"])
    assert m.peak_theta_error_urad == pytest.approx(_peak(s["e_theta"]) * 1e6, rel=1e-15)
    assert m.peak_theta_error_urad == pytest.approx(_peak(s["theta_y"]) * 1e6, rel=1e-15)
    assert m.x_final_um == pytest.approx(s["x_m"][-1] * 1e6, rel=1e-15)
    x = s["x_m"]
    assert m.x_overshoot_percent is not None and m.settling_time_s is not None
    assert m.x_overshoot_percent == pytest.approx((np.max(x) - STEP) / STEP * 100, rel=1e-12)
    assert m.x_overshoot_percent > 0.0  # four poles at 20 Hz and the zeros of c1: it does
    # settling: inside ±2 % from the settling time on, outside just before it
    k = int(np.searchsorted(r.time_s, m.settling_time_s))
    assert np.all(np.abs(x[k:] - STEP) <= SETTLING_BAND * STEP)
    assert abs(x[k - 1] - STEP) > SETTLING_BAND * STEP
    d = m.to_dict()
    assert d["stable"] is True and d["peak_force_n"] == m.peak_force_n


def _hand_made(x: np.ndarray) -> dict[str, np.ndarray]:
    n = x.size
    e_theta = np.zeros(n)
    e_theta[n // 3] = -7e-6  # peak |θ error| 7 µrad, negative
    f1 = np.linspace(0.0, 3.0, n)
    f2 = np.linspace(0.0, -4.5, n)
    tau = np.sin(np.linspace(0.0, 3.0, n)) * 0.25
    return {"x_m": x, "e_theta": e_theta, "f_x1": f1, "f_x2": f2, "tau_y": tau}


def test_step_metrics_of_a_hand_made_overshoot() -> None:
    """A ramp to 130 % at 0.1 s, back down to 100 % at 0.2 s: the ±2 % band is entered for
    good at t = 0.1 + 0.28/3 = 0.19333 s, so the settling time is the next sample, 0.194 s."""
    t = np.linspace(0.0, 1.0, 1001)
    x = STEP * np.interp(t, [0.0, 0.1, 0.2, 1.0], [0.0, 1.3, 1.0, 1.0])
    m = StepMetrics.of(t, _hand_made(x), STEP, True)
    assert m.x_overshoot_percent == pytest.approx(30.0, rel=1e-9)
    assert m.settling_time_s == pytest.approx(0.194, abs=1e-12)
    assert m.x_final_um == pytest.approx(100.0, rel=1e-12)
    assert m.peak_theta_error_urad == pytest.approx(7.0, rel=1e-12)
    assert m.peak_force_n == {"f_x1": 3.0, "f_x2": 4.5}
    assert m.peak_torque_nm == pytest.approx(0.25 * np.sin(np.pi / 2), rel=1e-4)


def test_step_metrics_of_a_first_order_rise() -> None:
    """x = step (1 − e^{−t/τ}): no overshoot, settled at τ ln 50 (within one sample)."""
    tau, dt = 0.05, 1e-4
    t = np.arange(0.0, 1.0 + dt / 2, dt)
    m = StepMetrics.of(t, _hand_made(STEP * (1 - np.exp(-t / tau))), STEP, True)
    assert m.x_overshoot_percent == 0.0
    assert m.settling_time_s is not None
    assert 0.0 <= m.settling_time_s - tau * np.log(1.0 / SETTLING_BAND) <= dt


def test_step_metrics_edge_cases() -> None:
    t = np.linspace(0.0, 1.0, 101)
    # never settles: ends outside the band
    m = StepMetrics.of(t, _hand_made(STEP * np.linspace(0.0, 0.9, 101)), STEP, True)
    assert m.settling_time_s is None
    # inside the band from the start
    m = StepMetrics.of(t, _hand_made(np.full(101, STEP * 1.01)), STEP, True)
    assert m.settling_time_s == 0.0
    assert m.x_overshoot_percent == pytest.approx(1.0, rel=1e-9)
    # unstable: nothing to measure
    m = StepMetrics.of(t, _hand_made(np.full(101, STEP)), STEP, False)
    assert not m.stable
    assert all(v is None for k, v in m.to_dict().items() if k != "stable")


def test_unstable_loop_has_no_metrics(stage: StageParameters) -> None:
    loop = _unstable_loop(stage)
    assert not loop.stability().stable
    r = loop_step_response(loop)
    assert r.metrics.stable is False
    for value in (r.metrics.peak_theta_error_urad, r.metrics.x_final_um,
                  r.metrics.x_overshoot_percent, r.metrics.settling_time_s,
                  r.metrics.peak_force_n, r.metrics.peak_torque_nm):
        assert value is None
    # not simulated (it would overflow): its signals are NaN, not numbers
    assert np.all(np.isnan(r.signals["x_m"]))


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"step_m": 0.0}, "step"),
        ({"step_m": float("nan")}, "step"),
        ({"step_m": float("inf")}, "step"),
        ({"duration_s": -0.4}, "duration"),
        ({"duration_s": 0.0}, "duration"),
        ({"duration_s": float("nan")}, "duration"),
        ({"output_rate_hz": 0.0}, "output_rate_hz"),
        ({"output_rate_hz": -10e3}, "output_rate_hz"),
    ],
)
def test_bad_input_is_refused(table1: StageParameters, kwargs: dict[str, float],
                              match: str) -> None:
    loop = closed_loop(table1, FixedHeight("cor"), loop=CONTINUOUS)
    with pytest.raises(InputError, match=match):
        loop_step_response(loop, test=StepTest(**kwargs))

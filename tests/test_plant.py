"""The plant: closed forms (3)–(7), state space, python-control, and physical limits."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import optimize

from conftest import SECOND_STAGE, loglog_slope, max_rel_err
from stagedecouple.drive.drives import FixedHeight, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.model.parameters import StageParameters, with_payload
from stagedecouple.model.plant import (
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    PLANT_STATES,
    break_frequency_hz,
    closed_form,
    plant_state_space,
)

# Heights in metres or the names "cor" (0), "cog" (L_g2), "m1"/"m2" (the two motors).
HEIGHTS = ["cor", "cog", "m1", "m2", -0.033, 0.05]


def _height(params: StageParameters, h: str | float) -> float:
    named = {"cor": 0.0, "cog": params.L_g2, "m1": params.L_fx1, "m2": params.L_fx2}
    return named[h] if isinstance(h, str) else h


def _split_response(params: StageParameters, height: float, f: np.ndarray) -> np.ndarray:
    """State-space G with f_x split by eq. (1) for the height: inputs (f_x, τ_y)."""
    g = plant_state_space(params).frequency_response(f)  # [2, 3, F], inputs (f_x1, f_x2, τ_y)
    a = ratio_for_height(params, height)
    return np.stack([a * g[:, 0] + (1.0 - a) * g[:, 1], g[:, 2]], axis=1)


def _mass_matrix(p: StageParameters) -> np.ndarray:
    """M of (x_g1, θ_y), written out here from the kinetic energy of Fig. 5.

    T = ½ M_x1 ẋ_g1² + ½ M_x2 (ẋ_g1 + L_g2 θ̇)² + ½ J_y θ̇².
    """
    return np.array(
        [[p.M_x1 + p.M_x2, p.M_x2 * p.L_g2], [p.M_x2 * p.L_g2, p.J_y + p.M_x2 * p.L_g2**2]]
    )


# --------------------------------------------------------------------------- agreement


@pytest.mark.parametrize("h", HEIGHTS)
def test_closed_form_equals_state_space(
    stage: StageParameters, h: str | float, freqs: np.ndarray
) -> None:
    height = _height(stage, h)
    want = closed_form(stage, height).response(freqs)
    assert want.shape == (2, 2, freqs.size)
    assert max_rel_err(_split_response(stage, height, freqs), want) < 1e-9


@pytest.mark.parametrize("h", HEIGHTS)
def test_closed_form_equals_python_control_tf(
    stage: StageParameters, h: str | float, freqs: np.ndarray
) -> None:
    cf = closed_form(stage, _height(stage, h))
    want = cf.response(freqs)
    tf = cf.to_control()
    assert tf.input_labels == ["f_x", "tau_y"]
    assert tf.output_labels == ["x_m", "theta_y"]
    omega = 2.0 * np.pi * freqs
    assert max_rel_err(control.frequency_response(tf, omega).complex, want) < 1e-9
    assert max_rel_err(tf(1j * omega), want) < 1e-9


@pytest.mark.parametrize("h", HEIGHTS)
def test_state_space_to_control_equals_closed_form(
    stage: StageParameters, h: str | float, freqs: np.ndarray
) -> None:
    height = _height(stage, h)
    sys = plant_state_space(stage).to_control()
    assert sys.input_labels == list(PLANT_INPUTS)
    assert sys.output_labels == list(PLANT_OUTPUTS)
    assert sys.state_labels == list(PLANT_STATES)
    g = control.frequency_response(sys, 2.0 * np.pi * freqs).complex  # [2, 3, F]
    a = ratio_for_height(stage, height)
    got = np.stack([a * g[:, 0] + (1.0 - a) * g[:, 1], g[:, 2]], axis=1)
    assert max_rel_err(got, closed_form(stage, height).response(freqs)) < 1e-9


def test_python_control_split_through_series_connection(stage: StageParameters) -> None:
    """The split as a control.ss feeding the plant: same as the closed form."""
    height = -0.033
    a = ratio_for_height(stage, height)
    split = control.ss([], [], [], [[a, 0.0], [1.0 - a, 0.0], [0.0, 1.0]])
    combined = control.series(split, plant_state_space(stage).to_control())
    f = np.logspace(-1, 4, 50)
    got = control.frequency_response(combined, 2 * np.pi * f).complex
    assert max_rel_err(got, closed_form(stage, height).response(f)) < 1e-9


def test_state_space_response_layout(table1: StageParameters) -> None:
    model = plant_state_space(table1)
    assert model.A.shape == (4, 4) and model.B.shape == (4, 3)
    assert model.C.shape == (2, 4) and model.D.shape == (2, 3)
    assert not model.D.any()  # a force produces no instantaneous displacement
    g = model.frequency_response([1.0, 10.0, 100.0])
    assert g.shape == (2, 3, 3)
    single = model.frequency_response([10.0])
    np.testing.assert_allclose(single[..., 0], g[..., 1], rtol=1e-14)


def test_state_space_response_accepts_a_scalar_frequency(table1: StageParameters) -> None:
    model = plant_state_space(table1)
    got = model.frequency_response(10.0)
    np.testing.assert_allclose(np.squeeze(got), model.frequency_response([10.0])[..., 0],
                               rtol=1e-14)


# --------------------------------------------------------------------------- physics limits


def _dc_gain_state_space(params: StageParameters) -> np.ndarray:
    m = plant_state_space(params)
    return -m.C @ np.linalg.solve(m.A, m.B) + m.D


@pytest.mark.parametrize("h", HEIGHTS)
def test_dc_gains(stage: StageParameters, h: str | float) -> None:
    """At s = 0 only the springs act: K q = (1, L_fx) f_x + (0, 1) τ_y."""
    height = _height(stage, h)
    k_net = stage.K_y - stage.M_x2 * stage.g * stage.L_g2
    want = np.array(
        [
            [1.0 / stage.K_x1 + height * stage.L_m / k_net, stage.L_m / k_net],
            [height / k_net, 1.0 / k_net],
        ]
    )
    cf = closed_form(stage, height)
    got_cf = np.array([[n[-1] / cf.den[-1] for n in row] for row in cf.numerators()])
    np.testing.assert_allclose(got_cf, want, rtol=1e-12, atol=1e-18)

    g = _dc_gain_state_space(stage)
    a = ratio_for_height(stage, height)
    got_ss = np.column_stack([a * g[:, 0] + (1 - a) * g[:, 1], g[:, 2]])
    np.testing.assert_allclose(got_ss, want, rtol=1e-9, atol=1e-15)

    # and the response itself approaches it at a very low frequency
    low = closed_form(stage, height).response([1e-6])[..., 0]
    np.testing.assert_allclose(low.real, want, rtol=1e-6, atol=1e-15)


def test_g22_dc_is_inverse_net_pitch_stiffness(stage: StageParameters) -> None:
    g22 = closed_form(stage, 0.0).response([1e-7])[1, 1, 0]
    assert g22.real == pytest.approx(1.0 / (stage.K_y - stage.M_x2 * stage.g * stage.L_g2))
    assert abs(g22.imag) < 1e-9 * abs(g22.real)


@pytest.mark.parametrize("h", HEIGHTS)
def test_high_frequency_limit_is_inverse_mass_matrix(
    stage: StageParameters, h: str | float
) -> None:
    """For s → ∞ only inertia acts: s² G → E M⁻¹ (1, L_fx | 0, 1)."""
    height = _height(stage, h)
    m = _mass_matrix(stage)
    e = np.array([[1.0, stage.L_m], [0.0, 1.0]])
    b = np.array([[1.0, 0.0], [height, 1.0]])
    want = e @ np.linalg.solve(m, b)

    f = 1e8
    s = 2j * np.pi * f
    got_cf = (s**2 * closed_form(stage, height).response([f])[..., 0]).real
    got_ss = (s**2 * _split_response(stage, height, np.array([f]))[..., 0]).real
    np.testing.assert_allclose(got_cf, want, rtol=1e-4)
    np.testing.assert_allclose(got_ss, want, rtol=1e-4)

    # the explicit form of g21·s² quoted from eq. (4) / eq. (7)
    p = stage
    det_m = (p.M_x1 + p.M_x2) * p.J_y + p.M_x1 * p.M_x2 * p.L_g2**2
    g21_inf = (height * p.M_x1 + (height - p.L_g2) * p.M_x2) / det_m
    assert want[1, 0] == pytest.approx(g21_inf, rel=1e-12, abs=1e-15)
    assert np.linalg.det(m) == pytest.approx(det_m, rel=1e-12)


def test_cor_drive_g21_rises_as_s_squared(stage: StageParameters) -> None:
    """CoR drive: g21 = −L_g2 M_x2 s² / D(s): +40 dB/decade at low frequency."""
    f = np.logspace(-4, -2, 21)
    g21 = closed_form(stage, 0.0).response(f)[1, 0]
    np.testing.assert_allclose(loglog_slope(f, g21), 2.0, atol=1e-3)
    s = 2j * np.pi * f
    k_net = stage.pitch_stiffness
    want = -stage.L_g2 * stage.M_x2 * s**2 / (stage.K_x1 * k_net)
    np.testing.assert_allclose(g21, want, rtol=1e-2)
    # the same from the state space, independently of the closed form
    g21_ss = _split_response(stage, 0.0, f)[1, 0]
    np.testing.assert_allclose(loglog_slope(f, g21_ss), 2.0, atol=1e-3)


def test_cog_drive_g21_is_flat_at_low_frequency(stage: StageParameters) -> None:
    """CoG drive: g21 = L_g2 (M_x1 s² + C_x1 s + K_x1) / D(s) → L_g2 / K_net at DC."""
    f = np.logspace(-4, -2, 21)
    g21 = _split_response(stage, stage.L_g2, f)[1, 0]
    np.testing.assert_allclose(loglog_slope(f, g21), 0.0, atol=1e-3)
    np.testing.assert_allclose(g21.real, stage.L_g2 / stage.pitch_stiffness, rtol=1e-3)


def test_cor_cog_trade_off(stage: StageParameters) -> None:
    """Fig. 6: CoR wins at low frequency, CoG at high frequency by the factor M_x1/M_x2."""
    f = np.array([1e-2, 1e6])
    r = drive_frequency_response(stage, [FixedHeight("cor"), FixedHeight("cog")], f)
    cor, cog = np.abs(r.entry("g21"))
    assert cor[0] < 1e-3 * cog[0]
    assert cog[1] < cor[1]
    assert cog[1] / cor[1] == pytest.approx(stage.M_x1 / stage.M_x2, rel=1e-3)
    # at high frequency both fall off as s⁻² (pure inertia)
    f_hi = np.logspace(6, 7, 5)
    r_hi = drive_frequency_response(stage, [FixedHeight("cor"), FixedHeight("cog")], f_hi)
    for g in np.abs(r_hi.entry("g21")):
        np.testing.assert_allclose(loglog_slope(f_hi, g), -2.0, atol=1e-3)


def test_reciprocity_force_at_measurement_height(stage: StageParameters) -> None:
    """Maxwell–Betti: θ per force applied at the height L_m equals x_m per torque."""
    cf = closed_form(stage, stage.L_m)
    np.testing.assert_allclose(cf.g21, cf.g12, rtol=1e-14, atol=1e-18)
    f = np.logspace(-1, 4, 30)
    g = _split_response(stage, stage.L_m, f)
    np.testing.assert_allclose(g[1, 0], g[0, 1], rtol=1e-9)


@pytest.mark.parametrize("variant", ["plain", "payload"])
def test_poles_are_the_roots_of_d(stage: StageParameters, variant: str) -> None:
    params = stage if variant == "plain" else with_payload(stage, 1.5, 0.03, 0.002)
    poles = np.linalg.eigvals(plant_state_space(params).A)
    roots = np.roots(closed_form(params, 0.0).den)
    assert poles.size == roots.size == 4
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(roots), rtol=1e-9)
    assert np.all(poles.real < 0.0)  # a valid, damped stage is asymptotically stable
    # and the denominator is the same for every height (eq. 7 has no L_fx)
    np.testing.assert_array_equal(closed_form(params, 0.04).den, closed_form(params, 0.0).den)


def test_denominator_coefficients_eq7(table1: StageParameters) -> None:
    p = table1
    k = p.K_y - p.L_g2 * p.M_x2 * p.g
    want = [
        (p.M_x1 + p.M_x2) * p.J_y + p.M_x1 * p.M_x2 * p.L_g2**2,
        (p.M_x1 + p.M_x2) * p.C_y + (p.J_y + p.M_x2 * p.L_g2**2) * p.C_x1,
        (p.J_y + p.M_x2 * p.L_g2**2) * p.K_x1 + (p.M_x1 + p.M_x2) * k + p.C_y * p.C_x1,
        p.C_y * p.K_x1 + p.C_x1 * k,
        p.K_x1 * k,
    ]
    np.testing.assert_allclose(closed_form(p, 0.0).den, want, rtol=1e-14)
    # a few hand-computed values for Table I
    assert want[4] == pytest.approx(11000 * 1202.6508, rel=1e-6)
    assert want[0] == pytest.approx(0.5377 + 0.077 * 5.3 * 0.051**2, rel=1e-12)


def test_paper_cor_and_cog_numerators(stage: StageParameters) -> None:
    """Sec. IV-A: CoR leaves −L_g2 M_x2 s², CoG leaves L_g2 (M_x1 s² + C_x1 s + K_x1)."""
    p = stage
    np.testing.assert_allclose(closed_form(p, 0.0).g21, [-p.L_g2 * p.M_x2, 0.0, 0.0], atol=1e-18)
    np.testing.assert_allclose(
        closed_form(p, p.L_g2).g21, [p.L_g2 * p.M_x1, p.L_g2 * p.C_x1, p.L_g2 * p.K_x1], rtol=1e-14
    )


def test_g12_and_g22_do_not_depend_on_lfx(stage: StageParameters) -> None:
    ref = closed_form(stage, 0.0)
    for h in (stage.L_g2, -0.033, 0.07):
        cf = closed_form(stage, h)
        np.testing.assert_array_equal(cf.g12, ref.g12)
        np.testing.assert_array_equal(cf.g22, ref.g22)
        assert cf.L_fx == h


# --------------------------------------------------------------------------- break frequency


def _log_ratio_cor_cog(params: StageParameters, f: float) -> float:
    r = drive_frequency_response(params, [FixedHeight("cor"), FixedHeight("cog")], [f])
    cor, cog = np.abs(r.entry("g21")[:, 0])
    return float(np.log(cor / cog))


def test_break_frequency_is_the_crossing(stage: StageParameters) -> None:
    lo, hi = 0.01, 1e4
    assert _log_ratio_cor_cog(stage, lo) < 0.0 < _log_ratio_cor_cog(stage, hi)
    crossing = optimize.brentq(
        lambda f: _log_ratio_cor_cog(stage, f), lo, hi, xtol=1e-13, rtol=1e-13
    )
    assert break_frequency_hz(stage) == pytest.approx(crossing, rel=1e-9)


def test_break_frequencies_of_the_two_stages() -> None:
    assert break_frequency_hz(StageParameters()) == pytest.approx(13.437, abs=5e-4)
    assert break_frequency_hz(SECOND_STAGE) == pytest.approx(5.1158, abs=5e-4)


@pytest.mark.parametrize(
    "change",
    [{"L_g2": -0.03}, {"L_g2": 0.02}, {"J_y": 0.5}, {"C_y": 10.0}, {"K_y": 3000.0}, {"L_m": 0.1}],
    ids=lambda c: next(iter(c)),
)
def test_break_frequency_depends_only_on_the_x_chain(stage: StageParameters, change) -> None:
    """L_g2 and D(s) cancel in |g21_CoR| = |g21_CoG|: only M_x1, M_x2, C_x1, K_x1 count."""
    changed = stage.replace(**change)
    assert break_frequency_hz(changed) == pytest.approx(break_frequency_hz(stage), rel=1e-13)
    crossing = optimize.brentq(lambda f: _log_ratio_cor_cog(changed, f), 0.01, 1e4, xtol=1e-12)
    assert break_frequency_hz(changed) == pytest.approx(crossing, rel=1e-8)


def test_break_frequency_moves_with_the_x_chain(stage: StageParameters) -> None:
    base = break_frequency_hz(stage)
    assert break_frequency_hz(stage.replace(K_x1=4 * stage.K_x1)) > base
    assert break_frequency_hz(stage.replace(M_x2=2 * stage.M_x2)) < base


def test_break_frequency_refuses_cog_at_cor() -> None:
    with pytest.raises(InputError, match="L_g2 = 0"):
        break_frequency_hz(StageParameters(L_g2=0.0))


@pytest.mark.parametrize("m_x2", [0.077, 0.05])
def test_break_frequency_refuses_light_fine_stage(m_x2: float) -> None:
    with pytest.raises(InputError, match=r"M_x2 = .* must exceed M_x1"):
        break_frequency_hz(StageParameters(M_x2=m_x2))

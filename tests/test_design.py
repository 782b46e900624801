"""Tests of pole assignment (stagedecouple.loop.design): poles land where placed, on real plants."""

from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.design import (
    Controller,
    PIDController,
    SecondOrderAxis,
    closed_loop_polynomial,
    design_axis_controllers,
    design_pid,
    nominal_axis_models,
    solve_diophantine,
    target_from_roots,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form, mass_matrix, plant_state_space

W20 = 2.0 * math.pi * 20.0  # rad/s, the paper's closed-loop poles

# ----------------------------------------------------------------------------- plants


Plant = tuple[FloatArray, FloatArray]  # (A, B) of B/A


def rigid_body(m: float = 2.0) -> Plant:
    """1/(m s²)."""
    return np.array([m, 0.0, 0.0]), np.array([1.0])


def mass_spring_damper() -> Plant:
    """The Table I x suspension: 1/(5.377 s² + 430 s + 11000)."""
    return np.array([5.377, 430.0, 11000.0]), np.array([1.0])


def two_mass(collocated: bool) -> Plant:
    """Two masses m1 (driven), m2 joined by k, c; output x1 (collocated) or x2.

    x1/f = (m2 s² + c s + k) / (s² (m1 m2 s² + c (m1+m2) s + k (m1+m2))),
    x2/f = (c s + k) / (same): a rigid-body mode and a resonance at
    sqrt(k (m1+m2)/(m1 m2)) = 346 rad/s (55 Hz), lightly damped.
    """
    m1, m2, k, c = 1.0, 0.5, 4.0e4, 2.0
    den = np.polymul([1.0, 0.0, 0.0], [m1 * m2, c * (m1 + m2), k * (m1 + m2)])
    num = np.array([m2, c, k]) if collocated else np.array([c, k])
    return np.asarray(den, dtype=np.float64), np.asarray(num, dtype=np.float64)


def distinct_roots(count: int, scale: float = W20) -> NDArray[np.complex128]:
    """``count`` well separated closed-loop poles around ``scale`` rad/s, conjugate-closed."""
    groups: list[tuple[complex, ...]] = [
        (-1.0,), (-0.6 + 0.5j, -0.6 - 0.5j), (-1.7,), (-1.2 + 1.1j, -1.2 - 1.1j), (-2.6,),
        (-0.35 + 0.2j, -0.35 - 0.2j), (-3.5,), (-0.45,), (-5.0,),
    ]
    chosen: list[complex] = []
    for group in groups:
        if len(chosen) + len(group) <= count:
            chosen.extend(group)
    assert len(chosen) == count
    return np.array(chosen, dtype=np.complex128) * np.complex128(scale)


def characteristic(a: FloatArray, b: FloatArray, c: Controller) -> FloatArray:
    """A L + B P, computed independently of the solver."""
    return np.asarray(np.polyadd(np.polymul(a, c.L), np.polymul(b, c.P)), dtype=np.float64)


def assert_roots_match(
    computed: ArrayLike, wanted: ArrayLike, rtol: float = 1e-6
) -> None:
    got = np.asarray(computed, dtype=complex)
    want = np.asarray(wanted, dtype=complex)
    assert got.size == want.size
    cost = np.abs(got[:, None] - want[None, :])
    rows, cols = linear_sum_assignment(cost)
    rel = cost[rows, cols] / np.abs(want[cols])
    assert np.max(rel) < rtol, (np.sort_complex(got), np.sort_complex(want), rel)


PLANTS: dict[str, Plant] = {
    "rigid body 1/(m s^2)": rigid_body(),
    "mass-spring-damper": mass_spring_damper(),
    "two-mass, non-collocated (4th order)": two_mass(collocated=False),
    "two-mass, collocated (4th order)": two_mass(collocated=True),
    "stage x_m/f_x, eq. (3) at the CoR (4th order)": (
        closed_form(StageParameters(), 0.0).den, closed_form(StageParameters(), 0.0).g11
    ),
}


# ----------------------------------------------------------------------------- placement


@pytest.mark.parametrize("integrator", [False, True], ids=["no integrator", "integrator"])
@pytest.mark.parametrize("plant", list(PLANTS), ids=list(PLANTS))
def test_roots_of_AL_plus_BP_are_the_requested_poles(plant: str, integrator: bool) -> None:
    a, b = PLANTS[plant]
    n = a.size - 1
    n_l = n - 1 + int(integrator)
    roots = distinct_roots(n + n_l)
    c = solve_diophantine(a, b, target_from_roots(roots), integrator=integrator)
    assert c.L[0] == 1.0  # monic
    assert c.L.size - 1 == n_l and c.P.size - 1 <= n_l  # proper, of the stated degree
    assert c.has_integrator is integrator
    assert_roots_match(np.roots(characteristic(a, b, c)), roots)


@pytest.mark.parametrize("integrator", [False, True], ids=["no integrator", "integrator"])
@pytest.mark.parametrize("plant", list(PLANTS), ids=list(PLANTS))
def test_python_control_closed_loop_has_the_placed_poles(plant: str, integrator: bool) -> None:
    a, b = PLANTS[plant]
    g = control.tf(b.tolist(), a.tolist())
    n = a.size - 1
    roots = distinct_roots(2 * n - 1 + int(integrator))
    c = solve_diophantine(a, b, target_from_roots(roots), integrator=integrator)
    loop = control.feedback(c.to_control() * g, 1)
    assert_roots_match(loop.poles(), roots)
    # and the loop is what it must be: unit DC gain with an integrator on a type-0 plant
    if integrator and plant == "mass-spring-damper":
        assert abs(complex(loop(0.0)) - 1.0) < 1e-9


@pytest.mark.parametrize("integrator", [False, True], ids=["no integrator", "integrator"])
@pytest.mark.parametrize("plant", list(PLANTS), ids=list(PLANTS))
def test_repeated_poles_at_20_hz(plant: str, integrator: bool) -> None:
    """Every pole at -2π·20: a root of multiplicity 2n-1 (2n), checked on the coefficients.

    Roots of multiplicity m move by ~eps^(1/m) under rounding, so np.roots cannot confirm
    them to 1e-6; equality of A L + B P with c·(s + ω)^N coefficient by coefficient can.
    """
    a, b = PLANTS[plant]
    n = a.size - 1
    order = 2 * n - 1 + int(integrator)
    acl = closed_loop_polynomial(pole_hz=20.0, order=order)
    c = solve_diophantine(a, b, acl, integrator=integrator)
    char = characteristic(a, b, c)
    np.testing.assert_allclose(char / char[0], acl / acl[0], rtol=1e-9)
    # the cluster is centred on -ω: the mean of the roots is -ω exactly (Vieta)
    assert abs(np.mean(np.roots(char)) + W20) < 1e-9 * W20


def test_biproper_plant() -> None:
    """(2 s + 3)/(s + 1) with a constant controller: 1 closed-loop pole, placed."""
    a, b = np.array([1.0, 1.0]), np.array([2.0, 3.0])
    c = solve_diophantine(a, b, target_from_roots([-10.0]))
    assert c.L.tolist() == [1.0]
    assert_roots_match(np.roots(characteristic(a, b, c)), [-10.0])
    # a PI controller on the same plant
    c = solve_diophantine(a, b, target_from_roots([-5.0, -20.0]), integrator=True)
    assert c.has_integrator
    assert_roots_match(np.roots(characteristic(a, b, c)), [-5.0, -20.0])


def test_first_order_plant_with_integrator_is_a_pi() -> None:
    """1/(τ s + 1) with an integrator: (b1 s + b0)/s, poles at -a, -b."""
    c = solve_diophantine([0.5, 1.0], [1.0], target_from_roots([-3.0, -7.0]), integrator=True)
    assert c.L.tolist() == [1.0, 0.0]
    # 0.5 s² + s + b1 s + b0 = 0.5 (s + 3)(s + 7) → b1 = 4, b0 = 10.5
    np.testing.assert_allclose(c.P, [4.0, 10.5], rtol=1e-12)


def test_larger_controller_degree_still_places_the_poles() -> None:
    a, b = mass_spring_damper()
    roots = distinct_roots(5)
    c = solve_diophantine(a, b, target_from_roots(roots), controller_degree=3)
    assert c.L.size == 4
    assert_roots_match(np.roots(characteristic(a, b, c)), roots)


@pytest.mark.parametrize("pole_hz", [1.0, 1e3, 1e4])
def test_poles_far_from_one_rad_per_second(pole_hz: float) -> None:
    """The s = ω₀σ scaling keeps the fourth-order design accurate from 1 Hz to 10 kHz."""
    a, b = two_mass(collocated=False)
    roots = distinct_roots(7, scale=2 * math.pi * pole_hz)
    c = solve_diophantine(a, b, target_from_roots(roots))
    assert_roots_match(np.roots(characteristic(a, b, c)), roots)


def test_rigid_body_textbook_solution() -> None:
    """1/s², poles at -1: L = s + 3, P = 3 s + 1 (hand-solved)."""
    c = solve_diophantine([1.0, 0.0, 0.0], [1.0], [1.0, 3.0, 3.0, 1.0])
    np.testing.assert_allclose(c.L, [1.0, 3.0], rtol=1e-12)
    np.testing.assert_allclose(c.P, [3.0, 1.0], rtol=1e-12)


# ----------------------------------------------------------------------------- targets


def test_closed_loop_polynomial_is_binomial() -> None:
    acl = closed_loop_polynomial(pole_hz=20.0, order=4)
    np.testing.assert_allclose(acl, np.poly([-W20] * 4), rtol=1e-12)
    assert acl[0] == 1.0


def test_target_from_roots_is_real_and_monic() -> None:
    acl = target_from_roots([-1.0 + 2.0j, -1.0 - 2.0j, -3.0])
    assert acl.dtype == np.float64
    np.testing.assert_allclose(acl, [1.0, 5.0, 11.0, 15.0], rtol=1e-12)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: closed_loop_polynomial(pole_hz=0.0), "pole_hz"),
        (lambda: closed_loop_polynomial(pole_hz=float("nan")), "pole_hz"),
        (lambda: closed_loop_polynomial(pole_hz=20.0, order=0), "order"),
        (lambda: closed_loop_polynomial(pole_hz=20.0, order=2.5), "order"),  # type: ignore[arg-type]
        (lambda: target_from_roots([-1.0 + 1.0j]), "roots"),
        (lambda: target_from_roots([]), "roots"),
        (lambda: target_from_roots([float("inf")]), "roots"),
    ],
)
def test_target_errors_name_the_parameter(call: object, name: str) -> None:
    with pytest.raises(InputError, match=name):
        call()  # type: ignore[operator]


# ----------------------------------------------------------------------------- errors


def test_wrong_target_degree() -> None:
    a, b = mass_spring_damper()
    with pytest.raises(InputError, match=r"Acl must have degree n \+ n_l = 2 \+ 1 = 3"):
        solve_diophantine(a, b, closed_loop_polynomial(pole_hz=20.0, order=4))
    with pytest.raises(InputError, match=r"Acl must have degree n \+ n_l = 2 \+ 2 = 4"):
        solve_diophantine(a, b, closed_loop_polynomial(pole_hz=20.0, order=3), integrator=True)


def test_common_root_is_reported() -> None:
    """(s + 1)/((s + 1)(s + 2)): the pole at -1 is uncontrollable from the loop."""
    match = r"A and B are not coprime: they share the root\(s\) s = -1"
    with pytest.raises(InputError, match=match):
        solve_diophantine(np.poly([-1.0, -2.0]), [1.0, 1.0], closed_loop_polynomial(pole_hz=5.0,
                                                                                    order=3))


def test_zero_at_origin_cancels_the_integrator() -> None:
    """A differentiating plant s/(s² + s + 1) can be placed, but not with an integrator."""
    a, b = [1.0, 1.0, 1.0], [1.0, 0.0]
    c = solve_diophantine(a, b, closed_loop_polynomial(pole_hz=1.0, order=3))
    assert not c.has_integrator
    with pytest.raises(InputError, match=r"A·s .* and B are not coprime.*s = 0.*B\(0\) = 0"):
        solve_diophantine(a, b, closed_loop_polynomial(pole_hz=1.0, order=4), integrator=True)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"A": [1.0, float("nan"), 1.0]}, "A must have finite"),
        ({"B": [float("inf")]}, "B must have finite"),
        ({"Acl": [1.0, 2.0, float("nan"), 1.0]}, "Acl must have finite"),
        ({"A": [0.0, 0.0]}, "A must not be the zero polynomial"),
        ({"A": [3.0]}, "A must have degree at least 1"),
        ({"B": [1.0, 0.0, 0.0, 0.0]}, "B has degree 3 > degree 2 of A"),
        ({"B": [1.0 + 1.0j]}, "B must have real coefficients"),
        ({"A": [[1.0, 2.0]]}, "A must be a 1-D"),
        ({"A": ["a", "b"]}, "A must be a sequence"),
        ({"controller_degree": 0}, "controller_degree must be at least n - 1 = 1"),
        ({"controller_degree": 1.5}, "controller_degree must be an integer"),
    ],
)
def test_bad_input_names_the_parameter(kwargs: dict[str, object], name: str) -> None:
    args: dict[str, object] = {
        "A": [1.0, 2.0, 1.0], "B": [1.0], "Acl": closed_loop_polynomial(pole_hz=1.0, order=3),
    }
    args.update(kwargs)
    with pytest.raises(InputError, match=name) as info:
        solve_diophantine(**args)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError)


def test_integrator_minimum_degree_message() -> None:
    with pytest.raises(InputError, match=r"controller_degree must be at least n - 1 \+ 1 = 2"):
        solve_diophantine([1.0, 2.0, 1.0], [1.0], closed_loop_polynomial(pole_hz=1.0, order=3),
                          controller_degree=1, integrator=True)


# ----------------------------------------------------------------------------- Controller


def test_controller_is_normalized_frozen_and_read_only() -> None:
    c = Controller(P=[4.0, 2.0], L=[0.0, 2.0, 1.0])
    np.testing.assert_allclose(c.L, [1.0, 0.5])
    np.testing.assert_allclose(c.P, [2.0, 1.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.P = np.array([1.0])  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        c.L[0] = 3.0
    with pytest.raises(InputError, match="improper"):
        Controller(P=[1.0, 0.0, 0.0], L=[1.0, 1.0])


def test_controller_response_matches_python_control() -> None:
    a, b = two_mass(collocated=True)
    c = solve_diophantine(a, b, closed_loop_polynomial(pole_hz=20.0, order=8), integrator=True)
    f = np.array([0.3, 3.0, 20.0, 55.0, 400.0])
    np.testing.assert_allclose(c.response(f), c.to_control()(2j * np.pi * f), rtol=1e-12)
    assert np.isinf(abs(c.response([0.0])[0]))  # the integrator
    assert json.loads(json.dumps(c.to_dict())) == c.to_dict()


# ----------------------------------------------------------------------------- PID form

FREQS = np.array([0.1, 1.0, 7.2, 20.0, 77.0, 1000.0])


def parallel_response(
    kp: float, ki: float, kd: float, tau: float, f: ArrayLike
) -> NDArray[np.complex128]:
    """kp + ki/s + kd s/(τ s + 1), written out independently of PIDController."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    return np.asarray(kp + ki / s + kd * s / (tau * s + 1.0), dtype=np.complex128)


@pytest.mark.parametrize(
    "pid",
    [
        PIDController(6.0, 4.0, 1.0, 4.0),
        PIDController(b2=-2.0, b1=30.0, b0=7.0, a1=150.0),
        PIDController(b2=1.0, b1=2.0, b0=3.0, a1=-5.0),  # unstable filter: tau < 0
    ],
)
def test_pid_parallel_and_polynomial_forms_agree(pid: PIDController) -> None:
    np.testing.assert_allclose(
        pid.response(FREQS), parallel_response(pid.kp, pid.ki, pid.kd, pid.tau, FREQS),
        rtol=1e-12,
    )
    back = PIDController.from_parallel(pid.kp, pid.ki, pid.kd, pid.tau)
    np.testing.assert_allclose(
        [back.b2, back.b1, back.b0, back.a1], [pid.b2, pid.b1, pid.b0, pid.a1], rtol=1e-12
    )


def test_table_i_pid_forms_agree() -> None:
    for pid in design_axis_controllers(StageParameters()):
        np.testing.assert_allclose(
            pid.response(FREQS), parallel_response(pid.kp, pid.ki, pid.kd, pid.tau, FREQS),
            rtol=1e-10,
        )
        d = pid.to_dict()
        assert set(d) == {"b2", "b1", "b0", "a1", "kp", "ki", "kd", "tau"}


def test_pid_from_polynomial_checks_the_form() -> None:
    pid = PIDController.from_polynomial([1.0, 2.0], [1.0, 4.0, 0.0])  # b2 = 0
    assert (pid.b2, pid.b1, pid.b0, pid.a1) == (0.0, 1.0, 2.0, 4.0)
    with pytest.raises(InputError, match="L must be"):
        PIDController.from_polynomial([1.0, 2.0, 3.0], [1.0, 4.0, 1.0])
    with pytest.raises(InputError, match="a1 must be non-zero"):
        PIDController.from_polynomial([1.0, 2.0, 3.0], [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="tau"):
        PIDController.from_parallel(1.0, 1.0, 1.0, 0.0)
    with pytest.raises(InputError, match="b1 must be finite"):
        PIDController(1.0, float("nan"), 1.0, 1.0)


def test_design_pid_matches_the_hand_formula() -> None:
    """a1 = 4ω - c/m, b2 = (6mω² - k - c a1)/b, b1 = (4mω³ - k a1)/b, b0 = mω⁴/b."""
    m, c, k, b = 5.377, 430.0, 11000.0, 2.5
    pid = design_pid(SecondOrderAxis(m, c, k, gain=b), pole_hz=20.0)
    w = W20
    a1 = 4 * w - c / m
    expected = [(6 * m * w**2 - k - c * a1) / b, (4 * m * w**3 - k * a1) / b, m * w**4 / b, a1]
    np.testing.assert_allclose([pid.b2, pid.b1, pid.b0, pid.a1], expected, rtol=1e-10)


def test_design_pid_with_explicit_roots() -> None:
    axis = SecondOrderAxis(0.1, 1.6, 1200.0)
    roots = distinct_roots(4)
    pid = design_pid(axis, roots=roots)
    char = characteristic(axis.denominator, axis.numerator, pid.to_controller())
    assert_roots_match(np.roots(char), roots)
    with pytest.raises(InputError, match="roots must be 4"):
        design_pid(axis, roots=[-1.0, -2.0, -3.0])


# ----------------------------------------------------------------------------- the stage


def test_table_i_loops_have_four_poles_at_20_hz() -> None:
    params = StageParameters()
    for axis, pid in zip(nominal_axis_models(params), design_axis_controllers(params), strict=True):
        c = pid.to_controller()
        char = characteristic(axis.denominator, axis.numerator, c)
        np.testing.assert_allclose(char, axis.inertia * closed_loop_polynomial(pole_hz=20.0,
                                                                               order=4), rtol=1e-9)
        loop = control.feedback(pid.to_control() * axis.to_control(), 1)
        poles = loop.poles()
        assert poles.size == 4
        # a fourfold root: rounding moves it by ~eps^(1/4) relative
        assert np.max(np.abs(poles + W20)) < 1e-3 * W20
        assert abs(np.mean(poles) + W20) < 1e-9 * W20
        assert abs(complex(loop(0.0)) - 1.0) < 1e-12  # the integrator: no static error


def test_design_scales_with_pole_frequency() -> None:
    """b0 = m ω⁴ (16× for twice the pole frequency) and a1 = 4ω - c/m, on the x axis."""
    params = StageParameters()
    c20, _ = design_axis_controllers(params, pole_hz=20.0)
    c40, _ = design_axis_controllers(params, pole_hz=40.0)
    assert c40.b0 / c20.b0 == pytest.approx(16.0, rel=1e-12)
    assert c40.a1 - c20.a1 == pytest.approx(4.0 * W20, rel=1e-12)


def test_x_nominal_model_is_the_pitch_clamped_x_row() -> None:
    params = StageParameters()
    x_axis, _ = nominal_axis_models(params)
    m = mass_matrix(params)
    assert x_axis.inertia == pytest.approx(m[0, 0])  # M_x1 + M_x2 moves as one
    assert (x_axis.damping, x_axis.stiffness) == (params.C_x1, params.K_x1)
    # CoR drive: exact at DC, g11(0) = 1/K_x1
    g11 = closed_form(params, 0.0).response([0.0])[0, 0, 0]
    assert g11.real == pytest.approx(1.0 / params.K_x1, rel=1e-12)
    # away from the pitch mode (17 Hz) the pitch-free plant is close: a few percent at 1 and 100 Hz
    f = np.array([1.0, 100.0])
    rel = np.abs(x_axis.response(f) / closed_form(params, 0.0).response(f)[0, 0] - 1.0)
    assert np.all(rel < 0.07)


def test_pitch_nominal_high_frequency_inertia_beats_cor_inertia_near_20_hz() -> None:
    """The chosen θ_y model against eq. (6), and against the alternative (CoR inertia)."""
    p = StageParameters()
    _, pitch = nominal_axis_models(p)
    j_hf = p.J_y + p.M_x2 * p.L_g2**2 * p.M_x1 / (p.M_x1 + p.M_x2)
    j_cor = p.J_y + p.M_x2 * p.L_g2**2
    assert pitch.inertia == pytest.approx(j_hf, rel=1e-12)
    cor = SecondOrderAxis(j_cor, p.C_y, p.pitch_stiffness)

    cf = closed_form(p, 0.0)
    band = np.linspace(10.0, 40.0, 301)
    g22 = cf.response(band)[1, 1]

    def rel_err(model: SecondOrderAxis) -> NDArray[np.float64]:
        return np.asarray(np.abs(model.response(band) / g22 - 1.0))

    e_hf, e_cor = rel_err(pitch), rel_err(cor)
    rms_hf, rms_cor = np.sqrt(np.mean(e_hf**2)), np.sqrt(np.mean(e_cor**2))
    assert rms_hf < rms_cor
    assert rms_hf == pytest.approx(0.224, abs=0.005) and rms_cor == pytest.approx(0.286, abs=0.005)
    at = {f: int(np.argmin(np.abs(band - f))) for f in (20.0, 30.0, 40.0)}
    for f, i in at.items():
        assert e_hf[i] < e_cor[i], f
    assert e_hf[at[30.0]] < 0.09 < 0.16 < e_cor[at[30.0]]

    # the pitch mode: true (lightly damped roots of D) 17.02 Hz, J_hf 17.44 Hz, CoR 16.36 Hz
    roots = np.roots(cf.den)
    true_hz = np.abs(roots[np.argmax(np.abs(roots.imag))]) / (2 * math.pi)
    assert true_hz == pytest.approx(17.02, abs=0.01)
    assert abs(pitch.natural_frequency_hz - true_hz) < abs(cor.natural_frequency_hz - true_hz)

    # exact at both ends: DC stiffness K_y - M_x2 g L_g2, and s² g22 → 1/J_hf
    assert cf.response([0.0])[1, 1, 0].real == pytest.approx(1.0 / p.pitch_stiffness, rel=1e-12)
    f_hi = 1e5
    s2 = (2 * math.pi * f_hi) ** 2
    assert -s2 * cf.response([f_hi])[1, 1, 0].real == pytest.approx(1.0 / j_hf, rel=1e-4)


@pytest.mark.parametrize("L_fx", [0.0, -0.015, -0.033, -0.051])
def test_decentralized_loops_are_stable_on_the_coupled_plant(L_fx: float) -> None:
    """c1, c2 designed without coupling, closed on the full 2×2 plant (Fig. 9, Sec. V-B)."""
    p = StageParameters()
    c1, c2 = design_axis_controllers(p)
    plant = plant_state_space(p)
    a = (L_fx - p.L_fx2) / (p.L_fx1 - p.L_fx2)  # eq. (2)
    split = np.array([[a, 0.0], [1.0 - a, 0.0], [0.0, 1.0]])  # (f_x, τ_y) → (f_x1, f_x2, τ_y)
    g = control.ss(plant.A, plant.B @ split, plant.C, plant.D @ split)
    k = control.append(control.ss(c1.to_control()), control.ss(c2.to_control()))
    loop = control.feedback(g * k, np.eye(2))
    assert np.max(loop.poles().real) < -0.3 * W20  # stable, with margin (about -55 rad/s)


def test_design_axis_controllers_rejects_bad_pole_frequency() -> None:
    with pytest.raises(InputError, match="pole_hz"):
        design_axis_controllers(StageParameters(), pole_hz=-20.0)

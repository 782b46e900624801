"""The Lagrange derivation against the paper's eqs. (3)–(7) and against plant.py."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import sympy
from sympy.physics.mechanics import dynamicsymbols

from stagedecouple.model import plant
from stagedecouple.model.derivation import (
    L_FX,
    S,
    SymbolicModel,
    derive_matrices,
    derive_transfer_functions,
    numeric_matrices,
)
from stagedecouple.model.parameters import StageParameters, parameter_names

SECOND_STAGE = StageParameters(
    M_x1=0.2, C_x1=300, K_x1=8000, M_x2=12.0, J_y=0.3, C_y=3.0, K_y=2500,
    L_m=0.01, L_g2=-0.02, L_fx1=0.03, L_fx2=-0.06,
)


@pytest.fixture(scope="module")
def model() -> SymbolicModel:
    return derive_matrices()


@pytest.fixture(scope="module")
def paper(model: SymbolicModel) -> dict[str, Any]:
    """Eqs. (3)–(7) as printed (J_θy, C_θy, K_θy are J_y, C_y, K_y here).

    Two typos of the seed text are corrected: eq. (4) is θ_y/f_x (printed
    θ_y/f_s) and eq. (5) is x_m/τ_y over D(s) (printed x_m/s over P(s)).
    """
    p = model.symbols
    m1, c1, k1 = p["M_x1"], p["C_x1"], p["K_x1"]
    m2, j, cy, ky = p["M_x2"], p["J_y"], p["C_y"], p["K_y"]
    lm, lg, g = p["L_m"], p["L_g2"], p["g"]
    s, lf = S, L_FX
    d = (
        ((m1 + m2) * j + m1 * m2 * lg**2) * s**4
        + ((m1 + m2) * cy + (j + m2 * lg**2) * c1) * s**3
        + ((j + m2 * lg**2) * k1 + (m1 + m2) * (ky - m2 * lg * g) + cy * c1) * s**2
        + (cy * k1 + c1 * (ky - lg * m2 * g)) * s
        + k1 * (ky - lg * m2 * g)
    )  # (7)
    g11 = (
        (j + lf * lm * m1 - (lf - lg) * (lg - lm) * m2) * s**2
        + (cy + lf * lm * c1) * s
        + ky + lf * lm * k1 - lg * m2 * g
    ) / d  # (3)
    g21 = ((lf * m1 + (lf - lg) * m2) * s**2 + lf * c1 * s + lf * k1) / d  # (4)
    g12 = ((lm * m1 + (lm - lg) * m2) * s**2 + lm * c1 * s + lm * k1) / d  # (5)
    g22 = ((m1 + m2) * s**2 + c1 * s + k1) / d  # (6)
    return {"g11": g11, "g21": g21, "g12": g12, "g22": g22, "D": d}


@pytest.fixture(scope="module")
def derived(model: SymbolicModel) -> dict[str, Any]:
    return derive_transfer_functions(model)


def test_symbols_are_the_table_i_names(model: SymbolicModel) -> None:
    assert tuple(model.symbols) == parameter_names()
    assert all(str(sym) == name for name, sym in model.symbols.items())


def test_matrix_shapes(model: SymbolicModel) -> None:
    assert [m.shape for m in (model.M, model.C, model.K, model.B, model.E)] == [
        (2, 2), (2, 2), (2, 2), (2, 3), (2, 2),
    ]


@pytest.mark.parametrize("key", ["g11", "g21", "g12", "g22"])
def test_transfer_function_equals_paper(
    key: str, derived: dict[str, Any], paper: dict[str, Any]
) -> None:
    assert sympy.simplify(derived[key] - paper[key]) == 0


def test_denominator_equals_eq7_term_by_term(
    model: SymbolicModel, derived: dict[str, Any], paper: dict[str, Any]
) -> None:
    mine = sympy.Poly(derived["D"], S)
    theirs = sympy.Poly(paper["D"], S)
    assert mine.degree() == theirs.degree() == 4
    for power in range(5):
        difference = mine.coeff_monomial(S**power) - theirs.coeff_monomial(S**power)
        assert sympy.expand(difference) == 0, f"s^{power}"
    pencil = model.M * S**2 + model.C * S + model.K
    assert sympy.expand(pencil.det() - derived["D"]) == 0


def test_transfer_functions_are_rational_in_s(derived: dict[str, Any]) -> None:
    for key in ("g11", "g21", "g12", "g22"):
        num, den = sympy.fraction(sympy.together(derived[key]))
        assert sympy.Poly(num, S).degree() == 2
        assert sympy.Poly(den, S).degree() == 4


def test_cor_and_cog_drive(derived: dict[str, Any], model: SymbolicModel) -> None:
    """Section IV.A: L_fx = 0 leaves −L_g2 M_x2 s², L_fx = L_g2 leaves L_g2 (M_x1 s² + ...)."""
    p = model.symbols
    num = sympy.fraction(sympy.together(derived["g21"]))[0]
    assert sympy.expand(num.subs(L_FX, 0) + p["L_g2"] * p["M_x2"] * S**2) == 0
    cog = p["L_g2"] * (p["M_x1"] * S**2 + p["C_x1"] * S + p["K_x1"])
    assert sympy.expand(num.subs(L_FX, p["L_g2"]) - cog) == 0


@pytest.mark.parametrize("params", [StageParameters(), SECOND_STAGE], ids=["table1", "second"])
def test_numeric_matrices_equal_plant(params: StageParameters) -> None:
    m, c, k, b, e = numeric_matrices(params)
    np.testing.assert_allclose(m, plant.mass_matrix(params), rtol=1e-13, atol=0)
    np.testing.assert_allclose(c, plant.damping_matrix(params), rtol=1e-13, atol=0)
    np.testing.assert_allclose(k, plant.stiffness_matrix(params), rtol=1e-13, atol=0)
    np.testing.assert_allclose(b, plant.input_matrix(params), rtol=1e-13, atol=0)
    np.testing.assert_allclose(e, plant.output_matrix(params), rtol=1e-13, atol=0)
    assert all(x.dtype == np.float64 for x in (m, c, k, b, e))


def test_symbolic_mass_matrix_equals_plant_docstring(model: SymbolicModel) -> None:
    p = model.symbols
    expected = sympy.Matrix([
        [p["M_x1"] + p["M_x2"], p["M_x2"] * p["L_g2"]],
        [p["M_x2"] * p["L_g2"], p["J_y"] + p["M_x2"] * p["L_g2"] ** 2],
    ])
    assert sympy.expand(model.M - expected) == sympy.zeros(2, 2)


def test_closed_form_of_plant_matches(derived: dict[str, Any], model: SymbolicModel) -> None:
    """plant.closed_form's coefficient arrays are the derived polynomials."""
    params = SECOND_STAGE
    l_fx = -0.033
    values = {model.symbols[n]: getattr(params, n) for n in parameter_names()}
    values[L_FX] = l_fx
    cf = plant.closed_form(params, l_fx)
    for key, coeffs in [("g11", cf.g11), ("g21", cf.g21), ("g12", cf.g12), ("g22", cf.g22)]:
        num = sympy.fraction(sympy.together(derived[key]))[0]
        mine = [float(x) for x in sympy.Poly(num.subs(values), S).all_coeffs()]
        np.testing.assert_allclose(mine, coeffs, rtol=1e-12, atol=1e-12)
    den = [float(x) for x in sympy.Poly(derived["D"].subs(values), S).all_coeffs()]
    np.testing.assert_allclose(den, cf.den, rtol=1e-12)


def _paper_linearization(expr: Any, theta: Any) -> Any:
    """cos θ ≈ 1, sin θ ≈ θ, θ̇² ≈ 0."""
    rules = {sympy.cos(theta): 1, sympy.sin(theta): theta}
    return sympy.expand(expr.subs(rules).subs(theta.diff() ** 2, 0))


def test_nonlinear_equations_really_were_linearized(model: SymbolicModel) -> None:
    theta = model.coordinates[1]
    q = sympy.Matrix(model.coordinates)
    t = dynamicsymbols._t
    eoms = model.nonlinear_mass_matrix * q.diff(t, 2) - model.nonlinear_forcing
    assert eoms.has(sympy.sin(theta)) and eoms.has(sympy.cos(theta))
    assert eoms.has(theta.diff(t) ** 2)
    assert model.nonlinear_outputs[0].has(sympy.sin(theta))
    # The paper's rules applied to the nonlinear equations give the linear model.
    linear = (
        model.M * q.diff(t, 2) + model.C * q.diff(t) + model.K * q
        - model.B * sympy.Matrix(model.inputs)
    )
    assert (eoms.applyfunc(lambda e: _paper_linearization(e, theta)) - linear).expand() == (
        sympy.zeros(2, 1)
    )
    outputs = model.nonlinear_outputs.applyfunc(lambda e: _paper_linearization(e, theta))
    assert (outputs - model.E * q).expand() == sympy.zeros(2, 1)


def test_damping_is_rayleigh(model: SymbolicModel) -> None:
    """The damper forces are −∂R/∂q̇ with R = C_x1 ẋ²/2 + C_y θ̇²/2."""
    p = model.symbols
    qd = [c.diff() for c in model.coordinates]
    rayleigh = (p["C_x1"] * qd[0] ** 2 + p["C_y"] * qd[1] ** 2) / 2
    undamped = model.nonlinear_forcing.subs({p["C_x1"]: 0, p["C_y"]: 0})
    expected = sympy.Matrix([-rayleigh.diff(v) for v in qd])
    assert (model.nonlinear_forcing - undamped - expected).expand() == sympy.zeros(2, 1)


def test_theta_positive_moves_points_above_cor_forward(model: SymbolicModel) -> None:
    theta = model.coordinates[1]
    x_m = model.nonlinear_outputs[0]
    lm = model.symbols["L_m"]
    assert sympy.diff(x_m, theta).subs({theta: 0, lm: 1}) == 1


def test_derivation_and_transfer_functions_are_cached(model: SymbolicModel) -> None:
    assert derive_matrices() is model
    first = derive_transfer_functions(model)
    second = derive_transfer_functions(model)
    assert first == second and first is not second  # a fresh dict each call
    assert first["g11"] is second["g11"]

"""Symbolic Lagrange derivation of the x / θ_y model of Fig. 5.

The model is built with :mod:`sympy.physics.mechanics` in the order of the
figure and of the four steps of Section III:

1. generalized coordinates ``q1 = x_g1`` (x of the planar air bearing and air
   gyro, whose curvature centre is the CoR) and ``q2 = θ_y`` (pitch of the fine
   stage about the CoR);
2. Lagrange's equations (:class:`~sympy.physics.mechanics.LagrangesMethod`);
3. linearization about rest (cos θ ≈ 1, sin θ ≈ θ, θ̇² ≈ 0);
4. transformation to the measurement point, ``x_m = x_g1 + L_m θ_y``.

Geometry and signs (those of :mod:`stagedecouple.model.plant`): the inertial frame N
has N.x horizontal and N.z up. The point CoR sits at ``x_g1 N.x``. The body
frame F of the fine stage is N rotated by θ_y about N.y, so a point at height h
on the fine stage is at ``CoR + h F.z = CoR + h (sin θ N.x + cos θ N.z)``:
θ_y positive moves points above the CoR in +x. Heights (L_g2, L_fx1, L_fx2,
L_m) are measured upward from the CoR; Table I's ``L_g2 = -0.051`` puts the CoG
below it.

Bodies, springs and forces:

* particle ``M_x1`` (air bearing + air gyro) at the CoR; it translates only;
* rigid body ``M_x2`` (fine stage), CoG at ``CoR + L_g2 F.z``, inertia ``J_y``
  about its own CoG for rotations about F.y;
* potential energy ``V = K_x1 x_g1²/2 + K_y θ_y²/2 + M_x2 g L_g2 cos θ_y``
  (the springs to ground and to the air gyro, and gravity on the fine stage);
* dampers as generalized forces: a force ``-C_x1 ẋ_g1 N.x`` on the CoR and a
  torque ``-C_y θ̇_y N.y`` on the fine stage. Their generalized forces are
  exactly ``-∂R/∂q̇`` of the Rayleigh function ``R = C_x1 ẋ_g1²/2 + C_y θ̇_y²/2``
  (``LagrangesMethod`` takes no dissipation function, so this is the direct
  way to write it);
* inputs: horizontal forces ``f_x1 N.x`` and ``f_x2 N.x`` at the points
  ``CoR + L_fx1 F.z`` and ``CoR + L_fx2 F.z`` of the fine stage, and a torque
  ``τ_y N.y`` on it.

The linear model is ``M q̈ + C q̇ + K q = B u`` with ``u = (f_x1, f_x2, τ_y)``
and ``y = (x_m, θ_y) = E q``; :func:`numeric_matrices` evaluates it for a
:class:`~stagedecouple.model.parameters.StageParameters`, and the tests check it
against :mod:`stagedecouple.model.plant` and against eqs. (3)–(7) of the paper.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Any, cast

import numpy as np
import sympy
from sympy.physics.mechanics import (
    LagrangesMethod,
    Lagrangian,
    Particle,
    Point,
    ReferenceFrame,
    RigidBody,
    dynamicsymbols,
    inertia,
)

from stagedecouple._typing import FloatArray
from stagedecouple.model.parameters import StageParameters, parameter_names

S = sympy.Symbol("s")
"""The Laplace variable of :func:`derive_transfer_functions`."""

L_FX = sympy.Symbol("L_fx", real=True)
"""The height of the virtual actuation point of f_x above the CoR (eq. (2))."""

TRANSFER_FUNCTION_KEYS = ("g11", "g21", "g12", "g22", "D")
"""The keys of :func:`derive_transfer_functions`."""


@dataclass(frozen=True)
class SymbolicModel:
    """The linearized x / θ_y model ``M q̈ + C q̇ + K q = B u``, ``y = E q``.

    Coordinates ``q = (x_g1, θ_y)``, inputs ``u = (f_x1, f_x2, τ_y)``, outputs
    ``y = (x_m, θ_y)``. All matrices are immutable sympy matrices in the
    symbols of ``symbols``.

    Attributes
    ----------
    M, C, K : sympy.ImmutableMatrix
        2×2 mass, damping and stiffness matrices (gravity is in K).
    B : sympy.ImmutableMatrix
        2×3 generalized forces of ``(f_x1, f_x2, τ_y)``.
    E : sympy.ImmutableMatrix
        2×2 map from ``(x_g1, θ_y)`` to ``(x_m, θ_y)``.
    symbols : Mapping[str, sympy.Symbol]
        The Table I names (the fields of
        :class:`~stagedecouple.model.parameters.StageParameters`) to their symbols.
    coordinates : tuple
        The generalized coordinates ``(x_g1(t), θ_y(t))`` as dynamic symbols.
    inputs : tuple
        The inputs ``(f_x1(t), f_x2(t), τ_y(t))`` as dynamic symbols.
    nonlinear_mass_matrix, nonlinear_forcing : sympy.ImmutableMatrix
        Lagrange's equations before linearization,
        ``nonlinear_mass_matrix · q̈ = nonlinear_forcing``.
    nonlinear_outputs : sympy.ImmutableMatrix
        ``(x_m, θ_y)`` before linearization, ``x_m = x_g1 + L_m sin θ_y``.

    Examples
    --------
    >>> model = derive_matrices()
    >>> model.C
    Matrix([
    [C_x1,   0],
    [   0, C_y]])
    """

    M: Any
    C: Any
    K: Any
    B: Any
    E: Any
    symbols: Mapping[str, Any] = field(hash=False)
    coordinates: tuple[Any, ...]
    inputs: tuple[Any, ...]
    nonlinear_mass_matrix: Any
    nonlinear_forcing: Any
    nonlinear_outputs: Any


def _parameter_symbols() -> dict[str, Any]:
    return {name: sympy.Symbol(name, real=True) for name in parameter_names()}


@lru_cache(maxsize=1)
def derive_matrices() -> SymbolicModel:
    """Derive the linear model of Fig. 5 with Lagrange's method (cached).

    Returns
    -------
    SymbolicModel
        M, C, K, B, E and the symbols, plus the nonlinear equations they were
        linearized from.

    Examples
    --------
    >>> model = derive_matrices()
    >>> model.M
    Matrix([
    [M_x1 + M_x2,          L_g2*M_x2],
    [  L_g2*M_x2, J_y + L_g2**2*M_x2]])
    >>> model.K[1, 1]
    K_y - L_g2*M_x2*g
    >>> model.E
    Matrix([
    [1, L_m],
    [0,   1]])
    """
    p = _parameter_symbols()

    # Step 1: generalized coordinates and inputs.
    x_g1, theta_y = dynamicsymbols("x_g1 theta_y")
    v_g1, omega_y = dynamicsymbols("x_g1 theta_y", 1)
    f_x1, f_x2, tau_y = dynamicsymbols("f_x1 f_x2 tau_y")
    q = [x_g1, theta_y]
    qd = [v_g1, omega_y]
    u = [f_x1, f_x2, tau_y]

    # Geometry of Fig. 5: ground, the CoR moving with x_g1, the fine stage
    # pitched by θ_y about the CoR (F.z is the stage's "up").
    frame_n = ReferenceFrame("N")
    ground = Point("O")
    ground.set_vel(frame_n, 0)
    frame_f = frame_n.orientnew("F", "Axis", (theta_y, frame_n.y))
    cor = ground.locatenew("CoR", x_g1 * frame_n.x)
    cor.set_vel(frame_n, v_g1 * frame_n.x)

    def on_stage(name: str, height: Any) -> Any:
        point = cor.locatenew(name, height * frame_f.z)
        point.v2pt_theory(cor, frame_n, frame_f)
        return point

    cog2 = on_stage("CoG2", p["L_g2"])
    act1 = on_stage("P_fx1", p["L_fx1"])
    act2 = on_stage("P_fx2", p["L_fx2"])
    meas = on_stage("P_m", p["L_m"])

    # Bodies: the air bearing + air gyro (translation only) and the fine stage.
    bearing = Particle("M_x1", cor, p["M_x1"])
    stage = RigidBody(
        "M_x2", cog2, frame_f, p["M_x2"], (inertia(frame_f, 0, p["J_y"], 0), cog2)
    )
    stage.potential_energy = p["M_x2"] * p["g"] * cog2.pos_from(cor).dot(frame_n.z)

    # Step 2: Lagrange's equations. Springs in the potential, dampers and
    # inputs as forces (the dampers' generalized forces are -∂R/∂q̇).
    springs = (p["K_x1"] * x_g1**2 + p["K_y"] * theta_y**2) / 2
    lagrangian = Lagrangian(frame_n, bearing, stage) - springs
    forces = [
        (cor, -p["C_x1"] * v_g1 * frame_n.x),
        (frame_f, -p["C_y"] * omega_y * frame_n.y),
        (act1, f_x1 * frame_n.x),
        (act2, f_x2 * frame_n.x),
        (frame_f, tau_y * frame_n.y),
    ]
    method = LagrangesMethod(lagrangian, q, forcelist=forces, frame=frame_n)
    method.form_lagranges_equations()

    # Step 3: linearize about rest, M_full [q̇; q̈] = A [q; q̇] + B_full r.
    linearizer = method.to_linearizer(q_ind=q, qd_ind=qd)
    rest = {**dict.fromkeys(q, 0), **dict.fromkeys(qd, 0), **dict.fromkeys(u, 0)}
    m_full, a_full, b_full = linearizer.linearize(op_point=rest, A_and_B=False)
    order = [list(linearizer.r).index(ui) for ui in u]
    mass = m_full[2:, 2:]
    damping = -a_full[2:, 2:]
    stiffness = -a_full[2:, :2]
    gen_input = b_full[2:, :].extract([0, 1], order)

    # Step 4: the measurement point, x_m = x of P_m.
    outputs = sympy.Matrix([meas.pos_from(ground).dot(frame_n.x), theta_y])
    output_map = outputs.jacobian(q).subs(rest)

    def frozen(matrix: Any) -> Any:
        return sympy.ImmutableMatrix(sympy.expand(matrix))

    return SymbolicModel(
        M=frozen(mass),
        C=frozen(damping),
        K=frozen(stiffness),
        B=frozen(gen_input),
        E=frozen(output_map),
        symbols=MappingProxyType(p),
        coordinates=tuple(q),
        inputs=tuple(u),
        nonlinear_mass_matrix=sympy.ImmutableMatrix(method.mass_matrix),
        nonlinear_forcing=sympy.ImmutableMatrix(method.forcing),
        nonlinear_outputs=sympy.ImmutableMatrix(outputs),
    )


@lru_cache(maxsize=8)
def _transfer_functions(model: SymbolicModel) -> tuple[Any, ...]:
    p = model.symbols
    # Eqs. (1)–(2): f_x1 = a f_x, f_x2 = (1 − a) f_x acts as f_x at L_fx.
    ratio = sympy.Symbol("a", real=True)
    distribution = sympy.Matrix([[ratio, 0], [1 - ratio, 0], [0, 1]])
    ratio_of_height = (L_FX - p["L_fx2"]) / (p["L_fx1"] - p["L_fx2"])
    inputs = (model.B * distribution).subs(ratio, ratio_of_height).applyfunc(sympy.cancel)
    pencil = model.M * S**2 + model.C * S + model.K
    den = sympy.expand(pencil.det())
    nums = (model.E * pencil.adjugate() * inputs).applyfunc(
        lambda e: sympy.collect(sympy.expand(e), S)
    )
    den = sympy.collect(den, S)
    return (nums[0, 0] / den, nums[1, 0] / den, nums[0, 1] / den, nums[1, 1] / den, den)


def derive_transfer_functions(model: SymbolicModel) -> dict[str, sympy.Expr]:
    """The transfer functions of eqs. (3)–(7) from a derived model (cached).

    The two x forces are distributed as in eqs. (1)–(2), ``f_x1 = a f_x`` and
    ``f_x2 = (1 − a) f_x``, which is one force f_x at the virtual height
    :data:`L_FX` ``= a L_fx1 + (1 − a) L_fx2``; the second input is τ_y.

    Parameters
    ----------
    model : SymbolicModel
        Usually :func:`derive_matrices`.

    Returns
    -------
    dict[str, sympy.Expr]
        ``'g11'`` = x_m/f_x, ``'g21'`` = θ_y/f_x, ``'g12'`` = x_m/τ_y,
        ``'g22'`` = θ_y/τ_y, each a numerator polynomial in :data:`S` over the
        common denominator ``'D'`` = det(M s² + C s + K), also returned.

    Examples
    --------
    >>> tf = derive_transfer_functions(derive_matrices())
    >>> sympy.fraction(tf["g22"])[0]
    C_x1*s + K_x1 + s**2*(M_x1 + M_x2)
    >>> sympy.Poly(tf["D"], S).degree()
    4
    """
    return dict(zip(TRANSFER_FUNCTION_KEYS, _transfer_functions(model), strict=True))


@lru_cache(maxsize=1)
def _numeric_function() -> Callable[..., Any]:
    model = derive_matrices()
    args = [model.symbols[name] for name in parameter_names()]
    return cast(
        Callable[..., Any],
        sympy.lambdify(args, [model.M, model.C, model.K, model.B, model.E], modules="numpy"),
    )


def numeric_matrices(params: StageParameters) -> tuple[FloatArray, ...]:
    """The derived M, C, K, B, E evaluated for one stage.

    Parameters
    ----------
    params : StageParameters
        The stage (Table I values by default).

    Returns
    -------
    tuple of numpy.ndarray
        ``(M, C, K, B, E)``, float arrays of shapes 2×2, 2×2, 2×2, 2×3, 2×2,
        in the layout of :mod:`stagedecouple.model.plant`.

    Examples
    --------
    >>> m, c, k, b, e = numeric_matrices(StageParameters())
    >>> k.round(2)
    array([[11000.  ,     0.  ],
           [    0.  ,  1202.65]])
    >>> b
    array([[ 1.   ,  1.   ,  0.   ],
           [ 0.021, -0.078,  1.   ]])
    """
    values = [getattr(params, name) for name in parameter_names()]
    matrices = _numeric_function()(*values)
    return tuple(np.array(matrix, dtype=np.float64) for matrix in matrices)

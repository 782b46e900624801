"""Symbolic Lagrange derivation of the 6-DOF stage (issue 23), the oracle of rigid_body.

Built with :mod:`sympy.physics.mechanics` as :mod:`stagedecouple.model.derivation` builds
the 2-DOF model, in the same four steps:

1. generalized coordinates ``q = (p_x, p_y, p_z, θ_x, θ_y, θ_z)``: the carrier's translation
   (the CoR) and the rotation vector of the fine stage about it. The fine stage's frame F
   is oriented by the exponential map ``R = exp([θ]×)``, written to second order,
   ``R = I + [θ]× + [θ]×²/2`` (enough: the potential is needed to second order, the
   velocities to first), and its angular velocity is ``vee(Ṙ Rᵀ)`` to first order in θ;
2. Lagrange's equations (:class:`~sympy.physics.mechanics.LagrangesMethod`) of the
   Lagrangian truncated to second order in ``(q, q̇)`` — the linearization about rest,
   done before forming the equations so that they stay small (the linearized equations of
   a Lagrangian are those of its quadratic part);
3. linearization about rest (the :meth:`~LagrangesMethod.to_linearizer` Jacobians);
4. the outputs: a displacement sensor, an angle sensor and the control point's pose, as
   Jacobians of their positions and of ``vee((R − Rᵀ)/2)``.

Bodies: three particles ``m1_x``, ``m1_y``, ``m1_z`` (the carrier moves each along its
axis with the CoR), and the fine stage, a rigid body of mass ``m2``, CoG at
``CoR + R r_g``, inertia tensor ``J`` (``J_xx`` … ``J_xz``, about the CoG, body axes).
Potential ``V = ½ pᵀK₁p + ½ θᵀK_θθ + m2 g z_G``; dampers ``−C₁ṗ`` on the carrier and
``−C_θ θ̇`` on the stage as forces, as in the 2-DOF derivation. One generic actuator
(force ``f`` along ``u``, body-fixed, at the body point ``a``) and a torque ``τ`` give the
input matrix column by column; the constant gravity torque of a lateral CoG offset is
dropped by the linearization (a constant generalized force: the canceller holds it).

:func:`numeric_rigid_matrices` evaluates the result for a
:class:`~stagedecouple.model.rigid_body.RigidStage`; the tests check it against
:mod:`stagedecouple.model.rigid_body` on random stages.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, cast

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

if TYPE_CHECKING:
    from stagedecouple.model.rigid_body import RigidStage

__all__ = ["RigidSymbolicModel", "derive_rigid_matrices", "numeric_rigid_matrices"]

_AXES = "xyz"
_PAIRS = ("xx", "yy", "zz", "xy", "yz", "xz")


@dataclass(frozen=True)
class RigidSymbolicModel:
    """The linearized 6-DOF model ``M q̈ + C q̇ + K q = Q``, ``Q = B u``.

    Attributes
    ----------
    M, C, K : sympy.ImmutableMatrix
        6×6 mass, damping and stiffness (gravity included) matrices.
    actuator_column : sympy.ImmutableMatrix
        6×1 generalized force of a unit force along ``u`` at the body point ``a``
        (symbols ``a_x`` …, ``u_x`` …).
    torque_columns : sympy.ImmutableMatrix
        6×3 generalized forces of a unit torque about x, y, z.
    sensor_row : sympy.ImmutableMatrix
        1×6 reading of a displacement sensor along ``n`` at the body point ``c``.
    angle_row : sympy.ImmutableMatrix
        1×6 reading of an angle sensor about ``n``.
    control_map : sympy.ImmutableMatrix
        6×6 map from q to the translation and rotation of the body point ``r_c``.
    symbols : Mapping[str, sympy.Symbol]
        Every parameter's name to its symbol.

    Examples
    --------
    >>> model = derive_rigid_matrices()
    >>> model.K[3, 5]                   # a lateral CoG offset couples θ_x and θ_z
    Kt_xz + g*m2*r_g_x/2
    """

    M: Any
    C: Any
    K: Any
    actuator_column: Any
    torque_columns: Any
    sensor_row: Any
    angle_row: Any
    control_map: Any
    symbols: Mapping[str, Any] = field(hash=False)


def _symbols() -> dict[str, Any]:
    names = ["m2", "g"]
    names += [f"{k}_{a}" for k in ("m1", "K1", "C1", "r_g", "a", "u", "c", "n", "r_c")
              for a in _AXES]
    names += [f"{k}_{p}" for k in ("J", "Kt", "Ct") for p in _PAIRS]
    return {n: sympy.Symbol(n, real=True) for n in names}


def _tensor(p: Mapping[str, Any], key: str) -> Any:
    def entry(i: int, j: int) -> Any:
        pair = _AXES[min(i, j)] + _AXES[max(i, j)]
        return p[f"{key}_{pair}"]

    return sympy.Matrix(3, 3, lambda i, j: entry(i, j))


def _vec(p: Mapping[str, Any], key: str) -> Any:
    return sympy.Matrix([p[f"{key}_{a}"] for a in _AXES])


@lru_cache(maxsize=1)
def derive_rigid_matrices() -> RigidSymbolicModel:
    """Derive the linear 6-DOF model with Lagrange's method (cached; a few seconds).

    Returns
    -------
    RigidSymbolicModel
        M, C, K, the input columns, the sensor rows and the control-point map.

    Examples
    --------
    >>> model = derive_rigid_matrices()
    >>> model.M[0, 4], model.K[4, 4]
    (m2*r_g_z, Kt_yy - g*m2*r_g_z)
    """
    p = _symbols()
    t = dynamicsymbols._t
    q = list(dynamicsymbols("p_x p_y p_z theta_x theta_y theta_z"))
    qd = [sympy.diff(x, t) for x in q]
    f, tau_x, tau_y, tau_z = dynamicsymbols("f tau_x tau_y tau_z")
    inputs = [f, tau_x, tau_y, tau_z]

    # plain symbols stand for q, q̇ while expressions are truncated to second order
    q_plain = sympy.symbols("q0:6", real=True)
    v_plain = sympy.symbols("v0:6", real=True)
    to_plain = {**dict(zip(qd, v_plain, strict=True))}
    to_plain_q = dict(zip(q, q_plain, strict=True))
    back = {**dict(zip(v_plain, qd, strict=True)), **dict(zip(q_plain, q, strict=True))}

    def truncated(expr: Any, order: int) -> Any:
        plain = sympy.expand(expr.xreplace(to_plain).xreplace(to_plain_q))
        poly = sympy.Poly(plain, *q_plain, *v_plain)
        kept = sum((coeff * sympy.prod([x**k for x, k in zip(poly.gens, mono, strict=True)])
                    for mono, coeff in poly.terms() if sum(mono) <= order), sympy.S.Zero)
        return sympy.sympify(kept).xreplace(back)

    # Step 1: frames and points. F: the fine stage, R = exp([θ]×) to second order.
    frame_n = ReferenceFrame("N")
    ground = Point("O")
    ground.set_vel(frame_n, 0)
    th = sympy.Matrix(q[3:])
    cross = sympy.Matrix([[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]])
    rot = sympy.eye(3) + cross + cross * cross / 2
    frame_f = ReferenceFrame("F")
    frame_f.orient_explicit(frame_n, rot)  # F.x, F.y, F.z are the columns of R in N
    spin = rot.diff(t) * rot.T
    omega = sympy.Matrix([spin[2, 1] - spin[1, 2], spin[0, 2] - spin[2, 0],
                          spin[1, 0] - spin[0, 1]]) / 2
    omega = omega.applyfunc(lambda e: truncated(e, 2))  # θ̇ + θ × θ̇ / 2
    frame_f.set_ang_vel(frame_n, sum((omega[i] * ax for i, ax in
                                      enumerate((frame_n.x, frame_n.y, frame_n.z))),
                                     sympy.S.Zero * frame_n.x))
    n_axes = (frame_n.x, frame_n.y, frame_n.z)
    cor = ground.locatenew("CoR", sum((q[i] * n_axes[i] for i in range(3)), 0 * frame_n.x))
    cor.set_vel(frame_n, sum((qd[i] * n_axes[i] for i in range(3)), 0 * frame_n.x))

    def body_vector(v: Any) -> Any:
        return v[0] * frame_f.x + v[1] * frame_f.y + v[2] * frame_f.z

    def space_vector(v: Any) -> Any:
        return v[0] * frame_n.x + v[1] * frame_n.y + v[2] * frame_n.z

    def on_stage(name: str, r: Any) -> Any:
        point = cor.locatenew(name, body_vector(r))
        point.v2pt_theory(cor, frame_n, frame_f)
        return point

    carrier = []
    for i, axis in enumerate(_AXES):
        point = ground.locatenew(f"P_{axis}", q[i] * n_axes[i])
        point.set_vel(frame_n, qd[i] * n_axes[i])
        carrier.append(Particle(f"m1_{axis}", point, p[f"m1_{axis}"]))
    cog = on_stage("G", _vec(p, "r_g"))
    j = _tensor(p, "J")
    stage = RigidBody("stage", cog, frame_f, p["m2"],
                      (inertia(frame_f, j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[1, 2], j[0, 2]),
                       cog))
    stage.potential_energy = p["m2"] * p["g"] * cog.pos_from(ground).dot(frame_n.z)

    # Step 2: the Lagrangian to second order, springs in the potential, dampers and
    # inputs as forces.
    pos, rot_q = sympy.Matrix(q[:3]), sympy.Matrix(q[3:])
    springs = ((pos.T * sympy.diag(*_vec(p, "K1")) * pos)[0]
               + (rot_q.T * _tensor(p, "Kt") * rot_q)[0]) / 2
    lagrangian = truncated(Lagrangian(frame_n, *carrier, stage) - springs, 2)
    act = on_stage("A", _vec(p, "a"))
    damp_t = _tensor(p, "Ct") * sympy.Matrix(qd[3:])
    forces = [(carrier[i].point, -p[f"C1_{a}"] * qd[i] * n_axes[i])
              for i, a in enumerate(_AXES)]
    forces += [(frame_f, -space_vector(damp_t)),
               (act, f * body_vector(_vec(p, "u"))),
               (frame_f, tau_x * frame_n.x + tau_y * frame_n.y + tau_z * frame_n.z)]
    method = LagrangesMethod(lagrangian, q, forcelist=forces, frame=frame_n)
    method.form_lagranges_equations()

    # Step 3: linearize about rest, M_full [q̇; q̈] = A [q; q̇] + B_full r.
    linearizer = method.to_linearizer(q_ind=q, qd_ind=qd)
    qdd = [sympy.diff(x, t, 2) for x in q]
    rest = {**dict.fromkeys(q, 0), **dict.fromkeys(qd, 0), **dict.fromkeys(qdd, 0),
            **dict.fromkeys(inputs, 0)}
    m_full, a_full, b_full = linearizer.linearize(op_point=rest, A_and_B=False)
    order = [list(linearizer.r).index(ui) for ui in inputs]
    gen_input = b_full[6:, :].extract(list(range(6)), order)

    # Step 4: outputs as Jacobians at rest.
    zero_q = dict.fromkeys(q, 0)
    sensor = on_stage("C", _vec(p, "c")).pos_from(ground).to_matrix(frame_n)
    reading = (_vec(p, "n").T * sensor)[0]
    vee = sympy.Matrix([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]) / 2
    angle = (_vec(p, "n").T * vee)[0]
    point = on_stage("R_c", _vec(p, "r_c")).pos_from(ground).to_matrix(frame_n)
    pose = sympy.Matrix.vstack(point, vee)

    def frozen(matrix: Any) -> Any:
        return sympy.ImmutableMatrix(sympy.expand(matrix))

    return RigidSymbolicModel(
        M=frozen(m_full[6:, 6:]),
        C=frozen(-a_full[6:, 6:]),
        K=frozen(-a_full[6:, :6]),
        actuator_column=frozen(gen_input[:, 0]),
        torque_columns=frozen(gen_input[:, 1:]),
        sensor_row=frozen(sympy.Matrix([reading]).jacobian(q).subs(zero_q)),
        angle_row=frozen(sympy.Matrix([angle]).jacobian(q).subs(zero_q)),
        control_map=frozen(pose.jacobian(q).subs(zero_q)),
        symbols=MappingProxyType(p),
    )


@lru_cache(maxsize=1)
def _functions() -> dict[str, Callable[..., Any]]:
    model = derive_rigid_matrices()
    names = sorted(model.symbols)
    args = [model.symbols[n] for n in names]
    out = {}
    for key in ("M", "C", "K", "actuator_column", "sensor_row", "angle_row", "control_map"):
        out[key] = cast(Callable[..., Any],
                        sympy.lambdify(args, getattr(model, key), modules="numpy"))
    return out


def _values(stage: RigidStage) -> dict[str, float]:
    v: dict[str, float] = {"m2": stage.mass_kg, "g": stage.g}
    for i, a in enumerate(_AXES):
        v[f"m1_{a}"] = float(stage.carrier_mass_kg[i])
        v[f"K1_{a}"] = float(stage.carrier_stiffness_n_per_m[i])
        v[f"C1_{a}"] = float(stage.carrier_damping_n_s_per_m[i])
        v[f"r_g_{a}"] = float(stage.cog_m[i])
        v[f"r_c_{a}"] = float(stage.control_point_m[i])
        v[f"a_{a}"] = v[f"u_{a}"] = v[f"c_{a}"] = v[f"n_{a}"] = 0.0
    for key, tensor in (("J", stage.inertia_kg_m2), ("Kt", stage.rotation_stiffness_nm_per_rad),
                        ("Ct", stage.rotation_damping_nm_s_per_rad)):
        for pair in _PAIRS:
            v[f"{key}_{pair}"] = float(tensor[_AXES.index(pair[0]), _AXES.index(pair[1])])
    return v


def numeric_rigid_matrices(stage: RigidStage) -> tuple[FloatArray, ...]:
    """The derived M, C, K, B, C_s and control-point map evaluated for one stage.

    Parameters
    ----------
    stage : RigidStage
        The stage, SI units.

    Returns
    -------
    tuple of numpy.ndarray
        ``(M, C, K, B, C_s, T_c)`` of shapes 6×6, 6×6, 6×6, 6×N, M×6, 6×6, in the layout of
        :mod:`stagedecouple.model.rigid_body`.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> m, c, k, b, cs, tc = numeric_rigid_matrices(example_stage())
    >>> b.shape, cs.shape
    ((6, 8), (6, 6))
    """
    fn = _functions()
    base = _values(stage)
    names = sorted(base)

    def call(key: str, **extra: float) -> FloatArray:
        v = {**base, **extra}
        return np.array(fn[key](*(v[n] for n in names)), dtype=np.float64)

    def spread(key: str, vec: FloatArray) -> dict[str, float]:
        return {f"{key}_{a}": float(vec[i]) for i, a in enumerate(_AXES)}

    columns = [call("actuator_column", **spread("a", act.position_m),
                    **spread("u", act.direction))[:, 0] for act in stage.actuators]
    rows = []
    for s in stage.sensors:
        key = "angle_row" if s.kind == "rotation" else "sensor_row"
        rows.append(call(key, **spread("c", s.position_m), **spread("n", s.direction))[0])
    return (call("M"), call("C"), call("K"), np.stack(columns, -1), np.stack(rows, 0),
            call("control_map"))

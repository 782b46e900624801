"""The whole stage of Fig. 1: a 6-DOF rigid body on the gravity canceller (issue 23).

Coordinates and conventions (docs/six_dof.md writes them out):

* the inertial frame has x, y horizontal and z up; gravity is ``−g e_z``;
* ``q = [p; θ]``: ``p`` the translation of the CoR (the carrier: planar air bearing and
  air gyro, masses ``m₁ = diag(m₁ₓ, m₁ᵧ, m₁_z)``, springs ``K₁`` and dampers ``C₁`` to
  ground, all diagonal), ``θ`` the small **rotation vector** of the fine stage about the
  CoR (exponential coordinates, ``R = exp([θ]×)``, right-handed: ``θ_y > 0`` moves points
  above the CoR in +x, as in the 2-DOF model);
* every position (CoG ``r_g``, actuators ``a_i``, sensors ``c_j``, the control point
  ``r_c``) is measured from the CoR in the stage at rest; a body point ``r`` moves by
  ``p + θ × r = p − [r]× θ``;
* the static gravity torque of a lateral CoG offset is held by the canceller as a
  constant generalized force in these coordinates, so it adds no stiffness.

Linearized about rest, ``M q̈ + C q̇ + K q = B u``, ``y = C_s q``, with ``S = [r_g]×``::

    M = [[m₁ + m₂ I, −m₂ S], [m₂ S, J_g − m₂ S²]]
    K = blkdiag(K₁, K_θ + K_grav),  K_grav = m₂ g (sym(e_z r_gᵀ) − r_g,z I)
    C = blkdiag(C₁, C_θ)
    B = [u_i; a_i × u_i]                 (one column an actuator, 6 × N)
    C_s rows [n_jᵀ, (c_j × n_j)ᵀ]        (an angle sensor [0, n_jᵀ])

``K_grav`` is the Hessian of ``m₂ g e_z·R r_g`` at rest for the rotation vector; Euler
angles would add the skew part of their second-order term, which a lateral CoG offset
(``r_g × e_z ≠ 0``) turns into a different stiffness. The 2-DOF check: ``r_g = L_g2 e_z``
gives ``K_grav,yy = −M_x2 g L_g2``, the ``K_y − M_x2 g L_g2`` of eq. (7).

The pose of the sensors is ``C_s⁺ y`` (rank 6 required); the controlled pose is that of
the control point, ``[I, −[r_c]×; 0, I] q``. Every matrix function takes arrays with
optional leading batch axes. :mod:`stagedecouple.model.rigid_derivation` derives the same
matrices with :mod:`sympy.physics.mechanics`, and the tests check one against the other.

Examples
--------
>>> st = RigidStage(mass_kg=5.3, cog_m=(0.0, 0.0, -0.051), inertia_kg_m2=(0.1, 0.1, 0.15),
...                 carrier_mass_kg=(0.077,) * 3, carrier_stiffness_n_per_m=(1.1e4, 1.1e4, 2e5),
...                 carrier_damping_n_s_per_m=(430.0, 430.0, 2e3),
...                 rotation_stiffness_nm_per_rad=(1200.0, 1200.0, 900.0),
...                 rotation_damping_nm_s_per_rad=(1.6, 1.6, 1.2),
...                 actuators=box_actuators(), sensors=box_sensors())
>>> round(float(st.stiffness()[4, 4]), 2)            # K_y − M_x2 g L_g2
1202.65
>>> st.plant().B.shape, signal_names(st.axes)[3:]
((12, 8), ('theta_x', 'theta_y', 'theta_z'))
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.protocol import Signal, signal_names

__all__ = [
    "AXES",
    "COORDINATES",
    "STANDARD_GRAVITY",
    "WRENCH",
    "Actuator",
    "RigidStage",
    "Sensor",
    "actuator_matrix",
    "box_actuators",
    "box_sensors",
    "control_point_map",
    "describe_direction",
    "describe_subspace",
    "gravity_stiffness",
    "mass_matrix",
    "pose_from_sensors",
    "sensor_matrix",
    "skew",
]

STANDARD_GRAVITY = 9.80665
"""m/s², the default ``g``."""

COORDINATES = ("p_x", "p_y", "p_z", "theta_x", "theta_y", "theta_z")
"""The generalized coordinates q: the CoR's translation (m) and the rotation vector (rad)."""

AXES = (
    Signal("x", "m", "x of the control point"),
    Signal("y", "m", "y of the control point"),
    Signal("z", "m", "z of the control point"),
    Signal("theta_x", "rad", "roll about x"),
    Signal("theta_y", "rad", "pitch about y"),
    Signal("theta_z", "rad", "yaw about z"),
)
"""The task axes: the pose of the control point."""

WRENCH = (
    Signal("f_x", "N", "virtual force along x"),
    Signal("f_y", "N", "virtual force along y"),
    Signal("f_z", "N", "virtual force along z"),
    Signal("tau_x", "N·m", "virtual torque about x"),
    Signal("tau_y", "N·m", "virtual torque about y"),
    Signal("tau_z", "N·m", "virtual torque about z"),
)
"""The virtual wrench a drive distributes, one entry a task axis."""

SensorKind = Literal["translation", "rotation"]


def skew(r: ArrayLike) -> FloatArray:
    """The cross-product matrix ``[r]×`` (``[r]× v = r × v``) of vectors ``[..., 3]``.

    Parameters
    ----------
    r : array_like, shape (..., 3)
        Vectors, any unit (m for positions).

    Examples
    --------
    >>> skew([0.0, 0.0, 1.0]) @ np.array([1.0, 0.0, 0.0])     # e_z × e_x = e_y
    array([0., 1., 0.])
    """
    v = np.asarray(r, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1),
                     np.stack([-y, x, z], -1)], -2)


def mass_matrix(carrier_mass_kg: ArrayLike, mass_kg: ArrayLike, cog_m: ArrayLike,
                inertia_kg_m2: ArrayLike) -> FloatArray:
    """``M = [[m₁ + m₂I, −m₂S], [m₂S, J_g − m₂S²]]``, ``S = [r_g]×``, shape ``[..., 6, 6]``.

    Parameters
    ----------
    carrier_mass_kg : array_like, shape (..., 3)
        The carrier's masses m₁ along x, y, z, kg.
    mass_kg : array_like, shape (...)
        The fine stage's mass m₂, kg.
    cog_m : array_like, shape (..., 3)
        The fine stage's CoG r_g from the CoR, m.
    inertia_kg_m2 : array_like, shape (..., 3, 3)
        The fine stage's inertia tensor J_g about its CoG, kg·m².

    Examples
    --------
    >>> m = mass_matrix([0.077] * 3, 5.3, [0.0, 0.0, -0.051], np.diag([0.1, 0.1, 0.15]))
    >>> round(float(m[0, 4]), 4), round(float(m[4, 4]), 5)      # M_x2 L_g2, J_y + M_x2 L_g2²
    (-0.2703, 0.11379)
    """
    m1 = np.asarray(carrier_mass_kg, dtype=float)
    m2 = np.asarray(mass_kg, dtype=float)[..., None, None]
    s = skew(cog_m)
    j = np.asarray(inertia_kg_m2, dtype=float)
    batch = np.broadcast_shapes(m1.shape[:-1], m2.shape[:-2], s.shape[:-2], j.shape[:-2])
    out = np.zeros((*batch, 6, 6))
    out[..., :3, :3] = m1[..., :, None] * np.eye(3) + m2 * np.eye(3)
    out[..., :3, 3:] = -m2 * s
    out[..., 3:, :3] = m2 * s
    out[..., 3:, 3:] = j - m2 * (s @ s)
    return out


def gravity_stiffness(mass_kg: ArrayLike, cog_m: ArrayLike, g: ArrayLike = STANDARD_GRAVITY
                      ) -> FloatArray:
    """The pendulum term ``K_grav = m₂ g (sym(e_z r_gᵀ) − r_g,z I)``, shape ``[..., 3, 3]``.

    The Hessian at rest of the fine stage's potential ``m₂ g e_z·exp([θ]×) r_g`` in the
    rotation vector θ (see the module docstring for why the convention matters).

    Parameters
    ----------
    mass_kg : array_like, shape (...)
        The fine stage's mass m₂, kg.
    cog_m : array_like, shape (..., 3)
        Its CoG r_g from the CoR, m.
    g : array_like, optional
        Gravitational acceleration, m/s².

    Examples
    --------
    >>> k = gravity_stiffness(5.3, [0.0, 0.0, -0.051])
    >>> round(float(k[1, 1]), 4)            # −M_x2 g L_g2
    2.6507
    """
    r = np.asarray(cog_m, dtype=float)
    scale = (np.asarray(mass_kg, dtype=float) * np.asarray(g, dtype=float))[..., None, None]
    ez_r = np.zeros((*r.shape[:-1], 3, 3))
    ez_r[..., 2, :] = r
    sym = 0.5 * (ez_r + np.swapaxes(ez_r, -1, -2))
    return np.asarray(scale * (sym - r[..., 2, None, None] * np.eye(3)), dtype=float)


def actuator_matrix(positions_m: ArrayLike, directions: ArrayLike) -> FloatArray:
    """``B = [u_i; a_i × u_i]``: generalized forces of unit actuator forces, ``[..., 6, N]``.

    Parameters
    ----------
    positions_m : array_like, shape (..., N, 3)
        Where each actuator acts, m from the CoR.
    directions : array_like, shape (..., N, 3)
        Its unit force direction (dimensionless).

    Examples
    --------
    >>> actuator_matrix([[0.0, 0.0, 0.021]], [[1.0, 0.0, 0.0]])[:, 0]   # (1, L_fx) in x, θ_y
    array([1.   , 0.   , 0.   , 0.   , 0.021, 0.   ])
    """
    a = np.asarray(positions_m, dtype=float)
    u = np.asarray(directions, dtype=float)
    return np.swapaxes(np.concatenate([u + 0.0 * a, np.cross(a, u)], -1), -1, -2)


def sensor_matrix(positions_m: ArrayLike, directions: ArrayLike, rotation: ArrayLike
                  ) -> FloatArray:
    """Sensor rows ``[n_jᵀ, (c_j × n_j)ᵀ]`` (an angle sensor ``[0, n_jᵀ]``), ``[..., M, 6]``.

    Parameters
    ----------
    positions_m : array_like, shape (..., M, 3)
        Where each sensor measures, m from the CoR (ignored for angle sensors).
    directions : array_like, shape (..., M, 3)
        The unit direction it measures along (or about, for an angle sensor).
    rotation : array_like of bool, shape (M,)
        Which sensors measure an angle.

    Examples
    --------
    >>> sensor_matrix([[0.0, 0.0, -0.028]], [[1.0, 0.0, 0.0]], [False])   # x_m = x + L_m θ_y
    array([[ 1.   ,  0.   ,  0.   ,  0.   , -0.028,  0.   ]])
    """
    c = np.asarray(positions_m, dtype=float)
    n = np.asarray(directions, dtype=float) + 0.0 * c
    is_angle = np.asarray(rotation, dtype=bool)[:, None]
    return np.concatenate([np.where(is_angle, 0.0, n),
                           np.where(is_angle, n, np.cross(c, n))], -1)


def control_point_map(point_m: ArrayLike) -> FloatArray:
    """``[I, −[r_c]×; 0, I]``: q to the pose (translation, rotation) of the point ``r_c``.

    Parameters
    ----------
    point_m : array_like, shape (..., 3)
        The control point from the CoR, m.

    Examples
    --------
    >>> float(control_point_map([0.0, 0.0, -0.028])[0, 4])     # x_m = x_g1 + L_m θ_y
    -0.028
    """
    r = np.asarray(point_m, dtype=float)
    out = np.zeros((*r.shape[:-1], 6, 6))
    out[..., :, :] = np.eye(6)
    out[..., :3, 3:] = -skew(r)
    return out


def describe_direction(vector: ArrayLike, names: Sequence[str] = COORDINATES) -> str:
    """A direction in words, its largest components first: ``"0.707 p_x + 0.707 theta_z"``.

    Parameters
    ----------
    vector : array_like, shape (6,)
        The direction (any scale; components below 1e-9 of the largest are left out).
    names : sequence of str, optional
        One name a component.

    Examples
    --------
    >>> describe_direction([0.0, 0.0, 0.0, 0.0, 0.0, -2.0])
    'theta_z'
    >>> describe_direction([1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    '0.707 p_x + 0.707 theta_z'
    """
    v = np.asarray(vector, dtype=float)
    v = v / np.abs(v).max()
    k = int(np.argmax(np.abs(v)))
    v = v * np.sign(v[k]) / np.linalg.norm(v)
    order = [int(i) for i in np.argsort(-np.abs(v)) if abs(v[i]) > 1e-9]
    if len(order) == 1:
        return str(names[order[0]])
    parts = [f"{abs(v[i]):.3g} {names[i]}" for i in order]
    signs = ["-" if v[i] < 0 else "+" for i in order]
    text = ("-" if signs[0] == "-" else "") + parts[0]
    for sign, part in zip(signs[1:], parts[1:], strict=True):
        text += f" {sign} {part}"
    return text


def describe_subspace(basis: ArrayLike, names: Sequence[str] = COORDINATES) -> str:
    """A subspace in words: the axes it contains whole, else its first direction.

    Parameters
    ----------
    basis : array_like, shape (6, k)
        Orthonormal columns spanning it.
    names : sequence of str, optional
        One name a coordinate.

    Examples
    --------
    >>> describe_subspace(np.eye(6)[:, [2, 3]], ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z"))
    'f_z and tau_x'
    """
    b = np.asarray(basis, dtype=float)
    inside = [i for i in range(b.shape[0]) if np.linalg.norm(b[i]) > 1.0 - 1e-9]
    parts = [str(names[i]) for i in inside]
    if len(inside) < b.shape[1]:  # the rest: a direction orthogonal to the whole axes
        rest = b.copy()
        rest[inside] = 0.0
        u, _, _ = np.linalg.svd(rest, full_matrices=False)
        parts.append(describe_direction(u[:, 0], names))
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def pose_from_sensors(rows: ArrayLike, names: Sequence[str] = ()) -> FloatArray:
    """``C_s⁺``: the generalized coordinates q from the sensor readings, ``[..., 6, M]``.

    Parameters
    ----------
    rows : array_like, shape (..., M, 6)
        The sensor matrix (:func:`sensor_matrix`).
    names : sequence of str, optional
        The sensors' names, for the error message.

    Raises
    ------
    InputError
        Fewer than six independent sensor rows; the message names the unobservable
        direction of q.

    Examples
    --------
    >>> pose_from_sensors(np.eye(6)).shape
    (6, 6)
    >>> pose_from_sensors(np.eye(6)[:5])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: the sensors see only 5 of the 6 degrees of freedom: theta_z ...
    """
    c = np.asarray(rows, dtype=float)
    flat = c.reshape(-1, *c.shape[-2:])
    for one in flat:
        _, sv, vt = np.linalg.svd(one)
        rank = int(np.sum(sv > 1e-9 * max(float(sv.max(initial=0.0)), 1e-300)))
        if rank < 6:
            which = f" ({', '.join(names)})" if names else ""
            lost = describe_subspace(vt[rank:].T)
            raise InputError(
                f"the sensors{which} see only {rank} of the 6 degrees of freedom: "
                f"{lost} {'is' if rank == 5 else 'are'} unobservable")
    return np.asarray(np.linalg.pinv(c), dtype=float)


def _vector(value: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,):
        raise InputError(f"{what} must be 3 numbers (x, y, z), got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what} must be finite, got {v.tolist()}")
    return _frozen(v)


def _frozen(v: FloatArray) -> FloatArray:
    out = np.array(v, dtype=float)
    out.setflags(write=False)
    return out


def _tensor(value: ArrayLike, what: str) -> FloatArray:
    """3 values (a diagonal) or a symmetric 3×3 list, as a read-only 3×3 array."""
    v = np.asarray(value, dtype=float)
    if v.shape == (3,):
        v = np.diag(v)
    if v.shape != (3, 3):
        raise InputError(f"{what} must be 3 values or a 3×3 list, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what} must be finite")
    if not np.allclose(v, v.T, rtol=1e-12, atol=1e-15 * float(np.abs(v).max(initial=0.0))):
        raise InputError(f"{what} must be symmetric, got {v.tolist()}")
    return _frozen(0.5 * (v + v.T))


def _unit(direction: ArrayLike, what: str) -> FloatArray:
    d = _vector(direction, what)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        raise InputError(f"{what} must not be zero")
    return _frozen(d / norm)


@dataclass(frozen=True, eq=False, init=False, repr=False)
class Actuator(Signal):
    """One actuator: a force (N) along ``direction`` at ``position_m`` of the fine stage.

    A :class:`~stagedecouple.model.protocol.Signal` (its name, unit ``"N"``) with its place.

    Parameters
    ----------
    name : str
        The signal name of its force.
    position_m : array_like, shape (3,)
        Where it acts, m from the CoR.
    direction : array_like, shape (3,)
        Its force direction (normalized here; dimensionless).

    Attributes
    ----------
    unit : str
        ``"N"``.
    description : str
        ``"actuator force"``.

    Examples
    --------
    >>> a = Actuator("x1", (0.0, 0.06, 0.021), (2.0, 0.0, 0.0))
    >>> a.direction, a.unit
    (array([1., 0., 0.]), 'N')
    """

    position_m: FloatArray = field(default_factory=lambda: _frozen(np.zeros(3)))
    direction: FloatArray = field(default_factory=lambda: _frozen(np.eye(3)[0]))

    def __init__(self, name: str, position_m: ArrayLike, direction: ArrayLike) -> None:
        if not isinstance(name, str) or not name:
            raise InputError(f"an actuator needs a name, got {name!r}")
        put = object.__setattr__
        put(self, "name", name)
        put(self, "unit", "N")
        put(self, "description", "actuator force")
        put(self, "position_m", _vector(position_m, f"actuator {name} position_m"))
        put(self, "direction", _unit(direction, f"actuator {name} direction"))

    def __repr__(self) -> str:
        return (f"Actuator({self.name!r}, {self.position_m.tolist()}, "
                f"{self.direction.tolist()})")


@dataclass(frozen=True, eq=False, init=False, repr=False)
class Sensor(Signal):
    """One sensor: a displacement (m) along ``direction`` at ``position_m``, or an angle (rad).

    A :class:`~stagedecouple.model.protocol.Signal` (its name, unit ``"m"`` or ``"rad"``)
    with its place.

    Parameters
    ----------
    name : str
        The signal name of its reading.
    position_m : array_like, shape (3,)
        Where it measures, m from the CoR (unused by an angle sensor).
    direction : array_like, shape (3,)
        The direction it measures along, or the axis of an angle (normalized here).
    kind : {"translation", "rotation"}
        A displacement sensor or an angle sensor.

    Attributes
    ----------
    unit : str
        ``"m"`` or ``"rad"``.
    description : str
        ``"translation sensor"`` or ``"rotation sensor"``.

    Examples
    --------
    >>> Sensor("pitch", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "rotation").unit
    'rad'
    """

    position_m: FloatArray = field(default_factory=lambda: _frozen(np.zeros(3)))
    direction: FloatArray = field(default_factory=lambda: _frozen(np.eye(3)[0]))
    kind: SensorKind = "translation"

    def __init__(self, name: str, position_m: ArrayLike, direction: ArrayLike,
                 kind: SensorKind = "translation") -> None:
        if not isinstance(name, str) or not name:
            raise InputError(f"a sensor needs a name, got {name!r}")
        if kind not in ("translation", "rotation"):
            raise InputError(f"sensor {name} kind must be 'translation' or 'rotation', "
                             f"got {kind!r}")
        put = object.__setattr__
        put(self, "name", name)
        put(self, "unit", "m" if kind == "translation" else "rad")
        put(self, "description", f"{kind} sensor")
        put(self, "kind", kind)
        put(self, "position_m", _vector(position_m, f"sensor {name} position_m"))
        put(self, "direction", _unit(direction, f"sensor {name} direction"))

    def __repr__(self) -> str:
        return (f"Sensor({self.name!r}, {self.position_m.tolist()}, "
                f"{self.direction.tolist()}, {self.kind!r})")


def _unique(names: Sequence[str], what: str) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise InputError(f"two {what}s are named {n!r}; names must be unique")
        seen.add(n)


def _positive_definite(matrix: FloatArray, what: str, strict: bool = True) -> None:
    low = float(np.linalg.eigvalsh(matrix).min())
    scale = float(np.abs(matrix).max(initial=0.0))
    if (low <= 0.0) if strict else (low < -1e-12 * scale):
        need = "positive definite" if strict else "positive semi-definite"
        raise InputError(f"{what} must be {need} (smallest eigenvalue {low:.6g})")


@dataclass(frozen=True, eq=False, init=False, repr=False)
class RigidStage:
    """A 6-DOF stage of the Fig. 1 kind, SI units; implements :class:`StageModel`.

    Parameters
    ----------
    mass_kg : float
        The fine stage's mass m₂, kg.
    cog_m : array_like, shape (3,)
        Its CoG r_g from the CoR, m.
    inertia_kg_m2 : array_like, shape (3,) or (3, 3)
        Its inertia J_g about the CoG, kg·m²: the principal values or the symmetric tensor.
    carrier_mass_kg : array_like, shape (3,)
        The carrier's masses m₁ along x, y, z, kg.
    carrier_stiffness_n_per_m : array_like, shape (3,)
        Its springs K₁ to ground, N/m.
    carrier_damping_n_s_per_m : array_like, shape (3,)
        Its dampers C₁ to ground, N·s/m.
    rotation_stiffness_nm_per_rad : array_like, shape (3,) or (3, 3)
        The rotational springs K_θ about the CoR (gravity not included), N·m/rad.
    rotation_damping_nm_s_per_rad : array_like, shape (3,) or (3, 3)
        The rotational dampers C_θ about the CoR, N·m·s/rad.
    actuators : sequence of Actuator
        The actuators (at least six, spanning every wrench).
    sensors : sequence of Sensor
        The sensors (at least six, seeing every degree of freedom).
    control_point_m : array_like, shape (3,), optional
        The point whose pose the loop controls, m from the CoR (default the CoR).
    g : float, optional
        Gravitational acceleration, m/s².

    Raises
    ------
    InputError
        A value of the wrong shape, not finite, a mass, inertia or carrier stiffness
        that is not positive, a damping that is negative, a statically unstable rotation
        (``K_θ + K_grav`` not positive definite), repeated names, or actuators that cannot
        produce some wrench (the message names it). Sensors that do not see every degree
        of freedom are refused by :meth:`pose_map`.
    """

    mass_kg: float
    cog_m: FloatArray
    inertia_kg_m2: FloatArray
    carrier_mass_kg: FloatArray
    carrier_stiffness_n_per_m: FloatArray
    carrier_damping_n_s_per_m: FloatArray
    rotation_stiffness_nm_per_rad: FloatArray
    rotation_damping_nm_s_per_rad: FloatArray
    actuators: tuple[Actuator, ...]
    sensors: tuple[Sensor, ...]
    control_point_m: FloatArray
    g: float

    def __init__(self, *, mass_kg: float, cog_m: ArrayLike, inertia_kg_m2: ArrayLike,
                 carrier_mass_kg: ArrayLike, carrier_stiffness_n_per_m: ArrayLike,
                 carrier_damping_n_s_per_m: ArrayLike, rotation_stiffness_nm_per_rad: ArrayLike,
                 rotation_damping_nm_s_per_rad: ArrayLike, actuators: Sequence[Actuator],
                 sensors: Sequence[Sensor], control_point_m: ArrayLike = (0.0, 0.0, 0.0),
                 g: float = STANDARD_GRAVITY) -> None:
        put = object.__setattr__
        for name, value in (("mass_kg", mass_kg), ("g", g)):
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise InputError(f"{name} must be a finite number, got {value!r}")
            put(self, name, float(value))
        if self.mass_kg <= 0.0:
            raise InputError(f"mass_kg must be positive, got {self.mass_kg!r}")
        if self.g < 0.0:
            raise InputError(f"g must not be negative, got {self.g!r}")
        put(self, "cog_m", _vector(cog_m, "cog_m"))
        put(self, "control_point_m", _vector(control_point_m, "control_point_m"))
        for name, raw, positive in (
                ("carrier_mass_kg", carrier_mass_kg, True),
                ("carrier_stiffness_n_per_m", carrier_stiffness_n_per_m, True),
                ("carrier_damping_n_s_per_m", carrier_damping_n_s_per_m, False)):
            v = _vector(raw, name)
            if (np.any(v <= 0.0) if positive else np.any(v < 0.0)):
                bad = float(v[v <= 0.0][0] if positive else v[v < 0.0][0])
                need = "positive" if positive else "not negative"
                raise InputError(f"{name} must be {need}, got {bad!r}")
            put(self, name, v)
        for name, raw, strict in (
                ("inertia_kg_m2", inertia_kg_m2, True),
                ("rotation_stiffness_nm_per_rad", rotation_stiffness_nm_per_rad, False),
                ("rotation_damping_nm_s_per_rad", rotation_damping_nm_s_per_rad, False)):
            t = _tensor(raw, name)
            _positive_definite(t, name, strict)
            put(self, name, t)
        net = self.rotation_stiffness_nm_per_rad + self.gravity_stiffness()
        if float(np.linalg.eigvalsh(net).min()) <= 0.0:
            raise InputError(
                f"the rotation is statically unstable: K_θ + K_grav has eigenvalue "
                f"{float(np.linalg.eigvalsh(net).min()):.6g} N·m/rad <= 0 (the CoG, cog_m = "
                f"{self.cog_m.tolist()} m, is too high above the CoR for the rotational "
                f"stiffness)")
        for a in actuators:
            if not isinstance(a, Actuator):
                raise InputError(f"actuators must be Actuator objects, got {a!r}")
        for sensor in sensors:
            if not isinstance(sensor, Sensor):
                raise InputError(f"sensors must be Sensor objects, got {sensor!r}")
        put(self, "actuators", tuple(actuators))
        put(self, "sensors", tuple(sensors))
        _unique([a.name for a in self.actuators], "actuator")
        _unique([x.name for x in self.sensors], "sensor")
        b = self.input_matrix()
        rank = int(np.linalg.matrix_rank(b)) if b.shape[1] else 0
        if rank < 6:
            _, _, vt = np.linalg.svd(b.T if b.shape[1] else np.zeros((1, 6)))
            raise InputError(
                f"the {len(self.actuators)} actuators span only {rank} of the 6 wrench "
                f"directions: {describe_subspace(vt[rank:].T, signal_names(WRENCH))} cannot "
                f"be produced")

    def __repr__(self) -> str:
        return (f"RigidStage(mass_kg={self.mass_kg!r}, cog_m={self.cog_m.tolist()}, "
                f"{len(self.actuators)} actuators, {len(self.sensors)} sensors)")

    # --- matrices -------------------------------------------------------------------
    def mass(self) -> FloatArray:
        """M, ``[6, 6]``, kg and kg·m (see the module docstring)."""
        return mass_matrix(self.carrier_mass_kg, self.mass_kg, self.cog_m, self.inertia_kg_m2)

    def gravity_stiffness(self) -> FloatArray:
        """K_grav, ``[3, 3]``, N·m/rad."""
        return gravity_stiffness(self.mass_kg, self.cog_m, self.g)

    def stiffness(self) -> FloatArray:
        """K = blkdiag(K₁, K_θ + K_grav), ``[6, 6]``."""
        k = np.zeros((6, 6))
        k[:3, :3] = np.diag(self.carrier_stiffness_n_per_m)
        k[3:, 3:] = self.rotation_stiffness_nm_per_rad + self.gravity_stiffness()
        return k

    def damping(self) -> FloatArray:
        """C = blkdiag(C₁, C_θ), ``[6, 6]``."""
        c = np.zeros((6, 6))
        c[:3, :3] = np.diag(self.carrier_damping_n_s_per_m)
        c[3:, 3:] = self.rotation_damping_nm_s_per_rad
        return c

    def input_matrix(self) -> FloatArray:
        """B, ``[6, N]``: one column an actuator, ``[u_i; a_i × u_i]``."""
        if not self.actuators:
            return np.zeros((6, 0))
        return actuator_matrix([a.position_m for a in self.actuators],
                               [a.direction for a in self.actuators])

    def output_matrix(self) -> FloatArray:
        """C_s, ``[M, 6]``: one row a sensor."""
        if not self.sensors:
            return np.zeros((0, 6))
        return sensor_matrix([s.position_m for s in self.sensors],
                             [s.direction for s in self.sensors],
                             [s.kind == "rotation" for s in self.sensors])

    def control_map(self) -> FloatArray:
        """``[I, −[r_c]×; 0, I]``, ``[6, 6]``: q to the control point's pose."""
        return control_point_map(self.control_point_m)

    def dynamic_stiffness(self, s: ArrayLike) -> ComplexArray:
        """``M s² + C s + K`` at complex frequencies s (rad/s), ``[F, 6, 6]``.

        Parameters
        ----------
        s : array_like, shape (F,)
            Complex frequencies, rad/s.
        """
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))[:, None, None]
        return np.asarray(self.mass() * s_arr**2 + self.damping() * s_arr + self.stiffness())

    # --- the StageModel protocol ----------------------------------------------------
    @property
    def axes(self) -> tuple[Signal, ...]:
        """The task axes: x, y, z, theta_x, theta_y, theta_z of the control point."""
        return AXES

    @property
    def wrench(self) -> tuple[Signal, ...]:
        """The virtual wrench: f_x, f_y, f_z, tau_x, tau_y, tau_z."""
        return WRENCH

    def plant(self) -> StateSpace:
        """Actuator forces → sensor readings; states q then q̇ (12), continuous.

        ``A = [[0, I], [−M⁻¹K, −M⁻¹C]]``, ``B = [0; M⁻¹B]``, ``C = [C_s, 0]``, ``D = 0``.
        """
        m_inv = np.linalg.inv(self.mass())
        a = np.zeros((12, 12))
        a[:6, 6:] = np.eye(6)
        a[6:, :6] = -m_inv @ self.stiffness()
        a[6:, 6:] = -m_inv @ self.damping()
        n = len(self.actuators)
        b = np.zeros((12, n))
        b[6:] = m_inv @ self.input_matrix()
        c = np.zeros((len(self.sensors), 12))
        c[:, :6] = self.output_matrix()
        states = (*COORDINATES, *(f"d{q}" for q in COORDINATES))
        return StateSpace(a, b, c, np.zeros((len(self.sensors), n)), dt=None,
                          inputs=tuple(x.name for x in self.actuators),
                          outputs=tuple(x.name for x in self.sensors), states=states)

    def sensor_pose_map(self) -> FloatArray:
        """``C_s⁺``, ``[6, M]``: the generalized coordinates from the sensors."""
        return pose_from_sensors(self.output_matrix(), [s.name for s in self.sensors])

    def pose_map(self) -> FloatArray:
        """``[I, −[r_c]×; 0, I] C_s⁺``, ``[6, M]``: the sensors to the control point's pose.

        Raises
        ------
        InputError
            The sensors see fewer than six degrees of freedom (the unobservable one named).
        """
        return np.asarray(self.control_map() @ self.sensor_pose_map(), dtype=float)

    def nominal_axes(self, nominal_model: Literal["suspended", "rigid"] = "suspended"
                     ) -> FloatArray:
        """``(inertia, damping, stiffness)`` of each task axis's SISO model, ``[6, 3]``.

        ``"suspended"``: translation j on ``(m₁ⱼ + m₂, C₁ⱼ, K₁ⱼ)``, rotation k on its
        high-frequency inertia (the k-th diagonal entry of ``M_θθ − M_θp M_pp⁻¹ M_pθ``) with
        ``(C_θ,kk, K_θ,kk + K_grav,kk)``; ``"rigid"``: ``(m₁ⱼ + m₂, 0, 0)`` and
        ``(J_g,kk, 0, 0)``. For the 2-DOF slice these are today's c1 and c2 models
        (``J_hf = J_y + M_x1 M_x2 / (M_x1 + M_x2) L_g2²``).

        Parameters
        ----------
        nominal_model : {"suspended", "rigid"}
            Which model the controllers are designed on.

        Examples
        --------
        >>> from stagedecouple.model.rigid_file import example_stage
        >>> example_stage().nominal_axes("rigid")[0].tolist()
        [5.377, 0.0, 0.0]
        """
        if nominal_model not in ("suspended", "rigid"):
            raise InputError(f"nominal model must be one of suspended, rigid, "
                             f"got {nominal_model!r}")
        out = np.zeros((6, 3))
        out[:3, 0] = self.carrier_mass_kg + self.mass_kg
        if nominal_model == "rigid":
            out[3:, 0] = np.diag(self.inertia_kg_m2)
            return out
        m = self.mass()
        schur = m[3:, 3:] - m[3:, :3] @ np.linalg.solve(m[:3, :3], m[:3, 3:])
        out[:3, 1] = self.carrier_damping_n_s_per_m
        out[:3, 2] = self.carrier_stiffness_n_per_m
        out[3:, 0] = np.diag(schur)
        out[3:, 1] = np.diag(self.rotation_damping_nm_s_per_rad)
        out[3:, 2] = np.diag(self.stiffness()[3:, 3:])
        return out

    def combined_cog(self) -> FloatArray:
        """``m₂ r_g / (m₁ⱼ + m₂)`` per force axis j, ``[3 (axis), 3]``: the exact HF points, m."""
        return np.asarray(self.mass_kg * self.cog_m[None, :]
                          / (self.carrier_mass_kg + self.mass_kg)[:, None], dtype=float)


def box_actuators(*, x_heights_m: tuple[float, float] = (0.021, -0.078),
                  y_heights_m: tuple[float, float] = (0.021, -0.078),
                  arm_m: float = 0.06, z_corner_m: float = 0.08, z_height_m: float = 0.0,
                  ) -> tuple[Actuator, ...]:
    """The 8 actuators of the example stage: two x motors at two heights, two y motors at
    two heights, four z motors at the corners of a square.

    ``x1``, ``x2`` push along x at ``(0, ±arm_m, h)`` with the heights ``x_heights_m`` (the
    2-DOF pair L_fx1, L_fx2; the lever arm in y gives θ_z); ``y1``, ``y2`` push along y at
    ``(∓arm_m, 0, h)``; ``z1``…``z4`` push along z at ``(±z_corner_m, ±z_corner_m,
    z_height_m)``.

    Parameters
    ----------
    x_heights_m : tuple of float
        Heights of the two x motors above the CoR, m.
    y_heights_m : tuple of float
        Heights of the two y motors above the CoR, m.
    arm_m : float
        Lateral offset of the x and y motors, m.
    z_corner_m : float
        Half the side of the square of z motors, m.
    z_height_m : float
        Height of the z motors above the CoR, m.

    Examples
    --------
    >>> [a.name for a in box_actuators()]
    ['x1', 'x2', 'y1', 'y2', 'z1', 'z2', 'z3', 'z4']
    """
    ex, ey, ez = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    (hx1, hx2), (hy1, hy2) = x_heights_m, y_heights_m
    acts = [Actuator("x1", (0.0, arm_m, hx1), ex), Actuator("x2", (0.0, -arm_m, hx2), ex),
            Actuator("y1", (-arm_m, 0.0, hy1), ey), Actuator("y2", (arm_m, 0.0, hy2), ey)]
    corners = ((1, 1), (-1, 1), (-1, -1), (1, -1))
    acts += [Actuator(f"z{i + 1}", (sx * z_corner_m, sy * z_corner_m, z_height_m), ez)
             for i, (sx, sy) in enumerate(corners)]
    return tuple(acts)


def box_sensors(*, height_m: float = -0.028, spread_m: float = 0.05) -> tuple[Sensor, ...]:
    """The 6 sensors of the example stage: x at two y, y at one point, z at three corners.

    Parameters
    ----------
    height_m : float
        Height of the horizontal sensors above the CoR, m (the 2-DOF L_m).
    spread_m : float
        Their lever arm, m.

    Examples
    --------
    >>> [s.name for s in box_sensors()]
    ['x_a', 'x_b', 'y_a', 'z_a', 'z_b', 'z_c']
    """
    ex, ey, ez = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    d = spread_m
    return (
        Sensor("x_a", (0.0, d, height_m), ex),
        Sensor("x_b", (0.0, -d, height_m), ex),
        Sensor("y_a", (0.0, 0.0, height_m), ey),
        Sensor("z_a", (d, d, 0.0), ez),
        Sensor("z_b", (-d, d, 0.0), ez),
        Sensor("z_c", (0.0, -d, 0.0), ez),
    )

"""Drives of the 6-DOF stage as virtual points, and the thrust distribution that places them.

A virtual wrench ``[F; τ]`` applied at the point ``r`` of the fine stage is the
generalized force ``P(r) [F; τ]`` with ``P(r) = [[I, 0], [[r]×, I]]``. A drive is a
virtual point per force axis j, fixed or a function of frequency, ``r_j(s)``, and the
thrust distribution ``T(s)`` (wrench → the N actuator forces) is a right inverse with
``B T(s) = P(R(s))``, ``P(R) = [[I, 0], [L, I]]``, ``L[:, j] = r_j × e_j``:

* :class:`PointDrive` — a fixed point: the CoR (``"cor"``), the stage's CoG (``"cog"``,
  the paper's choice), the combined CoG ``m₂ r_g / (m₁ⱼ + m₂)`` per force axis
  (``"combined"``, the exact high-frequency point), or any ``(x, y, z)``;
* :class:`HybridPointDrive` — ``r_j(s) = r_low + f_h,j(s) (r_high − r_low)``, f_h the
  complementary high-pass of order 1–4 (:mod:`stagedecouple.drive.filters`), one cutoff or
  one per force axis, by default each axis's break frequency (where the CoR and CoG
  drives' force→rotation couplings cross). Three high-pass filters for any N (Fig. 7(d));
  Fig. 7(c) filters each actuator's two shares instead, with the same forces;
* :class:`ExactPointDrive` — ``r_j(s) = m₂ s² r_g / ((m₁ⱼ + m₂) s² + C₁ⱼ s + K₁ⱼ)``: every
  force→rotation entry vanishes. It is the hybrid of the CoR and the combined CoG blended
  by the suspension's own high-pass ``(m₁ⱼ + m₂) s² / ((m₁ⱼ + m₂) s² + C₁ⱼ s + K₁ⱼ)``.

Every drive is written the same way, ``r_j(s) = r_low,j + h_j(s) (r_high,j − r_low,j)``
with a scalar transfer function h_j per force axis (:meth:`PointDrive.blend`), so the
frequency responses and the state-space realization (:func:`distribution_system`) are one
code path. The minimum-norm right inverse (optionally weighted per actuator) puts no force
in the null space of B (the internal forces of N > 6 actuators, :func:`internal_forces`).

Examples
--------
>>> from stagedecouple.model.rigid_file import example_stage
>>> st = example_stage()
>>> r = task_response(st, HybridPointDrive(), [1.0, 10.0, 100.0])
>>> r.response.shape, r.outputs[4], r.inputs[0]
((6, 6, 3), 'theta_y', 'f_x')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.filters import (
    MAX_ORDER,
    complementary_denominator,
    highpass_numerator,
)
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace, realize
from stagedecouple.model.plant import break_frequency_of
from stagedecouple.model.protocol import signal_names
from stagedecouple.model.rigid_body import WRENCH, RigidStage, describe_direction

__all__ = [
    "POINT_NAMES",
    "Blend",
    "ExactPointDrive",
    "HybridPointDrive",
    "PointDrive",
    "PointLike",
    "TaskResponse",
    "actuator_response",
    "axis_point_matrix",
    "break_frequencies_hz",
    "distribution",
    "distribution_system",
    "internal_forces",
    "parse_point",
    "point_drive_from_dict",
    "point_matrix",
    "resolve_point",
    "right_inverse",
    "task_response",
    "task_responses",
]

POINT_NAMES = ("cor", "cog", "combined")
"""The named virtual points."""

PointLike = str | tuple[float, float, float]
"""A virtual point: ``"cor"``, ``"cog"``, ``"combined"`` or ``(x, y, z)`` in m from the CoR."""

_E = np.eye(3)


def point_matrix(point_m: ArrayLike) -> ComplexArray:
    """``P(r) = [[I, 0], [[r]×, I]]``: a wrench at ``r`` as a generalized force, ``[..., 6, 6]``.

    Parameters
    ----------
    point_m : array_like, shape (..., 3)
        The point r from the CoR, m (complex for a frequency-dependent point).

    Examples
    --------
    >>> float(point_matrix([0.0, 0.0, -0.051]).real[4, 0])   # f_x at the CoG: L_g2 f_x on θ_y
    -0.051
    """
    r = np.asarray(point_m, dtype=complex)
    return axis_point_matrix(np.broadcast_to(r[..., None, :], (*r.shape[:-1], 3, 3)))


def axis_point_matrix(points_m: ArrayLike) -> ComplexArray:
    """``P(R) = [[I, 0], [L, I]]``, ``L[:, j] = r_j × e_j``: one point per force axis.

    Parameters
    ----------
    points_m : array_like, shape (..., 3, 3)
        ``points_m[..., j, :]`` is the point r_j (m from the CoR) of the force along axis j.

    Examples
    --------
    >>> pts = np.zeros((3, 3)); pts[0] = [0.0, 0.0, 0.021]
    >>> axis_point_matrix(pts).real[3:, :3]
    array([[0.   , 0.   , 0.   ],
           [0.021, 0.   , 0.   ],
           [0.   , 0.   , 0.   ]])
    """
    r = np.asarray(points_m, dtype=complex)
    out = np.zeros((*r.shape[:-2], 6, 6), dtype=complex)
    out[..., :, :] = np.eye(6)
    out[..., 3:, :3] = np.swapaxes(np.cross(r, _E), -1, -2)  # column j: r_j × e_j
    return out


def _weights(n: int, weights: ArrayLike | None) -> FloatArray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,):
        raise InputError(f"weights must be one positive number per actuator ({n}), "
                         f"got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise InputError(f"weights must be positive and finite, got {w.tolist()}")
    return w


def right_inverse(input_matrix: ArrayLike, weights: ArrayLike | None = None) -> FloatArray:
    """The minimum-norm right inverse ``B⁺ = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹`` of B, ``[N, 6]``.

    It minimizes ``Σ w_i f_i²`` among the forces with ``B f = Q`` (a larger weight spares
    that actuator), so its forces have no component along the internal forces in the
    weighted inner product: ``Nᵀ W B⁺ = 0`` for the null space N of B.

    Parameters
    ----------
    input_matrix : array_like, shape (6, N)
        B of the stage (:meth:`RigidStage.input_matrix`).
    weights : array_like, shape (N,), optional
        Positive cost weights per actuator (dimensionless); all 1 by default.

    Raises
    ------
    InputError
        B has rank < 6; the message names the wrench no actuator combination produces.

    Examples
    --------
    >>> b = np.hstack([np.eye(6), np.eye(6)[:, :1]])           # x twice
    >>> right_inverse(b)[[0, 6], 0]                            # shared equally
    array([0.5, 0.5])
    """
    b = np.asarray(input_matrix, dtype=float)
    w = _weights(b.shape[1], weights)
    _, sv, _ = np.linalg.svd(b)
    if b.shape[1] < 6 or sv.min() <= 1e-12 * sv.max():
        _, _, vt = np.linalg.svd(b.T)
        raise InputError(f"the actuators cannot produce every wrench: "
                         f"{describe_direction(vt[-1], signal_names(WRENCH))} is out of reach")
    bw = b / w
    return np.asarray(bw.T @ np.linalg.inv(bw @ b.T), dtype=float)


def internal_forces(input_matrix: ArrayLike) -> FloatArray:
    """An orthonormal basis of the null space of B, ``[N, N − 6]``: the internal forces.

    Actuator forces along these columns push the actuators against each other and move
    nothing; the thrust distribution never excites them.

    Parameters
    ----------
    input_matrix : array_like, shape (6, N)
        B of the stage.

    Examples
    --------
    >>> b = np.hstack([np.eye(6), np.eye(6)[:, :1]])
    >>> np.round(internal_forces(b)[[0, 6], 0] * np.sqrt(2), 12) + 0.0
    array([ 1., -1.])
    """
    b = np.asarray(input_matrix, dtype=float)
    _, sv, vt = np.linalg.svd(b)
    rank = int(np.sum(sv > 1e-12 * sv.max()))
    basis = vt[rank:].T
    k = np.argmax(np.abs(basis), axis=0) if basis.size else np.zeros(0, dtype=int)
    signs = np.sign(basis[k, np.arange(basis.shape[1])]) if basis.size else np.ones(0)
    return np.asarray(basis * signs, dtype=float)


def resolve_point(stage: RigidStage, point: PointLike | ArrayLike) -> FloatArray:
    """A virtual point per force axis, ``[3 (axis), 3]`` in m from the CoR.

    ``"cor"`` is the origin, ``"cog"`` the stage's CoG r_g, ``"combined"`` the combined CoG
    ``m₂ r_g / (m₁ⱼ + m₂)`` of force axis j; a point ``(x, y, z)`` serves all three axes.

    Parameters
    ----------
    stage : RigidStage
        The stage whose CoG and masses the names stand for.
    point : str or array_like, shape (3,) or (3, 3)
        A name, one point, or one point per force axis (m).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> round(float(resolve_point(example_stage(), "combined")[0, 2]), 5)
    -0.05027
    """
    if isinstance(point, str):
        if point == "cor":
            return np.zeros((3, 3))
        if point == "cog":
            return np.tile(stage.cog_m, (3, 1))
        if point == "combined":
            return stage.combined_cog()
        raise InputError(f"unknown point {point!r}; choose cor, cog, combined or X,Y,Z (m)")
    r = np.asarray(point, dtype=float)
    if r.shape == (3,):
        r = np.tile(r, (3, 1))
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise InputError(f"a point must be 3 finite numbers x, y, z (m), got {np.shape(point)}")
    return r


def parse_point(text: str, what: str = "--point") -> PointLike:
    """A point typed by a user: ``cor``, ``cog``, ``combined`` or ``X,Y,Z`` (m).

    Parameters
    ----------
    text : str
        What the user typed.
    what : str, optional
        The option's name, for the error message.

    Examples
    --------
    >>> parse_point("0,0,-0.051"), parse_point("cog")
    ((0.0, 0.0, -0.051), 'cog')
    >>> parse_point("0,0,-51")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: --point 0,0,-51: -51 m is beyond ±1 m of the CoR (is it in \
mm? -0.051 m); X,Y,Z are in m
    """
    name = text.strip().lower()
    if name in POINT_NAMES:
        return name
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{what} must be cor, cog, combined or X,Y,Z in m, got {text!r}")
    from stagedecouple._checks import HEIGHT_LIMIT_M, height_doubt

    far = next((v for v in values if abs(v) > HEIGHT_LIMIT_M), None)
    if far is not None:
        hint = height_doubt(far) or "a fine stage is centimetres across"
        raise InputError(f"{what} {text}: {far:g} m is beyond ±{HEIGHT_LIMIT_M:g} m of the CoR "
                         f"({hint}); X,Y,Z are in m")
    return (values[0], values[1], values[2])


def _check_point(point: Any, what: str) -> PointLike:
    if isinstance(point, str):
        if point not in POINT_NAMES:
            raise InputError(f"{what} must be cor, cog, combined or [x, y, z] (m), got {point!r}")
        return point
    values = np.asarray(point, dtype=float) if not isinstance(point, bool) else np.zeros(0)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise InputError(f"{what} must be cor, cog, combined or [x, y, z] (m), got {point!r}")
    return (float(values[0]), float(values[1]), float(values[2]))


def break_frequencies_hz(stage: RigidStage) -> FloatArray:
    """Each force axis's break frequency, Hz: where the CoR and CoG drives' couplings cross.

    With the CoR drive the rotation answers force j through ``−m₂ s² Σ⁻¹ S e_j / z_j``, with
    the CoG drive through ``(m₁ⱼ s² + C₁ⱼ s + K₁ⱼ) Σ⁻¹ S e_j / z_j`` (Σ the rotation's Schur
    complement, ``z_j = (m₁ⱼ + m₂) s² + C₁ⱼ s + K₁ⱼ``): one vector, two scalars, so they cross
    where ``|m₂ s²| = |m₁ⱼ s² + C₁ⱼ s + K₁ⱼ|`` — the 2-DOF break frequency of
    :func:`~stagedecouple.model.plant.break_frequency_of` with axis j's carrier.

    Parameters
    ----------
    stage : RigidStage
        The stage.

    Raises
    ------
    InputError
        An axis whose carrier mass is not below the stage's (the CoG drive never wins).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> np.round(break_frequencies_hz(example_stage()), 3)
    array([13.437, 13.437, 61.8  ])
    """
    m1 = stage.carrier_mass_kg
    if np.any(m1 >= stage.mass_kg):
        axis = "xyz"[int(np.argmax(m1 >= stage.mass_kg))]
        raise InputError(f"the carrier's {axis} mass must be below the stage's mass "
                         f"({stage.mass_kg!r} kg) for a break frequency on f_{axis}")
    return np.asarray(break_frequency_of(m1, stage.mass_kg, stage.carrier_damping_n_s_per_m,
                                         stage.carrier_stiffness_n_per_m), dtype=float)


@dataclass(frozen=True)
class Blend:
    """``r_j(s) = low[j] + h_j(s) (high[j] − low[j])``, ``h_j = num[j](s) / den[j](s)``.

    Parameters
    ----------
    low, high : ndarray, shape (3, 3)
        The points per force axis at h = 0 and h = 1, m from the CoR.
    num, den : ndarray, shape (3, K)
        h_j's polynomials in s (rad/s), highest power first (zero rows: a fixed point).
    """

    low: FloatArray
    high: FloatArray
    num: FloatArray
    den: FloatArray

    def weight(self, s: ArrayLike) -> ComplexArray:
        """h_j(s), ``[F, 3]``.

        Parameters
        ----------
        s : array_like, shape (F,)
            Complex frequencies, rad/s.
        """
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        top = np.zeros((s_arr.size, 3), dtype=complex)
        bottom = np.zeros((s_arr.size, 3), dtype=complex)
        for k in range(self.num.shape[1]):  # Horner, the three axes at once
            top = top * s_arr[:, None] + self.num[:, k]
            bottom = bottom * s_arr[:, None] + self.den[:, k]
        return np.asarray(top / bottom, dtype=complex)

    def points(self, s: ArrayLike) -> ComplexArray:
        """r_j(s), ``[F, 3 (axis), 3]``, m.

        Parameters
        ----------
        s : array_like, shape (F,)
            Complex frequencies, rad/s.
        """
        h = self.weight(s)
        return np.asarray(self.low + h[:, :, None] * (self.high - self.low), dtype=complex)


def _fixed_blend(points: FloatArray) -> Blend:
    return Blend(points, points, np.zeros((3, 1)), np.ones((3, 1)))


@dataclass(frozen=True)
class PointDrive:
    """A fixed virtual point: ``"cor"``, ``"cog"``, ``"combined"`` or ``(x, y, z)`` (m).

    Parameters
    ----------
    point : str or tuple of float
        The point's name or its coordinates from the CoR, m.

    Examples
    --------
    >>> PointDrive("cog").to_dict()
    {'kind': 'point', 'point_m': 'cog'}
    """

    point: PointLike = "cor"
    kind: ClassVar[str] = "point"

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _check_point(self.point, "point_m"))

    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        if isinstance(self.point, str):
            return {"cor": "CoR", "cog": "CoG", "combined": "combined CoG"}[self.point]
        return "point (" + ", ".join(f"{1e3 * v:.1f}" for v in self.point) + ") mm"

    def to_dict(self) -> dict[str, Any]:
        """The JSON/TOML form, ``{"kind": "point", "point_m": …}``."""
        p = self.point
        return {"kind": self.kind, "point_m": p if isinstance(p, str) else list(p)}

    def blend(self, stage: RigidStage) -> Blend:
        """The drive as ``r_j(s) = low + h_j(s) (high − low)`` (here h = 0).

        Parameters
        ----------
        stage : RigidStage
            The stage whose CoG and masses the point names stand for.
        """
        return _fixed_blend(resolve_point(stage, self.point))


@dataclass(frozen=True)
class HybridPointDrive:
    """The hybrid: ``r_j(s) = r_low + f_h,j(s) (r_high − r_low)`` per force axis j.

    Parameters
    ----------
    low : str or tuple of float
        The point below the cutoff (default the CoR), a name or m from the CoR.
    high : str or tuple of float
        The point above the cutoff (default the CoG).
    cutoff_hz : float, tuple of 3 floats or None
        The complementary pair's cutoff, Hz: one for all force axes, one per axis, or
        ``None`` for each axis's break frequency (:func:`break_frequencies_hz`).
    order : int
        The complementary pair's order, 1 to 4.
    form : {"d", "c"}
        The block diagram of :func:`distribution_system`: Fig. 7(d) (three high-pass
        filters) or Fig. 7(c) (one on each actuator's two shares); same forces.

    Examples
    --------
    >>> HybridPointDrive(cutoff_hz=(16.0, 16.0, 60.0)).to_dict()["cutoff_hz"]
    [16.0, 16.0, 60.0]
    """

    _: KW_ONLY
    low: PointLike = "cor"
    high: PointLike = "cog"
    cutoff_hz: float | tuple[float, float, float] | None = None
    order: int = 1
    form: Literal["c", "d"] = "d"
    kind: ClassVar[str] = "hybrid"

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", _check_point(self.low, "low"))
        object.__setattr__(self, "high", _check_point(self.high, "high"))
        if self.form not in ("c", "d"):
            raise InputError(f"hybrid form must be 'c' or 'd' (Fig. 7), got {self.form!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int) \
                or not 1 <= self.order <= MAX_ORDER:
            raise InputError(f"filter order must be an integer 1 to {MAX_ORDER}, "
                             f"got {self.order!r}")
        cut = self.cutoff_hz
        if cut is not None:
            values = np.atleast_1d(np.asarray(cut, dtype=float)) \
                if not isinstance(cut, bool) else np.zeros(0)
            if values.shape not in ((1,), (3,)) or not np.all(np.isfinite(values)) \
                    or np.any(values <= 0.0):
                raise InputError(f"cutoff must be one positive frequency in Hz or three "
                                 f"(per force axis), got {cut!r}")
            object.__setattr__(self, "cutoff_hz", float(values[0]) if values.size == 1
                               else (float(values[0]), float(values[1]), float(values[2])))

    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        low, high = PointDrive(self.low).label, PointDrive(self.high).label
        cut = "" if self.cutoff_hz is None else f", {self.cutoff_hz} Hz"
        return f"hybrid ({low}, {high}{cut})"

    def to_dict(self) -> dict[str, Any]:
        """The JSON/TOML form of issue 23's contract."""
        def point(p: PointLike) -> Any:
            return p if isinstance(p, str) else list(p)

        cut = self.cutoff_hz
        return {"kind": self.kind, "low": point(self.low), "high": point(self.high),
                "cutoff_hz": list(cut) if isinstance(cut, tuple) else cut,
                "order": self.order, "form": self.form}

    def cutoffs(self, stage: RigidStage) -> FloatArray:
        """The cutoff of each force axis, Hz, ``[3]``.

        Parameters
        ----------
        stage : RigidStage
            The stage whose break frequencies a default cutoff is.
        """
        if self.cutoff_hz is None:
            return break_frequencies_hz(stage)
        return np.broadcast_to(np.asarray(self.cutoff_hz, dtype=float), (3,)).copy()

    def blend(self, stage: RigidStage) -> Blend:
        """The drive as ``r_j(s) = low + h_j(s) (high − low)``, h_j the complementary high-pass.

        Parameters
        ----------
        stage : RigidStage
            The stage whose points and break frequencies the drive's defaults are.
        """
        den = complementary_denominator(self.cutoffs(stage), self.order)
        return Blend(resolve_point(stage, self.low), resolve_point(stage, self.high),
                     highpass_numerator(den, self.order), den)


@dataclass(frozen=True)
class ExactPointDrive:
    """The exact drive ``r_j(s) = m₂ s² r_g / ((m₁ⱼ + m₂) s² + C₁ⱼ s + K₁ⱼ)``.

    Every force→rotation entry of the task plant vanishes for the stage it is computed on
    (``model``, by default the stage it drives). The 2-DOF exact drive is its special case.

    Parameters
    ----------
    model : RigidStage or None
        The stage the filter is computed from; ``None``: the stage driven.

    Examples
    --------
    >>> ExactPointDrive().to_dict()
    {'kind': 'exact'}
    """

    model: RigidStage | None = None
    kind: ClassVar[str] = "exact"

    @property
    def label(self) -> str:
        """A short name for tables and legends."""
        return "exact" if self.model is None else "exact (on a model)"

    def to_dict(self) -> dict[str, Any]:
        """The JSON/TOML form, ``{"kind": "exact"}``."""
        return {"kind": self.kind}

    def blend(self, stage: RigidStage) -> Blend:
        """The CoR and the combined CoG blended by ``(m₁ⱼ + m₂)s² / z_j(s)``.

        Parameters
        ----------
        stage : RigidStage
            The stage driven (and the model, unless one was given).
        """
        m = self.model or stage
        total = m.carrier_mass_kg + m.mass_kg
        zeros = np.zeros(3)
        num = np.stack([total, zeros, zeros], -1)
        den = np.stack([total, m.carrier_damping_n_s_per_m, m.carrier_stiffness_n_per_m], -1)
        return Blend(np.zeros((3, 3)), m.combined_cog(), num, den)


PointDriveLike = PointDrive | HybridPointDrive | ExactPointDrive


def point_drive_from_dict(data: Mapping[str, Any], where: str = "drive") -> PointDriveLike:
    """A 6-DOF drive from its JSON/TOML form (issue 23's contract).

    ``{"kind": "point", "point_m": [x, y, z] | "cor" | "cog" | "combined"}``, the shorthands
    ``{"kind": "cor" | "cog" | "combined"}``, ``{"kind": "hybrid", "low": …, "high": …,
    "cutoff_hz": c | [cx, cy, cz], "order": 1, "form": "d"}`` and ``{"kind": "exact"}``.

    Parameters
    ----------
    data : mapping
        The parsed form.
    where : str, optional
        Where it was read, for the error message (a file and table).

    Examples
    --------
    >>> point_drive_from_dict({"kind": "hybrid", "cutoff_hz": [16, 16, 60]}).cutoff_hz
    (16.0, 16.0, 60.0)
    >>> point_drive_from_dict({"kind": "cog"})
    PointDrive(point='cog')
    """
    kind = data.get("kind")
    allowed = {"point": ("kind", "point_m"), "cor": ("kind",), "cog": ("kind",),
               "combined": ("kind",), "exact": ("kind",),
               "hybrid": ("kind", "low", "high", "cutoff_hz", "order", "form")}
    if kind not in allowed:
        raise InputError(f"{where}: kind must be one of {', '.join(allowed)}, got {kind!r}")
    extra = [k for k in data if k not in allowed[kind]]
    if extra:
        raise InputError(f"{where}: unknown key {extra[0]!r} for a {kind} drive; allowed: "
                         f"{', '.join(allowed[kind])}")
    try:
        if kind in POINT_NAMES:
            return PointDrive(kind)
        if kind == "point":
            if "point_m" not in data:
                raise InputError("missing key 'point_m'")
            return PointDrive(data["point_m"])
        if kind == "exact":
            return ExactPointDrive()
        cut = data.get("cutoff_hz")
        return HybridPointDrive(low=data.get("low", "cor"), high=data.get("high", "cog"),
                                cutoff_hz=tuple(cut) if isinstance(cut, list) else cut,
                                order=data.get("order", 1), form=data.get("form", "d"))
    except InputError as err:
        raise InputError(f"{where}: {err}") from None


def distribution(stage: RigidStage, drive: PointDriveLike, s: ArrayLike, *,
                 weights: ArrayLike | None = None) -> ComplexArray:
    """The thrust distribution T(s) = B⁺ P(R(s)), wrench → actuator forces, ``[F, N, 6]``.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drive : PointDrive, HybridPointDrive or ExactPointDrive
        The drive.
    s : array_like, shape (F,)
        Complex frequencies, rad/s.
    weights : array_like, shape (N,), optional
        Per-actuator cost weights of the minimum-norm inverse (:func:`right_inverse`).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> t = distribution(st, PointDrive("cog"), [1j])
    >>> np.allclose(st.input_matrix() @ t[0], point_matrix(st.cog_m))
    True
    """
    inverse = right_inverse(stage.input_matrix(), weights)
    return np.asarray(inverse @ axis_point_matrix(drive.blend(stage).points(s)), dtype=complex)


def distribution_system(stage: RigidStage, drive: PointDriveLike, *,
                        weights: ArrayLike | None = None) -> StateSpace:
    """T(s) realized: inputs the wrench (f_x … tau_z), outputs the actuator forces.

    A fixed point has no state. Otherwise, with ``T(s) = B⁺P(R_low) + Σ_j h_j(s) g_j e_jᵀ``,
    ``g_j = B⁺ [0; (r_high,j − r_low,j) × e_j]``: form ``"d"`` (and the exact drive) filters
    each force component once (three filters for any N, the 6-DOF Fig. 7(d)); a hybrid of
    form ``"c"`` filters each actuator's low and high shares of each force component (Fig.
    7(c), ``2 N × 3`` filters, the same forces).

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drive : PointDrive, HybridPointDrive or ExactPointDrive
        The drive.
    weights : array_like, shape (N,), optional
        Per-actuator cost weights of the minimum-norm inverse.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> d = distribution_system(st, HybridPointDrive())
    >>> c = distribution_system(st, HybridPointDrive(form="c"))
    >>> d.n_states, c.n_states, d.B.shape[1], d.C.shape[0]
    (3, 48, 6, 8)
    >>> np.allclose(d.frequency_response([5.0, 50.0]), c.frequency_response([5.0, 50.0]))
    True
    """
    inverse = right_inverse(stage.input_matrix(), weights)
    blend = drive.blend(stage)
    low = axis_point_matrix(blend.low).real
    high = axis_point_matrix(blend.high).real
    t_low, t_high = inverse @ low, inverse @ high
    n_act = t_low.shape[0]
    names = (signal_names(WRENCH), signal_names(stage.actuators))
    active = [j for j in range(3) if np.any(blend.num[j] != 0.0)
              and not np.allclose(t_low[:, j], t_high[:, j], rtol=0.0, atol=0.0)]
    if not active:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((n_act, 0)), t_low,
                          inputs=names[0], outputs=names[1])
    filters = [realize(blend.num[j], blend.den[j]) for j in active]
    c_form = isinstance(drive, HybridPointDrive) and drive.form == "c"
    blocks: list[tuple[int, FloatArray, FloatArray]] = []  # (input j, output gains, sign)
    for j in active:
        if c_form:
            for i in range(n_act):
                blocks.append((j, np.eye(n_act)[i] * t_low[i, j], -np.ones(1)))
                blocks.append((j, np.eye(n_act)[i] * t_high[i, j], np.ones(1)))
        else:
            blocks.append((j, t_high[:, j] - t_low[:, j], np.ones(1)))
    order = filters[0].n_states
    n = order * len(blocks)
    a, b = np.zeros((n, n)), np.zeros((n, 6))
    c, d = np.zeros((n_act, n)), t_low.copy()
    for k, (j, gains, sign) in enumerate(blocks):
        hp = filters[active.index(j)]
        part = slice(k * order, (k + 1) * order)
        a[part, part] = hp.A
        b[part, j] = hp.B[:, 0]
        c[:, part] = sign[0] * gains[:, None] * hp.C[0][None, :]
        d[:, j] += sign[0] * gains * hp.D[0, 0]
    states = tuple(f"h{k}_{i}" for k in range(len(blocks)) for i in range(order))
    return StateSpace(a, b, c, d, inputs=names[0], outputs=names[1], states=states)


@dataclass(frozen=True)
class TaskResponse:
    """A frequency response with named signals, ``[output, input, frequency]``.

    Attributes
    ----------
    outputs, inputs : tuple of str
        The signal names (the task plant: x … theta_z of the control point, m and rad;
        f_x … tau_z of the virtual wrench, N and N·m).
    frequency_hz : ndarray, shape (F,)
    response : ndarray, shape (len(outputs), len(inputs), F)
    label : str
        The drive's label (empty for the actuator plant).
    """

    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    frequency_hz: FloatArray
    response: ComplexArray
    label: str = ""

    def entry(self, name: str) -> ComplexArray:
        """One entry, ``"OUTPUT/INPUT"`` (e.g. ``"theta_y/f_x"``), ``[F]``.

        Parameters
        ----------
        name : str
            ``"OUTPUT/INPUT"`` by signal name.
        """
        out, _, inp = name.partition("/")
        if out not in self.outputs or inp not in self.inputs:
            raise InputError(f"unknown entry {name!r}; outputs {', '.join(self.outputs)}, "
                             f"inputs {', '.join(self.inputs)}")
        return np.asarray(self.response[self.outputs.index(out), self.inputs.index(inp)])

    def coupling(self) -> FloatArray:
        """``|G_ij| / √(|G_ii| |G_jj|)`` of a square response, ``[out, in, F]``: dimensionless.

        Output i of input j relative to the diagonal (axis i to its own input and axis j to
        its own), the off-diagonal entries of a coupling map; 1 on the diagonal. Units cancel
        (``θ/f`` in rad/N over ``√(x/f · θ/τ)``).

        Examples
        --------
        >>> from stagedecouple.model.rigid_file import symmetric_stage
        >>> from stagedecouple.model.parameters import StageParameters
        >>> r = task_response(symmetric_stage(StageParameters()), PointDrive("cor"), [1e3])
        >>> c = r.coupling()
        >>> float(c[0, 0, 0]), bool(c[4, 0, 0] > c[1, 0, 0])
        (1.0, True)
        """
        if len(self.outputs) != len(self.inputs):
            raise InputError("a coupling map needs as many outputs as inputs")
        mag = np.abs(self.response)
        diag = np.sqrt(np.einsum("iif->if", mag))
        return np.asarray(mag / (diag[:, None, :] * diag[None, :, :]), dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of issue 23's contract: one ``"OUTPUT/INPUT"`` entry a pair.

        Examples
        --------
        >>> from stagedecouple.model.rigid_file import example_stage
        >>> d = task_response(example_stage(), PointDrive("cor"), [10.0]).to_dict()
        >>> d["outputs"][:2], sorted(d["theta_y/f_x"])
        (['x', 'y'], ['magnitude', 'phase_deg'])
        """
        out: dict[str, Any] = {"outputs": list(self.outputs), "inputs": list(self.inputs),
                               "frequency_hz": self.frequency_hz.tolist()}
        if self.label:
            out["drive"] = self.label
        for i, o in enumerate(self.outputs):
            for j, inp in enumerate(self.inputs):
                g = self.response[i, j]
                out[f"{o}/{inp}"] = {"magnitude": np.abs(g).tolist(),
                                     "phase_deg": np.degrees(np.angle(g)).tolist()}
        return out


def _frequencies(frequency_hz: ArrayLike) -> FloatArray:
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0.0):
        raise InputError("frequencies must be a non-empty list of positive, finite Hz")
    return f


def _compliance(stage: RigidStage, s: ArrayLike) -> ComplexArray:
    """``C_s Z(s)⁻¹ B``: actuators → sensors, ``[F, M, N]``."""
    z = stage.dynamic_stiffness(s)
    b = np.broadcast_to(stage.input_matrix().astype(complex),
                        (z.shape[0], 6, len(stage.actuators)))
    return np.asarray(stage.output_matrix() @ np.linalg.solve(z, b), dtype=complex)


def actuator_response(stage: RigidStage, frequency_hz: ArrayLike) -> TaskResponse:
    """The actuator plant, actuator forces → sensor readings, ``[M, N, F]`` with names.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    frequency_hz : array_like, shape (F,)
        Frequencies, Hz.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> actuator_response(example_stage(), [1.0, 10.0]).response.shape
    (6, 8, 2)
    """
    f = _frequencies(frequency_hz)
    g = _compliance(stage, 2j * np.pi * f)
    return TaskResponse(signal_names(stage.sensors), signal_names(stage.actuators), f,
                        np.moveaxis(g, 0, -1))


def task_response(stage: RigidStage, drive: PointDriveLike, frequency_hz: ArrayLike, *,
                  through_actuators: bool = False, weights: ArrayLike | None = None
                  ) -> TaskResponse:
    """The task plant under a drive: virtual wrench → control-point pose, ``[6, 6, F]``.

    ``[I, −[r_c]×; 0, I] Z(s)⁻¹ P(R(s))``: every right inverse of B realizes the same
    ``P(R(s))``, so the task plant does not depend on the actuators' weights. With
    ``through_actuators`` it is computed along the whole chain instead, ``pose_map · C_s
    Z(s)⁻¹ B · T(s)`` (the sensors' pose estimate, the plant, the thrust distribution):
    the same to rounding (a residual ``B T − P`` of 1e-17 N·m per N shows as 1e-12
    relative where a coupling is nearly zero, e.g. the CoR drive's θ_y/f_x at 0.1 Hz).

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drive : PointDrive, HybridPointDrive or ExactPointDrive
        The drive.
    frequency_hz : array_like, shape (F,)
        Frequencies, Hz.
    through_actuators : bool, optional
        Compute along the actuators and the sensors (default: from the virtual points).
    weights : array_like, shape (N,), optional
        Per-actuator cost weights of the minimum-norm inverse (with ``through_actuators``).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> r = task_response(example_stage(), ExactPointDrive(), [10.0])
    >>> bool(abs(r.entry("theta_y/f_x")[0]) < 1e-12 * abs(r.entry("x/f_x")[0]))
    True
    """
    f = _frequencies(frequency_hz)
    s = 2j * np.pi * f
    if through_actuators:
        t = distribution(stage, drive, s, weights=weights)
        g = stage.pose_map() @ _compliance(stage, s) @ t
    else:
        points = axis_point_matrix(drive.blend(stage).points(s))
        g = stage.control_map() @ np.linalg.solve(stage.dynamic_stiffness(s), points)
    return TaskResponse(signal_names(stage.axes), signal_names(stage.wrench), f,
                        np.moveaxis(g, 0, -1), drive.label)


def task_responses(stage: RigidStage, drives: Sequence[PointDriveLike],
                   frequency_hz: ArrayLike) -> list[TaskResponse]:
    """:func:`task_response` of many drives at once: the stage's compliance solved once.

    ``W(s) = [I, −[r_c]×; 0, I] Z(s)⁻¹`` is the same for every drive; a drive only sets
    ``L(s) = L_low + L_Δ diag(h(s))`` in ``P(R(s)) = [[I, 0], [L, I]]`` (``L_low[:, j] =
    r_low,j × e_j``, ``L_Δ[:, j] = (r_high,j − r_low,j) × e_j``, h its blend), so its task
    plant is ``[W_p + W_θ L_low + (W_θ L_Δ) diag(h), W_θ]``: two 6 × 3 products a
    frequency, no solve. The torque columns ``W_θ`` are the same for every drive.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The drives.
    frequency_hz : array_like, shape (F,)
        Frequencies, Hz.

    Returns
    -------
    list of TaskResponse
        One a drive, as :func:`task_response` gives it (to rounding).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st, f = example_stage(), [1.0, 13.4, 100.0]
    >>> one, two = task_responses(st, [PointDrive("cog"), HybridPointDrive()], f)
    >>> bool(np.allclose(two.response, task_response(st, HybridPointDrive(), f).response,
    ...                  rtol=1e-12, atol=0.0)), one.label
    (True, 'CoG')
    """
    f = _frequencies(frequency_hz)
    s = 2j * np.pi * f
    n = f.size
    w = stage.control_map() @ np.linalg.inv(stage.dynamic_stiffness(s))  # [F, 6, 6]
    outputs, inputs = signal_names(stage.axes), signal_names(stage.wrench)
    out = []
    for drive in drives:
        blend = drive.blend(stage)
        g = np.empty((n, 6, 6), dtype=complex)
        g[:, :, 3:] = w[:, :, 3:]
        blended = bool(np.any(blend.num != 0.0) and np.any(blend.high != blend.low))
        m = np.zeros((6, 6 if blended else 3))  # [W_p, W_θ] m = [W_p + W_θ L_low, W_θ L_Δ]
        m[:3, :3] = np.eye(3)
        m[3:, :3] = _cross_columns(blend.low)
        if blended:  # products a frequency: too small for BLAS threads
            m[3:, 3:] = _cross_columns(blend.high - blend.low)
            both = w @ m
            forces = g[:, :, :3]
            np.multiply(both[:, :, 3:], blend.weight(s)[:, None, :], out=forces)
            forces += both[:, :, :3]
        else:
            g[:, :, :3] = w @ m
        out.append(TaskResponse(outputs, inputs, f, np.moveaxis(g, 0, -1), drive.label))
    return out


def _cross_columns(points: FloatArray) -> FloatArray:
    """``L[:, j] = r_j × e_j`` of one point per force axis (``points[j]``), ``[3, 3]``."""
    r = np.asarray(points, dtype=float)
    out = np.zeros((3, 3))
    out[1, 0], out[2, 0] = r[0, 2], -r[0, 1]
    out[0, 1], out[2, 1] = -r[1, 2], r[1, 0]
    out[0, 2], out[1, 2] = r[2, 1], -r[2, 0]
    return out

"""The x / θ_y plant of Fig. 5: matrices, state space and the closed forms (3)–(7).

Generalized coordinates ``q = (x_g1, θ_y)``: the x position of the planar air
bearing and air gyro (whose curvature centre is the CoR), and the pitch of the
fine stage about the CoR. Linearized as in the paper (cos θ ≈ 1, sin θ ≈ θ,
θ̇² ≈ 0), Lagrange's equations give

    M q̈ + C q̇ + K q = B u,        y = (x_m, θ_y) = E q

with

    M = [[M_x1 + M_x2,  M_x2 L_g2          ],
         [M_x2 L_g2,    J_y + M_x2 L_g2²   ]]
    C = diag(C_x1, C_y)
    K = diag(K_x1, K_y − M_x2 g L_g2)
    B = [[1,     1,     0],      u = (f_x1, f_x2, τ_y)
         [L_fx1, L_fx2, 1]]
    E = [[1, L_m],
         [0, 1  ]]

A force f_x at the virtual height L_fx enters as ``(1, L_fx)``; the closed
forms of eqs. (3)–(7) follow for one such f_x and τ_y. :mod:`stagedecouple.model.derivation`
derives the same matrices symbolically, and the tests check one against the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

PLANT_INPUTS = ("f_x1", "f_x2", "tau_y")
PLANT_OUTPUTS = ("x_m", "theta_y")
PLANT_STATES = ("x_g1", "theta_y", "v_g1", "omega_y")


def mass_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 mass matrix M of the coordinates (x_g1, θ_y).

    Examples
    --------
    >>> mass_matrix(StageParameters()).round(5)
    array([[ 5.377  , -0.2703 ],
           [-0.2703 ,  0.11379]])
    """
    p = params
    coupling = p.M_x2 * p.L_g2
    return np.array([[p.total_mass, coupling], [coupling, p.J_y + p.M_x2 * p.L_g2**2]])


def damping_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 damping matrix C = diag(C_x1, C_y).

    Examples
    --------
    >>> damping_matrix(StageParameters())
    array([[430. ,   0. ],
           [  0. ,   1.6]])
    """
    return np.diag([params.C_x1, params.C_y])


def stiffness_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 stiffness matrix K = diag(K_x1, K_y − M_x2 g L_g2), gravity included.

    Examples
    --------
    >>> stiffness_matrix(StageParameters()).round(2)
    array([[11000.  ,     0.  ],
           [    0.  ,  1202.65]])
    """
    return np.diag([params.K_x1, params.pitch_stiffness])


def input_matrix(params: StageParameters) -> FloatArray:
    """The 2×3 generalized forces of the inputs (f_x1, f_x2, τ_y).

    Examples
    --------
    >>> input_matrix(StageParameters())
    array([[ 1.   ,  1.   ,  0.   ],
           [ 0.021, -0.078,  1.   ]])
    """
    return np.array([[1.0, 1.0, 0.0], [params.L_fx1, params.L_fx2, 1.0]])


def output_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 map from (x_g1, θ_y) to the measured outputs (x_m, θ_y).

    Examples
    --------
    >>> output_matrix(StageParameters())
    array([[ 1.   , -0.028],
           [ 0.   ,  1.   ]])
    """
    return np.array([[1.0, params.L_m], [0.0, 1.0]])


@dataclass(frozen=True)
class StateSpaceModel:
    """A continuous-time state-space model ``ẋ = A x + B u, y = C x + D u``.

    ``inputs``, ``outputs`` and ``states`` name the signals, in SI units.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]

    def to_control(self) -> Any:
        """The same system as a :class:`control.StateSpace` with named signals.

        Examples
        --------
        >>> sys = plant_state_space(StageParameters()).to_control()
        >>> sys.ninputs, sys.noutputs
        (3, 2)
        """
        import control

        return control.ss(
            self.A, self.B, self.C, self.D,
            inputs=list(self.inputs), outputs=list(self.outputs), states=list(self.states),
        )

    def response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """``C (jωI − A)⁻¹ B + D`` laid out ``[output, input, frequency]``.

        Examples
        --------
        >>> plant_state_space(StageParameters()).response([1.0, 10.0]).shape
        (2, 3, 2)
        """
        s = 2j * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        n = self.A.shape[0]
        pencil = s[:, None, None] * np.eye(n) - self.A
        x = np.linalg.solve(pencil, np.broadcast_to(self.B, (s.size, *self.B.shape)))
        return np.moveaxis(np.asarray(self.C @ x + self.D, dtype=complex), 0, -1)


def plant_state_space(params: StageParameters) -> StateSpaceModel:
    """The plant with inputs (f_x1, f_x2, τ_y) and outputs (x_m, θ_y).

    States are (x_g1, θ_y, ẋ_g1, θ̇_y).

    Examples
    --------
    >>> model = plant_state_space(StageParameters())
    >>> model.A.shape, model.B.shape, model.C.shape
    ((4, 4), (4, 3), (2, 4))
    """
    m_inv = np.linalg.inv(mass_matrix(params))
    a = np.block(
        [
            [np.zeros((2, 2)), np.eye(2)],
            [-m_inv @ stiffness_matrix(params), -m_inv @ damping_matrix(params)],
        ]
    )
    b = np.vstack([np.zeros((2, 3)), m_inv @ input_matrix(params)])
    c = np.hstack([output_matrix(params), np.zeros((2, 2))])
    return StateSpaceModel(a, b, c, np.zeros((2, 3)), PLANT_INPUTS, PLANT_OUTPUTS, PLANT_STATES)


@dataclass(frozen=True)
class ClosedForm:
    """The transfer functions of eqs. (3)–(7) for a force f_x at height ``L_fx``.

    Polynomials are coefficient arrays, highest power of s first (the
    :func:`numpy.polyval` convention). ``g11 = x_m/f_x``, ``g21 = θ_y/f_x``,
    ``g12 = x_m/τ_y``, ``g22 = θ_y/τ_y``, all over the common ``den`` = D(s).
    """

    L_fx: float
    g11: FloatArray
    g12: FloatArray
    g21: FloatArray
    g22: FloatArray
    den: FloatArray

    def numerators(self) -> list[list[FloatArray]]:
        """The numerators as a nested list ``[output][input]``."""
        return [[self.g11, self.g12], [self.g21, self.g22]]

    def response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """G(j2πf) laid out ``[output, input, frequency]``, inputs (f_x, τ_y).

        Examples
        --------
        >>> closed_form(StageParameters(), 0.0).response([1.0]).shape
        (2, 2, 1)
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        den = np.polyval(self.den, s)
        return np.array([[np.polyval(n, s) / den for n in row] for row in self.numerators()])

    def to_control(self) -> Any:
        """The 2×2 :class:`control.TransferFunction`, inputs (f_x, τ_y), outputs (x_m, θ_y).

        Examples
        --------
        >>> tf = closed_form(StageParameters(), 0.0).to_control()
        >>> tf.ninputs, tf.noutputs
        (2, 2)
        """
        import control

        nums = [[list(n) for n in row] for row in self.numerators()]
        dens = [[list(self.den)] * 2 for _ in range(2)]
        return control.tf(nums, dens, inputs=["f_x", "tau_y"], outputs=list(PLANT_OUTPUTS))


def closed_form(params: StageParameters, L_fx: float) -> ClosedForm:
    """Eqs. (3)–(7) of the paper for the virtual actuation height ``L_fx`` (m).

    The seed text has two typos, corrected here: eq. (4) is θ_y/f_x and eq. (5)
    is x_m/τ_y, both over D(s).

    Examples
    --------
    >>> cf = closed_form(StageParameters(), 0.0)
    >>> cf.g21.round(4)            # CoR drive: only -L_g2 M_x2 s² is left
    array([0.2703, 0.    , 0.    ])
    """
    p = params
    m1, m2, c1, k1 = p.M_x1, p.M_x2, p.C_x1, p.K_x1
    j, cy, lg, lm = p.J_y, p.C_y, p.L_g2, p.L_m
    k_net = p.pitch_stiffness  # K_y − M_x2 g L_g2
    h = L_fx
    g11 = [j + h * lm * m1 - (h - lg) * (lg - lm) * m2, cy + h * lm * c1, k_net + h * lm * k1]
    g21 = [h * m1 + (h - lg) * m2, h * c1, h * k1]
    g12 = [lm * m1 + (lm - lg) * m2, lm * c1, lm * k1]
    g22 = [m1 + m2, c1, k1]
    den = [
        (m1 + m2) * j + m1 * m2 * lg**2,
        (m1 + m2) * cy + (j + m2 * lg**2) * c1,
        (j + m2 * lg**2) * k1 + (m1 + m2) * k_net + cy * c1,
        cy * k1 + c1 * k_net,
        k1 * k_net,
    ]
    return ClosedForm(float(h), *(np.array(c, dtype=float) for c in (g11, g12, g21, g22, den)))


def break_frequency_hz(params: StageParameters) -> float:
    """The break frequency of g21: where |g21| under CoR drive equals |g21| under CoG drive.

    With L_fx = 0 the numerator of eq. (4) is ``−L_g2 M_x2 s²``; with
    L_fx = L_g2 it is ``L_g2 (M_x1 s² + C_x1 s + K_x1)``. Equal magnitudes on
    s = jω give, in w = ω²,

        (M_x2² − M_x1²) w² + (2 K_x1 M_x1 − C_x1²) w − K_x1² = 0,

    whose one positive root is the break frequency (L_g2 and D(s) cancel). It
    exists when the fine stage outweighs the air bearing (M_x2 > M_x1) and the
    CoG is not at the CoR.

    Examples
    --------
    >>> round(break_frequency_hz(StageParameters()), 3)
    13.437
    """
    p = params
    if p.L_g2 == 0.0:
        raise InputError("L_g2 = 0: the CoG is at the CoR, so g21 has no break frequency")
    if p.M_x2 <= p.M_x1:
        raise InputError(
            f"M_x2 = {p.M_x2!r} kg must exceed M_x1 = {p.M_x1!r} kg for g21 to have a "
            f"break frequency (the CoG drive would never win at high frequency)"
        )
    return float(break_frequency_of(p.M_x1, p.M_x2, p.C_x1, p.K_x1))


def break_frequency_of(M_x1: ArrayLike, M_x2: ArrayLike, C_x1: ArrayLike, K_x1: ArrayLike
                       ) -> NDArray[np.float64]:
    """The break frequency of g21 in Hz, element-wise over arrays (no checks).

    The positive root of ``(M_x2² − M_x1²) w² + (2 K_x1 M_x1 − C_x1²) w − K_x1² = 0``,
    ``f = √w / 2π``; see :func:`break_frequency_hz`.

    Examples
    --------
    >>> np.round(break_frequency_of([0.077, 0.077], [5.3, 6.3], [430.0, 430.0], [1.1e4, 1.1e4]), 3)
    array([13.437, 11.48 ])
    """
    m1, m2 = np.asarray(M_x1, dtype=float), np.asarray(M_x2, dtype=float)
    c1, k1 = np.asarray(C_x1, dtype=float), np.asarray(K_x1, dtype=float)
    qa = m2**2 - m1**2
    qb = 2.0 * k1 * m1 - c1**2
    w = (-qb + np.sqrt(qb**2 + 4.0 * qa * k1**2)) / (2.0 * qa)
    return np.asarray(np.sqrt(w) / (2.0 * np.pi), dtype=float)

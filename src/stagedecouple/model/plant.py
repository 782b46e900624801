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

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, parameter_names

_NAMES = parameter_names()

PLANT_INPUTS = ("f_x1", "f_x2", "tau_y")
PLANT_OUTPUTS = ("x_m", "theta_y")
PLANT_STATES = ("x_g1", "theta_y", "v_g1", "omega_y")


class StageMatrices(NamedTuple):
    """M, C, K (``[..., 2, 2]``), the input matrix B (``[..., 2, 3]``) and the output map E."""

    M: FloatArray
    C: FloatArray
    K: FloatArray
    B: FloatArray
    E: FloatArray


def stage_matrices(stage: Mapping[str, ArrayLike]) -> StageMatrices:
    """The matrices of the module docstring for one stage or a stack (arrays per parameter).

    ``stage`` maps every Table I name to a number or to arrays of one shape
    (:meth:`StageParameters.to_dict`, or the columns of a sweep); the matrices
    carry that shape as leading batch axes.

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value in SI units, a number or an array
        (all arrays of one shape, the batch shape).

    Examples
    --------
    >>> m = stage_matrices(StageParameters().to_dict())
    >>> m.M.round(5)
    array([[ 5.377  , -0.2703 ],
           [-0.2703 ,  0.11379]])
    >>> stage_matrices({**StageParameters().to_dict(), "M_x2": np.array([5.3, 6.3])}).M.shape
    (2, 2, 2)
    """
    v = {k: np.asarray(stage[k], dtype=float) for k in _NAMES}
    shape = np.broadcast_shapes(*(a.shape for a in v.values()))
    one, zero = np.ones(shape), np.zeros(shape)
    m2, lg = v["M_x2"], v["L_g2"]

    def mat(rows: list[list[FloatArray]]) -> FloatArray:
        return np.stack([np.stack([one * e for e in row], -1) for row in rows], -2)

    coupling = m2 * lg
    return StageMatrices(
        M=mat([[v["M_x1"] + m2, coupling], [coupling, v["J_y"] + m2 * lg**2]]),
        C=mat([[v["C_x1"], zero], [zero, v["C_y"]]]),
        K=mat([[v["K_x1"], zero], [zero, v["K_y"] - m2 * v["g"] * lg]]),
        B=mat([[one, one, zero], [v["L_fx1"], v["L_fx2"], one]]),
        E=mat([[one, v["L_m"]], [zero, one]]),
    )


def mass_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 mass matrix M of the coordinates (x_g1, θ_y).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> mass_matrix(StageParameters()).round(5)
    array([[ 5.377  , -0.2703 ],
           [-0.2703 ,  0.11379]])
    """
    return stage_matrices(params.to_dict()).M


def damping_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 damping matrix C = diag(C_x1, C_y).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> damping_matrix(StageParameters())
    array([[430. ,   0. ],
           [  0. ,   1.6]])
    """
    return stage_matrices(params.to_dict()).C


def stiffness_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 stiffness matrix K = diag(K_x1, K_y − M_x2 g L_g2), gravity included.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> stiffness_matrix(StageParameters()).round(2)
    array([[11000.  ,     0.  ],
           [    0.  ,  1202.65]])
    """
    return stage_matrices(params.to_dict()).K


def input_matrix(params: StageParameters) -> FloatArray:
    """The 2×3 generalized forces of the inputs (f_x1, f_x2, τ_y).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> input_matrix(StageParameters())
    array([[ 1.   ,  1.   ,  0.   ],
           [ 0.021, -0.078,  1.   ]])
    """
    return stage_matrices(params.to_dict()).B


def output_matrix(params: StageParameters) -> FloatArray:
    """The 2×2 map from (x_g1, θ_y) to the measured outputs (x_m, θ_y).

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> output_matrix(StageParameters())
    array([[ 1.   , -0.028],
           [ 0.   ,  1.   ]])
    """
    return stage_matrices(params.to_dict()).E


def plant_system(stage: Mapping[str, ArrayLike]) -> StateSpace:
    """The plant, inputs (f_x1, f_x2, τ_y), outputs (x_m, θ_y), for one stage or a stack.

    States are (x_g1, θ_y, ẋ_g1, θ̇_y): ``A = [[0, I], [−M⁻¹K, −M⁻¹C]]``,
    ``B = [0; M⁻¹ B_q]``, ``C = [E, 0]``.

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value in SI units, a number or an array
        (all arrays of one shape, the batch shape).

    Examples
    --------
    >>> plant_system({**StageParameters().to_dict(), "L_g2": np.array([-0.05, -0.04])}).A.shape
    (2, 4, 4)
    """
    mats = stage_matrices(stage)
    batch = mats.M.shape[:-2]
    m_inv = np.linalg.inv(mats.M)
    a = np.zeros((*batch, 4, 4))
    a[..., :2, 2:] = np.eye(2)
    a[..., 2:, :2] = -m_inv @ mats.K
    a[..., 2:, 2:] = -m_inv @ mats.C
    b = np.zeros((*batch, 4, 3))
    b[..., 2:, :] = m_inv @ mats.B
    c = np.zeros((*batch, 2, 4))
    c[..., :, :2] = mats.E
    return StateSpace(a, b, c, np.zeros((*batch, 2, 3)), dt=None,
                      inputs=PLANT_INPUTS, outputs=PLANT_OUTPUTS, states=PLANT_STATES)


def plant_state_space(params: StageParameters) -> StateSpace:
    """The plant of one stage; see :func:`plant_system`.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

    Examples
    --------
    >>> model = plant_state_space(StageParameters())
    >>> model.A.shape, model.B.shape, model.C.shape
    ((4, 4), (4, 3), (2, 4))
    """
    return plant_system(params.to_dict())


def compliance(stage: Mapping[str, ArrayLike], s: ArrayLike) -> ComplexArray:
    """``E (M s² + C s + K)⁻¹``: generalized forces to (x_m, θ_y), ``[..., 2, 2, F]``.

    ``s`` are complex frequencies in rad/s; the 2×2 inverse is the adjugate
    over the determinant, so N stages × F frequencies cost a few products each.

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value in SI units, a number or an array
        (all arrays of one shape, the batch shape ``...``).
    s : array_like
        Complex frequencies, rad/s, shape ``(F,)``.

    Examples
    --------
    >>> g = compliance(StageParameters().to_dict(), [1e-9j])      # DC: E K⁻¹
    >>> round(float(g[1, 1, 0].real) * 1202.65, 4)
    1.0
    """
    mats = stage_matrices(stage)
    s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
    a = (mats.M[..., None] * s_arr**2 + mats.C[..., None] * s_arr
         + mats.K[..., None])  # [..., 2, 2, F]
    det = a[..., 0, 0, :] * a[..., 1, 1, :] - a[..., 0, 1, :] * a[..., 1, 0, :]
    adjugate = np.stack([np.stack([a[..., 1, 1, :], -a[..., 0, 1, :]], -2),
                         np.stack([-a[..., 1, 0, :], a[..., 0, 0, :]], -2)], -3)
    inv = adjugate / det[..., None, None, :]
    return np.asarray(np.einsum("...ij,...jkf->...ikf", mats.E, inv), dtype=complex)


@dataclass(frozen=True)
class ClosedForm:
    """The transfer functions of eqs. (3)–(7) for a force f_x at height ``L_fx``.

    Polynomials are coefficient arrays, highest power of s first (the
    :func:`numpy.polyval` convention). ``g11 = x_m/f_x``, ``g21 = θ_y/f_x``,
    ``g12 = x_m/τ_y``, ``g22 = θ_y/τ_y``, all over the common ``den`` = D(s).

    Parameters
    ----------
    L_fx : float
        Virtual actuation height of f_x above the CoR, m.
    g11, g12, g21, g22 : ndarray
        Numerator coefficients of x_m/f_x (m/N), x_m/τ_y (m/(N·m)), θ_y/f_x
        (rad/N) and θ_y/τ_y (rad/(N·m)), highest power of s (rad/s) first.
    den : ndarray
        Coefficients of the common denominator D(s), highest power first.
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

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies, Hz.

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

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    L_fx : float
        Virtual actuation height of f_x above the CoR, m.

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

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.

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

    Parameters
    ----------
    M_x1 : array_like
        Mass of the planar air bearing and the air gyro, kg.
    M_x2 : array_like
        Mass of the fine stage, kg.
    C_x1 : array_like
        Viscous damping of the x_g1 motion, N/(m/s).
    K_x1 : array_like
        Stiffness of the x_g1 motion, N/m.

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

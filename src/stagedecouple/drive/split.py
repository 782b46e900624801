"""The force split f_x* → (f_x1*, f_x2*) of every drive, as state-space systems (the kernel).

Thrust distribution (eqs. 1–2): with a ratio ``a``, ``f_x1 = a f_x``,
``f_x2 = (1 − a) f_x`` and the virtual actuation point is at
``L_fx = a L_fx1 + (1 − a) L_fx2``. A drive makes ``a`` a transfer function
``a(s)``; its realization, input ``f_x*`` and outputs ``(f_x1*, f_x2*)``, is
what the closed loop, the sampled implementation and the frequency
responses all use. Every function takes numbers or arrays of one shape and
returns a :class:`~stagedecouple.model.lti.StateSpace` with those leading
batch axes, so one design and a sweep of a million are the same call:

* :func:`static_split` — a constant ratio (a fixed height, Fig. 7(a), (b));
* :func:`hybrid_split` — ``a(s) = a_r + (a_g − a_r) f_h(s)`` with the
  complementary high-pass f_h of any order, in the block diagram of Fig. 7(d)
  (one high-pass filter) or Fig. 7(c) (four), which give the same forces;
* :func:`exact_split` — the exact decoupling ``L_fx(s) = M_x2 L_g2 s² / (M_t s² + C_x1 s + K_x1)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.drive.filters import complementary_denominator, highpass_numerator
from stagedecouple.model.lti import StateSpace, realize

__all__ = [
    "SPLIT_INPUTS",
    "SPLIT_OUTPUTS",
    "exact_height_polynomials",
    "exact_split",
    "height_between",
    "hybrid_split",
    "ratio_between",
    "static_split",
]

SPLIT_INPUTS = ("f_x",)
SPLIT_OUTPUTS = ("f_x1", "f_x2")

Form = Literal["c", "d"]


def ratio_between(height: ArrayLike, L_fx1: ArrayLike, L_fx2: ArrayLike) -> FloatArray:
    """The ratio ``a = (L_fx − L_fx2) / (L_fx1 − L_fx2)`` that puts the virtual point at a height.

    Parameters
    ----------
    height : array_like
        The virtual actuation height above the CoR, m.
    L_fx1 : array_like
        The height of motor 1 above the CoR, m.
    L_fx2 : array_like
        The height of motor 2 above the CoR, m.

    Examples
    --------
    >>> round(float(ratio_between(0.0, 0.021, -0.078)), 4)
    0.7879
    """
    h, h1, h2 = (np.asarray(v, dtype=float) for v in (height, L_fx1, L_fx2))
    return np.asarray((h - h2) / (h1 - h2), dtype=float)


def height_between(ratio: ArrayLike, L_fx1: ArrayLike, L_fx2: ArrayLike) -> FloatArray:
    """The virtual actuation height ``a L_fx1 + (1 − a) L_fx2`` in metres (eq. 2).

    Parameters
    ----------
    ratio : array_like
        The f_x1 share ``a`` of the total x-force, dimensionless.
    L_fx1 : array_like
        The height of motor 1 above the CoR, m.
    L_fx2 : array_like
        The height of motor 2 above the CoR, m.

    Examples
    --------
    >>> float(height_between(1.0, 0.021, -0.078))
    0.021
    """
    a, h1, h2 = (np.asarray(v, dtype=float) for v in (ratio, L_fx1, L_fx2))
    return np.asarray(a * h1 + (1.0 - a) * h2, dtype=float)


def _two_motors(c: FloatArray, top: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outputs ``f_x1 = c x + top f``, ``f_x2 = f − f_x1`` (C and D of a split)."""
    return (np.concatenate([c, -c], axis=-2),
            np.stack([top, 1.0 - top], -1)[..., None])


def static_split(a: ArrayLike) -> StateSpace:
    """A constant ratio: ``f_x1 = a f_x``, ``f_x2 = (1 − a) f_x`` (no state).

    Parameters
    ----------
    a : array_like
        The f_x1 share of the total x-force, dimensionless; any batch shape.

    Examples
    --------
    >>> static_split(0.25).D
    array([[0.25],
           [0.75]])
    """
    a_arr = np.asarray(a, dtype=float)
    batch = a_arr.shape
    c, d = _two_motors(np.zeros((*batch, 1, 0)), a_arr)
    return StateSpace(np.zeros((*batch, 0, 0)), np.zeros((*batch, 0, 1)), c, d, dt=None,
                      inputs=SPLIT_INPUTS, outputs=SPLIT_OUTPUTS)


def hybrid_split(
    a_r: ArrayLike, a_g: ArrayLike, cutoff_hz: ArrayLike, *, filter_order: int = 1, form: Form = "d"
) -> StateSpace:
    """The hybrid ``a(s) = a_r + (a_g − a_r) f_h(s)`` in either block diagram of Fig. 7.

    Parameters
    ----------
    a_r, a_g : array_like
        The ratios of the low-frequency (CoR) and high-frequency (CoG) heights.
    cutoff_hz : array_like
        Cutoff of the complementary pair, Hz.
    filter_order : int
        Order of the complementary pair (1 is the paper's; ``Hybrid.filter_order``).
    form : {"d", "c"}
        ``"d"``: Fig. 7(d), one high-pass filter,
        ``f_x1 = a_r f + (a_g − a_r) f_h f``, ``f_x2 = f − f_x1``;
        ``"c"``: Fig. 7(c), one high-pass on each of the four shares,
        ``f_x1 = a_r f − f_h(a_r f) + f_h(a_g f)``, ``f_x2`` likewise with
        ``1 − a_r``, ``1 − a_g``.

    Examples
    --------
    >>> d, c = hybrid_split(0.79, 0.27, 16.0), hybrid_split(0.79, 0.27, 16.0, form="c")
    >>> d.n_states, c.n_states
    (1, 4)
    >>> np.allclose(d.frequency_response([3.0, 30.0]), c.frequency_response([3.0, 30.0]))
    True
    """
    ar, ag = np.asarray(a_r, dtype=float), np.asarray(a_g, dtype=float)
    order = filter_order
    den = complementary_denominator(cutoff_hz, order)
    hp = realize(highpass_numerator(den, order), den)
    batch = np.broadcast_shapes(ar.shape, ag.shape, hp.batch_shape)
    hp_a = np.broadcast_to(hp.A, (*batch, order, order))
    hp_b = np.broadcast_to(hp.B, (*batch, order, 1))
    hp_c = np.broadcast_to(hp.C, (*batch, 1, order))
    hp_d = np.broadcast_to(hp.D[..., 0, 0], batch)
    gain = ag - ar
    if form == "d":
        c, d = _two_motors(gain[..., None, None] * hp_c, ar + gain * hp_d)
        states = tuple(f"f_h{i}" for i in range(order))
        return StateSpace(hp_a.copy(), hp_b.copy(), c, d, dt=None, inputs=SPLIT_INPUTS,
                          outputs=SPLIT_OUTPUTS, states=states)
    gains = (ar, ag, 1.0 - ar, 1.0 - ag)
    signs = ((-1.0, 1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 1.0))
    n = order
    a = np.zeros((*batch, 4 * n, 4 * n))
    b = np.zeros((*batch, 4 * n, 1))
    c = np.zeros((*batch, 2, 4 * n))
    top = np.broadcast_to(ar, batch).copy()
    for i, g in enumerate(gains):
        block = slice(i * n, (i + 1) * n)
        a[..., block, block] = hp_a
        b[..., block, :] = np.asarray(g)[..., None, None] * hp_b
        for row in (0, 1):
            c[..., row, block] = signs[row][i] * hp_c[..., 0, :]
        top = top + signs[0][i] * g * hp_d
    d = np.stack([top, 1.0 - top], -1)[..., None]
    states = tuple(f"f_h{j}_{i}" for j in range(1, 5) for i in range(n))
    return StateSpace(a, b, c, d, dt=None, inputs=SPLIT_INPUTS, outputs=SPLIT_OUTPUTS,
                      states=states)


def exact_height_polynomials(model: Mapping[str, ArrayLike]) -> tuple[FloatArray, FloatArray]:
    """Numerator ``[M_x2 L_g2, 0, 0]`` and denominator ``[M_t, C_x1, K_x1]`` of L_fx(s).

    The numerator of eq. (4) is ``L_fx (M_t s² + C_x1 s + K_x1) − M_x2 L_g2 s²``
    (``M_t = M_x1 + M_x2``); this height makes it vanish at every frequency.

    Parameters
    ----------
    model : mapping
        The stage's ``M_x1``, ``M_x2`` (kg), ``L_g2`` (m), ``C_x1`` (N·s/m), ``K_x1`` (N/m).

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> num, den = exact_height_polynomials(StageParameters().to_dict())
    >>> num.round(4), den
    (array([-0.2703,  0.    ,  0.    ]), array([5.377e+00, 4.300e+02, 1.100e+04]))
    """
    v = {k: np.asarray(model[k], dtype=float) for k in ("M_x1", "M_x2", "L_g2", "C_x1", "K_x1")}
    zero = np.zeros(np.broadcast_shapes(*(a.shape for a in v.values())))
    num = np.stack([v["M_x2"] * v["L_g2"] + zero, zero, zero], -1)
    den = np.stack([v["M_x1"] + v["M_x2"] + zero, v["C_x1"] + zero, v["K_x1"] + zero], -1)
    return num, den


def exact_split(model: Mapping[str, ArrayLike], L_fx1: ArrayLike, L_fx2: ArrayLike) -> StateSpace:
    """The exact decoupling drive computed on ``model``, for motors at ``L_fx1``, ``L_fx2``.

    ``a(s) = (L_fx(s) − L_fx2) / (L_fx1 − L_fx2)`` with L_fx(s) of
    :func:`exact_height_polynomials`: 0 (the CoR) at DC, ``M_x2 L_g2 / M_t`` at
    high frequency; its poles are those of the damped x suspension.

    Parameters
    ----------
    model : mapping
        The model's ``M_x1``, ``M_x2`` (kg), ``L_g2`` (m), ``C_x1`` (N·s/m), ``K_x1`` (N/m).
    L_fx1 : array_like
        The height of motor 1 above the CoR, m.
    L_fx2 : array_like
        The height of motor 2 above the CoR, m.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> p = StageParameters()
    >>> s = exact_split(p.to_dict(), p.L_fx1, p.L_fx2)
    >>> s.n_states, round(float(s.D[0, 0]), 4)     # a at high frequency
    (2, 0.2801)
    """
    h = realize(*exact_height_polynomials(model))
    h1, h2 = np.asarray(L_fx1, dtype=float), np.asarray(L_fx2, dtype=float)
    span = h1 - h2
    c, d = _two_motors(h.C / span[..., None, None], (h.D[..., 0, 0] - h2) / span)
    batch = d.shape[:-2]
    return StateSpace(np.broadcast_to(h.A, (*batch, 2, 2)).copy(),
                      np.broadcast_to(h.B, (*batch, 2, 1)).copy(), c, d, dt=None,
                      inputs=SPLIT_INPUTS, outputs=SPLIT_OUTPUTS, states=("L_fx0", "L_fx1"))

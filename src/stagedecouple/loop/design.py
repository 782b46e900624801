"""Pole assignment: SISO controllers from the Diophantine equation, and their PID form.

Section V-B of the paper closes the x and θ_y loops with single-input single-output
controllers ``c1(s)``, ``c2(s)`` "designed with a pole assignment approach [16], without
considering the coupling transfer functions", with every closed-loop pole at 20 Hz.
Reference [16] is Goodwin, Graebe and Salgado, *Control System Design* (2000), Sec. 7.2:
for a plant ``G(s) = B(s)/A(s)`` and a controller ``C(s) = P(s)/L(s)`` the closed-loop
characteristic polynomial is ``A(s) L(s) + B(s) P(s)``, and choosing it equal to a target
``A_cl(s)`` is a linear equation in the coefficients of ``L`` and ``P`` whose matrix is the
Sylvester matrix of ``A`` and ``B`` (Theorem 7.1: a unique solution for every ``A_cl`` of
degree ``2n - 1`` exactly when ``A`` and ``B`` are coprime).

Polynomials are 1-D coefficient arrays, highest power of s first (the :func:`numpy.polyval`
convention); roots are in rad/s, frequencies at the interface in Hz.

Contents
--------
:func:`solve_diophantine`
    ``A L + B P = A_cl`` for a plant of any order, with or without an integrator.
:func:`closed_loop_polynomial`, :func:`target_from_roots`
    Targets ``A_cl``: every pole at ``-2π f``, or an explicit list of roots.
:class:`Controller`
    The result ``P/L`` (``L`` monic).
:class:`PIDController`, :func:`design_pid`
    The PID-with-filter form ``(b2 s² + b1 s + b0) / (s (s + a1))`` for second-order plants,
    and its parallel gains ``kp, ki, kd, tau``.
:class:`SecondOrderAxis`, :func:`nominal_axis_models`, :func:`design_axis_controllers`
    The nominal x and θ_y models of the stage and the two controllers of Fig. 9.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import KW_ONLY, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import positive
from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters

NominalModel = Literal["suspended", "rigid"]
"""The axis models the SISO controllers are designed on (see :func:`nominal_axis_coefficients`)."""
NOMINAL_MODELS: tuple[NominalModel, ...] = ("suspended", "rigid")

__all__ = [
    "NOMINAL_MODELS",
    "Controller",
    "NominalModel",
    "PIDController",
    "SecondOrderAxis",
    "closed_loop_polynomial",
    "design_axis_controllers",
    "design_pid",
    "nominal_axis_coefficients",
    "nominal_axis_models",
    "pid_polynomials",
    "solve_diophantine",
    "target_from_roots",
]

_SINGULAR_RTOL = 1e-11
"""Smallest admissible ratio of extreme singular values of the (scaled) Sylvester matrix."""

_RESIDUAL_RTOL = 1e-8
"""Largest admissible relative residual of the solved (scaled) Sylvester system."""


# --------------------------------------------------------------------------- helpers


def _poly(name: str, value: ArrayLike, allow_zero: bool = False) -> FloatArray:
    """A validated real coefficient array, leading zeros removed, read-only.

    The zero polynomial is refused unless ``allow_zero`` (then it is ``[0.0]``).
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raw = np.asarray(None)
    if raw.dtype.kind not in "biufc":
        raise InputError(f"{name} must be a sequence of polynomial coefficients, got {value!r}")
    if np.iscomplexobj(raw):
        if np.any(np.imag(raw) != 0.0):
            raise InputError(f"{name} must have real coefficients, got {value!r}")
        raw = np.real(raw)
    arr = np.atleast_1d(np.asarray(raw, dtype=float))
    if arr.ndim != 1:
        raise InputError(f"{name} must be a 1-D coefficient array, got shape {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must have finite coefficients, got {arr.tolist()!r}")
    nonzero = np.flatnonzero(arr)
    if nonzero.size == 0:
        if allow_zero:
            return _read_only([0.0])
        raise InputError(f"{name} must not be the zero polynomial")
    out = arr[nonzero[0]:].copy()
    out.setflags(write=False)
    return out


def _degree(p: FloatArray) -> int:
    return int(p.size - 1)


def _convolution_matrix(p: FloatArray, columns: int) -> FloatArray:
    """The (deg p + columns) × columns Toeplitz matrix T with ``T @ x == np.polymul(p, x)``."""
    rows = p.size + columns - 1
    t = np.zeros((rows, columns))
    for j in range(columns):
        t[j:j + p.size, j] = p
    return t


def _rescale(p: FloatArray, w0: float) -> FloatArray:
    """Coefficients of ``p(w0 σ)`` in σ: the coefficient of s^k times ``w0**k``."""
    powers = np.arange(p.size - 1, -1, -1, dtype=float)
    return np.asarray(p * w0**powers, dtype=float)


def _frequency_scale(p: FloatArray) -> float:
    """Geometric mean of the magnitudes of the non-zero roots of ``p`` (1 if there are none)."""
    if p.size < 2:
        return 1.0
    mags = np.abs(np.roots(p))
    mags = mags[mags > 0.0]
    if mags.size == 0:
        return 1.0
    return float(np.exp(np.mean(np.log(mags))))


def _equilibrate(m: FloatArray, sweeps: int = 40) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ruiz scaling: ``E = diag(r) m diag(c)`` with rows and columns of unit max-norm."""
    e = np.array(m, dtype=float)
    r = np.ones(e.shape[0])
    c = np.ones(e.shape[1])
    for _ in range(sweeps):
        rn = np.sqrt(np.max(np.abs(e), axis=1))
        cn = np.sqrt(np.max(np.abs(e), axis=0))
        rn[rn == 0.0] = 1.0
        cn[cn == 0.0] = 1.0
        e = e / rn[:, None] / cn[None, :]
        r, c = r / rn, c / cn
        if np.all(np.abs(rn - 1.0) < 1e-3) and np.all(np.abs(cn - 1.0) < 1e-3):
            break
    return e, r, c


def _shared_roots(a: FloatArray, b: FloatArray) -> list[complex]:
    """Roots of ``a`` at which ``b`` (nearly) vanishes."""
    if a.size < 2:
        return []
    shared = []
    scale = float(np.max(np.abs(b)))
    for r in np.roots(a):
        size = max(1.0, abs(r)) ** _degree(b)
        if abs(np.polyval(b, r)) <= 1e-6 * scale * size:
            shared.append(complex(r))
    return shared


def _format_roots(roots: list[complex]) -> str:
    parts = []
    for r in roots:
        parts.append(f"{r.real:.6g}" if abs(r.imag) <= 1e-12 * max(1.0, abs(r)) else f"{r:.6g}")
    return ", ".join(parts)


def _read_only(x: ArrayLike) -> FloatArray:
    out = np.array(x, dtype=float)
    out.setflags(write=False)
    return out


# --------------------------------------------------------------------------- the controller


@dataclass(frozen=True, eq=False, init=False)
class Controller:
    """A SISO controller ``C(s) = P(s) / L(s)`` with ``L`` monic.

    Parameters
    ----------
    P : array_like
        Numerator coefficients, highest power of s first.
    L : array_like
        Denominator coefficients, highest power of s first. A non-monic ``L`` is
        normalized: ``P`` and ``L`` are both divided by its leading coefficient (the
        transfer function does not change).

    Raises
    ------
    InputError
        Non-finite or non-real coefficients, a zero polynomial, or an improper controller
        (``deg P > deg L``).

    Examples
    --------
    >>> c = Controller(P=[2.0, 4.0], L=[2.0, 0.0])   # (2 s + 4) / (2 s) = 1 + 2/s
    >>> c.P, c.L
    (array([1., 2.]), array([1., 0.]))
    >>> c.has_integrator, c.response([1.0]).round(4)
    (True, array([1.-0.3183j]))
    """

    P: FloatArray
    L: FloatArray

    def __init__(self, P: ArrayLike, L: ArrayLike) -> None:
        p = _poly("P", P, allow_zero=True)  # the zero controller P = [0] is allowed
        den = _poly("L", L)
        if _degree(p) > _degree(den):
            raise InputError(
                f"P has degree {_degree(p)} > degree {_degree(den)} of L: the controller "
                f"would be improper"
            )
        lead = den[0]
        object.__setattr__(self, "P", _read_only(p / lead))
        object.__setattr__(self, "L", _read_only(den / lead))

    @property
    def numerator(self) -> FloatArray:
        """``P``, the numerator (the name the closed loop reads)."""
        return self.P

    @property
    def denominator(self) -> FloatArray:
        """``L``, the denominator (the name the closed loop reads)."""
        return self.L

    @property
    def has_integrator(self) -> bool:
        """True when ``L(0) = 0`` exactly (a pole at s = 0)."""
        return bool(self.L[-1] == 0.0)

    def response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """``C(j 2π f)`` at the frequencies ``f`` in Hz (infinite at 0 Hz with an integrator).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies, Hz.

        Examples
        --------
        >>> Controller(P=[1.0], L=[1.0, 1.0]).response([0.0]).round(6)
        array([1.+0.j])
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray(np.polyval(self.P, s) / np.polyval(self.L, s), dtype=complex)

    def to_control(self) -> Any:
        """The controller as a :class:`control.TransferFunction`.

        Examples
        --------
        >>> Controller(P=[1.0, 2.0], L=[1.0, 0.0]).to_control().poles()
        array([0.+0.j])
        """
        import control

        return control.tf(self.P.tolist(), self.L.tolist())

    def to_dict(self) -> dict[str, list[float]]:
        """``{"P": [...], "L": [...]}``, plain lists for JSON.

        Examples
        --------
        >>> Controller(P=[1.0, 2.0], L=[1.0, 0.0]).to_dict()
        {'P': [1.0, 2.0], 'L': [1.0, 0.0]}
        """
        return {"P": self.P.tolist(), "L": self.L.tolist()}


# --------------------------------------------------------------------------- targets


def closed_loop_polynomial(*, pole_hz: float = 20.0, order: int = 4) -> FloatArray:
    """The default target ``A_cl(s) = (s + 2π f)^order``: every pole at ``-2π f`` rad/s.

    Parameters
    ----------
    pole_hz : float
        The pole frequency ``f`` in Hz (positive; the paper uses 20 Hz).
    order : int
        The number of poles, the degree of ``A_cl``: 4 for the PID-with-filter loop of a
        second-order axis, ``2n - 1`` (``2n`` with an integrator) for an n-th order plant.

    Returns
    -------
    ndarray
        Monic coefficients, highest power first.

    Examples
    --------
    >>> closed_loop_polynomial(pole_hz=1.0 / (2.0 * 3.141592653589793), order=2)
    array([1., 2., 1.])
    >>> float(closed_loop_polynomial(pole_hz=20.0)[1] / (4 * 2 * 3.141592653589793))
    20.0
    """
    if isinstance(pole_hz, bool) or not isinstance(pole_hz, int | float):
        raise InputError(f"pole_hz must be a number, got {pole_hz!r}")
    if not math.isfinite(pole_hz) or pole_hz <= 0.0:
        raise InputError(f"pole_hz must be a finite, positive frequency in Hz, got {pole_hz!r}")
    try:
        n = operator.index(order)
    except TypeError:
        raise InputError(f"order must be an integer, got {order!r}") from None
    if isinstance(order, bool) or n < 1:
        raise InputError(f"order must be a positive integer, got {order!r}")
    w = 2.0 * math.pi * float(pole_hz)
    # binomial coefficients C(n, k) w^k, exact up to rounding of w^k
    return _read_only([math.comb(n, k) * w**k for k in range(n + 1)])


def target_from_roots(roots: ArrayLike) -> FloatArray:
    """The monic target ``A_cl(s) = Π (s - r_i)`` from closed-loop poles ``r_i`` in rad/s.

    Parameters
    ----------
    roots : array_like
        Closed-loop poles in rad/s; complex ones must come in conjugate pairs so that
        ``A_cl`` is real.

    Raises
    ------
    InputError
        No roots, non-finite roots, or complex roots without their conjugates.

    Examples
    --------
    >>> target_from_roots([-1.0, -2.0])
    array([1., 3., 2.])
    >>> target_from_roots([-1 + 1j, -1 - 1j])
    array([1., 2., 2.])
    """
    try:
        r = np.atleast_1d(np.asarray(roots, dtype=complex))
    except (TypeError, ValueError):
        raise InputError(f"roots must be a sequence of numbers, got {roots!r}") from None
    if r.ndim != 1 or r.size == 0:
        raise InputError(f"roots must be a non-empty 1-D sequence, got {roots!r}")
    if not np.all(np.isfinite(r)):
        raise InputError(f"roots must be finite, got {r.tolist()!r}")
    coeffs = np.poly(r)
    scale = float(np.max(np.abs(coeffs)))
    if np.iscomplexobj(coeffs) and float(np.max(np.abs(np.imag(coeffs)))) > 1e-9 * scale:
        raise InputError(
            "roots must come in complex-conjugate pairs (the closed-loop polynomial is real)"
        )
    return _read_only(np.real(coeffs))


# --------------------------------------------------------------------------- pole assignment


def solve_diophantine(
    A: ArrayLike,
    B: ArrayLike,
    Acl: ArrayLike,
    *,
    controller_degree: int | None = None,
    integrator: bool = False,
) -> Controller:
    r"""Solve ``A(s) L(s) + B(s) P(s) = A_cl(s)`` for the controller ``C = P/L``.

    The plant is ``G = B/A`` of order ``n = deg A``, strictly proper or proper
    (``deg B <= n``). The controller has ``deg L = deg P = n_l`` (proper). Writing every
    polynomial by its coefficients, highest power first, the coefficients of
    ``s^N, ..., s^0`` (``N = n + n_l``) of the equation form the linear system

    .. math::

        M_e \, [\ell_{n_l}, \dots, \ell_0,\; p_{n_l}, \dots, p_0]^T = [c_N, \dots, c_0]^T,
        \qquad M_e = [\, T_{n_l+1}(A) \mid T_{n_l+1}(B) \,],

    where ``T_m(X)`` is the ``(N+1) × m`` convolution (banded Toeplitz) matrix whose
    column ``j`` holds the coefficients of ``X`` (``B`` padded to ``n + 1`` of them) shifted
    down ``j`` rows, so that ``T_m(X) x`` are the coefficients of ``X(s) x(s)``. For
    ``n_l = n - 1`` this is the ``2n × 2n`` Sylvester matrix of Goodwin, Graebe and
    Salgado, *Control System Design*, Sec. 7.2, Theorem 7.1: it is nonsingular exactly
    when ``A`` and ``B`` are coprime, and then every ``A_cl`` of degree ``2n - 1`` is
    reached by one controller.

    With ``integrator=True`` the controller is ``L(s) = s L̄(s)`` with ``deg L̄ = n_l - 1``,
    i.e. the same equation is solved for the augmented plant ``B / (A s)``:
    ``M_e = [T_{n_l}(A s) | T_{n_l+1}(B)]``, square ``(2n+1) × (2n+1)`` for the default
    ``n_l = n``. The loop then rejects constant disturbances with zero error.

    The system is solved with :func:`numpy.linalg.solve` (the square, default case) or
    :func:`numpy.linalg.lstsq` (a larger ``controller_degree``: a family of solutions, of
    which the minimum-norm one is returned), after the substitution ``s = ω₀ σ`` with ω₀
    the geometric mean of the target's pole magnitudes and a row/column (Ruiz)
    equilibration, which keep the Sylvester matrix well conditioned for closed-loop poles
    far from 1 rad/s. Coprimeness is judged on the equilibrated square Sylvester matrix of
    ``A`` and ``B`` alone. Closed-loop poles many decades *below* the plant's own dynamics
    remain ill-conditioned whatever the algorithm (``A L + B P`` then cancels in its
    coefficients); a relative residual above 1e-8 is refused.

    The returned ``L`` is normalized monic, so ``A L + B P`` equals ``A_cl`` up to a
    constant factor (exactly ``A_cl`` when ``A_cl`` has the leading coefficient ``a_n``
    of a strictly proper plant); the closed-loop poles are the roots of ``A_cl``.

    Parameters
    ----------
    A : array_like
        Plant denominator, degree ``n >= 1``.
    B : array_like
        Plant numerator, degree at most ``n``.
    Acl : array_like
        Target closed-loop polynomial, degree ``n + n_l``
        (see :func:`closed_loop_polynomial`, :func:`target_from_roots`).
    controller_degree : int, optional
        ``n_l = deg L = deg P``, including the integrator. Default (and minimum) ``n - 1``,
        or ``n`` with ``integrator=True``.
    integrator : bool
        Force ``L(0) = 0``.

    Returns
    -------
    Controller
        ``P`` and monic ``L``.

    Raises
    ------
    InputError
        Bad coefficients (non-finite, non-real, zero polynomial), ``deg B > deg A``,
        ``deg A < 1``, a ``controller_degree`` below the minimum, an ``Acl`` of the wrong
        degree, or ``A`` (``A s`` with an integrator) and ``B`` sharing a root, which makes
        the Sylvester matrix singular. The message names the parameter.

    Examples
    --------
    A rigid body ``1/s²`` with all three closed-loop poles at -1 rad/s: the
    lead controller ``(3 s + 1)/(s + 3)``.

    >>> c = solve_diophantine([1.0, 0.0, 0.0], [1.0], [1.0, 3.0, 3.0, 1.0])
    >>> c.P, c.L
    (array([3., 1.]), array([1., 3.]))

    The same plant with an integrator, four poles at -1: ``(6 s² + 4 s + 1)/(s (s + 4))``.

    >>> c = solve_diophantine([1.0, 0.0, 0.0], [1.0], [1.0, 4.0, 6.0, 4.0, 1.0], integrator=True)
    >>> c.P, c.L
    (array([6., 4., 1.]), array([1., 4., 0.]))
    """
    a = _poly("A", A)
    b = _poly("B", B)
    acl = _poly("Acl", Acl)
    n = _degree(a)
    if n < 1:
        raise InputError(f"A must have degree at least 1 (a dynamic plant), got {a.tolist()!r}")
    if _degree(b) > n:
        raise InputError(
            f"B has degree {_degree(b)} > degree {n} of A: the plant B/A is improper"
        )
    if not isinstance(integrator, bool | np.bool_):
        raise InputError(f"integrator must be True or False, got {integrator!r}")
    k = 1 if integrator else 0
    minimum = n - 1 + k
    if controller_degree is None:
        n_l = minimum
    else:
        try:
            n_l = operator.index(controller_degree)
        except TypeError:
            raise InputError(
                f"controller_degree must be an integer, got {controller_degree!r}"
            ) from None
        if isinstance(controller_degree, bool) or n_l < minimum:
            raise InputError(
                f"controller_degree must be at least n - 1{' + 1' if k else ''} = {minimum} "
                f"for a plant of order n = {n}{' with an integrator' if k else ''}, "
                f"got {controller_degree!r}"
            )
    expected = n + n_l
    if _degree(acl) != expected:
        raise InputError(
            f"Acl must have degree n + n_l = {n} + {n_l} = {expected} (plant order n, "
            f"controller degree n_l{' including the integrator' if k else ''}), "
            f"got degree {_degree(acl)}"
        )

    a_eff: FloatArray = np.asarray(np.polymul(a, [1.0, 0.0]) if k else a, dtype=np.float64)
    b_pad = np.concatenate([np.zeros(n + 1 - b.size), b])

    cols_l = n_l - k + 1
    cols_p = n_l + 1

    # Coprimeness is a property of A and B alone: the square Sylvester matrix of the
    # minimal controller degree, equilibrated, is singular exactly when they share a root.
    square = _equilibrate(
        np.hstack([_convolution_matrix(a_eff, n), _convolution_matrix(b_pad, n + k)])
    )[0]
    sv = np.linalg.svd(square, compute_uv=False)
    if sv[-1] <= _SINGULAR_RTOL * sv[0]:
        shared = _shared_roots(a_eff, b)
        which = "A·s (A with the integrator)" if k else "A"
        if shared:
            detail = f"they share the root(s) s = {_format_roots(shared)}"
        else:
            detail = "they nearly share a root"
        hint = (
            " (B(0) = 0: a plant zero at s = 0 cancels the integrator)"
            if k and abs(b[-1]) <= 1e-12 * float(np.max(np.abs(b)))
            else ""
        )
        raise InputError(
            f"{which} and B are not coprime: {detail}{hint}; the Sylvester matrix is "
            f"singular and the poles cannot be assigned"
        )

    # s = w0 σ: polynomials in σ, each normalized to unit max-norm, then the matrix
    # equilibrated (row and column scaling); the unknowns are scaled back below.
    w0 = _frequency_scale(acl)
    a_s = _rescale(a_eff, w0)
    b_s = _rescale(b_pad, w0)
    c_s = _rescale(acl, w0)
    alpha, beta = float(np.max(np.abs(a_s))), float(np.max(np.abs(b_s)))
    a_s, b_s, c_s = a_s / alpha, b_s / beta, c_s / float(np.max(np.abs(c_s)))
    m_e = np.hstack([_convolution_matrix(a_s, cols_l), _convolution_matrix(b_s, cols_p)])
    e, row_scale, col_scale = _equilibrate(m_e)
    rhs = row_scale * c_s
    if e.shape[0] == e.shape[1]:
        y = np.linalg.solve(e, rhs)
    else:  # a larger controller degree: the minimum-norm member of the family
        y = np.linalg.lstsq(e, rhs, rcond=None)[0]
    x = col_scale * y
    residual = float(np.linalg.norm(m_e @ x - c_s)) / float(np.linalg.norm(c_s))
    if residual > _RESIDUAL_RTOL:
        raise InputError(
            f"Acl cannot be reached accurately: the Sylvester system is too ill-conditioned "
            f"for these closed-loop poles (relative residual {residual:.3g})"
        )

    l_bar_s = x[:cols_l]
    p_s = x[cols_l:] * (alpha / beta)
    if abs(l_bar_s[0]) <= 1e-12 * float(np.max(np.abs(x))):
        raise InputError(
            f"Acl: the solution has deg L < {n_l}, i.e. an improper controller for this "
            f"biproper plant; choose other closed-loop poles or a larger controller_degree"
        )
    # back from σ to s: the coefficient of σ^j becomes that of s^j divided by w0^j
    l_bar = _rescale(l_bar_s, 1.0 / w0)
    p = _rescale(p_s, 1.0 / w0)
    den = np.concatenate([l_bar, [0.0]]) if k else l_bar
    return Controller(P=p, L=den)


# --------------------------------------------------------------------------- PID form


@dataclass(frozen=True)
class PIDController:
    r"""The PID-with-filter controller ``C(s) = (b2 s² + b1 s + b0) / (s (s + a1))``.

    Polynomial form (what pole assignment gives for a second-order plant with an
    integrator) and parallel form

    .. math::

        C(s) = k_p + \frac{k_i}{s} + \frac{k_d s}{\tau s + 1}

    are the same controller. Over the common denominator ``s (τ s + 1)``:

    ``kp + ki/s + kd s/(τ s + 1) = [(kp τ + kd) s² + (kp + ki τ) s + ki] / [s (τ s + 1)]``,

    and dividing through by ``τ`` to make the denominator ``s (s + a1)``:

    - ``a1 = 1/τ``,
    - ``b2 = kp + kd a1``,   ``b1 = kp a1 + ki``,   ``b0 = ki a1``,

    inverted as

    - ``τ = 1/a1``,   ``ki = b0/a1``,   ``kp = (b1 a1 - b0)/a1²``,
    - ``kd = (b2 a1² - b1 a1 + b0)/a1³``.

    (Check: the residue of ``C`` at ``s = 0`` is ``b0/a1 = ki``; ``C(∞) = b2 = kp + kd/τ``.)
    ``a1 < 0`` is allowed and means an unstable derivative filter (``τ < 0``); ``a1 = 0``
    has no parallel form (a double integrator) and is refused.

    Parameters
    ----------
    b2, b1, b0 : float
        Numerator coefficients.
    a1 : float
        The derivative-filter pole is at ``s = -a1``.

    Examples
    --------
    >>> c = PIDController(b2=6.0, b1=4.0, b0=1.0, a1=4.0)
    >>> c.kp, c.ki, c.kd, c.tau
    (0.9375, 0.25, 1.265625, 0.25)
    >>> PIDController.from_parallel(c.kp, c.ki, c.kd, c.tau) == c
    True
    """

    b2: float
    b1: float
    b0: float
    a1: float

    def __post_init__(self) -> None:
        for name in ("b2", "b1", "b0", "a1"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise InputError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.a1 == 0.0:
            raise InputError(
                "a1 must be non-zero: C(s) = (b2 s² + b1 s + b0)/s² has no PID-with-filter form"
            )

    @classmethod
    def from_polynomial(cls, P: ArrayLike, L: ArrayLike) -> PIDController:
        """From ``P(s)/L(s)`` with ``L = c (s² + a1 s)`` and ``deg P <= 2``.

        Parameters
        ----------
        P : array_like
            Numerator coefficients of ``C(s)``, highest power of s (rad/s) first,
            degree at most 2.
        L : array_like
            Denominator coefficients ``c (s² + a1 s)``, highest power first.

        Examples
        --------
        >>> PIDController.from_polynomial([12.0, 8.0, 2.0], [2.0, 8.0, 0.0])
        PIDController(b2=6.0, b1=4.0, b0=1.0, a1=4.0)
        """
        c = Controller(P=P, L=L)
        if c.L.size != 3 or c.L[-1] != 0.0:
            raise InputError(
                f"L must be c·s·(s + a1) (degree 2 with L(0) = 0) for the PID form, "
                f"got {c.L.tolist()!r} (normalized monic)"
            )
        p = np.concatenate([np.zeros(3 - c.P.size), c.P])
        return cls(b2=float(p[0]), b1=float(p[1]), b0=float(p[2]), a1=float(c.L[1]))

    @classmethod
    def from_controller(cls, controller: Controller) -> PIDController:
        """From a :class:`Controller` of the form ``P/(s (s + a1))``.

        Parameters
        ----------
        controller : Controller
            A controller whose denominator is ``c s (s + a1)`` and whose numerator has
            degree at most 2.

        Examples
        --------
        >>> PIDController.from_controller(Controller(P=[6.0, 4.0, 1.0], L=[1.0, 4.0, 0.0]))
        PIDController(b2=6.0, b1=4.0, b0=1.0, a1=4.0)
        """
        return cls.from_polynomial(controller.P, controller.L)

    @classmethod
    def from_parallel(cls, kp: float, ki: float, kd: float, tau: float) -> PIDController:
        """From the parallel gains: ``a1 = 1/τ``, ``b2 = kp + kd/τ``, ``b1 = kp/τ + ki``,
        ``b0 = ki/τ``.

        Parameters
        ----------
        kp : float
            Proportional gain, in the unit of the loop (N/m for x, N·m/rad for θ_y).
        ki : float
            Integral gain, that unit per second.
        kd : float
            Derivative gain, that unit times seconds.
        tau : float
            Time constant of the derivative filter, s (positive).

        Examples
        --------
        >>> PIDController.from_parallel(kp=1.0, ki=2.0, kd=0.5, tau=0.25)
        PIDController(b2=3.0, b1=6.0, b0=8.0, a1=4.0)
        """
        values = {"kp": kp, "ki": ki, "kd": kd, "tau": tau}
        for name, value in values.items():
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise InputError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"{name} must be finite, got {value!r}")
        if tau == 0.0:
            raise InputError("tau must be non-zero (the derivative filter time constant)")
        a1 = 1.0 / tau
        return cls(b2=kp + kd * a1, b1=kp * a1 + ki, b0=ki * a1, a1=a1)

    @property
    def tau(self) -> float:
        """Derivative-filter time constant ``τ = 1/a1``, s."""
        return 1.0 / self.a1

    @property
    def ki(self) -> float:
        """Integral gain ``ki = b0/a1``."""
        return self.b0 / self.a1

    @property
    def kp(self) -> float:
        """Proportional gain ``kp = (b1 a1 - b0)/a1²``."""
        return (self.b1 * self.a1 - self.b0) / self.a1**2

    @property
    def kd(self) -> float:
        """Derivative gain ``kd = (b2 a1² - b1 a1 + b0)/a1³``."""
        return (self.b2 * self.a1**2 - self.b1 * self.a1 + self.b0) / self.a1**3

    @property
    def numerator(self) -> FloatArray:
        """``[b2, b1, b0]``."""
        return _read_only([self.b2, self.b1, self.b0])

    @property
    def denominator(self) -> FloatArray:
        """``[1, a1, 0]``."""
        return _read_only([1.0, self.a1, 0.0])

    def to_controller(self) -> Controller:
        """The same controller as a :class:`Controller` ``P/L``.

        Examples
        --------
        >>> PIDController(6.0, 4.0, 1.0, 4.0).to_controller().L
        array([1., 4., 0.])
        """
        return Controller(P=self.numerator, L=self.denominator)

    def response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """``C(j 2π f)`` from the polynomial form, f in Hz.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies, Hz.

        Examples
        --------
        >>> PIDController(0.0, 1.0, 0.0, 1.0).response([1 / (2 * 3.141592653589793)])
        array([0.5-0.5j])
        """
        return self.to_controller().response(frequency_hz)

    def to_control(self) -> Any:
        """The controller as a :class:`control.TransferFunction`.

        Examples
        --------
        >>> PIDController(6.0, 4.0, 1.0, 4.0).to_control().poles()
        array([-4.+0.j,  0.+0.j])
        """
        return self.to_controller().to_control()

    def to_dict(self) -> dict[str, float]:
        """Both forms: ``b2, b1, b0, a1`` and ``kp, ki, kd, tau``.

        Examples
        --------
        >>> PIDController(6.0, 4.0, 1.0, 4.0).to_dict()["kd"]
        1.265625
        """
        return {
            "b2": self.b2, "b1": self.b1, "b0": self.b0, "a1": self.a1,
            "kp": self.kp, "ki": self.ki, "kd": self.kd, "tau": self.tau,
        }


@dataclass(frozen=True)
class SecondOrderAxis:
    """A second-order SISO plant ``gain / (inertia s² + damping s + stiffness)``.

    Parameters
    ----------
    inertia : float
        Mass (kg) or moment of inertia (kg·m²); positive.
    damping : float
        N/(m/s) or N·m/(rad/s).
    stiffness : float
        N/m or N·m/rad.
    gain : float
        Input gain (non-zero), 1 for a force or torque input.
    name : str
        A label, e.g. ``"x"`` or ``"theta_y"``.

    Examples
    --------
    >>> ax = SecondOrderAxis(2.0, 3.0, 4.0, name="demo")
    >>> ax.denominator, ax.numerator
    (array([2., 3., 4.]), array([1.]))
    >>> ax.response([0.0])
    array([0.25+0.j])
    """

    inertia: float
    damping: float
    stiffness: float
    _: KW_ONLY
    gain: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        for field_name in ("inertia", "damping", "stiffness", "gain"):
            value = getattr(self, field_name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise InputError(f"{field_name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"{field_name} must be finite, got {value!r}")
            object.__setattr__(self, field_name, float(value))
        if self.inertia <= 0.0:
            raise InputError(f"inertia must be positive, got {self.inertia!r}")
        if self.gain == 0.0:
            raise InputError("gain must be non-zero (the axis would not be controllable)")

    @property
    def numerator(self) -> FloatArray:
        """``B = [gain]``."""
        return _read_only([self.gain])

    @property
    def denominator(self) -> FloatArray:
        """``A = [inertia, damping, stiffness]``."""
        return _read_only([self.inertia, self.damping, self.stiffness])

    @property
    def natural_frequency_hz(self) -> float:
        """``sqrt(stiffness/inertia) / 2π`` (NaN for a negative stiffness)."""
        if self.stiffness < 0.0:
            return math.nan
        return math.sqrt(self.stiffness / self.inertia) / (2.0 * math.pi)

    def response(self, frequency_hz: ArrayLike) -> ComplexArray:
        """``B/A`` at ``s = j 2π f``, f in Hz.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies, Hz.
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return np.asarray(self.gain / np.polyval(self.denominator, s), dtype=complex)

    def to_control(self) -> Any:
        """The plant as a :class:`control.TransferFunction`."""
        import control

        return control.tf(self.numerator.tolist(), self.denominator.tolist())

    def to_dict(self) -> dict[str, float | str]:
        """The fields as a plain dictionary."""
        return {
            "name": self.name, "inertia": self.inertia, "damping": self.damping,
            "stiffness": self.stiffness, "gain": self.gain,
        }


def design_pid(
    axis: SecondOrderAxis, *, pole_hz: float = 20.0, roots: ArrayLike | None = None
) -> PIDController:
    """The PID-with-filter controller placing the 4 closed-loop poles of a second-order axis.

    With ``B/A = b/(m s² + c s + k)`` and ``C = (b2 s² + b1 s + b0)/(s (s + a1))`` the
    characteristic polynomial is

    ``m s⁴ + (c + m a1) s³ + (k + c a1 + b b2) s² + (k a1 + b b1) s + b b0``,

    and equating it to ``m (s + ω)⁴``, ``ω = 2π pole_hz``, gives
    ``a1 = 4ω - c/m``, ``b2 = (6 m ω² - k - c a1)/b``, ``b1 = (4 m ω³ - k a1)/b``,
    ``b0 = m ω⁴/b``. It is computed by :func:`solve_diophantine` with an integrator.

    Parameters
    ----------
    axis : SecondOrderAxis
        The nominal plant.
    pole_hz : float
        All four closed-loop poles at ``-2π pole_hz`` rad/s (ignored when ``roots`` is given).
    roots : array_like, optional
        Four closed-loop poles in rad/s instead.

    Examples
    --------
    >>> c = design_pid(SecondOrderAxis(1.0, 0.0, 0.0), pole_hz=1 / (2 * 3.141592653589793))
    >>> c
    PIDController(b2=6.0, b1=4.0, b0=1.0, a1=4.0)
    """
    if roots is None:
        pole_hz = positive("pole_hz", pole_hz)
        num, den = pid_polynomials(axis.inertia, axis.damping, axis.stiffness, pole_hz)
        b2, b1, b0 = (float(v) / axis.gain for v in num)
        return PIDController(b2=b2, b1=b1, b0=b0, a1=float(den[1]))
    acl = target_from_roots(roots)
    if _degree(acl) != 4:
        raise InputError(f"roots must be 4 closed-loop poles, got {_degree(acl)}")
    controller = solve_diophantine(axis.denominator, axis.numerator, acl, integrator=True)
    return PIDController.from_controller(controller)


def pid_polynomials(
    m: ArrayLike, c: ArrayLike, k: ArrayLike, pole_hz: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Numerators ``[b2, b1, b0]`` and denominators ``[1, a1, 0]`` placing 4 poles at −2π f.

    The closed form of the Diophantine equation for ``1/(m s² + c s + k)`` and
    ``(b2 s² + b1 s + b0)/(s (s + a1))`` with target ``m (s + ω)⁴``:
    ``a1 = 4ω − c/m``, ``b2 = 6 m ω² − k − c a1``, ``b1 = 4 m ω³ − k a1``, ``b0 = m ω⁴``.
    Element-wise over arrays (one design or a sweep); :func:`design_pid` is the
    batch of one, and the tests check it against :func:`solve_diophantine`.

    Parameters
    ----------
    m, c, k : array_like
        Inertia, damping and stiffness of the axis model.
    pole_hz : array_like
        Frequency of the four closed-loop poles, Hz.

    Returns
    -------
    (ndarray, ndarray)
        Coefficients, highest power first, shapes ``(..., 3)``.

    Examples
    --------
    >>> num, den = pid_polynomials(1.0, 0.0, 0.0, 1 / (2 * np.pi))
    >>> num, den
    (array([6., 4., 1.]), array([1., 4., 0.]))
    """
    m_a, c_a, k_a = (np.asarray(v, dtype=float) for v in (m, c, k))
    w = 2.0 * np.pi * np.asarray(pole_hz, dtype=float)
    a1 = 4.0 * w - c_a / m_a
    num = np.stack(np.broadcast_arrays(6.0 * m_a * w**2 - k_a - c_a * a1,
                                       4.0 * m_a * w**3 - k_a * a1, m_a * w**4), -1)
    den = np.stack([np.ones_like(a1), a1, np.zeros_like(a1)], -1)
    return num, den


# --------------------------------------------------------------------------- the stage axes


def nominal_axis_models(
    params: StageParameters, nominal_model: NominalModel = "suspended"
) -> tuple[SecondOrderAxis, SecondOrderAxis]:
    r"""The nominal second-order models of the x and θ_y axes, coupling left out.

    **x axis**, ``x_m/f_x ≈ 1/((M_x1 + M_x2) s² + C_x1 s + K_x1)``. The whole moving mass
    ``M_x1 + M_x2`` moves together on the air-bearing suspension ``K_x1, C_x1``. It is the
    x row of the plant with the pitch held, ``θ_y ≡ 0`` (the job of ``c2``): then
    ``x_m = x_g1`` and the force acts on the total mass whatever its height ``L_fx``. It is
    also exact at DC for the CoR drive (``g11(0) = 1/K_x1`` at ``L_fx = 0``). With the pitch
    free, eq. (3) differs from it near the pitch mode (about 17 Hz) and by a few percent at
    high frequency, where the measurement point ``L_m`` picks up some pitch.

    **θ_y axis**, ``θ_y/τ_y ≈ 1/(J_hf s² + C_y s + (K_y - M_x2 g L_g2))`` with the
    high-frequency inertia

    .. math::

        J_{hf} = J_y + \frac{M_{x1} M_{x2}}{M_{x1} + M_{x2}} L_{g2}^2
               = \lim_{s\to\infty} \frac{1}{s^2\, g_{22}(s)} .

    Why: eq. (6) is exactly ``g22 = Z_x / D`` with ``Z_x = (M_x1 + M_x2) s² + C_x1 s + K_x1``
    and ``D = Z_x Z_θ - (M_x2 L_g2 s²)²``, ``Z_θ = (J_y + M_x2 L_g2²) s² + C_y s + K_θ``, so
    the pitch impedance the controller sees is

    ``1/g22 = Z_θ - (M_x2 L_g2)² s⁴ / Z_x``.

    When the air bearing is held (``Z_x → ∞``, below the 7.2 Hz x_g1 corner
    ``sqrt(K_x1/(M_x1 + M_x2))``), the stage pitches about the CoR with inertia
    ``J_y + M_x2 L_g2²``. Above it, ``Z_x ≈ (M_x1 + M_x2) s²``: the light air bearing
    (0.077 kg against 5.3 kg) is pushed back and forth by the reaction of the pitching stage
    instead of holding the CoR, and the stage pitches nearly about the common centre of mass,
    with only the reduced mass ``M_x1 M_x2/(M_x1 + M_x2)`` at the lever ``L_g2``: ``J_hf``.
    The loop acts at 20 Hz, where ``|(M_x1 + M_x2) s² / Z_x| = 0.93`` for Table I (the
    remaining 36° of phase is damping that ``C_x1`` lends to the pitch mode), so the
    high-frequency inertia is the honest nominal choice: Table I's true pitch mode (roots of
    D) is at 17.02 Hz, the ``J_hf`` model's at 17.44 Hz, the CoR model's at 16.36 Hz; the
    complex relative error against eq. (6) is 0.22 (rms over 10–40 Hz) and 0.08 at 30 Hz
    for ``J_hf``, against 0.29 and 0.16 for the CoR inertia. The stiffness keeps the gravity
    term ``- M_x2 g L_g2`` (it acts on θ_y whatever x_g1 does), so the model is also exact at
    DC: ``g22(0) = 1/(K_y - M_x2 g L_g2)``.

    Parameters
    ----------
    params : StageParameters
        The stage.
    nominal_model : {"suspended", "rigid"}
        ``"rigid"`` designs on free rigid bodies instead,
        ``1/((M_x1 + M_x2) s²)`` and ``1/(J_y s²)`` (see :func:`nominal_axis_coefficients`).

    Returns
    -------
    (SecondOrderAxis, SecondOrderAxis)
        The x axis (force in N to x_m in m) and the θ_y axis (torque in N·m to θ_y in rad).

    Examples
    --------
    >>> x_axis, pitch_axis = nominal_axis_models(StageParameters())
    >>> x_axis.denominator
    array([5.377e+00, 4.300e+02, 1.100e+04])
    >>> round(pitch_axis.inertia, 6), round(pitch_axis.stiffness, 2)
    (0.100197, 1202.65)
    """
    (x_m, x_c, x_k), (t_m, t_c, t_k) = nominal_axis_coefficients(params.to_dict(), nominal_model)
    x_axis = SecondOrderAxis(float(x_m), float(x_c), float(x_k), name="x")
    pitch_axis = SecondOrderAxis(float(t_m), float(t_c), float(t_k), name="theta_y")
    return x_axis, pitch_axis


AxisCoefficients = tuple[FloatArray, FloatArray, FloatArray]


def nominal_axis_coefficients(
    stage: Mapping[str, ArrayLike], nominal_model: NominalModel = "suspended"
) -> tuple[AxisCoefficients, AxisCoefficients]:
    """``(inertia, damping, stiffness)`` of the x and θ_y axis models, element-wise over arrays.

    ``"suspended"`` (the default, see :func:`nominal_axis_models`):
    ``(M_x1 + M_x2, C_x1, K_x1)`` and ``(J_hf, C_y, K_y − M_x2 g L_g2)``;
    ``"rigid"``: free rigid bodies, ``(M_x1 + M_x2, 0, 0)`` and ``(J_y, 0, 0)``.

    Parameters
    ----------
    stage : mapping
        Table I names to numbers or arrays of one shape.
    nominal_model : {"suspended", "rigid"}
        Which model the SISO controllers are designed on.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> x, pitch = nominal_axis_coefficients(StageParameters().to_dict(), "rigid")
    >>> [float(v) for v in x], [float(v) for v in pitch]
    ([5.377, 0.0, 0.0], [0.1, 0.0, 0.0])
    """
    if nominal_model not in NOMINAL_MODELS:
        raise InputError(f"nominal model must be one of {', '.join(NOMINAL_MODELS)}, "
                         f"got {nominal_model!r}")
    v = {k: np.asarray(stage[k], dtype=float)
         for k in ("M_x1", "M_x2", "C_x1", "K_x1", "J_y", "C_y", "K_y", "L_g2", "g")}
    total = v["M_x1"] + v["M_x2"]
    if nominal_model == "rigid":
        zero = np.zeros_like(total)
        return (total, zero, zero), (v["J_y"] + zero, zero, zero)
    j_hf = v["J_y"] + v["M_x1"] * v["M_x2"] / total * v["L_g2"] ** 2
    k_pitch = v["K_y"] - v["M_x2"] * v["g"] * v["L_g2"]
    return (total, v["C_x1"], v["K_x1"]), (j_hf, v["C_y"], k_pitch)


def design_axis_controllers(
    params: StageParameters, *, pole_hz: float = 20.0, nominal_model: NominalModel = "suspended"
) -> tuple[PIDController, PIDController]:
    """The SISO controllers ``c1`` (x) and ``c2`` (θ_y) of Fig. 9 by pole assignment.

    Each axis is designed alone, without the coupling, on its nominal model from
    :func:`nominal_axis_models` (see there for why those models), as the PID-with-filter
    controller of :func:`design_pid`: an integrator, a first-order derivative filter, and
    all four closed-loop poles at ``-2π pole_hz`` rad/s (Sec. V-B: 20 Hz).

    Parameters
    ----------
    params : StageParameters
        The stage.
    pole_hz : float
        Closed-loop pole frequency, Hz.
    nominal_model : {"suspended", "rigid"}
        The axis models designed on (:func:`nominal_axis_models`).

    Returns
    -------
    (PIDController, PIDController)
        ``c1`` (N per m of x error) and ``c2`` (N·m per rad of θ_y error); their ``kp``,
        ``ki``, ``kd``, ``tau`` give the parallel form.

    Examples
    --------
    >>> c1, c2 = design_axis_controllers(StageParameters())
    >>> round(c1.kp), round(c1.ki), round(c1.kd, 1), round(c1.tau * 1e3, 3)
    (82470, 3172218, 554.2, 2.366)
    >>> round(c2.kp, 1), round(c2.ki), round(c2.kd, 3), round(c2.tau * 1e3, 3)
    (326.0, 51339, 14.765, 2.055)
    """
    x_axis, pitch_axis = nominal_axis_models(params, nominal_model)
    return design_pid(x_axis, pole_hz=pole_hz), design_pid(pitch_axis, pole_hz=pole_hz)

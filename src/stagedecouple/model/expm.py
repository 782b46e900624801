"""The matrix exponential of a stack of matrices, the whole stack at once.

:func:`expm` is the scaling-and-squaring algorithm of Al-Mohy and Higham
(2009, Algorithm 5.1), the one :func:`scipy.linalg.expm` implements, written
on arrays ``(..., n, n)`` so that no Python loop runs over the stack (scipy
loops over it in Python, about 12 µs a 12×12 slice). For every slice:

* the Padé order ``m ∈ {3, 5, 7, 9, 13}`` is the smallest whose ``θ_m``
  (the paper's Table 3.1, ``u = 2⁻⁵³``) bounds ``η = max(‖A^2j‖₁^(1/2j), …)``
  with the correction ``ℓ(A, m) = 0``, where
  ``ℓ(A, m) = max(⌈log₂(α/u) / 2m⌉, 0)``,
  ``α = |c_{2m+1}| ‖ |A|^(2m+1) ‖₁ / ‖A‖₁`` guards non-normal matrices
  (the same tests in the same order as scipy 1.17, exact 1-norms);
* order 13 scales ``A`` by ``2⁻ˢ``, ``s = max(⌈log₂(η₅/θ₁₃)⌉, 0) + ℓ(2⁻ˢA, 13)``;
* ``r_m = (V − U)⁻¹ (V + U) = I + 2 (V − U)⁻¹ U``, with ``U`` and ``V`` the odd
  and even parts of the Padé numerator, one :func:`numpy.linalg.solve` on the
  stack;
* ``s`` squarings, on the slices that still need one (the stack sorted by
  ``s``, so the ones that have finished drop out of the products);
  triangular slices get their diagonal and first off-diagonal recomputed
  exactly after every squaring (the paper's Code Fragment 2.1, as scipy);
* a diagonal slice is ``diag(exp(diag(A)))``, as scipy.

The stack is worked on in chunks of about 512 KiB a matrix array (measured
best for 4×4 to 20×20 on a 2 MiB L2), so the arrays a chunk needs stay in the
cache. Slices with a non-finite entry give NaN.

References
----------
A. H. Al-Mohy and N. J. Higham, "A new scaling and squaring algorithm for the
matrix exponential", SIAM J. Matrix Anal. Appl. 31(3), 970–989, 2009,
doi:10.1137/09074721X.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray

__all__ = ["expm"]

_ORDERS = (3, 5, 7, 9, 13)
_THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
          9: 2.097847961257068e0, 13: 4.25}
"""θ_m of Al-Mohy and Higham (2009), Table 3.1, for IEEE double (u = 2⁻⁵³)."""
_U = 2.0**-53
_ELL_SCALE = {m: _U * math.factorial(2 * m) * math.factorial(2 * m + 1) / math.factorial(m) ** 2
              for m in _ORDERS}
"""``u / |c_{2m+1}|``, ``c_{2m+1} = (m!)² / ((2m)! (2m+1)!)``, the backward error's leading term."""


def _pade_coefficients(m: int) -> list[float]:
    """``b_j = (2m − j)! / (j! (m − j)!)`` of the [m/m] Padé numerator of ``exp`` (``b_m = 1``)."""
    return [math.factorial(2 * m - j) / (math.factorial(j) * math.factorial(m - j))
            for j in range(m + 1)]


def _combinations() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For each order, the coefficients of ``W1, Z1, W2, Z2`` in ``(A², A⁴, A⁶, A⁸)`` and of ``I``.

    ``U = A (A⁶ W1 + Z1)`` and ``V = A⁶ W2 + Z2``: for m = 13 the nested
    form of the paper (3 products), for m ≤ 9 ``W1 = W2 = 0`` and ``Z1``,
    ``Z2`` the odd and even parts.
    """
    table = np.zeros((len(_ORDERS), 4, 4))
    eye = np.zeros((len(_ORDERS), 2))
    for i, m in enumerate(_ORDERS):
        b = _pade_coefficients(m)
        if m == 13:
            table[i, 0, :3] = b[9], b[11], b[13]
            table[i, 1, :3] = b[3], b[5], b[7]
            table[i, 2, :3] = b[8], b[10], b[12]
            table[i, 3, :3] = b[2], b[4], b[6]
            eye[i] = b[1], b[0]
        else:
            for k in range(1, m // 2 + 1):  # A^2k
                table[i, 1, k - 1] = b[2 * k + 1]
                table[i, 3, k - 1] = b[2 * k]
            eye[i] = b[1], b[0]
    return table, eye


_TABLE, _EYE = _combinations()


def _norm1(x: NDArray[np.inexact]) -> NDArray[np.float64]:
    """The 1-norm (largest column sum of magnitudes) of every slice ``(..., n, n)``."""
    ones = np.ones((1, x.shape[-1]))
    return np.asarray((ones @ np.abs(x))[..., 0, :].max(axis=-1), dtype=np.float64)


_ELL_LOW = np.array([_ELL_SCALE[m] for m in _ORDERS[:4]])[:, None]
_TWO_M_LOW = np.array([2.0 * m for m in _ORDERS[:4]])[:, None]
_THETA_LOW = np.array([_THETA[m] for m in _ORDERS[:4]])[:, None]


def _ell(w_max: NDArray[np.float64], norm_a: NDArray[np.float64],
         ell_scale: NDArray[np.float64], two_m: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether ``ℓ(A, m) = 0``, from ``‖ |A|^(2m+1) ‖₁`` (``w_max``) and ``‖A‖₁``.

    ``ℓ = max(⌈log₂(α/u) / 2m⌉, 0)``, ``α/u = ‖ |A|^(2m+1) ‖₁ / ‖A‖₁ / (u/|c_{2m+1}|)``;
    log₂(0) = −inf (a nilpotent |A|) is no correction, and an overflow (inf) is
    ignored, as scipy's C code ends up doing.
    """
    ell = np.ceil(np.log2(w_max / norm_a / ell_scale) / two_m)
    return np.asarray(~np.isfinite(ell) | (ell <= 0.0))


def _spin(w: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The row vectors ``w P`` of every slice."""
    return (w[:, None, :] @ p)[:, 0, :]


def _structure(a: NDArray[np.inexact], pw: NDArray[np.inexact]
               ) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Order index (into ``_ORDERS``) and scaling ``s`` of every slice of ``a`` ``(K, n, n)``.

    Fills ``pw`` ``(K, 4, n, n)`` with ``A², A⁴, A⁶, A⁸``. The tests and their order
    are scipy's: the first m of 3, 5, 7, 9 with ``η < θ_m`` and ``ℓ(A, m) = 0``
    (``η₁ = max(d₄, d₆)`` for m = 3, 5, ``η₂ = max(d₆, d₈)`` for 7, 9), else 13 with
    ``s``; ``1ᵀ|A|^k`` by products with ``|A|²`` and ``|A|⁴``.
    """
    k = a.shape[0]
    a2, a4, a6, a8 = (pw[:, i] for i in range(4))
    np.matmul(a, a, out=a2)
    np.matmul(a2, a2, out=a4)
    np.matmul(a4, a2, out=a6)
    np.matmul(a4, a4, out=a8)
    absa = np.abs(a)
    w1 = (np.ones((1, a.shape[-1])) @ absa)[:, 0, :]
    norm_a = w1.max(axis=-1)
    p2 = absa @ absa
    p4 = p2 @ p2
    d = _norm1(pw[:, 1:]) ** np.array([0.25, 1.0 / 6.0, 0.125])   # d₄, d₆, d₈
    eta1 = np.maximum(d[:, 0], d[:, 1])
    eta2 = np.maximum(d[:, 1], d[:, 2])
    ws = np.empty((4, k))                       # ‖ |A|^7 ‖₁, ^11, ^15, ^19
    w = _spin(_spin(w1, p2), p4)
    for i in range(4):
        if i:
            w = _spin(w, p4)
        ws[i] = w.max(axis=-1)
    eta = np.stack([eta1, eta1, eta2, eta2])
    ok = (eta < _THETA_LOW) & _ell(ws, norm_a, _ELL_LOW, _TWO_M_LOW)
    order = np.where(ok.any(axis=0), ok.argmax(axis=0), 4)
    undecided = order == 4
    if not undecided.any():
        return order, np.zeros(k)
    d10 = _norm1(a6 @ a4) ** 0.1
    eta4 = np.minimum(eta2, np.maximum(d[:, 2], d10))
    s0 = np.maximum(np.ceil(np.log2(eta4 / _THETA[13])), 0.0)
    # an overflowed power: the classical bound from ‖A‖₁ alone
    fallback = np.maximum(np.ceil(np.log2(norm_a / _THETA[13])), 0.0)
    s0 = np.where(np.isfinite(s0), s0, fallback)
    scale = 2.0**-s0
    p4s = p4 * (scale**4)[:, None, None]
    w27 = _spin(_spin(w * (scale**19)[:, None], p4s), p4s).max(axis=-1)
    ell13 = np.ceil(np.log2(w27 / (norm_a * scale) / _ELL_SCALE[13]) / 26.0)
    ell13 = np.where(np.isfinite(ell13), np.maximum(ell13, 0.0), 0.0)
    return order, np.where(undecided, s0 + ell13, 0.0)


def _exp_sinch(x: NDArray[np.inexact]) -> NDArray[np.inexact]:
    """``(e^x_{i+1} − e^x_i) / (x_{i+1} − x_i)`` along the last axis (``e^x_i`` where equal)."""
    e = np.exp(x)
    num = np.diff(e, axis=-1)
    den = np.diff(x, axis=-1)
    same = den == 0
    return np.asarray(np.where(same, e[..., :-1], num / np.where(same, 1.0, den)))


def _square(x: NDArray[np.inexact], a: NDArray[np.inexact], s: NDArray[np.int64],
            upper: NDArray[np.bool_], lower: NDArray[np.bool_]) -> NDArray[np.inexact]:
    """``x^(2^s)`` of every slice; the triangular ones by Code Fragment 2.1.

    Squaring ``j`` multiplies only the slices with ``s ≥ j``; a triangular slice
    gets ``exp(2^−i diag A)`` on its diagonal and the divided differences of
    ``exp`` times ``2^−i`` its first off-diagonal after every squaring
    (``i = s − j``), as scipy does.
    """
    s_max = int(s.max(initial=0))
    if s_max == 0:
        return x
    ti = np.flatnonzero((upper | lower) & (s > 0))
    n = x.shape[-1]
    rows = np.arange(n)
    if ti.size:
        diag = np.einsum("kii->ki", a[ti])
        up = upper[ti]
        off = np.where(up[:, None], np.einsum("kii->ki", a[ti, :-1, 1:]),
                       np.einsum("kii->ki", a[ti, 1:, :-1]))
        x[ti[:, None], rows, rows] = np.exp(diag * (2.0 ** -s[ti])[:, None])
    work = np.empty_like(x)
    for j in range(1, s_max + 1):
        active = s >= j
        if active.all():
            np.matmul(x, x, out=work)
            x, work = work, x
        else:
            idx = np.flatnonzero(active)
            xi = x[idx]
            x[idx] = xi @ xi
        if ti.size:
            pos = np.flatnonzero(s[ti] >= j)
            if pos.size:
                sel = ti[pos]
                f = 2.0 ** -(s[sel] - j)
                d = diag[pos] * f[:, None]
                x[sel[:, None], rows, rows] = np.exp(d)
                e = _exp_sinch(d) * (off[pos] * f[:, None])
                u = up[pos]
                x[sel[u][:, None], rows[:-1], rows[1:]] = e[u]
                x[sel[~u][:, None], rows[1:], rows[:-1]] = e[~u]
    return x


def _expm_chunk(a: NDArray[np.inexact]) -> NDArray[np.inexact]:
    """:func:`expm` of a stack ``(K, n, n)``, n ≥ 2, finite entries."""
    k, n, _ = a.shape
    rows, cols = np.tril_indices(n, -1)
    lower_zero = ~(a[:, rows, cols] != 0).any(axis=-1)   # upper triangular
    upper_zero = ~(a[:, cols, rows] != 0).any(axis=-1)   # lower triangular
    diagonal = lower_zero & upper_zero
    out = np.empty_like(a)
    if diagonal.any():
        idx = np.flatnonzero(diagonal)
        out[idx] = 0.0
        ar = np.arange(n)
        out[idx[:, None], ar, ar] = np.exp(np.einsum("kii->ki", a[idx]))
        if diagonal.all():
            return out
        general = np.flatnonzero(~diagonal)
        a = a[general]
        lower_zero = lower_zero[general]
        upper_zero = upper_zero[general]
        k = a.shape[0]
    pw = np.empty((k, 4, n, n), dtype=a.dtype)
    order, s = _structure(a, pw)
    a_s = a
    if s.any():  # A, A², A⁴, A⁶, A⁸ scaled by 2^(−s), 2^(−2s), … (s = 0 below order 13)
        scale = 2.0**-s
        pw *= (scale[:, None] ** np.array([2.0, 4.0, 6.0, 8.0]))[:, :, None, None]
        a_s = a * scale[:, None, None]
    # W1, Z1, W2, Z2 = the order's table @ (A², A⁴, A⁶, A⁸), slice by slice
    combos = (_TABLE[order].astype(a.dtype) @ pw.reshape(k, 4, n * n)).reshape(k, 4, n, n)
    w1, z1, w2, z2 = (combos[:, i] for i in range(4))
    diag_z1 = np.einsum("kii->ki", z1)
    diag_z1 += _EYE[order, 0][:, None]
    diag_z2 = np.einsum("kii->ki", z2)
    diag_z2 += _EYE[order, 1][:, None]
    inner = pw[:, 2] @ w1
    inner += z1
    u = a_s @ inner
    v = pw[:, 2] @ w2
    v += z2
    v -= u
    x = np.linalg.solve(v, u)
    x *= 2.0
    diag_x = np.einsum("kii->ki", x)
    diag_x += 1.0
    x = _square(x, a, s.astype(np.int64), lower_zero, upper_zero)
    x[lower_zero] = np.triu(x[lower_zero])
    x[upper_zero] = np.tril(x[upper_zero])
    if k == out.shape[0]:
        return x
    out[general] = x
    return out


_CHUNK_BYTES = 512 * 1024


@overload
def expm(a: FloatArray) -> FloatArray: ...
@overload
def expm(a: ComplexArray) -> ComplexArray: ...
@overload
def expm(a: ArrayLike) -> NDArray[np.inexact]: ...


def expm(a: ArrayLike) -> NDArray[np.inexact]:
    """The matrix exponential ``e^A`` of every ``n × n`` slice of a stack.

    Parameters
    ----------
    a : array_like, shape (..., n, n)
        Real or complex square matrices, any leading batch axes.

    Returns
    -------
    ndarray, shape (..., n, n)
        ``e^A`` slice by slice (float64 or complex128): the numbers of
        :func:`scipy.linalg.expm` to rounding (the same Padé orders and
        scalings), without its Python loop over the stack. NaN for a slice
        with a non-finite entry.

    Raises
    ------
    ValueError
        If the last two axes are not square.

    Examples
    --------
    >>> expm(np.array([[0.0, 1.0], [0.0, 0.0]]))        # a double integrator, t = 1
    array([[1., 1.],
           [0., 1.]])
    >>> rot = expm(np.array([[[0.0, -np.pi], [np.pi, 0.0]]] * 3))   # three half turns
    >>> rot.shape, bool(np.allclose(rot, -np.eye(2)))
    ((3, 2, 2), True)
    """
    arr = np.asarray(a)
    if arr.ndim < 2 or arr.shape[-1] != arr.shape[-2]:
        raise ValueError(f"expm: the last two axes must be square, got shape {arr.shape}")
    dtype = np.result_type(arr.dtype, np.float64)
    arr = arr.astype(dtype, copy=False)
    n = arr.shape[-1]
    if n == 0 or arr.size == 0:
        return np.empty(arr.shape, dtype=dtype)
    if n == 1:
        return np.asarray(np.exp(arr))
    flat = arr.reshape(-1, n, n)
    finite = np.isfinite(flat).all(axis=(-2, -1))
    if not finite.all():
        flat = np.where(finite[:, None, None], flat, 0.0)
    out = np.empty(flat.shape, dtype=dtype)
    chunk = max(16, _CHUNK_BYTES // (n * n * dtype.itemsize))
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for start in range(0, flat.shape[0], chunk):
            out[start:start + chunk] = _expm_chunk(flat[start:start + chunk])
    if not finite.all():
        out[~finite] = np.nan
    return out.reshape(arr.shape)

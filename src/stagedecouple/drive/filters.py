"""Complementary filter pairs: a low-pass L(s) and a high-pass H(s) with L + H = 1.

The paper's hybrid drive uses the first-order pair

    H(s) = s / (s + ω_c),    L(s) = ω_c / (s + ω_c),    ω_c = 2π f_c.

The order-n pairs split the binomial expansion of (s + ω_c)^n: the terms of
s^k with k < m go to the low-pass, the rest to the high-pass, with m = ⌈n/2⌉.
The low-pass then falls as s^-(n-m+1) above ω_c and the high-pass rises as
s^m below it; the two still sum to exactly one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError

MAX_ORDER = 4


def split_power(order: int) -> int:
    """m = ⌈n/2⌉: the lowest power of s in the high-pass numerator of an order-n pair.

    Parameters
    ----------
    order : int
        The order n of the complementary pair, 1 to 4.

    Examples
    --------
    >>> [split_power(n) for n in range(1, 5)]
    [1, 1, 2, 2]
    """
    return (order + 1) // 2


def complementary_denominator(cutoff_hz: ArrayLike, order: int) -> FloatArray:
    """(s + ω_c)^n, ω_c = 2π f_c, highest power first, for one cutoff or an array ``[...]``.

    Parameters
    ----------
    cutoff_hz : array_like
        The cutoff f_c of the pair, Hz; one value or an array of any shape.
    order : int
        The order n of the complementary pair, 1 to 4.

    Examples
    --------
    >>> complementary_denominator(1 / (2 * np.pi), 2)
    array([1., 2., 1.])
    >>> complementary_denominator([1.0, 2.0], 1).shape
    (2, 2)
    """
    w = 2.0 * np.pi * np.asarray(cutoff_hz, dtype=float)
    return np.stack([math.comb(order, k) * w ** (order - k) for k in range(order, -1, -1)], -1)


def highpass_numerator(denominator: ArrayLike, order: int) -> FloatArray:
    """The high-pass numerator: the terms s^k, k ≥ m = ⌈n/2⌉, of the denominator ``[..., n+1]``.

    Parameters
    ----------
    denominator : array_like
        Coefficients of (s + ω_c)^n (ω_c in rad/s), highest power first, shape ``[..., n+1]``.
    order : int
        The order n of the complementary pair, 1 to 4.

    Examples
    --------
    >>> highpass_numerator(complementary_denominator(1 / (2 * np.pi), 2), 2)
    array([1., 2., 0.])
    """
    num = np.array(denominator, dtype=float)
    num[..., order - split_power(order) + 1:] = 0.0  # drop s^k for k < m
    return num


@dataclass(frozen=True)
class ComplementaryFilter:
    """A complementary pair of order ``order`` with cutoff ``cutoff_hz``.

    Parameters
    ----------
    cutoff_hz : float
        The cutoff f_c of the pair, Hz (positive).
    order : int
        The order n of the pair, 1 to 4 (1 is the paper's).

    Examples
    --------
    >>> f = ComplementaryFilter(cutoff_hz=16.0)
    >>> f.highpass_polynomials()[0]
    array([1., 0.])
    >>> complex(f.highpass(1e6) + f.lowpass(1e6))
    (1+0j)
    """

    cutoff_hz: float
    order: int = 1

    def __post_init__(self) -> None:
        cutoff = self.cutoff_hz
        if (
            isinstance(cutoff, bool)
            or not isinstance(cutoff, int | float)
            or not (math.isfinite(cutoff) and cutoff > 0.0)
        ):
            raise InputError(f"cutoff must be a positive frequency in Hz, got {self.cutoff_hz!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int):
            raise InputError(f"filter order must be an integer, got {self.order!r}")
        if not 1 <= self.order <= MAX_ORDER:
            raise InputError(f"filter order must be 1 to {MAX_ORDER}, got {self.order}")

    @property
    def split_power(self) -> int:
        """m: the lowest power of s that belongs to the high-pass numerator."""
        return split_power(self.order)

    def denominator(self) -> FloatArray:
        """(s + ω_c)^n as coefficients, highest power first."""
        return complementary_denominator(self.cutoff_hz, self.order)

    def highpass_polynomials(self) -> tuple[FloatArray, FloatArray]:
        """(numerator, denominator) of H(s), highest power first."""
        den = self.denominator()
        return highpass_numerator(den, self.order), den

    def lowpass_polynomials(self) -> tuple[FloatArray, FloatArray]:
        """(numerator, denominator) of L(s) = 1 − H(s), highest power first."""
        den = self.denominator()
        return np.trim_zeros(den - highpass_numerator(den, self.order), "f"), den

    def highpass(self, s: ArrayLike) -> NDArray[np.complex128]:
        """H(s) at the complex frequencies ``s`` (rad/s).

        Parameters
        ----------
        s : array_like
            Complex frequencies, rad/s.
        """
        num, den = self.highpass_polynomials()
        s_arr = np.asarray(s, dtype=complex)
        return np.asarray(np.polyval(num, s_arr) / np.polyval(den, s_arr), dtype=complex)

    def lowpass(self, s: ArrayLike) -> NDArray[np.complex128]:
        """L(s) at the complex frequencies ``s`` (rad/s).

        Parameters
        ----------
        s : array_like
            Complex frequencies, rad/s.
        """
        num, den = self.lowpass_polynomials()
        s_arr = np.asarray(s, dtype=complex)
        return np.asarray(np.polyval(num, s_arr) / np.polyval(den, s_arr), dtype=complex)

    def to_control(self, name: str = "complementary_filter") -> Any:
        """The pair as one :class:`control.TransferFunction`, input ``u``, outputs L u and H u.

        Outputs ``lowpass`` and ``highpass`` (``sys[0, 0]`` is L(s), ``sys[1, 0]`` is H(s)),
        both over (s + ω_c)^n, continuous time.

        Parameters
        ----------
        name : str, optional
            The python-control system name.

        Examples
        --------
        >>> sys = ComplementaryFilter(cutoff_hz=16.0).to_control()
        >>> sys.name, sys.input_labels, sys.output_labels
        ('complementary_filter', ['u'], ['lowpass', 'highpass'])
        >>> complex(sys(1j)[0, 0] + sys(1j)[1, 0])       # L + H = 1
        (1+0j)
        """
        import control

        (lo, den), (hi, _) = self.lowpass_polynomials(), self.highpass_polynomials()
        return control.tf([[lo.tolist()], [hi.tolist()]], [[den.tolist()], [den.tolist()]],
                          inputs=["u"], outputs=["lowpass", "highpass"], name=name)

"""Complementary filter pairs: L + H = 1, asymptotic slopes, the paper's 1st-order pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import loglog_slope
from stagedecouple.drive.filters import MAX_ORDER, ComplementaryFilter
from stagedecouple.errors import InputError

ORDERS = list(range(1, MAX_ORDER + 1))


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("cutoff", [0.5, 16.0, 2500.0])
def test_lowpass_plus_highpass_is_one(order: int, cutoff: float) -> None:
    filt = ComplementaryFilter(cutoff, order)
    wc = 2 * np.pi * cutoff
    s_axis = 1j * wc * np.logspace(-4, 4, 400)
    rng = np.random.default_rng(order)
    s_plane = wc * (rng.normal(size=100) + 1j * rng.normal(size=100))  # off the jω axis too
    for s in (s_axis, s_plane):
        total = filt.lowpass(s) + filt.highpass(s)
        np.testing.assert_allclose(total, 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_asymptotic_slopes(order: int) -> None:
    filt = ComplementaryFilter(10.0, order)
    wc = 2 * np.pi * 10.0
    m = filt.split_power
    assert m == math.ceil(order / 2)

    w_low = wc * np.logspace(-6, -5, 5)
    np.testing.assert_allclose(loglog_slope(w_low, filt.highpass(1j * w_low)), m, atol=1e-4)
    np.testing.assert_allclose(loglog_slope(w_low, filt.lowpass(1j * w_low)), 0.0, atol=1e-4)

    w_high = wc * np.logspace(5, 6, 5)
    np.testing.assert_allclose(
        loglog_slope(w_high, filt.lowpass(1j * w_high)), -(order - m + 1), atol=1e-4
    )
    np.testing.assert_allclose(loglog_slope(w_high, filt.highpass(1j * w_high)), 0.0, atol=1e-4)


@pytest.mark.parametrize("order", ORDERS)
def test_limits_and_stability(order: int) -> None:
    filt = ComplementaryFilter(16.0, order)
    assert filt.highpass(0.0) == 0.0
    assert filt.lowpass(0.0) == 1.0
    assert abs(filt.highpass(1e12j) - 1.0) < 1e-9
    assert abs(filt.lowpass(1e12j)) < 1e-9
    # all poles at -ω_c: the n-fold pole of (s + ω_c)^n
    _, den = filt.highpass_polynomials()
    poles = np.roots(den)
    np.testing.assert_allclose(poles.real, -2 * np.pi * 16.0, rtol=1e-3)
    assert np.all(poles.real < 0.0)
    # both are proper: the high-pass shares the denominator and has its leading coefficient
    hp_num, hp_den = filt.highpass_polynomials()
    lp_num, lp_den = filt.lowpass_polynomials()
    np.testing.assert_array_equal(hp_den, lp_den)
    assert hp_num.size == hp_den.size and hp_num[0] == hp_den[0] == 1.0
    assert lp_num.size < lp_den.size  # strictly proper low-pass


def test_first_order_pair_is_the_papers() -> None:
    fc = 16.0
    filt = ComplementaryFilter(fc)
    wc = 2 * np.pi * fc
    s = 1j * 2 * np.pi * np.logspace(-2, 4, 100)
    np.testing.assert_allclose(filt.highpass(s), s / (s + wc), rtol=1e-14)
    np.testing.assert_allclose(filt.lowpass(s), wc / (s + wc), rtol=1e-14)


def test_first_order_at_cutoff() -> None:
    filt = ComplementaryFilter(16.0)
    s = 2j * np.pi * 16.0
    h, low = complex(filt.highpass(s)), complex(filt.lowpass(s))
    assert abs(h) == pytest.approx(1 / math.sqrt(2), rel=1e-14)
    assert abs(low) == pytest.approx(1 / math.sqrt(2), rel=1e-14)
    assert h == pytest.approx((1 + 1j) / 2, rel=1e-14)  # +45°
    assert low == pytest.approx((1 - 1j) / 2, rel=1e-14)  # −45°


def test_second_order_pair_explicit() -> None:
    wc = 2 * np.pi * 3.0
    filt = ComplementaryFilter(3.0, 2)
    s = 1j * wc * np.logspace(-2, 2, 50)
    np.testing.assert_allclose(filt.highpass(s), (s**2 + 2 * wc * s) / (s + wc) ** 2, rtol=1e-13)
    np.testing.assert_allclose(filt.lowpass(s), wc**2 / (s + wc) ** 2, rtol=1e-13)


@pytest.mark.parametrize("cutoff", [0.0, -16.0, math.nan, math.inf, -math.inf])
def test_invalid_cutoff(cutoff: float) -> None:
    with pytest.raises(InputError, match="cutoff must be a positive frequency"):
        ComplementaryFilter(cutoff)


@pytest.mark.parametrize("order", [0, -1, MAX_ORDER + 1, 10])
def test_order_out_of_range(order: int) -> None:
    with pytest.raises(InputError, match=f"filter order must be 1 to {MAX_ORDER}"):
        ComplementaryFilter(16.0, order)


@pytest.mark.parametrize("order", [2.0, True, "2", None])
def test_order_must_be_an_integer(order: object) -> None:
    with pytest.raises(InputError, match="filter order must be an integer"):
        ComplementaryFilter(16.0, order)  # type: ignore[arg-type]


@pytest.mark.parametrize("cutoff", ["16", None])
def test_non_numeric_cutoff_is_an_input_error(cutoff: object) -> None:
    with pytest.raises(InputError, match="cutoff"):
        ComplementaryFilter(cutoff)  # type: ignore[arg-type]

"""The batched frequency responses: the numbers of a 40-digit reference, of the slow paths, and
of the batched compliance and the numpy path bit for bit (the single-stage and compiled paths)."""

from __future__ import annotations

import dataclasses
import math
import re

import mpmath
import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid, design_label
from stagedecouple.drive.filters import split_power
from stagedecouple.errors import InputError
from stagedecouple.loop.frequency import (
    _compliance,
    _kernel,
    _points,
    _response,
    as_frequencies,
    drive_frequency_response,
    response_for_heights,
    virtual_heights,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import compliance

HYBRIDS = [Hybrid(), Hybrid(cutoff_hz=16.0, form="c"), Hybrid(low=0.01, high=-0.06, cutoff_hz=3.0),
           Hybrid(filter_order=2, cutoff_hz=1.0), Hybrid(filter_order=3, cutoff_hz=5.0),
           Hybrid(filter_order=4, cutoff_hz=90.0, form="c")]


def reference_height(stage: StageParameters, drive: Hybrid, s: np.ndarray) -> np.ndarray:
    """L_fx(s) of a hybrid with 40 digits: a_r + (a_g − a_r) f_h(s), f_h from (s + ω_c)^n."""
    mpmath.mp.dps = 40
    a_r, a_g = (mpmath.mpf(a) for a in drive.constant_ratios(stage))
    w = 2 * mpmath.pi * mpmath.mpf(drive.cutoff(stage))
    n, m = drive.filter_order, split_power(drive.filter_order)
    out = []
    for value in s:
        x = mpmath.mpc(0, value.imag)
        high = sum(mpmath.binomial(n, k) * x**k * w ** (n - k) for k in range(m, n + 1))
        a = a_r + (a_g - a_r) * high / (x + w) ** n
        out.append(complex(stage.L_fx2 + a * (mpmath.mpf(stage.L_fx1) - stage.L_fx2)))
    return np.array(out)


@pytest.mark.parametrize("drive", HYBRIDS, ids=lambda d: d.label)
def test_hybrid_heights_are_as_accurate_as_the_state_space(drive: Hybrid) -> None:
    """Horner on the filter polynomials vs the split's state space, both against 40 digits."""
    stage = StageParameters()
    s = 2j * np.pi * np.geomspace(0.1, 1e4, 120)
    ref = reference_height(stage, drive, s)
    scale = np.abs(ref)
    fast = np.abs(virtual_heights(stage, [drive], s)[0] - ref) / scale
    slow = np.abs(drive.virtual_height(stage, s) - ref) / scale
    assert np.max(fast) <= max(2.0 * np.max(slow), 1e-15)
    assert np.max(fast) < 1e-10


def test_mixed_drives_equal_the_drives_one_by_one() -> None:
    stage = StageParameters(L_g2=-0.06, K_x1=2e4)
    f = np.geomspace(0.5, 5e3, 300)
    drives: list[Drive] = [FixedHeight("cor"), *HYBRIDS, FixedHeight(-0.02), ExactDecoupling(),
                           FixedHeight("cog")]
    got = drive_frequency_response(stage, drives, f).response
    for i, d in enumerate(drives):
        want = response_for_heights(stage, d.virtual_height(stage, 2j * np.pi * f)[None], f)[0]
        scale = np.max(np.abs(want), axis=-1, keepdims=True)  # each entry on its own scale
        assert np.max(np.abs(got[i] - want) / scale) < 1e-12, d.label


def test_fixed_heights_stay_real_and_constant() -> None:
    h = virtual_heights(StageParameters(), [FixedHeight("cor"), FixedHeight(0.01)],
                        2j * np.pi * np.array([1.0, 10.0]))
    assert h.dtype == np.float64 and h.shape == (2, 1)
    assert h[1, 0] == 0.01


def _random_stages(n: int, seed: int) -> list[StageParameters]:
    """Table I with every nonzero value scaled by 0.3-3 (those the checks accept)."""
    rng = np.random.default_rng(seed)
    base, stages = StageParameters(), []
    while len(stages) < n:
        values = {k: v * rng.uniform(0.3, 3.0) for k, v in base.to_dict().items() if v != 0}
        try:
            stages.append(dataclasses.replace(base, **values))
        except InputError:
            continue
    return stages


def test_one_stage_compliance_is_the_batched_one_bit_for_bit() -> None:
    """The single-stage path does the batched path's operations in its order: same bits."""
    rng = np.random.default_rng(7)
    for stage in _random_stages(40, 7):
        f = np.geomspace(rng.uniform(1e-4, 1.0), rng.uniform(10.0, 1e6), rng.integers(1, 700))
        s = 2j * np.pi * f
        want = compliance(stage.to_dict(), s)
        assert np.array_equal(_compliance(stage, s).view(float), want.view(float))


@pytest.mark.skipif(_kernel()[0] is None, reason="loop._freqkernel not built: numpy runs")
def test_the_compiled_responses_are_numpys_bit_for_bit() -> None:
    """Fixed heights (real), hybrids and the exact drive (complex per frequency), any F."""
    rng = np.random.default_rng(8)
    for stage in _random_stages(25, 8):
        f = np.geomspace(rng.uniform(1e-4, 1.0), rng.uniform(10.0, 1e6), rng.integers(1, 700))
        s = 2j * np.pi * f
        for drives in ([FixedHeight("cor"), FixedHeight(float(rng.uniform(-0.1, 0.1)))],
                       [FixedHeight("cog"), *HYBRIDS], [ExactDecoupling()]):
            h = virtual_heights(stage, drives, s)
            want = _response(stage, h, s, compiled=False)
            assert np.array_equal(_response(stage, h, s).view(float), want.view(float))


def _frequency_sets(rng: np.random.Generator) -> list[np.ndarray]:
    """Log-spaced grids, random ones, one point, the extremes of the doubles (subnormal, huge)."""
    sets = [np.geomspace(rng.uniform(1e-4, 1.0), rng.uniform(10.0, 1e6), rng.integers(1, 700))
            for _ in range(20)]
    sets += [rng.uniform(1e-3, 1e4, 333), np.array([7.0]), np.array([5e-324, 2.2e-308, 1.0]),
             np.array([1e300, 1.7976931348623157e308]), np.geomspace(1.0, 2.0, 1000)[::3]]
    return sets


def test_the_compiled_frequency_points_are_numpys_bit_for_bit() -> None:
    """s = 2j·π·f and the checked f, from the compiled unit (where built) and numpy alike."""
    for f in _frequency_sets(np.random.default_rng(9)):
        with np.errstate(over="ignore"):  # 2π × 1.8e308 is inf, on either path
            want = np.asarray(2j * np.pi * f, dtype=complex)  # what the package computed before
        for compiled in (True, False):
            with np.errstate(over="ignore"):
                got_f, got_s = _points(f, compiled=compiled)
            assert np.array_equal(got_f, as_frequencies(f))
            assert np.array_equal(got_s.view(float), want.view(float))
            assert not np.signbit(got_s.real).any()  # +0, as numpy's product gives it


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("bad", [[1.0, 0.0], [2.0, -3.0, 1.0], [1.0, math.nan], [math.inf],
                                 [1.0, -math.inf], [-0.0]])
def test_bad_frequencies_are_named_on_either_path(bad: list[float], compiled: bool) -> None:
    first = next(x for x in bad if not (math.isfinite(x) and x > 0.0))
    with pytest.raises(InputError, match=f"^frequency must be positive and finite \\(Hz\\), "
                                         f"got {re.escape(repr(first))}$"):
        _points(np.array(bad), compiled=compiled)


def test_one_drive_is_the_batch_of_many_bit_for_bit() -> None:
    """One design a call (the single-drive path) gives the numbers of the same design among
    others (the grouped path), for every kind and for f given as a list, scalar or view."""
    stage = StageParameters(L_g2=-0.04)
    f = np.geomspace(0.3, 3e3, 401)
    drives: list[Drive] = [FixedHeight("cor"), FixedHeight(-0.02), *HYBRIDS, ExactDecoupling(),
                           FixedHeight("cog")]
    many = drive_frequency_response(stage, drives, f)
    for i, d in enumerate(drives):
        for given in (f, list(f), np.repeat(f, 2)[::2]):
            one = drive_frequency_response(stage, [d], given)
            assert np.array_equal(one.response[0].view(float), many.response[i].view(float))
            assert one.labels == (many.labels[i],) and one.kinds == (d.kind,)
            assert np.array_equal(one.frequency_hz, f)
    scalar = drive_frequency_response(stage, [FixedHeight("cog")], 50.0)
    among = drive_frequency_response(stage, drives, [50.0])
    assert scalar.response.shape == (1, 2, 2, 1)
    assert np.array_equal(scalar.response[0].view(float), among.response[-1].view(float))


class _UnhashableHeight(FixedHeight):
    """A fixed height that cannot be hashed (as a drive holding arrays could not)."""

    __hash__ = None  # type: ignore[assignment]


def test_labels_are_the_designs_on_each_stage_by_value() -> None:
    """The labels (cached by value) follow the stage: a hybrid's cutoff is its break frequency."""
    f = [1.0, 10.0]
    table1 = StageParameters()
    stiffer = StageParameters(K_x1=4.0 * table1.K_x1, L_g2=-0.06)
    for stage in (table1, stiffer, StageParameters(), dataclasses.replace(stiffer)):
        r = drive_frequency_response(stage, [Hybrid(), FixedHeight("cog")], f)
        assert r.labels == (design_label(Hybrid(), stage), "CoG")
    assert design_label(Hybrid(), table1) != design_label(Hybrid(), stiffer)
    odd = _UnhashableHeight(-0.02)
    r = drive_frequency_response(table1, [odd], f)
    assert r.labels == ("L_fx = -20.0 mm",) and r.kinds == (odd.kind,)
    want = drive_frequency_response(table1, [FixedHeight(-0.02)], f).response
    assert np.array_equal(r.response.view(float), want.view(float))


def test_a_unit_built_before_its_frequency_points_still_serves(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """An editable install whose unit predates ``frequencies``: numpy forms s, same bits."""
    import stagedecouple.loop.frequency as frequency

    _kernel()
    f = np.geomspace(0.2, 2e3, 99)
    want = drive_frequency_response(StageParameters(), [FixedHeight(-0.01)], f).response
    monkeypatch.setattr(frequency, "_KERNEL", [*frequency._KERNEL[:2], None])
    got = drive_frequency_response(StageParameters(), [FixedHeight(-0.01)], f).response
    assert np.array_equal(got.view(float), want.view(float))
    with pytest.raises(InputError, match=r"got 0\.0$"):
        drive_frequency_response(StageParameters(), [FixedHeight(-0.01)], [1.0, 0.0])

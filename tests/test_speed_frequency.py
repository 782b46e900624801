"""The batched frequency responses: the numbers of a 40-digit reference, of the slow paths, and
of the batched compliance and the numpy path bit for bit (the single-stage and compiled paths)."""

from __future__ import annotations

import dataclasses

import mpmath
import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.filters import split_power
from stagedecouple.errors import InputError
from stagedecouple.loop.frequency import (
    _compliance,
    _kernel,
    _response,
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

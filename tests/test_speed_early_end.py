"""The compiled step test ends early only where no later sample can change a metric."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.errors import InputError
from stagedecouple.loop.batch import closed_loops, designs_from
from stagedecouple.loop.closed import LOOP_OUTPUTS
from stagedecouple.loop.timeresp import (
    STEP_METRICS,
    STEP_NEEDS,
    STEP_SIGNALS,
    _assemble_metrics,
    _extremes_compiled,
    _step_recursion,
    compiled_kernel,
    step_test_metrics,
)
from test_engine import random_drives, random_stages
from test_speed_kernel import wild_designs

pytestmark = pytest.mark.skipif(compiled_kernel() is None, reason="the C kernel is not built")


@pytest.fixture(scope="module")
def loops():
    """Loops of every kind: random drives, and heights far above the CoG (some loops
    unstable, some never settling)."""
    wild = wild_designs(60, seed=11)
    tame = [designs_from(random_stages(20, seed=4), random_drives(kind, 20, seed=4),
                         pole_hz=np.linspace(8.0, 60.0, 20)) for kind in ("fixed", "hybrid2",
                                                                          "exact")]
    return [closed_loops(d) for d in (wild, *tame)]


def metrics_of(extremes, n_samples: int, step_m: float) -> dict[str, np.ndarray]:
    high, low, x_final, last, certain = extremes
    return _assemble_metrics(high, low, x_final, last, certain, n_samples, 1e-4, step_m)


def every_and_early(loop, n_samples: int, step_m: float):
    """The extremes of every sample and of an early end of the 32-sample-block kernel, after
    checking that their metrics are the same numbers."""
    module = compiled_kernel()
    every = _extremes_compiled(module, *loop, n_samples, step_m, 32)
    early = _extremes_compiled(module, *loop, n_samples, step_m, 32, STEP_NEEDS)
    ref, got = (metrics_of(e, n_samples, step_m) for e in (every, early))
    for key in ref:
        assert np.array_equal(got[key], ref[key], equal_nan=True), key
    return every, early, got


@pytest.mark.parametrize("step_m", [100e-6, -30e-6])
@pytest.mark.parametrize("duration_s", [1e-4, 3.3e-3, 0.05, 0.4])
@pytest.mark.parametrize("block", [1, 4, 32, 64])
def test_the_metrics_of_an_early_end_are_those_of_every_sample(loops, step_m: float,
                                                               duration_s: float,
                                                               block: int) -> None:
    """Bit for bit, at every unit this CPU runs: the early end only leaves out samples
    that are provably below a peak already seen and inside the settling band."""
    module = compiled_kernel()
    rows = [LOOP_OUTPUTS.index(name) for name in STEP_SIGNALS]
    built = list(module.targets())
    for group in loops:
        phi, gamma, c, delta, n_samples, _, _ = _step_recursion(group, step_m, duration_s,
                                                                10e3, rows, stability=False)
        for target in built[:built.index(module.target()) + 1]:
            every = _extremes_compiled(module, phi, gamma, c, delta, n_samples, step_m, block,
                                       target=target)
            early = _extremes_compiled(module, phi, gamma, c, delta, n_samples, step_m, block,
                                       STEP_NEEDS, target)
            ref, got = (metrics_of(e, n_samples, step_m) for e in (every, early))
            for key in ref:
                assert np.array_equal(got[key], ref[key], equal_nan=True), (target, key)
            assert np.array_equal(early[4], every[4])
            # the peaks alone: every output an 'a'
            peaks_early = _extremes_compiled(module, phi, gamma, c, delta, n_samples, step_m,
                                             block, "a" * len(rows), target)
            assert np.array_equal(np.maximum(peaks_early[0], -peaks_early[1]),
                                  np.maximum(every[0], -every[1]), equal_nan=True), target


def modal(rates: list[float], gains: list[float], feedthrough: float, outputs: int = 5):
    """A loop of first-order modes: y_k = δ + Σ_j g_j (1 − ρ_j^k) on every output."""
    rho = np.array(rates)
    phi = np.diag(rho)[None]
    gamma = (np.array(gains) * (1.0 - rho))[None]
    c = np.ones((1, outputs, len(rates)))
    delta = np.full((1, outputs), feedthrough)
    return phi, gamma, c, delta


def test_an_unneeded_extreme_is_that_of_the_samples_formed() -> None:
    """x = s (1 + ½ · 0.5^k − b (0.9998^k − 0.998^k)): it peaks at k = 0, is inside the band
    from k = 5 on, and dips by ½ % at k = 1278, in the middle of the test. Every metric is
    that of every sample, the minimum of x (an upward step's overshoot does not need it)
    that of fewer: the test did end early, before the dip."""
    step, b = 100e-6, 0.005 / 0.697
    loop = modal([0.5, 0.9998, 0.998], [-0.5 * step, b * step, -b * step], 1.5 * step)
    every, early, got = every_and_early(loop, 4000, step)
    assert every[4][0] and got["x_overshoot_percent"][0] == pytest.approx(50.0)
    k = np.arange(4000)
    dip = 1.0 - b * (0.9998 ** k - 0.998 ** k)
    assert every[1][0, 0] == pytest.approx(step * dip.min(), rel=1e-12)
    assert early[1][0, 0] > step * (dip.min() + 0.001)
    # with no eye on the band ('a' for x too), the last sample outside it is not known
    peaks = _extremes_compiled(compiled_kernel(), *loop, 4000, step, 32, "aaaaa")
    assert every[3][0] >= 0 and peaks[3][0] == -2


def test_an_output_that_is_zero_throughout_ends_its_test() -> None:
    """Peak 0 and a bound of 0: a sample equal to the peak cannot raise it."""
    phi, gamma, c, delta = modal([0.5, 0.999], [1.0, 1.0], 0.0, outputs=2)
    c[0, 1] = 0.0  # the second output is zero at every sample
    module = compiled_kernel()
    every = _extremes_compiled(module, phi, gamma, c, delta, 4000, 1.0, 32)
    early = _extremes_compiled(module, phi, gamma, c, delta, 4000, 1.0, 32, "aa")
    zero = _extremes_compiled(module, phi, gamma, c[:, 1:], delta[:, 1:], 4000, 1.0, 32, "a")
    assert np.array_equal(np.maximum(early[0], -early[1]), np.maximum(every[0], -every[1]))
    assert zero[0][0, 0] == zero[1][0, 0] == 0.0 and zero[3][0] == -2  # it ended early


@pytest.mark.parametrize(("rates", "gains", "feedthrough"), [
    ([0.9995], [1.0], 0.0),               # the peak of y and of x: the last sample
    ([0.9995, 0.5], [0.97, 0.03], 0.0),   # x creeps in: settles late
    ([0.9995, 0.3], [-0.5, 0.5], 1.0),    # x leaps past the step, creeps back
    ([0.99995], [1.0], 0.0),              # never settles
])
@pytest.mark.parametrize("step_m", [1.0, -2.0])
def test_a_late_peak_or_a_late_settling_stops_no_test_early(rates, gains, feedthrough,
                                                            step_m: float) -> None:
    loop = modal(rates, [g * step_m for g in gains], feedthrough * step_m)
    every, _, _ = every_and_early(loop, 4000, step_m)
    peaks = _extremes_compiled(compiled_kernel(), *loop, 4000, step_m, 32, "aaaaa")
    assert np.array_equal(np.maximum(peaks[0], -peaks[1]), np.maximum(every[0], -every[1]))


@pytest.mark.parametrize("need", ["xaaa", "xaaaaa", "axaaa", "xxaaa", "xaa a", "", "xaaab"])
def test_a_need_that_is_not_one_code_an_output_is_refused(need: str) -> None:
    phi, gamma, c, delta = modal([0.5], [1.0], 0.0)
    with pytest.raises(ValueError, match="need"):
        _extremes_compiled(compiled_kernel(), phi, gamma, c, delta, 100, 1.0, 32, need)


@pytest.mark.parametrize("metrics", [["peak_theta_error_urad"], ["settling_time_s"],
                                     ["peak_motor_force_n"], ["x_final_um", "peak_torque_nm"],
                                     ["peak_theta_error_urad", "settling_time_s",
                                      "peak_motor_force_n"], ["peak_f_x2_n"], []])
@pytest.mark.parametrize("step_m", [100e-6, -30e-6])
def test_the_outputs_of_the_metrics_asked_for_give_the_same_metrics(loops, metrics,
                                                                    step_m: float) -> None:
    """Only the outputs the metrics are computed from are formed (and their test ends when
    these are settled): the same numbers as of every output, the rest not returned."""
    for batch in loops:
        every = step_test_metrics(batch, step_m, 0.05)
        got = step_test_metrics(batch, step_m, 0.05, metrics=metrics)
        assert list(got) == [k for k in STEP_METRICS if k in ("stable", *metrics)]
        for key, value in got.items():
            assert np.array_equal(value, every[key], equal_nan=True), key


def test_an_unknown_metric_is_refused() -> None:
    with pytest.raises(InputError, match="peak_speed"):
        step_test_metrics(closed_loops(wild_designs(2, seed=1)), 1e-4, 0.01,
                          metrics=["peak_speed"])
    with pytest.raises(InputError, match="a list of names, got the string 'x_final_um'"):
        step_test_metrics(closed_loops(wild_designs(2, seed=1)), 1e-4, 0.01,
                          metrics="x_final_um")

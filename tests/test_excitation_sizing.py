"""The excitation sized to the stage, with a low crest factor and detection lines (issue 21).

The crest-factor iteration must keep what makes a multisine a multisine (equal
amplitudes on the chosen lines, nothing elsewhere) while lowering max |r| / rms(r);
the detection lines must stay empty through a linear system and fill through a
nonlinear one, even-order distortion on the even lines and odd-order on the free odd
ones; the sizing's peaks must be those of the loop, checked against the periodic
steady state computed in the frequency domain, not against the simulation it runs.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import get_args

import numpy as np
import pytest

from stagedecouple.cli.experiment import LineSetName, PhasesName
from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.experiment import excitation
from stagedecouple.experiment.excitation import LINE_SETS, PHASES, Multisine
from stagedecouple.experiment.measurement import (
    MeasurementSettings,
    noiseless,
    run_experiment,
)
from stagedecouple.experiment.program import (
    ExcitationLimits,
    excitation_description,
    size_excitation,
)
from stagedecouple.loop.closed import DISTURBED_INPUTS, LOOP_OUTPUTS, closed_loop
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters

SMALL = MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0, periods=2)
"""5000 samples a period, 50 lines: fast."""


def crest(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))


def test_the_option_values_are_those_of_the_library() -> None:
    assert get_args(LineSetName) == LINE_SETS
    assert get_args(PhasesName) == PHASES


def test_low_crest_phases_beat_schroeder_and_random_and_keep_a_flat_spectrum() -> None:
    m = Multisine()  # 1000 lines, 1-1000 Hz at 10 kHz
    signals = {phases: replace(m, phases=phases).period() for phases in PHASES}
    factors = {phases: crest(x) for phases, x in signals.items()}
    assert factors["low-crest"] < 0.9 * factors["schroeder"] < 0.5 * factors["random"]
    assert m.crest_factor == pytest.approx(factors["low-crest"], rel=1e-12)
    spectrum = np.abs(np.fft.rfft(signals["low-crest"])) * 2 / m.samples_per_period
    amplitude = m.rms * math.sqrt(2.0 / m.lines.size)
    assert np.allclose(spectrum[m.lines], amplitude, rtol=1e-9, atol=0)
    others = np.setdiff1d(np.arange(spectrum.size), m.lines)
    assert spectrum[others].max() < 1e-12 * amplitude


def test_low_crest_phases_are_deterministic_and_the_same_for_every_rms_and_seed() -> None:
    m = replace(SMALL.multisine("f_x"), rms=3.0, seed=7)
    first = m.period()
    excitation._low_crest_phases.cache_clear()
    again = m.period()
    assert first.tobytes() == again.tobytes()
    other = replace(m, rms=1.0, seed=0).period()
    assert np.allclose(other * 3.0, first, rtol=1e-14, atol=0)
    assert not np.array_equal(replace(m, phases="random").period(),
                              replace(m, phases="random", seed=8).period())


def test_line_sets() -> None:
    band = Multisine(f_min_hz=3.0, f_max_hz=100.0, sample_rate_hz=1000.0)
    all_lines = np.arange(3, 101)
    assert np.array_equal(band.lines, all_lines) and band.detection_lines.size == 0
    odd = replace(band, line_set="odd")
    assert np.array_equal(odd.lines, all_lines[all_lines % 2 == 1])
    odd_odd = replace(band, line_set="odd-odd")
    assert np.array_equal(odd_odd.lines, np.arange(5, 98, 4))
    assert np.array_equal(np.union1d(odd_odd.lines, odd_odd.detection_lines), np.arange(5, 98))
    # log spacing: every line on the grid of the set, the grid as before for every line
    log = replace(Multisine(), spacing="log", line_set="odd-odd")
    assert np.all(log.lines % 4 == 1) and log.lines[0] == 1 and log.lines[-1] == 997
    gaps = np.diff(log.lines)  # quasi-logarithmic: 50 a decade, each within 2 bins of its point
    assert np.all(gaps <= np.maximum(4, log.lines[:-1] * (10 ** (1 / 50) - 1) + 4))
    old = np.unique(np.round(np.geomspace(1, 1000, 3 * 50 + 1)).astype(np.int64))
    assert np.array_equal(replace(Multisine(), spacing="log").lines, old)
    with pytest.raises(InputError, match=r"no frequency line \(odd-odd\)"):
        Multisine(f_min_hz=2.0, f_max_hz=4.0, sample_rate_hz=100.0, line_set="odd-odd")
    with pytest.raises(InputError, match="line_set"):
        Multisine(line_set="even")  # type: ignore[arg-type]


@pytest.mark.parametrize(("power", "filled", "empty"), [(2, "even", "odd"), (3, "odd", "even")])
def test_detection_lines_show_the_order_of_a_nonlinearity(power: int, filled: str,
                                                          empty: str) -> None:
    """Through a linear filter the detection lines stay empty; through x + 0.1 x^p, an even
    p fills the even lines only, an odd p the free odd (4m+3) lines only."""
    m = Multisine(f_max_hz=200.0, sample_rate_hz=2000.0, line_set="odd-odd")
    x = m.period()
    n = x.size
    free = m.detection_lines
    parity = {"even": free[free % 2 == 0], "odd": free[free % 2 == 1]}
    assert np.all(parity["odd"] % 4 == 3)
    kernel = np.exp(-np.arange(n) / 7.0)  # a first-order low pass, circular: periodic output
    linear = np.fft.irfft(np.fft.rfft(x) * np.fft.rfft(kernel), n)
    excited_power = np.abs(np.fft.rfft(linear)[m.lines]).min()
    assert np.abs(np.fft.rfft(linear)[free]).max() < 1e-9 * excited_power
    distorted = np.fft.rfft(x + 0.1 * x**power)
    top = np.abs(distorted[m.lines]).max()
    assert np.abs(distorted[parity[filled]]).max() > 1e-3 * top
    assert np.abs(distorted[parity[empty]]).max() < 1e-9 * top


def test_the_toml_records_the_line_set_detection_lines_and_crest_factors() -> None:
    cfg = replace(SMALL, line_set="odd-odd")
    d = excitation_description(cfg)
    assert d["excitation"]["line_set"] == "odd-odd"
    lines = np.array(d["experiment_1"]["lines"])
    free = np.array(d["detection"]["even_lines"] + d["detection"]["odd_lines"])
    assert np.all(free[:len(d["detection"]["even_lines"])] % 2 == 0)
    assert np.array_equal(np.union1d(lines, free), np.arange(lines[0], lines[-1] + 1))
    for j, (r_fx, r_tau) in enumerate(cfg.excitations(), start=1):
        signal = r_fx if j == 1 else r_tau
        period = signal[:cfg.multisine("f_x").samples_per_period]
        assert d[f"experiment_{j}"]["crest_factor"] == pytest.approx(crest(period), rel=1e-12)
    assert "sizing" not in d


def steady_state_peaks(params: StageParameters, drive: object, cfg: MeasurementSettings,
                       j: int) -> dict[str, float]:
    """The peak of each loop output in the periodic steady state of experiment j, from the
    loop's frequency response at the excited lines (no time simulation)."""
    loop = closed_loop(params, drive, loop=LoopSettings(sample_rate_hz=cfg.sample_rate_hz))  # type: ignore[arg-type]
    m = cfg.multisine("f_x" if j == 1 else "tau_y")
    n = m.samples_per_period
    r = np.fft.rfft(m.period())
    h = loop.disturbed.frequency_response(m.frequencies_hz)
    column = DISTURBED_INPUTS.index("d_fx" if j == 1 else "d_tau")
    out = {}
    for name in ("f_x1", "f_x2", "tau_y", "x_m", "theta_y"):
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[m.lines] = h[LOOP_OUTPUTS.index(name), column] * r[m.lines]
        out[name] = float(np.max(np.abs(np.fft.irfft(spectrum, n))))
    return out


@pytest.mark.parametrize("drive", [Hybrid(), FixedHeight(0.0)], ids=["hybrid", "cor"])
def test_the_sized_excitation_meets_every_limit_and_the_binding_one_exactly(
        drive: object) -> None:
    p = StageParameters()
    limits = ExcitationLimits(force_n=5.0, torque_nm=4.0, x_m=30e-6, theta_rad=1e-3)
    sizing = size_excitation(p, drive, SMALL, limits)  # type: ignore[arg-type]
    cfg = noiseless(sizing.sized(SMALL))
    log = run_experiment(p, drive, settings=cfg)  # type: ignore[arg-type]
    bound = limits.by_signal()
    for j in (1, 2):
        peaks = {name: float(np.abs(log.signal(j, name)).max()) for name in bound}
        assert all(peaks[name] <= bound[name] * (1 + 1e-12) for name in bound), (j, peaks)
        binding = sizing.limited_by[j - 1]
        assert peaks[binding] == pytest.approx(bound[binding], rel=1e-9)
        assert sizing.peaks(j, cfg.force_rms if j == 1 else cfg.torque_rms)[binding] == (
            pytest.approx(bound[binding], rel=1e-12))
        # the peak over what the target plays is at least that of the steady state, which
        # the last period shows (the loop's transient is gone)
        steady = steady_state_peaks(p, drive, cfg, j)
        last = slice(-cfg.multisine("f_x").samples_per_period, None)
        for name, value in steady.items():
            assert float(np.abs(log.signal(j, name)[last]).max()) == pytest.approx(
                value, rel=1e-6)
            assert sizing.peaks(j, 1.0)[name] * (cfg.force_rms if j == 1 else cfg.torque_rms) \
                >= value * (1 - 1e-9)
    assert sizing.rms[0] != sizing.rms[1]  # each experiment on its own


def test_sizing_needs_a_positive_limit() -> None:
    with pytest.raises(InputError, match="at least one limit"):
        size_excitation(StageParameters(), Hybrid(), SMALL, ExcitationLimits())
    with pytest.raises(InputError, match="force_n"):
        ExcitationLimits(force_n=-1.0)


def test_the_readme_states_the_crest_factors_the_tool_gives() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    text = " ".join(readme.split())
    found = re.search(r"1000 lines the crest factor max\|r\|/rms is ([\d.]+), against ([\d.]+) "
                      r"for Schroeder's phases and ([\d.]+) for random ones", text)
    assert found is not None
    for phases, stated in zip(("low-crest", "schroeder", "random"), found.groups(), strict=True):
        assert f"{Multisine(phases=phases).crest_factor:.2f}" == stated  # type: ignore[arg-type]

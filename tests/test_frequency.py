"""Batched frequency responses under drives, against the closed forms (3)–(7)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from conftest import loglog_slope, max_rel_err
from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid, design_label
from stagedecouple.errors import InputError
from stagedecouple.loop.frequency import (
    UNITS,
    FrequencyResponse,
    as_frequencies,
    drive_frequency_response,
    response_for_heights,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form, compliance, plant_state_space
from stagedecouple.model.two_dof import ENTRY_ALIASES


def _fixed_heights(params: StageParameters) -> list[float]:
    return [0.0, params.L_g2, params.L_fx1, params.L_fx2, -0.033, 0.05]


def _linear_in_height(params: StageParameters, heights: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Column f_x of eqs. (3)/(4) for complex, frequency-dependent heights ``[F]``.

    The numerators of g11 and g21 are affine in L_fx, so
    G(L) = G(0) + L (G(1) − G(0)), evaluated with the closed forms at L = 0 and L = 1.
    """
    g0 = closed_form(params, 0.0).response(f)[:, 0]
    g1 = closed_form(params, 1.0).response(f)[:, 0]
    return g0 + heights[None, :] * (g1 - g0)


def test_response_for_heights_equals_closed_forms(
    stage: StageParameters, freqs: np.ndarray
) -> None:
    heights = _fixed_heights(stage)
    g = response_for_heights(stage, heights, freqs)
    assert g.shape == (len(heights), 2, 2, freqs.size)
    for k, h in enumerate(heights):
        assert max_rel_err(g[k], closed_form(stage, h).response(freqs)) < 1e-9


def test_frequency_response_of_fixed_drives_equals_closed_forms(
    stage: StageParameters, freqs: np.ndarray
) -> None:
    heights = _fixed_heights(stage)
    drives = [FixedHeight("cor"), FixedHeight("cog"), *(FixedHeight(h) for h in heights[2:])]
    r = drive_frequency_response(stage, drives, freqs)
    assert r.response.shape == (len(drives), 2, 2, freqs.size)
    np.testing.assert_array_equal(r.frequency_hz, freqs)
    assert r.labels == tuple(d.label for d in drives)
    for k, h in enumerate(heights):
        assert max_rel_err(r.response[k], closed_form(stage, h).response(freqs)) < 1e-9


def test_compliance_is_the_state_space_per_generalized_force(
    stage: StageParameters, freqs: np.ndarray
) -> None:
    """E A(s)⁻¹ against the state space, with the generalized forces (1, L) and (0, 1)."""
    comp = compliance(stage.to_dict(), 2j * np.pi * freqs)
    g = plant_state_space(stage).frequency_response(freqs)  # inputs (f_x1, f_x2, τ_y)
    # a force at height L_fx1 is the generalized force (1, L_fx1)
    assert max_rel_err(comp[:, 0] + stage.L_fx1 * comp[:, 1], g[:, 0]) < 1e-9
    assert max_rel_err(comp[:, 0] + stage.L_fx2 * comp[:, 1], g[:, 1]) < 1e-9
    assert max_rel_err(comp[:, 1], g[:, 2]) < 1e-9


@pytest.mark.parametrize(
    "drive",
    [
        Hybrid(),
        Hybrid(form="c"),
        Hybrid(cutoff_hz=16.0),
        Hybrid(cutoff_hz=30.0, filter_order=3),
        Hybrid(low=0.01, high=-0.07, cutoff_hz=5.0, filter_order=2),
    ],
    ids=["hyb", "hyb-c", "hyb-16", "hyb-o3", "hyb-other"],
)
def test_hybrid_equals_closed_form_at_the_virtual_height(
    stage: StageParameters, drive: Drive, freqs: np.ndarray
) -> None:
    r = drive_frequency_response(stage, [drive], freqs)
    heights = drive.virtual_height(stage, 2j * np.pi * freqs)
    assert np.iscomplexobj(heights) and np.any(np.abs(heights.imag) > 1e-4)  # really dynamic
    want = _linear_in_height(stage, heights, freqs)
    assert max_rel_err(r.entry("g11")[0], want[0]) < 1e-9
    assert max_rel_err(r.entry("g21")[0], want[1]) < 1e-9
    # the same through the explicit [N, F] heights interface (the heights from the split's
    # state space; drive_frequency_response evaluates the filter polynomials, at least as accurate:
    # tests/test_speed_frequency.py)
    g = response_for_heights(stage, heights[None, :], freqs)
    np.testing.assert_allclose(g[0], r.response[0], rtol=1e-11)


def test_hybrid_equals_state_space_with_the_split(
    stage: StageParameters, freqs: np.ndarray
) -> None:
    """Plant (f_x1, f_x2) × split (a(s), 1 − a(s)): an independent path to g21 of the hybrid."""
    drive = Hybrid(cutoff_hz=16.0)
    split = drive.split(stage).frequency_response(freqs)[:, 0]  # [2, F]
    g = plant_state_space(stage).frequency_response(freqs)
    want = g[:, 0] * split[0] + g[:, 1] * split[1]
    r = drive_frequency_response(stage, [drive], freqs)
    assert max_rel_err(r.response[0, :, 0], want) < 1e-9


def test_g12_and_g22_do_not_depend_on_the_drive(stage: StageParameters, freqs: np.ndarray) -> None:
    """Sec. IV-A: moving the actuation point changes g21 (and g11) only."""
    drives: list[Drive] = [
        FixedHeight("cor"),
        FixedHeight("cog"),
        FixedHeight(0.05),
        Hybrid(),
        Hybrid(cutoff_hz=40.0, form="c", filter_order=4),
    ]
    r = drive_frequency_response(stage, drives, freqs)
    ref = closed_form(stage, 0.0).response(freqs)
    for name, (i, j) in (("g12", (0, 1)), ("g22", (1, 1))):
        for row in r.entry(name):
            assert max_rel_err(row, ref[i, j]) < 1e-9
    # whereas g21 does change
    g21 = np.abs(r.entry("g21"))
    assert np.all(np.max(np.abs(np.log(g21[1:] / g21[0])), axis=1) > 0.1)


def test_hybrid_beats_each_method_where_it_is_weak(stage: StageParameters) -> None:
    """Low end: hybrid ≪ CoG drive. High end: hybrid ≪ CoR drive (by ≈ M_x1/M_x2)."""
    f = np.array([1e-3, 1e-2, 1e5, 1e6])
    r = drive_frequency_response(stage, [FixedHeight("cor"), FixedHeight("cog"), Hybrid()], f)
    cor, cog, hyb = np.abs(r.entry("g21"))
    assert np.all(hyb[:2] < 1e-2 * cog[:2])
    assert np.all(hyb[2:] < 0.1 * cor[2:])
    assert hyb[-1] / cor[-1] == pytest.approx(stage.M_x1 / stage.M_x2, rel=1e-2)
    assert hyb[-1] / cog[-1] == pytest.approx(1.0, rel=1e-2)  # at the CoG at high frequency


def test_hybrid_never_worse_than_the_worse_of_cor_and_cog(stage: StageParameters) -> None:
    """Fig. 8(c): the hybrid reduces the coupling over the whole band."""
    f = np.logspace(-2, 5, 400)
    r = drive_frequency_response(stage, [FixedHeight("cor"), FixedHeight("cog"), Hybrid()], f)
    cor, cog, hyb = np.abs(r.entry("g21"))
    assert np.all(hyb < np.maximum(cor, cog))


def test_first_order_hybrid_leaks_the_cog_share_at_low_frequency(
    stage: StageParameters,
) -> None:
    """Below the cutoff L_fx ≈ L_g2 s/ω_c, so g21 ∝ s: +20 dB/dec, between CoR's +40 and 0."""
    f = np.logspace(-5, -3, 11)
    r = drive_frequency_response(stage, [FixedHeight("cor"), FixedHeight("cog"), Hybrid()], f)
    cor, cog, hyb = r.entry("g21")
    np.testing.assert_allclose(loglog_slope(f, cor), 2.0, atol=1e-3)
    np.testing.assert_allclose(loglog_slope(f, cog), 0.0, atol=1e-3)
    np.testing.assert_allclose(loglog_slope(f, hyb), 1.0, atol=1e-3)
    wc = 2 * np.pi * Hybrid().cutoff(stage)
    s = 2j * np.pi * f
    np.testing.assert_allclose(hyb, stage.L_g2 * s / wc / stage.pitch_stiffness, rtol=1e-3)


def test_entry_names_and_layout(table1: StageParameters) -> None:
    r = drive_frequency_response(table1, [FixedHeight("cor"), Hybrid()], [1.0, 10.0, 100.0])
    assert r.outputs == ("x_m", "theta_y") and r.inputs == ("f_x", "tau_y")
    assert [s.unit for s in r.output_signals] == ["m", "rad"]
    assert [s.unit for s in r.input_signals] == ["N", "N·m"]
    layout = {("x_m", "f_x"): (0, 0), ("x_m", "tau_y"): (0, 1), ("theta_y", "f_x"): (1, 0),
              ("theta_y", "tau_y"): (1, 1)}
    for (out, inp), (i, j) in layout.items():
        want = r.response[:, i, j, :]
        np.testing.assert_array_equal(r.entry(f"{out}/{inp}"), want)
        np.testing.assert_array_equal(r.entry(out, inp), want)
        assert r.position(out, inp) == (i, j)


def test_aliases_are_the_models_entries(table1: StageParameters) -> None:
    """g11 … g22 name output i over input j of the model's signals, not positions."""
    r = drive_frequency_response(table1, [FixedHeight("cog"), Hybrid()], [2.0, 200.0])
    assert ENTRY_ALIASES == {"g11": ("x_m", "f_x"), "g12": ("x_m", "tau_y"),
                             "g21": ("theta_y", "f_x"), "g22": ("theta_y", "tau_y")}
    for alias, (out, inp) in ENTRY_ALIASES.items():
        np.testing.assert_array_equal(r.entry(alias), r.entry(out, inp))
        assert r.unit(alias) == r.unit(out, inp) == UNITS[alias]
    # read by name, the CoR drive's θ_y/f_x is eq. (4)'s (the closed form's row 1, column 0)
    cor = drive_frequency_response(table1, [FixedHeight("cor")], [50.0])
    want = closed_form(table1, 0.0).response(np.array([50.0]))[1, 0]
    np.testing.assert_allclose(cor.entry("theta_y/f_x")[0], want, rtol=1e-12)


def test_responses_of_other_signals_are_read_by_their_names() -> None:
    """A response of other signals: its names resolve, the 2-DOF aliases do not."""
    from stagedecouple.loop.frequency import FrequencyResponse
    from stagedecouple.model.protocol import Signal

    g = np.arange(6.0).reshape(1, 3, 2, 1) + 0j
    r = FrequencyResponse(np.array([1.0]), g, ("a",),
                          output_signals=(Signal("x", "m"), Signal("y", "m"), Signal("z", "m")),
                          input_signals=(Signal("f_z", "N"), Signal("tau_x", "N·m")))
    assert r.entry("z/f_z")[0, 0] == 4.0 and r.entry("y", "tau_x")[0, 0] == 3.0
    assert r.unit("x/tau_x") == "m/(N·m)"
    assert sorted(r.to_dict()) == sorted(["label", "frequency_hz", "x/f_z", "x/tau_x", "y/f_z",
                                          "y/tau_x", "z/f_z", "z/tau_x"])
    with pytest.raises(InputError, match="unknown output 'x_m'"):
        r.entry("g11")


@pytest.mark.parametrize(("name", "message"), [
    ("g33", "unknown transfer function 'g33'; choose x_m/f_x, x_m/tau_y, theta_y/f_x, "
            "theta_y/tau_y, g11, g12, g21, g22"),
    ("theta_z/f_x", "unknown output 'theta_z'; the response's outputs are x_m, theta_y"),
    ("theta_y/f_z", "unknown input 'f_z'; the response's inputs are f_x, tau_y"),
    ("G21", "unknown transfer function 'G21'"),
])
def test_bad_entry_names_say_what_was_typed(table1: StageParameters, name: str,
                                            message: str) -> None:
    r = drive_frequency_response(table1, [FixedHeight("cor")], [1.0])
    with pytest.raises(InputError, match=f"^{re.escape(message)}"):
        r.entry(name)
    with pytest.raises(InputError, match=f"^{re.escape(message)}"):
        r.unit(name)
    if "/" in name:
        out, _, inp = name.partition("/")
        with pytest.raises(InputError, match=f"^{re.escape(message)}"):
            r.entry(out, inp)


def test_to_dict_json(stage: StageParameters) -> None:
    f = [0.5, 5.0, 50.0, 500.0]
    drives = [FixedHeight("cor"), Hybrid(cutoff_hz=16.0)]
    r = drive_frequency_response(stage, drives, f)
    for design, drive in enumerate(drives):
        d = json.loads(json.dumps(r.to_dict(design)))
        assert sorted(d) == ["frequency_hz", "g11", "g12", "g21", "g22", "label"]
        assert d["label"] == design_label(drive, stage)
        assert d["frequency_hz"] == f
        for name in UNITS:
            assert sorted(d[name]) == ["magnitude", "phase_deg"]
            mag = np.array(d[name]["magnitude"])
            phase = np.array(d[name]["phase_deg"])
            assert mag.shape == phase.shape == (len(f),)
            assert np.all(mag > 0) and np.all(np.abs(phase) <= 180.0)
            np.testing.assert_allclose(
                mag * np.exp(1j * np.radians(phase)), r.entry(name)[design], rtol=1e-12
            )
    # default design is the first
    assert r.to_dict() == r.to_dict(0)
    # a physical check on the exported numbers: g22 at 0.5 Hz ≈ 1/K_net (quasi-static)
    assert r.to_dict()["g22"]["magnitude"][0] == pytest.approx(
        1.0 / stage.pitch_stiffness, rel=0.05
    )


def test_units() -> None:
    assert UNITS == {"g11": "m/N", "g21": "rad/N", "g12": "m/(N·m)", "g22": "rad/(N·m)"}


def test_as_frequencies_accepts_scalars_and_lists() -> None:
    np.testing.assert_array_equal(as_frequencies(5), [5.0])
    np.testing.assert_array_equal(as_frequencies((1, 2.5)), [1.0, 2.5])
    assert as_frequencies([1, 2]).dtype == np.float64


@pytest.mark.parametrize(
    "bad",
    [[0.0], [1.0, -1.0], [math.nan], [1.0, math.inf], -5.0, 0.0],
    ids=["zero", "negative", "nan", "inf", "neg-scalar", "zero-scalar"],
)
def test_bad_frequencies_raise(table1: StageParameters, bad: object) -> None:
    with pytest.raises(InputError, match="must be positive and finite"):
        as_frequencies(bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="frequency"):
        drive_frequency_response(table1, [FixedHeight("cor")], bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="frequency"):
        response_for_heights(table1, [0.0], bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [[], [[1.0, 2.0]]], ids=["empty", "2d"])
def test_empty_or_2d_frequencies_raise(table1: StageParameters, bad: object) -> None:
    with pytest.raises(InputError, match="non-empty list of frequencies"):
        as_frequencies(bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="non-empty list of frequencies"):
        drive_frequency_response(table1, [Hybrid()], bad)  # type: ignore[arg-type]


def test_name_of_the_frequency_argument_is_used() -> None:
    with pytest.raises(InputError, match=r"^cutoff grid must be positive"):
        as_frequencies([-1.0], name="cutoff grid")


def test_heights_of_wrong_shape_raise(table1: StageParameters) -> None:
    with pytest.raises(InputError, match=r"heights must be shaped \[N\] or \[N, 2\]"):
        response_for_heights(table1, np.zeros((2, 3)), [1.0, 2.0])
    with pytest.raises(InputError, match="heights must be shaped"):
        response_for_heights(table1, np.zeros((1, 2, 2)), [1.0, 2.0])


def test_a_response_not_shaped_as_its_signals_is_refused() -> None:
    from stagedecouple.model.protocol import Signal

    f = np.array([1.0, 10.0])
    with pytest.raises(InputError, match=r"2 outputs and 2 inputs .* got \(1, 3, 3, 2\)"):
        FrequencyResponse(f, np.zeros((1, 3, 3, 2), dtype=complex), ("a",))
    three = tuple(Signal(n, "m") for n in ("x", "y", "z"))
    r = FrequencyResponse(f, np.ones((1, 3, 2, 2), dtype=complex), ("a",),
                          output_signals=three)
    assert r.entry("z/tau_y").shape == (1, 2)
    with pytest.raises(InputError, match="at 3 frequencies"):
        FrequencyResponse(np.array([1.0, 2.0, 3.0]), np.ones((1, 2, 2, 2)), ("a",))

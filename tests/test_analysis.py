"""Tests of the loop analysis of Fig. 9 (loop.analysis, gains, margins, interaction)."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
from numpy.typing import NDArray

from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.analysis import LoopAnalysis, loop_analysis
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.gains import loop_systems
from stagedecouple.loop.interaction import (
    column_dominance,
    interaction_table,
    relative_gain_array,
    row_dominance,
)
from stagedecouple.loop.margins import Margins, margins_from_response, margins_from_system
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form

DRIVES: dict[str, Drive] = {
    "cor": FixedHeight("cor"),
    "cog": FixedHeight("cog"),
    "hybrid": Hybrid(),
    "hybrid_c": Hybrid(form="c"),
    "hybrid_16hz_2nd": Hybrid(cutoff_hz=16.0, filter_order=2),
    "lfx_-0.033": FixedHeight(-0.033),
}
THREE = ["cor", "cog", "hybrid"]

DENSE = np.logspace(-2.0, 4.0, 6001)  # 1000 points per decade: resolves every resonance
BAND = np.logspace(0.0, 3.0, 3001)  # 1–1000 Hz


def loglog_slope(f: NDArray[np.float64], mag: NDArray[np.float64]) -> NDArray[np.float64]:
    """d log|L| / d log f between neighbouring points."""
    return np.asarray(np.diff(np.log(np.abs(mag))) / np.diff(np.log(f)), dtype=float)


@pytest.fixture(params=list(DRIVES), ids=list(DRIVES))
def drive(request: pytest.FixtureRequest) -> Drive:
    return DRIVES[request.param]


_CACHE: dict[tuple[StageParameters, Drive], LoopAnalysis] = {}


@pytest.fixture
def analysis(stage: StageParameters, drive: Drive) -> LoopAnalysis:
    """``loop_analysis`` on the dense grid, computed once per (stage, drive); read-only."""
    key = (stage, drive)
    if key not in _CACHE:
        _CACHE[key] = loop_analysis(stage, drive, DENSE)
    return _CACHE[key]


# ----------------------------------------------------------------------------- the loops


def test_sensitivity_plus_complementary_is_one(analysis: LoopAnalysis) -> None:
    for loop in analysis.loops:
        np.testing.assert_allclose(
            loop.sensitivity + loop.complementary_sensitivity, 1.0, rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(loop.sensitivity * (1.0 + loop.loop_gain), 1.0, atol=1e-12)


def test_loop_gain_is_plant_times_controller(analysis: LoopAnalysis) -> None:
    g, c = analysis.plant, analysis.controller_response
    np.testing.assert_allclose(analysis.x.loop_gain, g[0, 0] * c[0], rtol=1e-14)
    np.testing.assert_allclose(analysis.theta.loop_gain, g[1, 1] * c[1], rtol=1e-14)


def test_loop_vanishes_at_high_frequency(stage: StageParameters, drive: Drive) -> None:
    f = np.logspace(4.0, 6.0, 21)
    a = loop_analysis(stage, drive, f)
    for loop in a.loops:
        mag = np.abs(loop.loop_gain)
        assert mag[-1] < 1e-6
        assert np.all(np.diff(mag) < 0)
        # plant of relative degree 2, biproper PID with filter: -40 dB/decade
        np.testing.assert_allclose(loglog_slope(f, mag)[-5:], -2.0, atol=1e-3)
        np.testing.assert_allclose(np.abs(loop.sensitivity[-1]), 1.0, atol=1e-6)


def test_loop_is_infinite_at_dc(stage: StageParameters, drive: Drive) -> None:
    f = np.logspace(-6.0, -3.0, 16)
    a = loop_analysis(stage, drive, f)
    for loop in a.loops:
        mag = np.abs(loop.loop_gain)
        assert mag[0] > 1e6
        # the integrators of c1, c2 on a plant with a finite static gain: -20 dB/decade
        np.testing.assert_allclose(loglog_slope(f, mag)[:5], -1.0, atol=1e-3)
        s = np.abs(loop.sensitivity)
        assert s[0] < 1e-6
        assert np.all(np.diff(s) > 0)  # |S| -> 0 towards DC, like f
        np.testing.assert_allclose(np.abs(loop.complementary_sensitivity[0]), 1.0, atol=1e-6)


def test_state_space_loops_match_frequency_response(analysis: LoopAnalysis,
                                                    stage: StageParameters,
                                                    drive: Drive) -> None:
    """The control interconnection (plant, split, controllers) is the same L as g11 c1."""
    lx, lt = loop_systems(stage, drive)
    w = 2.0 * np.pi * DENSE[::50]
    np.testing.assert_allclose(lx(1j * w), analysis.x.loop_gain[::50], rtol=1e-8)
    np.testing.assert_allclose(lt(1j * w), analysis.theta.loop_gain[::50], rtol=1e-8)


def test_theta_loop_does_not_depend_on_the_drive(stage: StageParameters) -> None:
    a = loop_analysis(stage, DRIVES["cor"], BAND)
    b = loop_analysis(stage, DRIVES["hybrid"], BAND)
    np.testing.assert_allclose(a.theta.loop_gain, b.theta.loop_gain, rtol=1e-12)
    assert a.theta.margins.phase_margin_deg == pytest.approx(b.theta.margins.phase_margin_deg)


def test_given_controllers_are_used(stage: StageParameters) -> None:
    c = design_axis_controllers(stage, pole_hz=30.0)
    a = loop_analysis(stage, DRIVES["hybrid"], BAND, controllers=c)
    b = loop_analysis(stage, DRIVES["hybrid"], BAND, loop=LoopSettings(pole_hz=30.0))
    d = loop_analysis(stage, DRIVES["hybrid"], BAND)
    np.testing.assert_allclose(a.x.loop_gain, b.x.loop_gain, rtol=1e-14)
    assert a.x.margins == b.x.margins
    assert not np.allclose(a.x.loop_gain, d.x.loop_gain)


# ----------------------------------------------------------------------------- margins


def _assert_margins_agree(sys_m: Margins, grid_m: Margins, sm_rtol: float = 1e-5) -> None:
    assert len(sys_m.gain_crossovers_hz) == len(grid_m.gain_crossovers_hz)
    np.testing.assert_allclose(grid_m.gain_crossovers_hz, sys_m.gain_crossovers_hz, rtol=1e-4)
    np.testing.assert_allclose(grid_m.phase_margins_deg, sys_m.phase_margins_deg, atol=0.01)
    assert len(sys_m.phase_crossovers_hz) == len(grid_m.phase_crossovers_hz)
    np.testing.assert_allclose(grid_m.phase_crossovers_hz, sys_m.phase_crossovers_hz, rtol=1e-4)
    np.testing.assert_allclose(grid_m.gain_margins, sys_m.gain_margins, rtol=1e-4)
    assert grid_m.phase_margin_deg == pytest.approx(sys_m.phase_margin_deg, abs=0.01)
    assert grid_m.gain_crossover_hz == pytest.approx(sys_m.gain_crossover_hz, rel=1e-4)
    if math.isinf(sys_m.gain_margin):
        assert math.isinf(grid_m.gain_margin)
    else:
        assert grid_m.gain_margin == pytest.approx(sys_m.gain_margin, rel=1e-4)
    # the grid's minimum of |1 + L| can only be above the true one, and barely
    assert sys_m.modulus_margin <= grid_m.modulus_margin * (1.0 + 1e-12)
    assert grid_m.modulus_margin == pytest.approx(sys_m.modulus_margin, rel=sm_rtol)
    assert grid_m.modulus_margin_hz == pytest.approx(sys_m.modulus_margin_hz, rel=0.01)


def test_margins_from_system_agree_with_the_grid(analysis: LoopAnalysis) -> None:
    for loop in analysis.loops:
        sys_m = loop.margins
        assert sys_m.method == "state_space"  # margins_from_system's numbers, without control
        grid_m = margins_from_response(analysis.frequency_hz, loop.loop_gain)
        assert grid_m.method == "grid"
        _assert_margins_agree(sys_m, grid_m)
        assert loop.peak_sensitivity == pytest.approx(sys_m.peak_sensitivity, rel=1e-5)


def test_margins_agree_with_control_stability_margins(analysis: LoopAnalysis,
                                                      stage: StageParameters,
                                                      drive: Drive) -> None:
    """Same numbers as control.stability_margins on the loop (its poly method, unscaled)."""
    lx, lt = loop_systems(stage, drive)
    for loop, sys in zip(analysis.loops, (lx, lt), strict=True):
        _, pm, sm, _, wgc, wms = control.stability_margins(control.tf(sys))
        assert loop.margins.phase_margin_deg == pytest.approx(pm, abs=1e-6)
        assert loop.margins.gain_crossover_hz == pytest.approx(wgc / (2 * np.pi), rel=1e-8)
        assert loop.margins.modulus_margin == pytest.approx(sm, rel=1e-8)
        assert loop.margins.modulus_margin_hz == pytest.approx(wms / (2 * np.pi), rel=1e-6)


@pytest.mark.parametrize("name", ["cor", "cog", "lfx_-0.033"])
def test_margins_match_the_closed_form_loop(stage: StageParameters, name: str) -> None:
    """For a fixed height, L_x from eq. (3) as a transfer function gives the same margins."""
    drive = DRIVES[name]
    assert isinstance(drive, FixedHeight)
    c1, _ = design_axis_controllers(stage)
    height = {"cor": 0.0, "cog": stage.L_g2}.get(name, -0.033)
    g11 = closed_form(stage, height).to_control()[0, 0]
    direct = margins_from_system(g11 * c1.to_control())
    a = loop_analysis(stage, drive, [1.0])
    np.testing.assert_allclose(direct.gain_crossovers_hz, a.x.margins.gain_crossovers_hz,
                               rtol=1e-9)
    np.testing.assert_allclose(direct.phase_margins_deg, a.x.margins.phase_margins_deg,
                               atol=1e-7)


def test_stage_loops_are_stable_with_margins(stage: StageParameters, drive: Drive) -> None:
    """No phase crossover (GM infinite), positive PM; the SISO closed loops are stable."""
    a = loop_analysis(stage, drive, [1.0])
    for loop, sys in zip(a.loops, loop_systems(stage, drive), strict=True):
        m = loop.margins
        assert math.isinf(m.gain_margin) and m.phase_crossovers_hz == ()
        assert 40.0 < m.phase_margin_deg < 80.0
        assert 0.7 < m.modulus_margin < 1.0
        poles = control.feedback(sys, 1).poles()
        assert np.all(poles.real < 0)


@pytest.mark.parametrize("k", [2.0, 8.0, 20.0])
def test_textbook_margins(k: float) -> None:
    """L = k/(s(s+1)(s+2)): phase crossover at ω = √2 with |L| = k/6, so GM = 6/k."""
    sys = control.tf([k], [1.0, 3.0, 2.0, 0.0])
    m = margins_from_system(sys)
    assert m.gain_margin == pytest.approx(6.0 / k, rel=1e-10)
    assert m.phase_crossover_hz == pytest.approx(math.sqrt(2.0) / (2 * math.pi), rel=1e-10)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(6.0 / k), rel=1e-10)
    _, pm, _, _, wgc, _ = control.stability_margins(sys)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-9)
    assert m.gain_crossover_hz == pytest.approx(wgc / (2 * math.pi), rel=1e-10)
    f = np.logspace(-3.0, 1.0, 4001)
    s = 2j * np.pi * f
    grid = margins_from_response(f, k / (s * (s + 1) * (s + 2)))
    _assert_margins_agree(m, grid, sm_rtol=1e-4)  # a sharp minimum of |1 + L| for large k


def test_no_crossing_margins() -> None:
    """|L| < 1 everywhere and no negative-real crossing: both margins infinite."""
    sys = control.tf([0.5], [1.0, 1.0])
    m = margins_from_system(sys)
    assert math.isinf(m.gain_margin) and math.isinf(m.phase_margin_deg)
    assert math.isnan(m.gain_crossover_hz) and math.isnan(m.phase_crossover_hz)
    assert m.modulus_margin == pytest.approx(1.0)  # approached as ω → ∞
    f = np.logspace(-2, 2, 401)
    g = margins_from_response(f, 0.5 / (2j * np.pi * f + 1.0))
    assert math.isinf(g.gain_margin) and math.isinf(g.phase_margin_deg)


# ----------------------------------------------------------------------------- interaction


def test_rga_is_the_hadamard_product(analysis: LoopAnalysis) -> None:
    g = np.moveaxis(analysis.plant, -1, 0)  # [F, 2, 2]
    want = g * np.swapaxes(np.linalg.inv(g), -1, -2)
    np.testing.assert_allclose(np.moveaxis(analysis.rga, -1, 0), want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(analysis.rga.sum(axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(analysis.rga.sum(axis=1), 1.0, atol=1e-12)
    g11, g12, g21, g22 = (analysis.plant[i, j] for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
    np.testing.assert_allclose(analysis.rga_11, g11 * g22 / (g11 * g22 - g12 * g21), rtol=1e-12)


@pytest.mark.parametrize(
    "drive", [FixedHeight("cor"), FixedHeight("cog"), Hybrid(cutoff_hz=16.0)],
    ids=["cor", "cog", "hybrid"],
)
def test_decoupled_stage_has_no_interaction(drive: Drive) -> None:
    """CoG and measurement point at the CoR, force at the CoR: g12 = g21 = 0."""
    p = StageParameters(L_g2=0.0, L_m=0.0)
    a = loop_analysis(p, drive, DENSE)
    assert np.all(a.plant[0, 1] == 0) and np.all(a.plant[1, 0] == 0)
    assert np.all(a.rga_11 == 1.0)
    assert np.all(a.rga[0, 1] == 0.0) and np.all(a.rga[1, 0] == 0.0)
    assert np.all(a.column_dominance == 0.0)
    assert np.all(a.row_dominance == 0.0)
    assert np.all(a.column_band_ratio == 0.0)
    row = interaction_table(p, [drive], BAND)[0]
    assert row.max_column1_dominance == 0.0 and row.max_rga_deviation == 0.0


def test_off_centre_force_couples_the_decoupled_stage() -> None:
    p = StageParameters(L_g2=0.0, L_m=0.0)
    a = loop_analysis(p, FixedHeight(0.01), BAND)
    assert np.all(a.column_dominance[0] > 0)
    assert np.all(a.plant[0, 1] == 0)  # g12 does not depend on the drive
    assert np.all(a.rga_11 == 1.0)  # one zero off-diagonal entry is enough for Λ = I
    assert np.all(a.column_dominance[1] == 0.0)


def test_cor_drive_rga_is_one_at_dc(stage: StageParameters) -> None:
    """CoR drive: g21 = -L_g2 M_x2 s²/D(s) → 0 at DC, so λ11 → 1; the CoG drive is not."""
    f = np.array([1e-3, 1e-2])
    rows = {d: loop_analysis(stage, DRIVES[d], f) for d in ("cor", "cog")}
    cor = np.abs(rows["cor"].rga_11 - 1.0)
    cog = np.abs(rows["cog"].rga_11 - 1.0)
    assert cor[0] < 1e-8
    assert np.all(cor < 1e-3 * cog)
    assert cor[0] < cor[1] / 50  # |λ11 − 1| ∝ |g21| ∝ f² at DC
    assert rows["cor"].column_dominance[0, 0] < 1e-6


def test_hybrid_is_the_most_column_dominant(stage: StageParameters) -> None:
    """Over 1–1000 Hz the hybrid drive's x column is more dominant than CoR's and CoG's."""
    rows = interaction_table(stage, [DRIVES[d] for d in THREE], BAND)
    cor, cog, hyb = rows
    assert hyb.max_column1_dominance < min(cor.max_column1_dominance, cog.max_column1_dominance)
    assert hyb.max_rga_deviation < min(cor.max_rga_deviation, cog.max_rga_deviation)
    # the θ column does not depend on the drive, and is dominant
    assert cor.max_column2_dominance == hyb.max_column2_dominance < 0.05
    for r in rows:
        assert r.band_hz == (1.0, 1000.0)
        assert 1.0 <= r.column1_dominance_hz <= 1000.0


def test_interaction_table_matches_loop_analysis(stage: StageParameters) -> None:
    rows = interaction_table(stage, [DRIVES[d] for d in THREE], BAND)
    for name, row in zip(THREE, rows, strict=True):
        a = loop_analysis(stage, DRIVES[name], BAND)
        assert row.label == a.label
        assert row.max_column1_dominance == pytest.approx(a.column_dominance[0].max(), rel=1e-12)
        assert row.max_rga_deviation == pytest.approx(np.abs(a.rga_11 - 1).max(), rel=1e-12)


def test_column_dominance_is_invariant_to_the_diagonal_controller(
    analysis: LoopAnalysis,
) -> None:
    plant_only = column_dominance(analysis.plant)
    np.testing.assert_allclose(analysis.column_dominance, plant_only, rtol=1e-12)
    # any diagonal controller, e.g. a random complex one
    rng = np.random.default_rng(0)
    c = rng.normal(size=(2, DENSE.size)) + 1j * rng.normal(size=(2, DENSE.size))
    np.testing.assert_allclose(column_dominance(analysis.plant, c), plant_only, rtol=1e-12)
    g = analysis.plant
    np.testing.assert_allclose(plant_only[0], np.abs(g[1, 0]) / np.abs(g[0, 0]), rtol=1e-14)
    np.testing.assert_allclose(plant_only[1], np.abs(g[0, 1]) / np.abs(g[1, 1]), rtol=1e-14)


def test_row_dominance_depends_on_the_controller(analysis: LoopAnalysis) -> None:
    c = analysis.controller_response
    plant_only = row_dominance(analysis.plant)
    ratio = np.abs(c[1] / c[0])
    np.testing.assert_allclose(analysis.row_dominance[0], plant_only[0] * ratio, rtol=1e-12)
    np.testing.assert_allclose(analysis.row_dominance[1], plant_only[1] / ratio, rtol=1e-12)
    assert not np.allclose(analysis.row_dominance, plant_only)


def test_band_ratio_is_dominance_times_t(analysis: LoopAnalysis) -> None:
    """Σ|q_ij|/|1 + q_jj| = δ_j |T_j|: the Gershgorin disc of column j against −1."""
    t = np.abs([analysis.x.complementary_sensitivity,
                analysis.theta.complementary_sensitivity])
    np.testing.assert_allclose(analysis.column_band_ratio, analysis.column_dominance * t,
                               rtol=1e-12)


def test_batched_interaction_measures() -> None:
    """The functions broadcast over leading design axes, [N, 2, 2, F]."""
    p = StageParameters()
    g = drive_frequency_response(p, [DRIVES[d] for d in THREE], BAND).response
    lam = relative_gain_array(g)
    col = column_dominance(g)
    assert lam.shape == g.shape and col.shape == (3, 2, BAND.size)
    for n in range(3):
        np.testing.assert_array_equal(lam[n], relative_gain_array(g[n]))
        np.testing.assert_array_equal(col[n], column_dominance(g[n]))


# ----------------------------------------------------------------------------- interface


@pytest.mark.parametrize("name", THREE)
def test_to_dict_is_strict_json(stage: StageParameters, name: str) -> None:
    analysis = loop_analysis(stage, DRIVES[name], BAND[::30])
    d = json.loads(json.dumps(analysis.to_dict(), allow_nan=False))
    assert d["label"] == analysis.label
    assert d["loops"]["x"]["margins"]["gain_margin"] is None  # infinite
    assert d["loops"]["x"]["margins"]["phase_margin_deg"] == pytest.approx(
        analysis.x.margins.phase_margin_deg)
    assert d["loops"]["theta_y"]["margins"]["gain_crossovers_hz"] == list(
        analysis.theta.margins.gain_crossovers_hz)
    assert len(d["rga"]["lambda11"]["magnitude"]) == analysis.frequency_hz.size
    assert np.shape(d["column_dominance"]) == (2, analysis.frequency_hz.size)
    row = interaction_table(stage, [DRIVES[name]], BAND)[0]
    assert json.loads(json.dumps(row.to_dict(), allow_nan=False))["label"] == row.label


def test_frozen(analysis: LoopAnalysis) -> None:
    with pytest.raises(AttributeError):
        analysis.label = "x"  # type: ignore[misc]


@pytest.mark.parametrize("bad", [[], [0.0, 1.0], [-1.0], [np.nan]])
def test_bad_frequencies(bad: list[float]) -> None:
    with pytest.raises(InputError):
        loop_analysis(StageParameters(), Hybrid(), bad)


def test_bad_inputs() -> None:
    p = StageParameters()
    c1, _ = design_axis_controllers(p)
    with pytest.raises(InputError, match="pair"):
        loop_analysis(p, Hybrid(), [1.0], controllers=(c1,))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="2×2"):
        relative_gain_array(np.ones((3, 3, 4)))
    with pytest.raises(InputError, match="controller responses"):
        column_dominance(np.ones((2, 2, 4)), np.ones((2, 3)))
    with pytest.raises(InputError, match="SISO"):
        margins_from_system(control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(InputError, match="increasing"):
        margins_from_response([2.0, 1.0], [1.0, 1.0])
    with pytest.raises(InputError, match="shaped"):
        margins_from_response([1.0, 2.0], [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="at least one drive"):
        interaction_table(p, [], [1.0])

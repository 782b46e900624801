"""The scan test: the jerk-limited profile, MA/MSD, feedforward, the drives, the figures.

The profile is checked against its bounds and against an independent numerical
integration of its own jerk; MA/MSD against hand-computed cases, a brute-force sliding
window and a large offset that defeats the naive formula; the loop against what the
physics must give (feedforward removing the x error, the exact drive removing the pitch
error, the hybrid beating both fixed heights).
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.lib.stride_tricks import sliding_window_view
from scipy.integrate import cumulative_trapezoid

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData
from stagedecouple.figures.scan import scan_figure, scan_metrics_figure
from stagedecouple.figures.style import legend_label
from stagedecouple.loop.closed import LOOP_OUTPUTS
from stagedecouple.loop.design import PIDController, design_axis_controllers
from stagedecouple.loop.settings import CONTINUOUS
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.scan import (
    ScanProfile,
    ScanResult,
    feedforward_force,
    moving_average_std,
    scan_test,
    scan_tests,
)

FS = 10e3
DRIVES: dict[str, Drive] = {
    "cor": FixedHeight("cor"),
    "cog": FixedHeight("cog"),
    "hybrid": Hybrid(),
    "exact": ExactDecoupling(),
}

PROFILES = {
    "default": ScanProfile(),
    # V J = 0.8 < A² = 4: the acceleration bound is never reached (triangular acceleration)
    "triangular": ScanProfile(distance_m=2e-3, velocity_m_s=20e-3, acceleration_m_s2=2.0,
                              jerk_m_s3=40.0),
    # V J = A² exactly: no constant-acceleration phase, the bound just reached
    "touching": ScanProfile(distance_m=3e-3, velocity_m_s=10e-3, acceleration_m_s2=1.0,
                            jerk_m_s3=100.0, settle_s=0.0),
    "long": ScanProfile(distance_m=10e-3, velocity_m_s=50e-3, acceleration_m_s2=5.0,
                        jerk_m_s3=2000.0, settle_s=0.02),
}


@pytest.fixture(scope="module")
def table1_results() -> dict[tuple[str, str], ScanResult]:
    """Every drive with and without feedforward on Table I (computed once)."""
    p = StageParameters()
    return {
        (name, ff): scan_test(p, drive, feedforward=ff)
        for name, drive in DRIVES.items()
        for ff in ("model", "mass", "none")
    }


# --------------------------------------------------------------------------- the profile


@pytest.mark.parametrize("name", PROFILES)
def test_profile_respects_its_bounds_and_reaches_them(name: str) -> None:
    prof = PROFILES[name]
    sp = prof.sample(FS)
    tol = 1e-9
    assert np.max(np.abs(sp.v)) <= prof.velocity_m_s * (1 + tol)
    assert np.max(np.abs(sp.a)) <= prof.acceleration_m_s2 * (1 + tol)
    assert np.max(np.abs(sp.j)) <= prof.jerk_m_s3 * (1 + tol)
    assert np.max(sp.v) == pytest.approx(prof.velocity_m_s, rel=tol)
    assert np.max(np.abs(sp.j)) == pytest.approx(prof.jerk_m_s3, rel=tol)
    # the peak acceleration is the bound, or √(VJ) when the bound cannot be reached
    expected_peak = min(prof.acceleration_m_s2, math.sqrt(prof.velocity_m_s * prof.jerk_m_s3))
    _, _, a_peak, _ = prof.evaluate([prof.jerk_time_s, prof.move_time_s - prof.jerk_time_s])
    np.testing.assert_allclose(a_peak, [expected_peak, -expected_peak], rtol=1e-12)
    assert prof.peak_acceleration_m_s2 == pytest.approx(expected_peak, rel=1e-12)


@pytest.mark.parametrize("name", PROFILES)
def test_profile_reaches_the_distance_exactly(name: str) -> None:
    prof = PROFILES[name]
    sp = prof.sample(FS)
    assert sp.t[-1] >= prof.move_time_s
    assert abs(sp.x[-1] - prof.distance_m) <= 1e-15 * prof.distance_m
    x, v, a, _ = prof.evaluate([prof.move_time_s, prof.move_time_s + 1.0])
    assert np.all(np.abs(x - prof.distance_m) <= 1e-15 * prof.distance_m)
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    assert np.all(np.diff(sp.x) >= -1e-18)  # a scan never goes back
    assert np.all(sp.v >= -1e-18)


@pytest.mark.parametrize("name", PROFILES)
def test_velocity_is_constant_during_the_scan(name: str) -> None:
    prof = PROFILES[name]
    sp = prof.sample(FS)
    scan = sp.scan_mask
    assert scan.sum() >= round(prof.scan_time_s * FS)
    np.testing.assert_allclose(sp.v[scan], prof.velocity_m_s, rtol=1e-12)
    np.testing.assert_allclose(sp.a[scan], 0.0, atol=1e-9 * prof.acceleration_m_s2)
    # outside the scan (while moving) the velocity is below the scan velocity
    assert np.all(sp.v[sp.acceleration_mask] <= prof.velocity_m_s * (1 + 1e-12))


@pytest.mark.parametrize("name", PROFILES)
def test_position_velocity_acceleration_are_continuous(name: str) -> None:
    prof = PROFILES[name]
    tj, ta, tacc = prof.jerk_time_s, prof.constant_acceleration_time_s, prof.acceleration_time_s
    total = prof.move_time_s
    boundaries = np.array([0.0, tj, tj + ta, tacc, total - tacc, total - tj - ta, total - tj,
                           total])
    eps = 1e-10
    before = prof.evaluate(boundaries - eps)
    after = prof.evaluate(boundaries + eps)
    bounds = (prof.velocity_m_s, prof.acceleration_m_s2, prof.jerk_m_s3)
    for k, rate in enumerate(bounds):  # x, v, a jump by at most (bound on the derivative) · 2 eps
        jump = np.abs(after[k] - before[k])
        assert np.all(jump <= 2.5 * eps * rate), (k, jump)
    # on the sample grid: each step is bounded by the next derivative's bound
    sp = prof.sample(FS)
    dt = 1.0 / FS
    assert np.max(np.abs(np.diff(sp.x))) <= prof.velocity_m_s * dt * (1 + 1e-9)
    assert np.max(np.abs(np.diff(sp.v))) <= prof.acceleration_m_s2 * dt * (1 + 1e-9)
    assert np.max(np.abs(np.diff(sp.a))) <= prof.jerk_m_s3 * dt * (1 + 1e-9)


@pytest.mark.parametrize("name", PROFILES)
def test_profile_is_the_integral_of_its_jerk(name: str) -> None:
    """An independent oracle: integrate a → v → x numerically and compare."""
    prof = PROFILES[name]
    t = np.linspace(0.0, prof.move_time_s, 400_001)
    x, v, a, j = prof.evaluate(t)
    h = t[1] - t[0]
    a_int = cumulative_trapezoid(j, t, initial=0.0)
    v_int = cumulative_trapezoid(a, t, initial=0.0)
    x_int = cumulative_trapezoid(v, t, initial=0.0)
    assert np.max(np.abs(a_int - a)) <= 8 * prof.jerk_m_s3 * h  # jerk jumps: O(J h) each
    assert np.max(np.abs(v_int - v)) <= 1e-6 * prof.velocity_m_s
    assert np.max(np.abs(x_int - x)) <= 1e-8 * prof.distance_m


def test_phase_durations_follow_the_formulas() -> None:
    prof = ScanProfile()  # V J = 8 ≥ A² = 4: A reached
    assert prof.jerk_time_s == pytest.approx(2.0 / 400.0)
    assert prof.constant_acceleration_time_s == pytest.approx(20e-3 / 2.0 - 2.0 / 400.0)
    assert prof.scan_time_s == pytest.approx(2e-3 / 20e-3 - 0.015)
    assert prof.scan_interval_s == pytest.approx((0.015, 0.1))
    tri = PROFILES["triangular"]
    assert tri.jerk_time_s == pytest.approx(math.sqrt(20e-3 / 40.0))
    assert tri.constant_acceleration_time_s == 0.0
    # one acceleration phase covers V T_acc / 2
    x, _, _, _ = tri.evaluate([tri.acceleration_time_s])
    assert x[0] == pytest.approx(20e-3 * tri.acceleration_time_s / 2, rel=1e-12)


def test_the_move_is_point_symmetric() -> None:
    prof = ScanProfile()
    t = np.linspace(0.0, prof.move_time_s, 1001)[1:-1]  # no sample on a jerk switch
    x, v, a, j = prof.evaluate(t)
    xr, vr, ar, jr = prof.evaluate(prof.move_time_s - t)
    np.testing.assert_allclose(x + xr, prof.distance_m, rtol=1e-14)
    np.testing.assert_allclose(v, vr, atol=1e-15)
    np.testing.assert_allclose(a, -ar, atol=1e-12)
    np.testing.assert_array_equal(j, jr)


def test_setpoint_masks_partition_the_move() -> None:
    sp = ScanProfile().sample(FS)
    assert not np.any(sp.scan_mask & sp.acceleration_mask)
    moving = sp.t <= sp.move_end_s
    np.testing.assert_array_equal(sp.scan_mask | sp.acceleration_mask, moving)
    assert sp.sample_rate_hz == FS


@pytest.mark.parametrize("field", ["distance_m", "velocity_m_s", "acceleration_m_s2",
                                   "jerk_m_s3"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_non_positive_bounds_are_refused(field: str, value: float) -> None:
    with pytest.raises(InputError, match=field):
        ScanProfile(**{field: value})


def test_bad_settle_and_types_are_refused() -> None:
    with pytest.raises(InputError, match="settle_s"):
        ScanProfile(settle_s=-0.1)
    with pytest.raises(InputError, match="distance_m"):
        ScanProfile(distance_m="2e-3")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="sample rate"):
        ScanProfile().sample(0.0)


@pytest.mark.parametrize("distance", [0.2e-3, 0.3e-3])  # 0.3 mm: no scan left at all
def test_a_distance_too_short_to_scan_is_refused(distance: float) -> None:
    # default bounds: accelerating to 20 mm/s and back takes 0.3 mm
    with pytest.raises(InputError, match=r"too short.*constant-velocity part"):
        ScanProfile(distance_m=distance)
    assert ScanProfile(distance_m=0.31e-3).scan_time_s == pytest.approx(0.5e-3)


# --------------------------------------------------------------------------- MA and MSD


def test_moving_average_std_by_hand() -> None:
    ma, msd = moving_average_std([1.0, 3.0, 5.0, 4.0], 2)
    np.testing.assert_allclose(ma, [2.0, 4.0, 4.5])
    np.testing.assert_allclose(msd, [1.0, 1.0, 0.5])
    ma, msd = moving_average_std([1.0, 3.0, 5.0, 4.0], 3)
    np.testing.assert_allclose(ma, [3.0, 4.0])
    np.testing.assert_allclose(msd, [math.sqrt(8.0 / 3.0), math.sqrt(2.0 / 3.0)])
    ma, msd = moving_average_std([2.0, -2.0, 7.0], 1)  # one sample: the signal, no spread
    np.testing.assert_allclose(ma, [2.0, -2.0, 7.0])
    np.testing.assert_allclose(msd, 0.0)
    ma, msd = moving_average_std([1.0, 2.0, 3.0, 4.0], 4)  # one window: population std
    np.testing.assert_allclose(ma, [2.5])
    np.testing.assert_allclose(msd, [math.sqrt(1.25)])


@pytest.mark.parametrize("periods", [1, 3])
@pytest.mark.parametrize("phase", [0.0, 0.7])
def test_ma_and_msd_of_a_sine_plus_a_constant(periods: int, phase: float) -> None:
    amplitude, offset, per_period = 2.5, -0.4, 40
    k = np.arange(10 * per_period)
    e = offset + amplitude * np.sin(2 * np.pi * k / per_period + phase)
    ma, msd = moving_average_std(e, periods * per_period)
    np.testing.assert_allclose(ma, offset, atol=1e-13)
    np.testing.assert_allclose(msd, amplitude / math.sqrt(2.0), rtol=1e-12)


@pytest.mark.parametrize(("n", "w"), [(1, 1), (10, 1), (10, 10), (10, 3), (11, 5),
                                      (1000, 7), (1001, 100), (2150, 100)])
def test_moving_average_std_matches_brute_force(n: int, w: int) -> None:
    rng = np.random.default_rng(n * 1000 + w)
    e = rng.normal(0.0, 3.0, n) + np.linspace(0.0, 50.0, n) + 1e3 * rng.normal()
    ma, msd = moving_average_std(e, w)
    windows = sliding_window_view(e, w)
    assert ma.shape == msd.shape == (n - w + 1,)
    np.testing.assert_allclose(ma, windows.mean(axis=1), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(msd, windows.std(axis=1), rtol=1e-10, atol=1e-12)


def test_moving_std_survives_a_large_offset() -> None:
    """The naive mean(e²) − mean(e)² with one global cumulative sum loses every digit."""
    per_period, w = 20, 200
    e = 1e8 + np.sin(2 * np.pi * np.arange(4000) / per_period)
    ma, msd = moving_average_std(e, w)
    np.testing.assert_allclose(msd, 1 / math.sqrt(2.0), rtol=1e-7)
    np.testing.assert_allclose(ma, 1e8, rtol=1e-15)
    # the naive formula on the same data is far off: this test can tell them apart
    c1 = np.concatenate([[0.0], np.cumsum(e)])
    c2 = np.concatenate([[0.0], np.cumsum(e * e)])
    mean = (c1[w:] - c1[:-w]) / w
    naive = np.sqrt(np.abs((c2[w:] - c2[:-w]) / w - mean**2))
    assert np.max(np.abs(naive - 1 / math.sqrt(2.0))) > 1e-2


@pytest.mark.parametrize(("signal", "w", "match"), [
    (np.zeros((3, 3)), 2, "one-dimensional"),
    (np.array([1.0, np.nan, 2.0]), 2, "finite"),
    (np.ones(5), 0, "between 1"),
    (np.ones(5), 6, "between 1"),
    (np.ones(5), 2.5, "whole number"),
    (np.ones(5), True, "whole number"),
])
def test_moving_average_std_refuses_bad_input(signal: np.ndarray, w: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        moving_average_std(signal, w)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- the scan test


def test_signals_and_feedforward_enter_where_they_should(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    p = StageParameters()
    r = table1_results[("cor", "model")]
    sp = r.setpoint
    assert set(r.signals) == {*LOOP_OUTPUTS, "f_ff"}
    np.testing.assert_allclose(r.signals["e_x"], sp.x - r.signals["x_m"], atol=1e-15)
    np.testing.assert_allclose(r.signals["e_theta"], -r.signals["theta_y"], atol=1e-15)
    # the feedforward is the nominal x model's inverse, half a sample ahead
    x, v, a, _ = r.profile.evaluate(sp.t + 0.5 / FS)
    np.testing.assert_allclose(r.signals["f_ff"], p.total_mass * a + p.C_x1 * v + p.K_x1 * x)
    np.testing.assert_array_equal(table1_results[("cor", "none")].signals["f_ff"], 0.0)
    np.testing.assert_allclose(table1_results[("cor", "mass")].signals["f_ff"],
                               p.total_mass * a)
    # a fixed height splits everything, feedforward included, in the ratio a
    f1, f2 = r.signals["f_x1"], r.signals["f_x2"]
    big = np.abs(f1 + f2) > 1.0
    np.testing.assert_allclose(f1[big] / (f1 + f2)[big], ratio_for_height(p, 0.0), rtol=1e-9)


def test_feedforward_reduces_the_x_error_during_acceleration(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    for name in ("cor", "cog"):
        with_ff = table1_results[(name, "model")].metrics.peak_accel_x_error_nm
        without = table1_results[(name, "none")].metrics.peak_accel_x_error_nm
        assert without > 10.0 * with_ff, (name, without, with_ff)


@pytest.mark.parametrize("stage", ["table1", "second_stage"], indirect=True)
def test_feedforward_and_exact_drive_on_both_stages(stage: StageParameters) -> None:
    cor_ff = scan_test(stage, FixedHeight("cor"), feedforward=True).metrics
    cor_none = scan_test(stage, FixedHeight("cor"), feedforward=False).metrics
    exact = scan_test(stage, ExactDecoupling()).metrics
    assert cor_none.peak_accel_x_error_nm > 10.0 * cor_ff.peak_accel_x_error_nm
    assert exact.ma_theta_urad < 0.01 * cor_ff.ma_theta_urad
    assert exact.msd_theta_urad < 0.01 * cor_ff.msd_theta_urad
    assert exact.peak_scan_theta_error_urad < 0.01 * cor_ff.peak_scan_theta_error_urad
    assert exact.ma_x_nm < 5.0  # perfect decoupling + model feedforward: nm, not µm


def test_acceleration_feedforward_alone_leaves_the_suspension_to_the_integrator(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    """K_x1 x + C_x1 v (up to 30 N) is not fed forward: the error stays at tens of µm."""
    mass = table1_results[("exact", "mass")].metrics
    model = table1_results[("exact", "model")].metrics
    assert mass.ma_x_nm > 10e3
    assert model.ma_x_nm < 1e-3 * mass.ma_x_nm


def test_exact_drive_pitch_error_is_far_below_the_cor_drive(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    for ff in ("model", "mass", "none"):
        exact = table1_results[("exact", ff)].metrics
        cor = table1_results[("cor", ff)].metrics
        assert exact.ma_theta_urad < 0.01 * cor.ma_theta_urad
        assert exact.peak_accel_theta_error_urad < 0.01 * cor.peak_accel_theta_error_urad


def test_x_error_moving_average_is_tiny_with_feedforward_and_no_pitch(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    """The exact drive removes the Abbe term, so what is left is the x loop and its feedforward."""
    with_ff = table1_results[("exact", "model")].metrics
    without = table1_results[("exact", "none")].metrics
    assert with_ff.ma_x_nm < 5.0
    assert with_ff.msd_x_nm < 5.0
    assert without.ma_x_nm > 10e3  # 10 µm: the loop alone lags a 20 mm/s ramp


def test_hybrid_beats_both_fixed_heights_in_pitch(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    for ff in ("model", "none"):
        hyb = table1_results[("hybrid", ff)].metrics
        for name in ("cor", "cog"):
            fixed = table1_results[(name, ff)].metrics
            assert hyb.ma_theta_urad < fixed.ma_theta_urad
            assert hyb.peak_accel_theta_error_urad < fixed.peak_accel_theta_error_urad


def test_metrics_are_the_windows_inside_the_scan(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    r = table1_results[("hybrid", "model")]
    sp, w = r.setpoint, round(r.exposure_window_s * FS)
    inside = np.flatnonzero(sp.scan_mask)
    windows = sliding_window_view(r.signals["e_x"][inside], w)
    assert r.metrics.ma_x_nm == pytest.approx(np.max(np.abs(windows.mean(axis=1))) * 1e9)
    assert r.metrics.msd_x_nm == pytest.approx(np.max(windows.std(axis=1)) * 1e9)
    windows = sliding_window_view(r.signals["e_theta"][inside], w)
    assert r.metrics.ma_theta_urad == pytest.approx(np.max(np.abs(windows.mean(axis=1))) * 1e6)
    assert r.metrics.msd_theta_urad == pytest.approx(np.max(windows.std(axis=1)) * 1e6)
    half = r.exposure_window_s / 2
    assert r.window_time_s[0] >= sp.scan_start_s + half - 1.0 / FS
    assert r.window_time_s[-1] <= sp.scan_end_s - half + 1.0 / FS
    accel = sp.acceleration_mask
    assert r.metrics.peak_accel_theta_error_urad == pytest.approx(
        np.max(np.abs(r.signals["e_theta"][accel])) * 1e6)
    assert r.metrics.peak_force_n["f_x1"] == pytest.approx(np.max(np.abs(r.signals["f_x1"])))


def test_to_dict_is_json_ready_with_units(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    d = table1_results[("cor", "model")].to_dict()
    back = json.loads(json.dumps(d))
    assert back == d
    for key in ("ma_x_nm", "msd_x_nm", "ma_theta_urad", "msd_theta_urad",
                "peak_accel_x_error_nm", "peak_accel_theta_error_urad", "peak_torque_nm"):
        assert isinstance(d[key], float) and math.isfinite(d[key])
    assert set(d["peak_force_n"]) == {"f_x1", "f_x2"}
    assert d["drive"] == "CoR" and d["feedforward"] == "model"
    assert d["profile"]["distance_m"] == 2e-3
    names, data = table1_results[("cor", "model")].to_rows()
    assert data.shape == (table1_results[("cor", "model")].setpoint.t.size, len(names))


def test_scan_test_refuses_bad_settings() -> None:
    p, d = StageParameters(), FixedHeight("cor")
    with pytest.raises(InputError, match="longer than the constant-velocity part"):
        scan_test(p, d, exposure_window_s=0.09)  # the default scan lasts 85 ms
    with pytest.raises(InputError, match="shorter than two samples"):
        scan_test(p, d, exposure_window_s=1e-5)
    for bad in (0.0, -0.01, math.nan):
        with pytest.raises(InputError, match="exposure_window_s"):
            scan_test(p, d, exposure_window_s=bad)
    with pytest.raises(InputError, match="feedforward"):
        scan_test(p, d, feedforward="acceleration")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="sampled loop"):
        scan_test(p, d, loop=CONTINUOUS)
    with pytest.raises(InputError, match="at least one drive"):
        scan_tests(p, [])
    with pytest.raises(InputError, match="feedforward"):
        feedforward_force(p, ScanProfile(), [0.0], "yes")


def test_an_unstable_loop_is_refused() -> None:
    p = StageParameters()
    c1, c2 = design_axis_controllers(p)
    neg = PIDController(b2=-c1.b2, b1=-c1.b1, b0=-c1.b0, a1=c1.a1)
    with pytest.raises(InputError, match="UNSTABLE"):
        scan_test(p, Hybrid(), controllers=(neg, c2))


def test_feedforward_params_set_the_gains() -> None:
    p = StageParameters()
    wrong = p.replace(K_x1=0.5 * p.K_x1)
    good = scan_test(p, ExactDecoupling()).metrics
    off = scan_test(p, ExactDecoupling(), feedforward_params=wrong).metrics
    assert off.ma_x_nm > 100.0 * good.ma_x_nm


# --------------------------------------------------------------------------- figures


def test_scan_figure_layout_and_data(table1_results: dict[tuple[str, str], ScanResult]) -> None:
    results = [table1_results[(name, "model")] for name in DRIVES]
    fig, data = scan_figure(results)
    assert isinstance(fig, Figure) and isinstance(data, FigureData)
    assert len(fig.axes) == 4  # setpoint (with its acceleration twin), e_x, e_θ
    ax_x, ax_t = fig.axes[1], fig.axes[2]
    assert "[nm]" in ax_x.get_ylabel() and "[µrad]" in ax_t.get_ylabel()
    assert "[mm]" in fig.axes[0].get_ylabel() and "[m/s²]" in fig.axes[3].get_ylabel()
    assert ax_t.get_xlabel() == "Time [s]"
    assert ax_t.get_legend() is None  # under the axes, off the traces
    (box,) = fig.legends
    legend = [t.get_text() for t in box.get_texts()]
    assert legend == [legend_label(r.label) for r in results]
    assert legend[2] == "hybrid (0.0 mm, −51.0 mm, 13.44 Hz)"  # design_label
    assert data.n_rows == results[0].setpoint.t.size
    np.testing.assert_array_equal(data.column("e_theta_exact_rad"),
                                  results[3].signals["e_theta"])
    ma = data.column("ma_x_CoR_m")
    np.testing.assert_allclose(ma[np.isfinite(ma)], results[0].ma_x)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=60)
    assert buffer.getvalue().startswith(b"\x89PNG")


def test_scan_figure_names_the_feedforward_when_it_differs(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    results = [table1_results[("cor", "model")], table1_results[("cor", "none")]]
    fig, data = scan_figure(results)
    (box,) = fig.legends
    legend = [t.get_text() for t in box.get_texts()]
    assert legend == ["CoR, feedforward model", "CoR, feedforward none"]
    assert "µm" in fig.axes[1].get_ylabel()  # 100 µm of error without feedforward
    assert "e_x_CoR_feedforward_none_m" in data.columns


def test_scan_figure_refuses_mixed_moves(
    table1_results: dict[tuple[str, str], ScanResult],
) -> None:
    other = scan_test(StageParameters(), FixedHeight("cor"), profile=PROFILES["long"])
    with pytest.raises(InputError, match="same"):
        scan_figure([table1_results[("cor", "model")], other])
    with pytest.raises(InputError, match="at least one"):
        scan_figure([])
    with pytest.raises(InputError, match="at least one"):
        scan_metrics_figure([])


def test_scan_metrics_figure(table1_results: dict[tuple[str, str], ScanResult]) -> None:
    results = [table1_results[(name, "model")] for name in DRIVES]
    fig, data = scan_metrics_figure(results)
    assert len(fig.axes) == 4 and data.n_rows == 1
    hybrid = data.column("ma_theta_urad_hybrid_0.0_mm_-51.0_mm_13.44_Hz")  # design_label
    assert hybrid[0] == results[2].metrics.ma_theta_urad
    assert fig.axes[2].get_yscale() == "log"  # exact vs CoR: six decades
    assert len(fig.axes[2].yaxis.get_majorticklocs()) >= 4  # labelled decades
    assert len(fig.axes[2].yaxis.get_minorticklocs()) == 0  # no unlabelled ticks between
    assert all("[" in ax.get_ylabel() for ax in fig.axes)

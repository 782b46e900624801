"""Thrust distribution (eqs. 1–2) and the drives of Fig. 7."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from stagedecouple.drive.drives import (
    Drive,
    ExactDecoupling,
    FixedHeight,
    Hybrid,
    drive_from_dict,
    height_for_ratio,
    parse_drive,
    ratio_for_height,
    resolve_height,
)
from stagedecouple.drive.filters import MAX_ORDER
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

ORDERS = list(range(1, MAX_ORDER + 1))


def _drives() -> list[Drive]:
    return [
        FixedHeight("cor"),
        FixedHeight("cog"),
        FixedHeight(-0.033),
        FixedHeight(0.05),  # outside the motors: a > 1
        Hybrid(),
        Hybrid(form="c"),
        Hybrid(cutoff_hz=16.0, filter_order=2),
        Hybrid(cutoff_hz=40.0, form="c", filter_order=3),
        Hybrid(low=0.01, high=-0.07, cutoff_hz=5.0, filter_order=4),
    ]


DRIVE_IDS = ["cor", "cog", "fixed", "outside", "hyb-d", "hyb-c", "hyb-o2", "hyb-c-o3", "hyb-o4"]


def _simulate(drive: Drive, params: StageParameters, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Outputs (f_x1, f_x2) of the split, ``[T, 2]``, by scipy.signal.lsim."""
    split = drive.split(params)
    _, y, _ = signal.lsim((split.A, split.B, split.C, split.D), u, t)
    return np.asarray(y).reshape(t.size, 2)


@pytest.fixture
def random_force() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(20240607)
    t = np.arange(0.0, 0.5, 1e-4)
    u = np.cumsum(rng.normal(size=t.size)) + 3.0 * rng.normal(size=t.size)
    return t, u


# --------------------------------------------------------------------------- eqs. (1)–(2)


def test_ratios_of_table_i(table1: StageParameters) -> None:
    # motors at +0.021 and -0.078 m: a = (L_fx - L_fx2) / (L_fx1 - L_fx2)
    assert ratio_for_height(table1, 0.0) == pytest.approx(0.078 / 0.099, rel=1e-14)
    assert ratio_for_height(table1, -0.051) == pytest.approx(0.027 / 0.099, rel=1e-12)
    assert ratio_for_height(table1, table1.L_fx1) == 1.0
    assert ratio_for_height(table1, table1.L_fx2) == 0.0
    assert FixedHeight("cor").constant_ratios(table1) == pytest.approx((0.078 / 0.099,))
    assert Hybrid().constant_ratios(table1) == pytest.approx((0.078 / 0.099, 0.027 / 0.099))


@pytest.mark.parametrize("height", [-0.2, -0.078, -0.051, -0.033, 0.0, 0.021, 0.3])
def test_ratio_and_height_are_inverse(stage: StageParameters, height: float) -> None:
    a = ratio_for_height(stage, height)
    assert height_for_ratio(stage, a) == pytest.approx(height, rel=1e-12, abs=1e-15)
    # eq. (2) from eq. (1): the torque of the two motor forces about the CoR
    f_x = 3.7
    torque = a * f_x * stage.L_fx1 + (1 - a) * f_x * stage.L_fx2
    assert torque == pytest.approx(f_x * height, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("a", [-0.5, 0.0, 0.25, 1.0, 1.7])
def test_height_and_ratio_are_inverse(stage: StageParameters, a: float) -> None:
    assert ratio_for_height(stage, height_for_ratio(stage, a)) == pytest.approx(a, abs=1e-12)


def test_resolve_height(stage: StageParameters) -> None:
    assert resolve_height(stage, "cor") == 0.0
    assert resolve_height(stage, "cog") == stage.L_g2
    assert resolve_height(stage, -0.04) == -0.04
    for bad in (float("nan"), float("inf"), "cop"):
        with pytest.raises(InputError, match="virtual height"):
            resolve_height(stage, bad)  # type: ignore[arg-type]


def test_fixed_heights_place_the_virtual_point(stage: StageParameters) -> None:
    s = 2j * np.pi * np.logspace(-2, 4, 7)
    for drive, want in [
        (FixedHeight("cor"), 0.0),
        (FixedHeight("cog"), stage.L_g2),
        (FixedHeight(0.012), 0.012),
    ]:
        h = drive.virtual_height(stage, s)
        assert h.shape == s.shape
        np.testing.assert_allclose(h, want, rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------- the split


@pytest.mark.parametrize("drive", _drives(), ids=DRIVE_IDS)
def test_split_sums_to_total_force_in_frequency(stage: StageParameters, drive: Drive) -> None:
    split = drive.split(stage)
    assert split.inputs == ("f_x",) and split.outputs == ("f_x1", "f_x2")
    g = split.frequency_response(np.logspace(-3, 5, 300))  # [2, 1, F]
    np.testing.assert_allclose(g[0, 0] + g[1, 0], 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("drive", _drives(), ids=DRIVE_IDS)
def test_split_sums_to_total_force_in_time(
    stage: StageParameters, drive: Drive, random_force: tuple[np.ndarray, np.ndarray]
) -> None:
    t, u = random_force
    y = _simulate(drive, stage, t, u)
    np.testing.assert_allclose(y.sum(axis=1), u, rtol=0, atol=1e-11 * np.max(np.abs(u)))


@pytest.mark.parametrize("drive", _drives()[4:], ids=DRIVE_IDS[4:])
def test_split_sums_with_python_control(
    stage: StageParameters, drive: Drive, random_force: tuple[np.ndarray, np.ndarray]
) -> None:
    t, u = random_force
    sys = drive.split(stage).to_control()
    assert sys.input_labels == ["f_x"] and sys.output_labels == ["f_x1", "f_x2"]
    y = control.forced_response(sys, t, u).outputs
    np.testing.assert_allclose(y[0] + y[1], u, rtol=0, atol=1e-11 * np.max(np.abs(u)))
    # and control agrees with scipy
    np.testing.assert_allclose(y.T, _simulate(drive, stage, t, u), rtol=0, atol=1e-9)


@pytest.mark.parametrize("drive", _drives(), ids=DRIVE_IDS)
def test_split_response_is_the_ratio(stage: StageParameters, drive: Drive) -> None:
    f = np.logspace(-3, 5, 200)
    a = drive.ratio(stage, 2j * np.pi * f)
    g = drive.split(stage).frequency_response(f)
    np.testing.assert_allclose(g[0, 0], a, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(g[1, 0], 1.0 - a, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("order", ORDERS)
def test_hybrid_forms_c_and_d_agree_in_time(
    stage: StageParameters, order: int, random_force: tuple[np.ndarray, np.ndarray]
) -> None:
    t, u = random_force
    y_c = _simulate(Hybrid(form="c", filter_order=order), stage, t, u)
    y_d = _simulate(Hybrid(form="d", filter_order=order), stage, t, u)
    for k in range(2):  # f_x1 and f_x2 each
        scale = np.max(np.abs(y_d[:, k]))
        assert np.max(np.abs(y_c[:, k] - y_d[:, k])) <= 1e-9 * scale


@pytest.mark.parametrize("order", ORDERS)
def test_hybrid_forms_c_and_d_agree_in_frequency(stage: StageParameters, order: int) -> None:
    f = np.logspace(-3, 5, 300)
    g_c = Hybrid(form="c", filter_order=order).split(stage).frequency_response(f)
    g_d = Hybrid(form="d", filter_order=order).split(stage).frequency_response(f)
    np.testing.assert_allclose(g_c, g_d, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("order", ORDERS)
def test_fig7c_has_four_filters_and_fig7d_one(stage: StageParameters, order: int) -> None:
    split_c = Hybrid(form="c", filter_order=order).split(stage)
    split_d = Hybrid(form="d", filter_order=order).split(stage)
    assert split_d.A.shape == (order, order)
    assert split_c.A.shape == (4 * order, 4 * order)
    assert len(split_c.states) == 4 * order and len(split_d.states) == order
    assert FixedHeight("cor").split(stage).A.shape == (0, 0)  # a static split


def test_fig7d_against_its_block_diagram(
    stage: StageParameters, random_force: tuple[np.ndarray, np.ndarray]
) -> None:
    """f_x1 = a_r f + (a_g − a_r) f_h f with f_h = s / (s + ω_c), simulated from scratch."""
    t, u = random_force
    fc = 16.0
    a_r = (0.0 - stage.L_fx2) / (stage.L_fx1 - stage.L_fx2)
    a_g = (stage.L_g2 - stage.L_fx2) / (stage.L_fx1 - stage.L_fx2)
    wc = 2 * np.pi * fc
    _, hp_u, _ = signal.lsim(([1.0, 0.0], [1.0, wc]), u, t)
    f_x1 = a_r * u + (a_g - a_r) * hp_u
    y = _simulate(Hybrid(cutoff_hz=fc), stage, t, u)
    scale = np.max(np.abs(f_x1))
    np.testing.assert_allclose(y[:, 0], f_x1, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(y[:, 1], u - f_x1, rtol=0, atol=1e-9 * scale)


def test_fixed_split_is_static(
    stage: StageParameters, random_force: tuple[np.ndarray, np.ndarray]
) -> None:
    t, u = random_force
    a = ratio_for_height(stage, -0.033)
    y = _simulate(FixedHeight(-0.033), stage, t, u)
    np.testing.assert_allclose(y[:, 0], a * u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(y[:, 1], (1 - a) * u, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- the hybrid


@pytest.mark.parametrize("order", ORDERS)
def test_hybrid_virtual_height_goes_from_cor_to_cog(stage: StageParameters, order: int) -> None:
    drive = Hybrid(filter_order=order)
    fc = break_frequency_hz(stage)
    low = drive.virtual_height(stage, 2j * np.pi * fc * np.array([1e-8, 1e-6]))
    high = drive.virtual_height(stage, 2j * np.pi * fc * np.array([1e6, 1e8]))
    assert np.all(np.abs(low - 0.0) < 1e-5 * abs(stage.L_g2))  # CoR
    assert np.all(np.abs(high - stage.L_g2) < 1e-5 * abs(stage.L_g2))  # CoG
    # the approach is monotone in |L_fx − L_CoR| for the 1st-order pair
    if order == 1:
        s = 2j * np.pi * np.logspace(-3, 4, 100)
        dist = np.abs(drive.virtual_height(stage, s))
        assert np.all(np.diff(dist) > 0)


def test_hybrid_at_cutoff_is_halfway_with_a_phase(stage: StageParameters) -> None:
    fc = 16.0
    h = complex(Hybrid(cutoff_hz=fc).virtual_height(stage, 2j * np.pi * fc))
    # L_fx = L_g2 f_h(jω_c) = L_g2 (1 + j)/2
    assert h == pytest.approx(stage.L_g2 * (1 + 1j) / 2, rel=1e-12)


def test_hybrid_with_other_heights(stage: StageParameters) -> None:
    drive = Hybrid(low=0.01, high=-0.07, cutoff_hz=5.0, filter_order=2)
    h = drive.virtual_height(stage, 2j * np.pi * np.array([1e-7, 1e9]))
    np.testing.assert_allclose(h, [0.01, -0.07], rtol=1e-6)
    reverse = Hybrid(low="cog", high="cor", cutoff_hz=5.0)
    h = reverse.virtual_height(stage, 2j * np.pi * np.array([1e-7, 1e9]))
    np.testing.assert_allclose(h, [stage.L_g2, 0.0], rtol=1e-6, atol=1e-9)


def test_hybrid_default_cutoff_is_the_break_frequency(stage: StageParameters) -> None:
    assert Hybrid().cutoff(stage) == break_frequency_hz(stage)
    assert Hybrid(cutoff_hz=16.0).cutoff(stage) == 16.0
    assert Hybrid().complementary_filter(stage).cutoff_hz == break_frequency_hz(stage)


def test_hybrid_ratio_is_eq_of_fig7(stage: StageParameters) -> None:
    drive = Hybrid(cutoff_hz=16.0)
    wc = 2 * np.pi * 16.0
    s = 2j * np.pi * np.logspace(-2, 4, 60)
    a_r, a_g = drive.constant_ratios(stage)
    np.testing.assert_allclose(drive.ratio(stage, s), a_r + (a_g - a_r) * s / (s + wc), rtol=1e-13)


def test_hybrid_validation() -> None:
    with pytest.raises(InputError, match="form must be 'c' or 'd'"):
        Hybrid(form="e")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="cutoff"):
        Hybrid(cutoff_hz=0.0)
    with pytest.raises(InputError, match="filter order"):
        Hybrid(cutoff_hz=16.0, filter_order=5)


def test_hybrid_bad_order_without_cutoff_is_refused_at_construction() -> None:
    with pytest.raises(InputError, match="filter order"):
        Hybrid(filter_order=9)


def test_labels() -> None:
    assert FixedHeight("cor").label == "CoR"
    assert FixedHeight("cog").label == "CoG"
    assert FixedHeight(-0.033).label == "L_fx = -33.0 mm"
    assert Hybrid().label == "hybrid (CoR, CoG)"
    assert Hybrid(cutoff_hz=16.0).label == "hybrid (CoR, CoG, 16.00 Hz)"


# --------------------------------------------------------------------------- split notes


def test_split_notes_empty_for_cor_and_cog_of_table_i(table1: StageParameters) -> None:
    assert FixedHeight("cor").split_notes(table1) == []
    assert FixedHeight("cog").split_notes(table1) == []
    assert Hybrid().split_notes(table1) == []
    # the motor heights themselves are the inclusive ends
    assert FixedHeight(table1.L_fx1).split_notes(table1) == []
    assert FixedHeight(table1.L_fx2).split_notes(table1) == []


@pytest.mark.parametrize("height", [0.05, -0.1, 0.0211])
def test_split_notes_report_ratio_outside_0_1(table1: StageParameters, height: float) -> None:
    notes = FixedHeight(height).split_notes(table1)
    a = (height + 0.078) / 0.099
    assert not 0.0 <= a <= 1.0
    assert len(notes) == 1
    assert f"a = {a:.4g}" in notes[0]
    assert "outside [0, 1]" in notes[0]
    assert "push against each other" in notes[0]


def test_split_notes_of_a_hybrid_name_each_bad_end(table1: StageParameters) -> None:
    notes = Hybrid(low=0.05, high=-0.1).split_notes(table1)
    assert len(notes) == 2
    assert "L_fx = 0.05 m" in notes[0] and "L_fx = -0.1 m" in notes[1]
    assert len(Hybrid(high=-0.1).split_notes(table1)) == 1


def test_split_notes_follow_the_motor_heights(second_stage: StageParameters) -> None:
    # second stage: motors at +0.03 and -0.06 m; -0.07 is below both
    assert FixedHeight("cog").split_notes(second_stage) == []
    assert len(FixedHeight(-0.07).split_notes(second_stage)) == 1
    assert FixedHeight(-0.07).split_notes(StageParameters()) == []  # inside Table I's motors


# --------------------------------------------------------------------------- named drives


def test_parse_drive() -> None:
    assert parse_drive(name="cor") == FixedHeight("cor")
    assert parse_drive(name="COG") == FixedHeight("cog")
    assert parse_drive(height=-0.033) == FixedHeight(-0.033)
    hyb = parse_drive(name="hybrid", cutoff_hz=16.0, form="c", filter_order=2)
    assert hyb == Hybrid(cutoff_hz=16.0, form="c", filter_order=2)
    assert parse_drive(name="Hybrid") == Hybrid()


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({}, "exactly one of"),
        ({"name": "cor", "height": 0.0}, "exactly one of"),
        ({"name": "cop"}, "unknown drive 'cop'"),
        ({"name": ""}, "unknown drive ''"),
        ({"height": float("nan")}, "height must be a finite number"),
        ({"name": "cor", "cutoff_hz": 16.0}, "cutoff_hz applies to a hybrid drive only"),
        ({"name": "exact", "low": 0.01}, "low applies to a hybrid drive only"),
        ({"name": "hybrid", "filter_order": 5}, "filter_order must be an integer from 1 to 4"),
        ({"name": "hybrid", "form": "x"}, "form must be"),
        ({"name": "hybrid", "cutoff_hz": -1.0}, "cutoff"),
    ],
)
def test_parse_drive_errors(kwargs: dict[str, object], fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        parse_drive(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "drive",
    [FixedHeight("cor"), FixedHeight("cog"), FixedHeight(-0.033), ExactDecoupling(),
     Hybrid(), Hybrid(low=0.01, high=-0.06, cutoff_hz=8.67, form="c", filter_order=3)],
)
def test_the_one_drive_form_round_trips(drive: Drive) -> None:
    """to_dict → JSON → drive_from_dict gives the same drive, for every kind."""
    import json

    data = json.loads(json.dumps(drive.to_dict()))
    assert data["kind"] == drive.kind.value
    assert drive_from_dict(data) == drive


def test_a_resolved_hybrid_prints_the_issue_form() -> None:
    d = Hybrid().resolved(StageParameters())
    got = d.to_dict()
    assert got["kind"] == "hybrid" and got["order"] == 1 and got["form"] == "d"
    assert got["low_m"] == 0.0 and got["high_m"] == -0.051
    assert got["cutoff_hz"] == pytest.approx(13.437, abs=1e-3)


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ({"kind": "wobble"}, "kind must be one of fixed, hybrid, exact"),
        ({"kind": "fixed"}, "missing key 'lfx_m'"),
        ({"kind": "exact", "lfx_m": 0.0}, "unknown key 'lfx_m' for a exact drive"),
        ({"kind": "hybrid", "order": 9}, "order must be an integer from 1 to 4"),
        ({"kind": "hybrid", "cutoff_hz": -3.0}, "cutoff_hz must be a positive"),
        ({"kind": "hybrid", "low_m": "top"}, "low_m must be a number"),
    ],
)
def test_drive_form_errors_name_the_file_and_key(data: dict[str, object], fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        drive_from_dict(data, "s.toml: [drive]")


def test_labels_round_heights_to_tenths_of_mm_and_cutoffs_to_hundredths_of_hz() -> None:
    d = Hybrid(low=0.0190872, high=-0.049668, cutoff_hz=8.66604)
    assert d.label == "hybrid (19.1 mm, -49.7 mm, 8.67 Hz)"
    assert FixedHeight(-0.0).label == "L_fx = 0.0 mm"
    assert Hybrid(form="c", filter_order=2).label == "hybrid (CoR, CoG, order 2, Fig. 7(c))"

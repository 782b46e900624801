"""Tests of stagedecouple.report.beyond: the "beyond the paper" tables say what the physics says."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.beyond import (
    _describe,
    cost_drives,
    cost_table,
    decoupling_figure,
    decoupling_study,
    scan_table,
)
from stagedecouple.studies.scan import scan_tests
from stagedecouple.studies.uncertainty import default_uncertainty

FIXTURES = ["table1", "second_stage"]


def _rows(csv_text: str) -> dict[str, dict[str, str]]:
    return {r["drive"]: r for r in csv.DictReader(io.StringIO(csv_text))}


@pytest.mark.parametrize("stage", FIXTURES)
def test_cost_table_exact_decouples_and_hybrid_beats_fixed_heights(
    stage: str, request: pytest.FixtureRequest
) -> None:
    p: StageParameters = request.getfixturevalue(stage)
    rows = _rows(cost_table(decoupling_study(p)).to_csv())
    assert list(rows) == ["CoR", "CoG", *(f"hybrid, order {n}" for n in range(1, 5)), "exact"]
    exact = rows["exact"]
    assert float(exact["peak_theta_error_urad"]) < 0.1  # issue 5
    assert float(exact["peak_g21_relative_to_cor"]) < 1e-6
    assert float(rows["CoR"]["peak_g21_relative_to_cor"]) == 1.0
    hybrid = float(rows["hybrid, order 1"]["peak_theta_error_urad"])
    assert hybrid < min(float(rows[k]["peak_theta_error_urad"]) for k in ("CoR", "CoG"))


def test_cost_table_numbers_are_the_step_test(table1: StageParameters) -> None:
    """Each row is the one-at-a-time step test of that drive (10 kHz sampled loop)."""
    rows = _rows(cost_table(decoupling_study(table1)).to_csv())
    for drive, name in ((Hybrid(filter_order=3), "hybrid, order 3"), (ExactDecoupling(), "exact")):
        m = loop_step_response(closed_loop(table1, drive)).metrics
        assert m.peak_force_n is not None
        assert float(rows[name]["peak_theta_error_urad"]) == pytest.approx(
            m.peak_theta_error_urad, rel=1e-9)
        assert float(rows[name]["peak_f_x2_n"]) == pytest.approx(m.peak_force_n["f_x2"], rel=1e-9)
    assert len(cost_drives()) == 7


def test_scan_table_is_the_scan_metrics(table1: StageParameters) -> None:
    results = scan_tests(table1, [FixedHeight("cor"), ExactDecoupling()])
    rows = _rows(scan_table(results).to_csv())
    for r in results:
        m = r.metrics
        assert float(rows[r.label]["ma_theta_urad"]) == m.ma_theta_urad
        assert float(rows[r.label]["msd_x_nm"]) == m.msd_x_nm
        assert float(rows[r.label]["peak_force_n"]) == max(m.peak_force_n.values())


def test_uncertainty_is_described_in_words(table1: StageParameters) -> None:
    text = _describe(default_uncertainty(table1))
    assert text.startswith("±10 % on M_x1, C_x1,") and "L_fx2" in text and " g," not in text
    assert "payload" in text and "kg" in text


def test_decoupling_figure_data_is_g21_in_db(table1: StageParameters) -> None:
    study = decoupling_study(table1)
    fig, data = decoupling_figure(study)
    assert data.column("g21_CoR_db") == pytest.approx(20 * np.log10(np.abs(study.g21[0])))
    assert len(fig.axes[0].lines) == len(cost_drives()) - 1  # exact is off the dB scale
    assert len(fig.axes[1].lines) == len(cost_drives())
    # the hybrid tends to the CoR drive at low frequency and to the CoG drive at high
    hybrid = data.column("g21_hybrid_order_1_db")
    assert abs(hybrid[-1] - data.column("g21_CoG_db")[-1]) < 0.1
    assert abs(hybrid[0] - data.column("g21_CoR_db")[0]) < abs(hybrid[0] -
                                                              data.column("g21_CoG_db")[0])

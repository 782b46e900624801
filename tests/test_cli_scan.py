"""Tests of ``stagedecouple scan``: its numbers are those of ``scan.scan_test``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid, design_label
from stagedecouple.io.manifest import MANIFEST_NAME
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.studies.scan import ScanProfile, scan_test
from test_cli import PNG_MAGIC, assert_one_line_error, run, run_json


def test_json_is_the_library_result(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    stage = tmp_path / "stage.toml"
    save_stage(SECOND_STAGE, stage)
    data, _ = run_json(capsys, "scan", "--stage", str(stage), "--drive", "hybrid",
                       "--velocity-mm-s", "10", "--window-ms", "5", "--feedforward", "mass")
    want = scan_test(SECOND_STAGE, Hybrid(), profile=ScanProfile(velocity_m_s=10e-3),
                     feedforward="mass", exposure_window_s=5e-3).to_dict()
    assert data["drive_label"] == want["drive"] and data["feedforward"] == "mass"
    assert data["drive"] == Hybrid().resolved(SECOND_STAGE).to_dict()
    assert data["nominal_model"] == "suspended"
    assert data["profile"] == pytest.approx(want["profile"], rel=1e-12)
    for key in ("ma_x_nm", "msd_x_nm", "ma_theta_urad", "msd_theta_urad",
                "peak_accel_theta_error_urad"):
        assert data[key] == pytest.approx(want[key], rel=1e-12), key


def test_all_drives_rank_as_the_physics_says(capsys: pytest.CaptureFixture[str]) -> None:
    """Exact ≪ hybrid < CoR, CoG in pitch MA while scanning (Table I)."""
    data, _ = run_json(capsys, "scan", "--all-drives")
    assert [d["drive_label"] for d in data] == [design_label(d, StageParameters()) for d in (
        FixedHeight("cor"), FixedHeight("cog"), Hybrid(), ExactDecoupling())]
    assert [d["drive"]["kind"] for d in data] == ["fixed", "fixed", "hybrid", "exact"]
    ma = {d["drive_label"]: d["ma_theta_urad"] for d in data}
    cor, cog, hybrid, exact = ma.values()
    assert exact < 1e-3 * hybrid and hybrid < min(cor, cog)


def test_out_writes_figures_and_signals(capsys: pytest.CaptureFixture[str],
                                        tmp_path: Path) -> None:
    code, out, err = run(capsys, "scan", "--drive", "cor", "--out", str(tmp_path / "o"))
    assert code == 0, err
    names = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert names == [MANIFEST_NAME, "scan.csv", "scan.png", "scan_metrics.csv", "scan_metrics.png",
                     "scan_signals_CoR.csv"]
    assert (tmp_path / "o" / "scan.png").read_bytes()[:8] == PNG_MAGIC
    with open(tmp_path / "o" / "scan_signals_CoR.csv") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    assert header[:2] == ["time_s", "x_ref_m"] and "theta_y_rad" in header
    assert values[-1, 1] == pytest.approx(2e-3, rel=1e-12)  # the move lands on its distance
    assert "CoR" in out and "ma_theta_urad" in out


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--drive", "cor", "--feedforward", "acc"], ["--feedforward", "model"]),
        (["--drive", "cor", "--distance-mm", "0.1"], ["too short"]),
        (["--drive", "cor", "--velocity-mm-s", "-1"], ["--velocity-mm-s"]),
        (["--drive", "cor", "--window-ms", "0"], ["--window-ms"]),
        (["--drive", "cor", "--jerk", "nan"], ["--jerk"]),
        (["--drive", "cor", "--window-ms", "500"], ["window"]),
        (["--all-drives", "--drive", "cor"], ["--all-drives"]),
        (["--all-drives", "--form", "c"], ["--form"]),
        (["--drive", "cor", "--cutoff", "10"], ["--cutoff"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                                          words: list[str]) -> None:
    assert_one_line_error(*run(capsys, "scan", *argv), *words)


def test_out_that_is_a_file_is_refused(capsys: pytest.CaptureFixture[str],
                                       tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("keep")
    assert_one_line_error(*run(capsys, "scan", "--drive", "cor", "--out", str(f)), "--out")
    assert f.read_text() == "keep"

"""Tests of the ``robust`` and ``optimize`` commands (stagedecouple.cli.app, issue 5).

In-process through :func:`stagedecouple.cli.app.main`, as tests/test_cli.py does; the
numbers printed are checked against the library functions behind them.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.robust import evaluate_drive
from stagedecouple.studies.robust_design import DRIVE_NAMES
from stagedecouple.studies.uncertainty import UncertaintySet, default_uncertainty
from test_cli import PNG_MAGIC, assert_one_line_error, run


def test_robust_json_matches_the_library(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "robust", "--drive", "hybrid", "--samples", "6", "--seed", "2",
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    assert {"drive", "uncertainty", "n_samples", "seed", "nominal_peak_theta_error_urad",
            "nominal_peak_force_n", "nominal_g21_peak_rad_per_n", "monte_carlo",
            "worst_case"} <= set(data)
    assert set(data["monte_carlo"]["peak_theta_error_urad"]) == {"mean", "p95", "max", "n"}
    assert {"peak_theta_error_urad", "point", "params", "source"} <= set(data["worst_case"])
    p = StageParameters()
    assert len(data["uncertainty"]["relative"]) == 11 and data["uncertainty"]["payload"]
    want = evaluate_drive(Hybrid(), p, default_uncertainty(p), n_samples=6, seed=2)
    assert data["worst_case"]["peak_theta_error_urad"] == pytest.approx(
        want.worst.peak_theta_error_urad, rel=1e-9)
    assert data["monte_carlo"]["peak_theta_error_urad"]["max"] == pytest.approx(want.theta.max)
    assert "robust:" in err  # progress on stderr


def test_robust_tol_overrides_and_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "robust", "--lfx", "-0.03", "--tolerance", "0",
                         "--tol", "L_g2=0.1", "--payload-shift", "0", "--samples", "4", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["uncertainty"] == {"relative": {"L_g2": 0.1}, "payload": None}
    p = StageParameters()
    from stagedecouple.drive.drives import FixedHeight

    want = evaluate_drive(FixedHeight(-0.03), p, UncertaintySet({"L_g2": 0.1}), n_samples=4)
    assert data["worst_case"]["peak_theta_error_urad"] == pytest.approx(
        want.worst.peak_theta_error_urad, rel=1e-9)
    code, out, err = run(capsys, "robust", "--drive", "cor", "--samples", "4")
    assert code == 0, err
    assert "worst_case.peak_theta_error_urad" in out  # the JSON's key


def test_optimize_json_and_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run(capsys, "optimize", "--tolerance", "0.05", "--samples", "4",
                         "--json", "--out", str(tmp_path))
    assert code == 0, err
    data = json.loads(out)
    assert {"stage", "uncertainty", "monte_carlo", "force_limit_n", "drives",
            "robust_design", "files"} <= set(data)
    assert [d["name"] for d in data["drives"]] == list(DRIVE_NAMES)
    rows = {d["name"]: d for d in data["drives"]}
    robust = rows["hybrid (robust)"]["worst_case"]["peak_theta_error_urad"]
    paper = rows["hybrid (paper rule)"]["worst_case"]["peak_theta_error_urad"]
    assert robust <= paper
    design = data["robust_design"]
    assert {"drive", "worst_case", "paper_rule_worst_case", "force_limit_n"} <= set(design)
    assert 1 <= design["drive"]["filter_order"] <= 4
    assert max(design["nominal_peak_force_n"].values()) <= 50.0
    names = {Path(f).name for f in data["files"]}
    assert names == {"comparison.csv", "comparison.md", "robustness.png", "robustness.csv",
                     "robust.toml"}
    assert (tmp_path / "robustness.png").read_bytes().startswith(PNG_MAGIC)
    assert (tmp_path / "comparison.md").read_text().count("| hybrid (robust) |") == 1
    assert "robust design" in err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (("robust", "--drive", "hybrid", "--tolerance", "1.5"), ("--tolerance",)),
        (("robust", "--drive", "hybrid", "--tol", "M_x9=0.1"), ("M_x9",)),
        (("robust", "--drive", "hybrid", "--tol", "J_y=-0.2"), ("J_y",)),
        (("robust", "--drive", "hybrid", "--tol", "J_y"), ("--tol", "NAME=REL")),
        (("robust", "--drive", "hybrid", "--tol", "J_y=big"), ("J_y",)),
        (("robust", "--drive", "hybrid", "--payload-shift", "1.2"), ("--payload-shift",)),
        (("robust", "--drive", "hybrid", "--samples", "0"), ("--samples",)),
        (("robust", "--drive", "cor", "--filter-order", "2"), ("--filter-order",)),
        (("robust",), ("--drive",)),
        (("robust", "--drive", "middle"), ("middle",)),
        (("optimize", "--force-limit", "-3"), ("--force-limit",)),
        (("optimize", "--tolerance", "nan"), ("--tolerance",)),
        (("optimize", "--samples", "x"), ("--samples",)),
        (("optimize", "--jobs", "0"), ("--jobs",)),
        (("optimize", "--jobs", "10000"), ("--jobs",)),
    ],
)
def test_bad_input_exits_2_with_one_line(
    capsys: pytest.CaptureFixture[str], argv: tuple[str, ...], words: tuple[str, ...]
) -> None:
    code, out, err = run(capsys, *argv)
    assert_one_line_error(code, out, err, *words)


def test_optimize_out_must_be_a_folder(capsys: pytest.CaptureFixture[str], tmp_path: Path
                                       ) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    code, out, err = run(capsys, "optimize", "--samples", "2", "--out", str(f))
    assert_one_line_error(code, out, err, "--out")


def test_optimize_out_below_a_file_fails_before_the_design(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    code, out, err = run(capsys, "optimize", "--samples", "2", "--out", str(f / "sub"))
    assert_one_line_error(code, out, err, "Not a directory")  # no progress lines before it


def test_nothing_uncertain_is_the_nominal_stage(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "robust", "--drive", "cor", "--tolerance", "0",
                         "--payload-shift", "0", "--samples", "3", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["uncertainty"] == {"relative": {}, "payload": None}
    nominal = data["nominal_peak_theta_error_urad"]
    assert data["worst_case"]["peak_theta_error_urad"] == pytest.approx(nominal, rel=1e-12)


def test_json_of_an_unstable_loop_is_strict_json(capsys: pytest.CaptureFixture[str]) -> None:
    """An unstable nominal loop has no peak force: null, never NaN or Infinity."""
    code, out, err = run(capsys, "robust", "--lfx", "-1", "--samples", "3", "--json")
    assert code == 1, err  # an unstable nominal loop is a failed test, said by the exit code

    def refuse(token: str) -> None:
        raise AssertionError(f"{token} is not JSON")

    data = json.loads(out, parse_constant=refuse)
    assert data["nominal_peak_force_n"] == {"f_x1": None, "f_x2": None}

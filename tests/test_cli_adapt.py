"""The ``adapt`` command (stagedecouple.cli.adapt, issue 14), in-process like tests/test_cli.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stagedecouple.model.parameters import StageParameters, save_stage
from test_cli import PNG_MAGIC, assert_one_line_error, run


@pytest.mark.slow
def test_adapt_json_and_figures(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plant = tmp_path / "true.toml"
    save_stage(StageParameters(L_g2=-0.058), plant)
    out = tmp_path / "figs"
    code, stdout, err = run(capsys, "adapt", "--plant", str(plant), "--moves", "4",
                            "--payload-at", "2:1.0:0.05", "--no-retune", "--json",
                            "--out", str(out))
    assert code == 0, err
    data = json.loads(stdout)
    assert {"peak_theta_error_urad", "L_g2_estimate_m", "converged_after_moves", "drive",
            "nominal_model"} <= set(data)
    assert len(data["peak_theta_error_urad"]) == 4 and len(data["L_g2_estimate_m"]) == 4
    assert data["drive"]["kind"] == "hybrid"
    assert data["L_g2_estimate_m"][1] == pytest.approx(-0.058, rel=1e-3)
    for name in ("adaptive_peaks", "adaptive_estimate"):
        assert (out / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
        assert (out / f"{name}.csv").is_file()


def test_adapt_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, err = run(capsys, "adapt", "--moves", "2", "--no-retune")
    assert code == 0, err
    assert "converged_after_moves" in stdout and "drive hybrid" in stdout


@pytest.mark.parametrize(("argv", "words"), [
    (("--payload-at", "1:1.0"), ("--payload-at", "MOVE:KG:HEIGHT_M")),
    (("--moves", "3", "--payload-at", "5:1.0:0.05"), ("--payload-at", "--moves")),
    (("--moves", "0"), ("--moves",)),
    (("--noise-scale", "-1"), ("--noise-scale",)),
])
def test_adapt_bad_options(capsys: pytest.CaptureFixture[str], argv: tuple[str, ...],
                           words: tuple[str, ...]) -> None:
    code, out, err = run(capsys, "adapt", *argv)
    assert_one_line_error(code, out, err, *words)


def test_adapt_runs_the_loop_its_options_give(capsys: pytest.CaptureFixture[str]) -> None:
    """--pole-hz reaches the scenario: without noise, the first move (the paper's hybrid on
    the model, a 100 µm step) is the step test of `step --drive hybrid --pole-hz 25`."""
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--noise-scale", "0",
                         "--pole-hz", "25", "--json")
    assert code == 0, err
    first = json.loads(out)["strategies"]["paper rule"][0]
    code, out, err = run(capsys, "step", "--drive", "hybrid", "--pole-hz", "25", "--json")
    assert code == 0, err
    assert first == pytest.approx(json.loads(out)["peak_theta_error_urad"], rel=1e-9)
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--noise-scale", "0",
                         "--json")
    assert json.loads(out)["strategies"]["paper rule"][0] != pytest.approx(first, rel=1e-3)

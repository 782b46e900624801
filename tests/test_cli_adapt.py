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
    (("--delay-samples", "-1"), ("--delay-samples",)),
    (("--delay-samples", "1.5"), ("--delay-samples",)),
    (("--delay-samples", "1001"), ("--delay-samples",)),
    (("--nominal-model", "stiff"), ("--nominal-model",)),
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


@pytest.mark.parametrize("loop", [("--nominal-model", "rigid"), ("--delay-samples", "1")])
def test_adapt_runs_the_loop_of_every_loop_command(capsys: pytest.CaptureFixture[str],
                                                   loop: tuple[str, str]) -> None:
    """--nominal-model and --delay-samples reach the scenario: without noise the first move
    (the paper's hybrid on the model) is `step --drive hybrid` with the same option, and
    differs from the default loop's."""
    base = ("adapt", "--moves", "1", "--no-retune", "--noise-scale", "0", "--json")
    code, out, err = run(capsys, *base, *loop)
    assert code == 0, err
    data = json.loads(out)
    first = data["strategies"]["paper rule"][0]
    assert (data["nominal_model"], data["delay_samples"]) == (
        ("rigid", 0) if loop[0] == "--nominal-model" else ("suspended", 1))
    code, out, err = run(capsys, "step", "--drive", "hybrid", *loop, "--json")
    assert code == 0, err
    assert first == pytest.approx(json.loads(out)["peak_theta_error_urad"], rel=1e-9)
    code, out, err = run(capsys, *base)
    assert json.loads(out)["strategies"]["paper rule"][0] != pytest.approx(first, rel=1e-4)


@pytest.mark.slow
def test_adapt_with_a_computation_delay_stays_stable(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    """One sample of delay changes every peak, and the adaptive hybrid still converges
    on a stage whose CoG is 7 mm off the model's, its loop stable in every move."""
    plant = tmp_path / "true.toml"
    save_stage(StageParameters(L_g2=-0.058), plant)
    argv = ("adapt", "--moves", "4", "--no-retune", "--json", "--plant", str(plant))
    peaks = {}
    for delay in ("0", "1"):
        code, out, err = run(capsys, *argv, "--delay-samples", delay)
        assert code == 0, err
        peaks[delay] = json.loads(out)
    late, now = peaks["1"]["strategies"], peaks["0"]["strategies"]
    for name in ("paper rule", "adaptive"):
        assert all(a != pytest.approx(b, rel=1e-4) for a, b in zip(late[name], now[name],
                                                                     strict=True))
    assert all(v is not None for v in late["adaptive"])               # stable in every move
    assert late["adaptive"][2] < late["paper rule"][2] / 2             # the second step move
    assert peaks["1"]["L_g2_estimate_m"][-1] == pytest.approx(-0.058, rel=1e-3)


def test_adapt_unstable_first_loop_is_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "adapt", "--moves", "2", "--no-retune", "--pole-hz", "1000",
                         "--delay-samples", "1")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "UNSTABLE" in err and "adaptive scenario" in err


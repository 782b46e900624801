"""The ``adapt`` command (stagedecouple.cli.adapt, issue 14), in-process like tests/test_cli.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.design_file import save_design
from stagedecouple.model.parameters import StageParameters, save_stage
from test_cli import PNG_MAGIC, assert_one_line_error, run

FIVE = ["paper rule", "robust", "exact", "re-tuned", "adaptive"]


def _robust_file(folder: Path, stage: StageParameters | None = None) -> Path:
    """A stage file with a hybrid [drive], as `optimize --out` writes robust.toml."""
    path = folder / "robust.toml"
    save_design(stage or StageParameters(), path,
                drive=Hybrid(low=0.0191, high=-0.0497, cutoff_hz=8.67, filter_order=2))
    return path


@pytest.mark.slow
def test_adapt_json_and_figures(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """The default run compares the five strategies of issue 14, move by move; its robust
    hybrid is the one `optimize` designs."""
    plant = tmp_path / "true.toml"
    save_stage(StageParameters(L_g2=-0.058), plant)
    out = tmp_path / "figs"
    code, stdout, err = run(capsys, "adapt", "--plant", str(plant), "--moves", "4",
                            "--payload-at", "2:1.0:0.05", "--json", "--out", str(out))
    assert code == 0, err
    data = json.loads(stdout)
    assert {"peak_theta_error_urad", "L_g2_estimate_m", "converged_after_moves", "drive",
            "nominal_model"} <= set(data)
    assert len(data["peak_theta_error_urad"]) == 4 and len(data["L_g2_estimate_m"]) == 4
    assert data["drive"]["kind"] == "hybrid"
    assert data["L_g2_estimate_m"][1] == pytest.approx(-0.058, rel=1e-3)
    assert data["strategies"] == FIVE
    assert data["references"] == ["true-tuned", "true-optimal"]
    by = data["peak_theta_error_urad_by_strategy"]
    assert set(by) == {*FIVE, "true-tuned", "true-optimal"}
    assert set(data["peak_motor_force_n_by_strategy"]) == set(by)
    assert all(len(v) == 4 and all(x > 0.0 for x in v) for v in by.values())
    assert by["adaptive"] == data["peak_theta_error_urad"]
    assert data["move_kind"] == ["step", "scan", "step", "scan"]
    assert data["robust_from"] == "designed as optimize does"
    code, stdout, err = run(capsys, "optimize", "--json")
    assert code == 0, err
    assert data["robust_drive"] == json.loads(stdout)["drive"]          # optimize's hybrid
    for name in ("adaptive_peaks", "adaptive_estimate"):
        assert (out / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
        assert (out / f"{name}.csv").is_file()


def test_adapt_text_compares_the_five(capsys: pytest.CaptureFixture[str],
                                      tmp_path: Path) -> None:
    robust = _robust_file(tmp_path)
    code, stdout, err = run(capsys, "adapt", "--moves", "2", "--robust", str(robust))
    assert code == 0, err
    header, *rows = stdout.splitlines()
    assert header.split("   (")[0].split("  ")[3:] == ["L_g2_estimate_mm", *FIVE,
                                                         "true-tuned", "true-optimal"]
    assert len(rows[0].split()) == 4 + 7                       # move, kind, L_g2 ×2, 7 peaks
    assert "converged_after_moves" in stdout and "drive hybrid" in stdout
    assert "robust hybrid (19.1 mm, -49.7 mm, 8.67 Hz, order 2)" in stdout


def test_adapt_robust_file_is_the_robust_row(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    """Without noise the robust row's first move is `step --stage robust.toml` (its drive)."""
    robust = _robust_file(tmp_path)
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--noise-scale", "0",
                         "--robust", str(robust), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["strategies"] == ["paper rule", "robust", "exact", "adaptive"]
    assert data["robust_from"] == str(robust)
    code, out, err = run(capsys, "step", "--stage", str(robust), "--json")
    assert code == 0, err
    assert data["peak_theta_error_urad_by_strategy"]["robust"][0] == pytest.approx(
        json.loads(out)["peak_theta_error_urad"], rel=1e-9)
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--no-robust",
                         "--json")
    assert code == 0, err
    assert "robust" not in json.loads(out)["strategies"]


def test_adapt_bad_robust_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plain = tmp_path / "plain.toml"
    save_stage(StageParameters(), plain)
    other = tmp_path / "other"
    other.mkdir()
    for argv, words in (
        (("--robust", str(plain)), ("--robust", "hybrid")),
        (("--robust", str(_robust_file(other, StageParameters(L_g2=-0.06)))),
         ("--robust", "another stage", "L_g2")),
        (("--robust", str(tmp_path / "missing.toml")), ("missing.toml", "not found")),
        (("--robust", str(_robust_file(tmp_path)), "--no-robust"), ("--robust", "--no-robust")),
    ):
        code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", *argv)
        assert_one_line_error(code, out, err, *words)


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
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--no-robust",
                         "--noise-scale", "0", "--pole-hz", "25", "--json")
    assert code == 0, err
    first = json.loads(out)["peak_theta_error_urad_by_strategy"]["paper rule"][0]
    code, out, err = run(capsys, "step", "--drive", "hybrid", "--pole-hz", "25", "--json")
    assert code == 0, err
    assert first == pytest.approx(json.loads(out)["peak_theta_error_urad"], rel=1e-9)
    code, out, err = run(capsys, "adapt", "--moves", "1", "--no-retune", "--no-robust",
                         "--noise-scale", "0", "--json")
    later = json.loads(out)["peak_theta_error_urad_by_strategy"]["paper rule"][0]
    assert later != pytest.approx(first, rel=1e-3)


@pytest.mark.parametrize("loop", [("--nominal-model", "rigid"), ("--delay-samples", "1")])
def test_adapt_runs_the_loop_of_every_loop_command(capsys: pytest.CaptureFixture[str],
                                                   loop: tuple[str, str]) -> None:
    """--nominal-model and --delay-samples reach the scenario: without noise the first move
    (the paper's hybrid on the model) is `step --drive hybrid` with the same option, and
    differs from the default loop's."""
    base = ("adapt", "--moves", "1", "--no-retune", "--no-robust", "--noise-scale", "0",
            "--json")
    code, out, err = run(capsys, *base, *loop)
    assert code == 0, err
    data = json.loads(out)
    first = data["peak_theta_error_urad_by_strategy"]["paper rule"][0]
    assert (data["nominal_model"], data["delay_samples"]) == (
        ("rigid", 0) if loop[0] == "--nominal-model" else ("suspended", 1))
    code, out, err = run(capsys, "step", "--drive", "hybrid", *loop, "--json")
    assert code == 0, err
    assert first == pytest.approx(json.loads(out)["peak_theta_error_urad"], rel=1e-9)
    code, out, err = run(capsys, *base)
    later = json.loads(out)["peak_theta_error_urad_by_strategy"]["paper rule"][0]
    assert later != pytest.approx(first, rel=1e-4)


@pytest.mark.slow
def test_adapt_with_a_computation_delay_stays_stable(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    """One sample of delay changes every peak, and the adaptive hybrid still converges
    on a stage whose CoG is 7 mm off the model's, its loop stable in every move."""
    plant = tmp_path / "true.toml"
    save_stage(StageParameters(L_g2=-0.058), plant)
    argv = ("adapt", "--moves", "4", "--no-retune", "--no-robust", "--json", "--plant",
            str(plant))
    peaks = {}
    for delay in ("0", "1"):
        code, out, err = run(capsys, *argv, "--delay-samples", delay)
        assert code == 0, err
        peaks[delay] = json.loads(out)
    late = peaks["1"]["peak_theta_error_urad_by_strategy"]
    now = peaks["0"]["peak_theta_error_urad_by_strategy"]
    for name in ("paper rule", "adaptive"):
        assert all(a != pytest.approx(b, rel=1e-4) for a, b in zip(late[name], now[name],
                                                                     strict=True))
    assert all(v is not None for v in late["adaptive"])               # stable in every move
    assert late["adaptive"][2] < late["paper rule"][2] / 2             # the second step move
    assert peaks["1"]["L_g2_estimate_m"][-1] == pytest.approx(-0.058, rel=1e-3)


def test_adapt_unstable_first_loop_is_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "adapt", "--moves", "2", "--no-retune", "--no-robust",
                         "--pole-hz", "1000", "--delay-samples", "1")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "UNSTABLE" in err and "adaptive scenario" in err


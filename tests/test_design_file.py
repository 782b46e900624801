"""Design files ([stage] + [drive] + [loop]) and the self-tuning workflow end to end.

measure → identify --out → tune --out → step --stage tuned.toml, with no hand-written file;
flags override the file; --plant runs a design on another stage; bad tables name file and key.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.implemented import implemented
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.design_file import load_design, save_design
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters, load_stage, save_stage, with_payload
from test_cli import assert_one_line_error, run


@pytest.mark.parametrize("drive", [FixedHeight("cog"), FixedHeight(-0.02), ExactDecoupling(),
                                   Hybrid(low=0.01, high=-0.06, cutoff_hz=9.0, filter_order=2)])
@pytest.mark.parametrize("loop", [LoopSettings(), LoopSettings(pole_hz=25.0, sample_rate_hz=None,
                                                               nominal_model="rigid")])
def test_a_design_file_round_trips(drive, loop, tmp_path: Path) -> None:
    f = tmp_path / "d.toml"
    save_design(SECOND_STAGE, f, drive=drive, loop=loop)
    design = load_design(f)
    assert (design.stage, design.drive, design.loop) == (SECOND_STAGE, drive, loop)
    assert load_stage(f) == SECOND_STAGE  # a design file is a stage file too


@pytest.mark.parametrize(("extra", "fragment"), [
    ('[drive]\nkind = "hybrid"\norder = 7\n', "[drive]: order must be an integer from 1 to 4"),
    ('[drive]\nkind = "fixed"\n', "[drive]: missing key 'lfx_m'"),
    ("[drive]\nkind = \"exact\"\ncutoff_hz = 3.0\n", "[drive]: unknown key 'cutoff_hz'"),
    ("[loop]\npole_hz = -3.0\n", "[loop] pole_hz must be a positive"),
    ("[loop]\ncontinuous = true\nsample_rate_hz = 1e4\n", "not both"),
    ('[loop]\nnominal_model = "stiff"\n', "[loop] nominal_model must be one of"),
    ("[loop]\nrate = 3\n", "[loop] unknown key 'rate'"),
    ("[extra]\na = 1\n", "unknown table or key 'extra'"),
])
def test_bad_design_tables_are_one_line_naming_file_and_key(
    extra: str, fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "bad.toml"
    save_stage(StageParameters(), f)
    f.write_text(f.read_text() + "\n" + extra)
    code, out, err = run(capsys, "step", "--stage", str(f))
    assert_one_line_error(code, out, err, str(f), fragment)


def test_the_self_tuning_workflow_runs_with_no_hand_written_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """measure → identify --out → tune --out → step --stage tuned.toml (the README's session)."""
    frf, fitted, tuned = tmp_path / "frf.csv", tmp_path / "fitted.toml", tmp_path / "tuned.toml"
    assert run(capsys, "measure", "--lfx", "0", "--f-max", "300", "--resolution", "2",
               "--periods", "2", "--out", str(frf))[0] == 0
    assert run(capsys, "identify", "--frf", str(frf), "--out", str(fitted))[0] == 0
    fit = load_stage(fitted)
    assert fit.L_g2 == pytest.approx(StageParameters().L_g2, rel=0.02)
    code, out, _ = run(capsys, "tune", "--frf", str(frf), "--out", str(tuned), "--json")
    assert code == 0
    drive = load_design(tuned).drive
    assert isinstance(drive, Hybrid) and json.loads(out)["drive"] == drive.to_dict()
    code, out, _ = run(capsys, "step", "--stage", str(tuned), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["drive"] == drive.to_dict() and data["nominal_model"] == "suspended"
    want = loop_step_response(closed_loop(fit, drive))
    assert data["peak_theta_error_urad"] == pytest.approx(
        want.metrics.peak_theta_error_urad, rel=1e-12)
    # the file is not overwritten without --force
    code, out, err = run(capsys, "tune", "--frf", str(frf), "--out", str(tuned))
    assert_one_line_error(code, out, err, "--out", "exists")


def test_flags_override_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "d.toml"
    save_design(StageParameters(), f, drive=Hybrid(cutoff_hz=16.0), loop=LoopSettings(pole_hz=25.0,
                                                                                      sample_rate_hz=None,
                                                                                      nominal_model="rigid"))
    code, out, _ = run(capsys, "step", "--stage", str(f), "--json")
    data = json.loads(out)
    assert (data["pole_hz"], data["sampled"], data["nominal_model"]) == (25.0, False, "rigid")
    assert data["drive"]["cutoff_hz"] == 16.0
    code, out, _ = run(capsys, "step", "--stage", str(f), "--drive", "cor", "--pole-hz", "20",
                       "--sample-rate", "1e4", "--nominal-model", "suspended", "--json")
    data = json.loads(out)
    assert (data["pole_hz"], data["sampled"], data["nominal_model"]) == (20.0, True, "suspended")
    assert data["drive"] == {"kind": "fixed", "lfx_m": 0.0}
    code, out, err = run(capsys, "step", "--stage", str(f), "--cutoff", "3")
    assert_one_line_error(code, out, err, "--cutoff", "needs --drive hybrid")


def test_plant_runs_the_design_on_another_stage(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """--stage designs the controllers and the split, --plant is the stage that moves."""
    model, true = StageParameters(), with_payload(StageParameters(), 1.0, 0.05)
    plant = tmp_path / "plant.toml"
    save_stage(true, plant)
    code, out, _ = run(capsys, "step", "--drive", "hybrid", "--plant", str(plant), "--json")
    assert code == 0
    loop = closed_loop(true, implemented(Hybrid(), model),
                       controllers=design_axis_controllers(model))
    want = loop_step_response(loop).metrics.peak_theta_error_urad
    assert json.loads(out)["peak_theta_error_urad"] == pytest.approx(want, rel=1e-12)
    nominal = loop_step_response(closed_loop(model, Hybrid()))
    assert want > 1.5 * nominal.metrics.peak_theta_error_urad  # the payload spoils the tuning


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from stagedecouple import __version__

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.splitlines()[0] == f"stagedecouple {__version__}"


@pytest.mark.parametrize(("argv", "words"), [
    (("step", "--drive", "hybrid", "--cutoff", "1_0"), ("--cutoff 1_0", "without underscores")),
    (("scan", "--drive", "cor", "--acceleration", "5e-324"), ("acceleration", "not a usable")),
    (("step", "--drive", "cor", "--lfx", "0.01"), ("exactly one of --drive",)),
    (("step", "--drive", "cor", "--duration", "1e5"), ("--duration must be at most",)),
    (("step", "--drive", "cor", "--sample-rate", "1e4", "--continuous"), ("not both",)),
])
def test_more_bad_values_are_one_line(argv: tuple[str, ...], words: tuple[str, ...],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, *argv)
    assert_one_line_error(code, out, err, *words)


def test_plant_on_scan_and_measure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """scan and measure run the design of --stage on the --plant stage, as step does."""
    from stagedecouple.experiment.frf import read_frf
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf
    from stagedecouple.studies.scan import ScanProfile, scan_test

    model, true = StageParameters(), with_payload(StageParameters(), 1.0, 0.05)
    plant = tmp_path / "plant.toml"
    save_stage(true, plant)
    controllers = design_axis_controllers(model)
    code, out, _ = run(capsys, "scan", "--drive", "hybrid", "--plant", str(plant), "--json")
    assert code == 0
    want = scan_test(true, implemented(Hybrid(), model), profile=ScanProfile(),
                     controllers=controllers,
                     feedforward_params=model)
    assert json.loads(out)["ma_theta_urad"] == pytest.approx(want.to_dict()["ma_theta_urad"],
                                                             rel=1e-12)
    frf = tmp_path / "frf.csv"
    code, _, _ = run(capsys, "measure", "--drive", "cog", "--plant", str(plant), "--f-max", "100",
                     "--resolution", "5", "--periods", "2", "--out", str(frf))
    assert code == 0
    settings = MeasurementSettings(f_max_hz=100.0, resolution_hz=5.0, periods=2)
    direct = measure_frf(true, implemented(FixedHeight("cog"), model), settings=settings,
                         controllers=controllers)
    assert read_frf(frf).response == pytest.approx(direct.response, rel=1e-9)

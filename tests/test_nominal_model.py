"""The nominal model of the axis controllers as a choice, and one design through every face.

Sec. V-B says only that c1, c2 are designed by pole assignment at 20 Hz "without
considering the coupling". The suspended axis models are the default; rigid-body
models are the other reading. Both columns of Table II are pinned here: the rigid,
continuous one against values computed independently of this project (issue 9), the
suspended, sampled one against the README.
"""

from __future__ import annotations

import json

import pytest

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.loop.batch import designs_from, evaluate
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import design_axis_controllers, nominal_axis_models
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.loop.timeresp import loop_step_response, loop_step_responses
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.studies.paper import table2
from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk
from test_cli import run

TABLE2_DRIVES = [FixedHeight(0.0), FixedHeight(-0.015), FixedHeight(-0.033), FixedHeight(-0.051),
                 Hybrid(), Hybrid(cutoff_hz=16.0)]
RIGID_CONTINUOUS_URAD = [110.5, 78.2, 69.5, 75.7, 10.1, 14.2]
"""Peak θ_y error of the continuous loops with c1, c2 on 1/((M_x1+M_x2)s²) and 1/(J_y s²)."""
SUSPENDED_SAMPLED_URAD = [111.5, 90.0, 87.1, 102.1, 15.1, 19.5]
"""The README's Table II (suspended axis models, sampled at 10 kHz)."""


@pytest.mark.parametrize(("model", "rate", "want"), [
    ("rigid", None, RIGID_CONTINUOUS_URAD),
    ("suspended", 10e3, SUSPENDED_SAMPLED_URAD),
])
def test_table2_for_both_nominal_models(model: str, rate: float | None, want: list[float]
                                        ) -> None:
    p = StageParameters()
    loops = [closed_loop(p, d, loop=LoopSettings(sample_rate_hz=rate, nominal_model=model))  # type: ignore[arg-type]
             for d in TABLE2_DRIVES]
    got = [r.metrics.peak_theta_error_urad for r in loop_step_responses(loops)]
    assert got == pytest.approx(want, abs=0.05)


def test_the_rigid_models_are_free_bodies() -> None:
    p = StageParameters()
    x_axis, pitch = nominal_axis_models(p, "rigid")
    assert (x_axis.inertia, x_axis.damping, x_axis.stiffness) == (p.total_mass, 0.0, 0.0)
    assert (pitch.inertia, pitch.damping, pitch.stiffness) == (p.J_y, 0.0, 0.0)
    # and the controllers differ from the suspended design (the choice matters)
    assert design_axis_controllers(p, nominal_model="rigid")[0] != design_axis_controllers(p)[0]


def test_report_table2_carries_its_nominal_model() -> None:
    t = table2(StageParameters(), loop=LoopSettings(nominal_model="rigid"))
    assert t.nominal_model == "rigid" and t.to_dict()["nominal_model"] == "rigid"


@pytest.mark.parametrize("model", ["suspended", "rigid"])
def test_one_design_gives_one_number_through_every_face(model: str, tmp_path, capsys) -> None:
    """step (CLI), sweep, the robust tester, the batch and the object API: the same peak θ_y
    error to 1e-9 for one hybrid on a stage that is not Table I."""
    p = SECOND_STAGE
    drive = Hybrid(low=0.004, high=-0.03, cutoff_hz=9.5)
    want = loop_step_response(closed_loop(p, drive, loop=LoopSettings(nominal_model=model))
                         ).metrics.peak_theta_error_urad
    designs = designs_from([p], [drive], pole_hz=20.0, loop=LoopSettings(nominal_model=model))  # type: ignore[arg-type]
    batch = float(evaluate(designs)["peak_theta_error_urad"][0])
    tester = StepTester(p, loop=LoopSettings(nominal_model=model))  # type: ignore[arg-type]
    robust = float(tester.run(drive, [p]).theta_urad[0])
    spec = SweepSpec((parse_axis("cutoff=9.5:9.5:1"),), stage=p,
                     loop=LoopSettings(nominal_model=model),  # type: ignore[arg-type]
                     drive=Hybrid(low=0.004, high=-0.03))
    sweep = float(run_chunk(spec, 0)["peak_theta_error_urad"][0])
    stage_file = tmp_path / "stage.toml"
    save_stage(p, stage_file)
    code, out, _ = run(capsys, "step", "--stage", str(stage_file), "--drive", "hybrid",
                       "--low", "0.004", "--high", "-0.03", "--cutoff", "9.5",
                       "--nominal-model", model, "--json")
    assert code == 0
    cli = json.loads(out)["peak_theta_error_urad"]
    for got in (batch, robust, sweep, cli):
        assert got == pytest.approx(want, rel=1e-9)
    assert json.loads(out)["nominal_model"] == model


@pytest.mark.parametrize("argv", [
    ("step", "--drive", "hybrid"),
    ("sweep", "--vary", "cutoff=5:30:3", "--out", "{tmp}/s.csv"),
    ("robust", "--drive", "hybrid", "--samples", "2"),
])
@pytest.mark.parametrize(("option", "value"), [("--pole-hz", "-5"), ("--sample-rate", "0"),
                                               ("--filter-order", "0"), ("--cutoff", "nan")])
def test_every_front_end_refuses_a_bad_value_with_the_same_message(
    argv: tuple[str, ...], option: str, value: str, tmp_path, capsys
) -> None:
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = run(capsys, *args, option, value)
    assert code == 2
    assert err.strip().startswith(f"stagedecouple: error: {option} must be")
    assert "\n" not in err.strip()

"""One LoopSettings and one StepTest: one default loop everywhere, the studies embed them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.experiment.measurement import MeasurementSettings, run_experiment
from stagedecouple.loop import closed
from stagedecouple.loop.batch import designs_from, evaluate
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest, sample_rate
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.adaptive_scenario import ScenarioSettings
from stagedecouple.studies.robust import EvaluationSettings
from stagedecouple.studies.sweep import SweepSpec, parse_axis

README = Path(__file__).resolve().parents[1] / "README.md"


def test_closed_loop_default_is_the_loop_of_evaluate_and_the_cli() -> None:
    """The object face and the batch face agree by default: the sampled 10 kHz loop."""
    p = StageParameters()
    one = loop_step_response(closed_loop(p, Hybrid())).metrics.peak_theta_error_urad
    batch = evaluate(designs_from([p], [Hybrid()]))["peak_theta_error_urad"][0]
    assert one == pytest.approx(float(batch), rel=1e-12)
    assert round(one, 2) == 15.07  # the README's number, and `stagedecouple step`'s
    cont = loop_step_response(closed_loop(p, Hybrid(), loop=CONTINUOUS)).metrics
    assert round(cont.peak_theta_error_urad, 2) == 14.99  # the README's continuous number
    assert closed_loop(p, Hybrid()).system.dt == pytest.approx(1e-4, rel=1e-15)


def test_the_loop_settings_reach_the_loop() -> None:
    """Each field of LoopSettings changes the loop it names (pole, rate, model, delay)."""
    p = StageParameters()
    base = closed_loop(p, FixedHeight("cor"))
    assert closed_loop(p, FixedHeight("cor"), loop=LoopSettings(sample_rate_hz=5e3)).system.dt \
        == pytest.approx(2e-4, rel=1e-15)
    delayed = closed_loop(p, FixedHeight("cor"), loop=LoopSettings(delay_samples=2))
    assert delayed.delay_samples == 2 and delayed.system.n_states == base.system.n_states + 6
    rigid = closed_loop(p, FixedHeight("cor"), loop=LoopSettings(nominal_model="rigid"))
    assert rigid.nominal_model == "rigid"
    assert not np.array_equal(rigid.system.A, base.system.A)
    faster = closed_loop(p, FixedHeight("cor"), loop=LoopSettings(pole_hz=30.0))
    assert not np.array_equal(faster.system.A, base.system.A)


def test_the_checks_have_one_home() -> None:
    assert closed.sample_rate is sample_rate
    with pytest.raises(InputError, match="sample_rate_hz"):
        LoopSettings(sample_rate_hz=0.5)
    with pytest.raises(InputError, match="step_m"):
        StepTest(step_m=0.0)


def test_studies_embed_the_loop_and_need_it_sampled() -> None:
    loop = LoopSettings(pole_hz=25.0, delay_samples=1)
    assert ScenarioSettings(loop=loop).step_test == EvaluationSettings(loop=loop)
    for make in (lambda: EvaluationSettings(loop=CONTINUOUS),
                 lambda: ScenarioSettings(loop=CONTINUOUS)):
        with pytest.raises(InputError, match="sampled loop"):
            make()


def test_the_experiment_runs_the_loop_at_the_measurement_rate() -> None:
    cfg = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=1, sample_rate_hz=5e3)
    with pytest.raises(InputError, match="measurement's sample rate"):
        run_experiment(StageParameters(), FixedHeight("cor"), settings=cfg, loop=LoopSettings())
    log = run_experiment(StageParameters(), FixedHeight("cor"), settings=cfg,
                         loop=LoopSettings(sample_rate_hz=5e3, pole_hz=25.0))
    assert log.sample_rate_hz == 5e3 and "poles at 25 Hz" in log.comments[0]


def test_a_sweep_spec_is_stored_flat_as_before() -> None:
    """A sweep stored before the settings were grouped resumes: the same keys, flat."""
    spec = SweepSpec((parse_axis("cutoff=5:20:2"),), loop=LoopSettings(pole_hz=25.0),
                     test=StepTest(duration_s=0.1))
    data = json.loads(spec.to_json())
    assert "loop" not in data and "test" not in data and "delay_samples" not in data
    assert (data["pole_hz"], data["sample_rate_hz"], data["nominal_model"], data["step_m"],
            data["duration_s"]) == (25.0, 10e3, "suspended", 100e-6, 0.1)
    delayed = SweepSpec(spec.axes, loop=LoopSettings(delay_samples=2))
    assert json.loads(delayed.to_json())["delay_samples"] == 2


def test_the_readme_python_block_runs() -> None:
    """The README's "From Python" block, as written."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## From Python"):]
    block = re.search(r"```python\n(.*?)```", section, re.S)
    assert block is not None
    exec(compile(block.group(1), "README.md", "exec"), {})

"""The exact dynamic decoupling drive: g21 ≡ 0 on its own model, and what it costs."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid, parse_drive
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, with_payload

STAGES = [StageParameters(), SECOND_STAGE]
FREQ = np.logspace(-2, 4, 400)


@pytest.mark.parametrize("stage", STAGES, ids=["table1", "second"])
def test_g21_vanishes_at_every_frequency(stage: StageParameters) -> None:
    r = drive_frequency_response(stage, [ExactDecoupling(), FixedHeight("cor")], FREQ)
    g21 = np.abs(r.entry("g21"))
    assert np.all(g21[0] < 1e-6 * g21[1])
    # and the other three transfer functions are those of any drive: only g21 is shaped
    assert np.allclose(r.entry("g12")[0], r.entry("g12")[1], rtol=1e-12)
    assert np.allclose(r.entry("g22")[0], r.entry("g22")[1], rtol=1e-12)


@pytest.mark.parametrize("stage", STAGES, ids=["table1", "second"])
@pytest.mark.parametrize("rate", [None, 10e3], ids=["continuous", "sampled"])
def test_step_peak_theta_error_below_0_1_urad(stage: StageParameters, rate: float | None) -> None:
    m = loop_step_response(closed_loop(stage, ExactDecoupling(),
                                  loop=LoopSettings(sample_rate_hz=rate))).metrics
    assert m.stable
    assert m.peak_theta_error_urad is not None
    assert m.peak_theta_error_urad < 0.1
    assert m.x_final_um == pytest.approx(100.0, rel=1e-3)


@pytest.mark.parametrize("stage", STAGES, ids=["table1", "second"])
def test_height_limits_and_split(stage: StageParameters) -> None:
    d = ExactDecoupling()
    h = d.virtual_height(stage, np.array([1e-6j, 1e9j]))
    assert abs(h[0]) < 1e-12  # the CoR at DC
    assert h[1].real == pytest.approx(stage.M_x2 * stage.L_g2 / stage.total_mass, rel=1e-9)
    split = d.split(stage)
    assert np.all(np.linalg.eigvals(split.A).real < 0)  # a stable filter
    fr = StateSpace(split.A, split.B, split.C, split.D).frequency_response(FREQ)
    assert np.allclose(fr[0, 0] + fr[1, 0], 1.0, atol=1e-12)  # the split sums to the force
    assert np.allclose(fr[0, 0], d.ratio(stage, 2j * np.pi * FREQ), rtol=1e-10)


def test_on_a_wrong_model_the_coupling_returns() -> None:
    true = with_payload(StageParameters(), mass=1.0, height=0.03)
    nominal = ExactDecoupling().resolved(StageParameters())
    r = drive_frequency_response(true, [nominal, ExactDecoupling(), FixedHeight("cor")], FREQ)
    g21 = np.abs(r.entry("g21"))
    assert np.all(g21[1] < 1e-6 * g21[2])  # on its own model: decoupled
    assert np.max(g21[0] / g21[2]) > 1e-2  # on the nominal model: not any more
    m_true = loop_step_response(closed_loop(true, ExactDecoupling(), loop=CONTINUOUS)).metrics
    m_stale = loop_step_response(closed_loop(true, nominal, loop=CONTINUOUS)).metrics
    assert m_stale.peak_theta_error_urad is not None and m_true.peak_theta_error_urad is not None
    assert m_stale.peak_theta_error_urad > 100 * m_true.peak_theta_error_urad


def test_its_force_peaks_are_those_of_a_hybrid() -> None:
    p = StageParameters()
    exact = loop_step_response(closed_loop(p, ExactDecoupling(), loop=CONTINUOUS)).metrics
    hybrid = loop_step_response(closed_loop(p, Hybrid(), loop=CONTINUOUS)).metrics
    assert exact.peak_force_n is not None and hybrid.peak_force_n is not None
    for motor in ("f_x1", "f_x2"):
        assert exact.peak_force_n[motor] == pytest.approx(hybrid.peak_force_n[motor], rel=0.1)


def test_named() -> None:
    assert isinstance(parse_drive(name="exact"), ExactDecoupling)
    assert ExactDecoupling().resolved(SECOND_STAGE).model == SECOND_STAGE

"""Identification of the stage from a measured FRF, and the self-tuned hybrid drive.

The measurements are the virtual closed-loop experiment of
:func:`stagedecouple.experiment.measurement.measure_frf`; each test says which physical
claim it checks.
"""

from __future__ import annotations

import json
import math
from functools import cache
from typing import Any

import numpy as np
import pytest

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.experiment.frf import FRF
from stagedecouple.experiment.identify import (
    DEFAULT_FIT,
    PENALTY,
    Identification,
    Tuning,
    _Problem,
    identify,
    tune,
)
from stagedecouple.experiment.measurement import (
    MeasurementSettings,
    measure_frf,
    noiseless,
    sampled_model_frf,
)
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters, with_payload
from stagedecouple.model.plant import break_frequency_hz, mass_matrix

TABLE1 = StageParameters()
STAGE_A = StageParameters(
    M_x1=0.1, C_x1=350.0, K_x1=9000.0, M_x2=6.5, J_y=0.13, C_y=2.0, K_y=1500.0,
    L_m=-0.02, L_g2=-0.04,
)
"""A stage tens of percent away from Table I in every fitted parameter."""

# Both fixed heights identify the same eight numbers (G fixes E A(s)⁻¹ for any L_fx);
# stage A is measured at the CoR (the paper's CoR drive: g21 has no static part, so its
# low-frequency lines have little coherence and the weighting must cope), the second
# stage at -0.033 m, one of the paper's measurement heights and inside its two motors
# (a = 0.3), so that both paths are covered.
NOISY_CASES = [("stage_a", STAGE_A, 0.0), ("second_stage", SECOND_STAGE, -0.033)]


@cache
def measured(params: StageParameters, height: float, seed: int = 0, noise: bool = True) -> FRF:
    """One default measurement (1–1000 Hz at 1 Hz, 4 periods), cached across tests."""
    settings = MeasurementSettings(seed=seed)
    return measure_frf(params, FixedHeight(height),
                       settings=settings if noise else noiseless(settings))


@cache
def coarse(params: StageParameters, height: float) -> FRF:
    """A quick noiseless measurement, 2–200 Hz every 2 Hz, for tests of the interface."""
    settings = MeasurementSettings(f_max_hz=200.0, resolution_hz=2.0, periods=1)
    return measure_frf(params, FixedHeight(height), settings=noiseless(settings))


def table1_start(true: StageParameters) -> StageParameters:
    """Table I for the unknowns; the true weighed M_x2, g and motor heights."""
    return TABLE1.replace(M_x2=true.M_x2, g=true.g, L_fx1=true.L_fx1, L_fx2=true.L_fx2)


def rel_errors(got: StageParameters, true: StageParameters) -> dict[str, float]:
    return {n: abs(getattr(got, n) / getattr(true, n) - 1.0) for n in DEFAULT_FIT}


def off_start(true: StageParameters) -> StageParameters:
    """Every fitted parameter 20–30 % off, alternately up and down."""
    factors = (1.25, 0.75, 1.3, 0.8, 1.2, 0.7, 1.25, 0.8)
    return true.replace(**{n: getattr(true, n) * k for n, k in zip(DEFAULT_FIT, factors,
                                                                   strict=True)})


# --------------------------------------------------------------------------- recovery


def test_noiseless_measurement_recovers_every_parameter(stage: StageParameters) -> None:
    frf = measured(stage, -0.033, noise=False)
    ident = identify(frf, known=stage, start=off_start(stage))
    assert ident.converged, ident.message
    assert ident.fitted == DEFAULT_FIT
    errors = rel_errors(ident.parameters, stage)
    assert max(errors.values()) < 1e-6, errors
    # the known values are untouched
    for name in ("M_x2", "g", "L_fx1", "L_fx2"):
        assert getattr(ident.parameters, name) == getattr(stage, name)
    assert ident.break_frequency_hz == pytest.approx(break_frequency_hz(stage), rel=1e-6)


def test_continuous_frf_without_coherence_is_fitted_with_the_continuous_model() -> None:
    f = np.geomspace(0.5, 2000.0, 300)
    g = drive_frequency_response(STAGE_A, [FixedHeight(0.01)], f).response[0]
    ident = identify(FRF(f, g), known=table1_start(STAGE_A), L_fx=0.01)
    assert ident.converged, ident.message
    assert max(rel_errors(ident.parameters, STAGE_A).values()) < 1e-6


def test_the_zero_order_hold_is_part_of_what_was_measured() -> None:
    """Fitting sampled data with the continuous plant leaves a misfit the ZOH explains."""
    frf = measured(TABLE1, 0.0, noise=False)
    stripped = FRF(frf.frequency_hz, frf.response, coherence=frf.coherence, L_fx=frf.L_fx)
    right = identify(frf, known=TABLE1, start=off_start(TABLE1))
    wrong = identify(stripped, known=TABLE1, start=off_start(TABLE1))
    # the hold's half-sample delay is 18° at 1 kHz: no stage parameter absorbs it
    assert wrong.residual > 1e4 * right.residual
    assert max(rel_errors(wrong.parameters, TABLE1).values()) > 1e-3


@pytest.mark.parametrize(("name", "true", "height"), NOISY_CASES, ids=[c[0] for c in NOISY_CASES])
def test_noisy_measurement_of_other_stages(name: str, true: StageParameters,
                                           height: float) -> None:
    frf = measured(true, height)
    ident = identify(frf, known=table1_start(true))
    assert ident.converged, ident.message
    errors = rel_errors(ident.parameters, true)
    # the required accuracy ...
    for n in DEFAULT_FIT:
        assert errors[n] < (0.20 if n == "M_x1" else 0.03), (n, errors)
    assert ident.break_frequency_hz is not None
    brk = break_frequency_hz(true)
    assert ident.break_frequency_hz == pytest.approx(brk, rel=0.02)
    # ... and what the method achieves at the default noise (10x margin over 10 seeds)
    for n in DEFAULT_FIT:
        assert errors[n] < (2e-2 if n == "M_x1" else 5e-3), (n, errors)
    assert ident.break_frequency_hz == pytest.approx(brk, rel=1e-3)
    # M_x1 = (M_x1 + M_x2) - M_x2 is a small difference of large numbers, and says so
    rel_se = {n: ident.standard_errors[n] / abs(getattr(ident.parameters, n))
              for n in DEFAULT_FIT}
    others = [rel_se[n] for n in DEFAULT_FIT if n != "M_x1"]
    assert rel_se["M_x1"] > max(others), rel_se
    assert rel_se["M_x1"] > 3.0 * float(np.median(others)), rel_se
    # the fit explains the data down to the noise: no systematic misfit left, and it says so
    assert ident.residual < 0.01
    assert ident.fit is not None and ident.consistent is True, ident.fit
    assert 0.8 < (ident.fit.ratio or 0.0) < 1.2, ident.fit
    assert ident.warnings == ()


def test_standard_errors_match_the_spread_over_seeds() -> None:
    """Over repeated measurements the reported σ is the size of the actual scatter.

    Weighting by each entry's coherence alone makes some of these σ up to 15x too small (the
    closed-loop estimate G = Y U⁻¹ mixes both experiments' noise into every entry);
    the calibrated second pass brings the ratio to 0.5–2.5.
    """
    true, height = SECOND_STAGE, -0.033
    errors, ses = [], []
    for seed in range(6):
        ident = identify(measured(true, height, seed), known=table1_start(true))
        assert ident.converged, ident.message
        errors.append([getattr(ident.parameters, n) - getattr(true, n) for n in DEFAULT_FIT])
        ses.append([ident.standard_errors[n] for n in DEFAULT_FIT])
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    ratio = rms / np.mean(ses, axis=0)
    assert np.all((ratio > 0.2) & (ratio < 5.0)), dict(zip(DEFAULT_FIT, ratio, strict=True))


def test_l_fx_argument_overrides_the_file_and_matters() -> None:
    frf = coarse(STAGE_A, -0.033)
    mislabelled = FRF(frf.frequency_hz, frf.response, coherence=frf.coherence, L_fx=0.0,
                      sample_rate_hz=frf.sample_rate_hz)
    right = identify(mislabelled, known=table1_start(STAGE_A), L_fx=-0.033)
    assert max(rel_errors(right.parameters, STAGE_A).values()) < 1e-6
    wrong = identify(mislabelled, known=table1_start(STAGE_A))  # believes L_fx = 0
    assert wrong.L_fx == 0.0
    assert wrong.residual > 1e4 * right.residual


def test_three_of_the_four_mass_unknowns_can_be_fitted() -> None:
    """With M_x1 known instead, the scale weight M_x2 itself is recovered."""
    frf = coarse(TABLE1, 0.0)
    fit = ("M_x2", "L_g2", "J_y", "K_y")
    start = TABLE1.replace(M_x2=6.5, L_g2=-0.04, J_y=0.13, K_y=1000.0)
    ident = identify(frf, known=TABLE1, fit=fit, start=start)
    assert ident.converged and ident.fitted == fit
    for n in fit:
        assert getattr(ident.parameters, n) == pytest.approx(getattr(TABLE1, n), rel=1e-6)


# --------------------------------------------------------------------------- identifiability


def _same_response(a: StageParameters, b: StageParameters, height: float) -> float:
    f = np.geomspace(0.5, 4000.0, 200)
    ga = sampled_model_frf(a, FixedHeight(height), f, 10e3)
    gb = sampled_model_frf(b, FixedHeight(height), f, 10e3)
    return float(np.max(np.abs(gb / ga - 1.0)))


def test_g_enters_only_with_k_y() -> None:
    p = TABLE1
    other = p.replace(g=3.7, K_y=p.K_y + p.M_x2 * (3.7 - p.g) * p.L_g2)
    assert other.pitch_stiffness == pytest.approx(p.pitch_stiffness, rel=1e-14)
    assert _same_response(p, other, -0.033) < 1e-9


def test_motor_heights_do_not_enter_a_fixed_height_frf() -> None:
    assert _same_response(TABLE1, TABLE1.replace(L_fx1=0.06, L_fx2=-0.2), -0.033) < 1e-9


def test_the_frf_sees_three_numbers_of_four_mass_unknowns() -> None:
    p = TABLE1
    m = mass_matrix(p)
    m2 = 5.0  # a different fine-stage mass with the same mass matrix
    lg = m[0, 1] / m2
    other = p.replace(M_x2=m2, M_x1=m[0, 0] - m2, L_g2=lg, J_y=m[1, 1] - m2 * lg**2,
                      K_y=p.pitch_stiffness + m2 * p.g * lg)
    np.testing.assert_allclose(mass_matrix(other), m, rtol=1e-13)
    assert other.M_x1 > 4.0 * p.M_x1  # a very different air bearing, ...
    assert _same_response(p, other, 0.0) < 1e-9  # ... the same measurement


# --------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("fit", "needle"),
    [
        (["K_y", "g"], "g cannot be fitted"),
        (["L_g2", "L_fx1"], "L_fx1 cannot be fitted"),
        (["L_fx2"], "L_fx2 cannot be fitted"),
        (["M_x1", "M_x2", "L_g2", "J_y"], "cannot all be fitted"),
        (["M_x1", "Jy"], "unknown parameter 'Jy'"),
        ([], "empty"),
        ("", "empty"),
        (["L_g2", "L_g2"], "twice"),
    ],
)
def test_refuses_what_an_frf_cannot_tell(fit: list[str], needle: str) -> None:
    frf = coarse(TABLE1, 0.0)
    with pytest.raises(InputError, match=needle):
        identify(frf, known=TABLE1, fit=fit)


def test_unknown_name_gets_a_hint() -> None:
    frf = coarse(TABLE1, 0.0)
    with pytest.raises(InputError, match="did you mean 'J_y'"):
        identify(frf, known=TABLE1, fit=["Jy"])


def test_refuses_an_frf_without_virtual_height() -> None:
    frf = coarse(TABLE1, 0.0)
    unlabelled = FRF(frf.frequency_hz, frf.response, coherence=frf.coherence,
                     sample_rate_hz=frf.sample_rate_hz)
    with pytest.raises(InputError, match="virtual height L_fx"):
        identify(unlabelled, known=TABLE1)


def test_refuses_starts_it_cannot_fit() -> None:
    frf = coarse(TABLE1, 0.0)
    with pytest.raises(InputError, match="C_y must be positive"):
        identify(frf, known=TABLE1, start=TABLE1.replace(C_y=0.0))
    with pytest.raises(InputError, match="within ±1 m"):
        identify(frf, known=TABLE1, start=TABLE1.replace(L_m=1.5))
    soft = TABLE1.replace(K_y=20.0)  # stable only because the CoG is below the CoR
    with pytest.raises(InputError, match=r"not a valid stage.*statically unstable"):
        identify(frf, known=soft, fit=["L_g2"], start=TABLE1.replace(L_g2=0.5))


def test_a_fit_set_given_as_text() -> None:
    frf = coarse(TABLE1, 0.0)
    ident = identify(frf, known=TABLE1, fit="L_g2, J_y", start=TABLE1.replace(L_g2=-0.03))
    assert ident.fitted == ("L_g2", "J_y")
    assert ident.parameters.L_g2 == pytest.approx(TABLE1.L_g2, rel=1e-8)


# --------------------------------------------------------------------------- robustness


def test_an_invalid_trial_point_is_charged_not_raised() -> None:
    """A trial with a statically unstable pitch gets the penalty residual, not an error."""
    frf = coarse(TABLE1, 0.0)
    soft = TABLE1.replace(K_y=20.0)  # 22.7 N·m/rad net with the CoG 51 mm below the CoR
    with pytest.raises(InputError, match="statically unstable"):
        soft.replace(L_g2=0.5)  # 50 cm above it: K_y - M_x2 g L_g2 = -6 N·m/rad
    problem = _Problem(frf, soft, ("L_g2",), 0.0, None)
    r = problem.residual(np.array([50.0]))  # L_g2 = +0.5 m in units of 0.01 m
    assert np.all(r == PENALTY)  # unit weights times the penalty
    valid = problem.residual(np.array([-5.1]))
    assert np.all(np.isfinite(valid)) and np.abs(valid).max() < PENALTY


def test_a_fit_that_cannot_converge_reports_it() -> None:
    """Data 100,000 times too compliant push the masses to the edge of the search."""
    frf = coarse(TABLE1, 0.0)
    scaled = FRF(frf.frequency_hz, frf.response * 1e5, coherence=frf.coherence, L_fx=0.0,
                 sample_rate_hz=frf.sample_rate_hz)
    ident = identify(scaled, known=TABLE1)
    assert not ident.converged
    assert "bound" in ident.message


@pytest.mark.parametrize(("scale", "unit"), [((1e6, 1.0), "µm"), ((1.0, 1e6), "µrad"),
                                             ((1e3, 1e3), "mm")])
def test_an_output_logged_in_another_unit_is_named(scale: tuple[float, float],
                                                   unit: str) -> None:
    frf = coarse(TABLE1, 0.0)
    rows = np.array(scale)[:, None, None]
    wrong = FRF(frf.frequency_hz, frf.response * rows, coherence=frf.coherence, L_fx=0.0,
                sample_rate_hz=frf.sample_rate_hz)
    with pytest.raises(InputError, match=f"logged in {unit} rather than"):
        identify(wrong, known=TABLE1, source="frf.csv")


def test_progress_is_reported() -> None:
    calls: list[tuple[int, float]] = []
    frf = coarse(TABLE1, 0.0)
    ident = identify(frf, known=TABLE1, start=off_start(TABLE1),
                     progress=lambda n, cost: calls.append((n, cost)))
    assert len(calls) >= 3
    counts = [n for n, _ in calls]
    assert counts == list(range(10, 10 * len(calls) + 1, 10))
    assert ident.evaluations >= counts[-1]
    assert all(isinstance(c, float) and c >= 0.0 for _, c in calls)


def test_identification_to_dict_is_json() -> None:
    frf = measured(TABLE1, 0.0)
    ident = identify(frf, known=TABLE1, fit=["L_g2", "K_y"])
    data = json.loads(json.dumps(ident.to_dict(), allow_nan=False))
    assert data["fitted"] == ["L_g2", "K_y"]
    assert data["parameters"]["L_g2"] == pytest.approx(TABLE1.L_g2, rel=1e-3)
    assert set(data["standard_errors"]) == {"L_g2", "K_y"}
    assert isinstance(data["converged"], bool) and data["converged"]
    inf = Identification(TABLE1, ("M_x1",), {"M_x1": math.inf}, 0.0, None, False, "x", 1, 0.0)
    assert json.loads(json.dumps(inf.to_dict(), allow_nan=False))["standard_errors"] == {
        "M_x1": None}


# --------------------------------------------------------------------------- tuning


def test_tune_puts_the_actuation_point_at_the_cor_and_the_fitted_cog(
    stage: StageParameters,
) -> None:
    t = tune(stage)
    assert isinstance(t, Tuning)
    assert t.cutoff_hz == pytest.approx(break_frequency_hz(stage), rel=1e-12)
    assert t.L_g2 == stage.L_g2
    drive = t.drive()
    assert isinstance(drive, Hybrid)
    assert drive.low == 0.0 and drive.high == stage.L_g2 and drive.cutoff_hz == t.cutoff_hz
    # the virtual height: the CoR at DC, the CoG far above the cutoff
    h = drive.virtual_height(stage, np.array([1e-4j, 1e8j]))
    np.testing.assert_allclose(h.real, [0.0, stage.L_g2], atol=1e-9)
    np.testing.assert_allclose(drive.constant_ratios(stage), [t.a_cor, t.a_cog], rtol=1e-12)
    assert sorted(t.to_dict()) == ["L_g2", "a_cog", "a_cor", "cutoff_hz"]


def test_tune_takes_an_identification() -> None:
    shifted = TABLE1.replace(L_g2=-0.03)
    ident = Identification(shifted, DEFAULT_FIT, {}, 0.0, 1.0, True, "", 0, 0.0)
    assert tune(ident) == tune(shifted)
    with pytest.raises(TypeError):
        tune("Table I")  # type: ignore[arg-type]


def _peak_urad(params: StageParameters, drive: Any) -> float:
    metrics = loop_step_response(closed_loop(params, drive)).metrics
    assert metrics.peak_theta_error_urad is not None
    return metrics.peak_theta_error_urad


def test_payload_retuning_restores_the_decoupling() -> None:
    """The paper's motivation: a payload moves the CoG; measure, identify, re-tune.

    1.5 kg at 4 cm above the CoR lifts the CoG of Table I from -51 mm to -30.9 mm
    and lowers the break frequency from 13.4 Hz to 10.7 Hz. The stage is measured at
    the CoR with the default noise and identified with the new, weighed M_x2.
    """
    loaded = with_payload(TABLE1, mass=1.5, height=0.04)
    ident = identify(measured(loaded, 0.0), known=TABLE1.replace(M_x2=loaded.M_x2))
    assert ident.converged, ident.message
    assert ident.parameters.L_g2 == pytest.approx(loaded.L_g2, rel=0.01)
    retuned = _peak_urad(loaded, tune(ident).drive())
    ideal = _peak_urad(loaded, Hybrid(low=0.0, high=loaded.L_g2, cutoff_hz=None))
    stale = _peak_urad(loaded, Hybrid(low=0.0, high=-0.051,
                                      cutoff_hz=break_frequency_hz(TABLE1)))
    assert retuned == pytest.approx(ideal, rel=0.10), (retuned, ideal, stale)
    assert stale > 1.2 * ideal, (retuned, ideal, stale)
    # measured: 10.18 µrad re-tuned, 10.18 ideal, 49.8 stale
    assert retuned == pytest.approx(ideal, rel=1e-3)
    assert stale > 3.0 * ideal



@pytest.mark.parametrize("seed", [2, 3, 5])
def test_a_correct_but_very_noisy_measurement_is_consistent(seed: int) -> None:
    """Where many lines have a signal-to-noise ratio near one, the log error is biased; the fit
    ends on the linear error the verdict judges, so a right model is not called wrong (from a
    review: these seeds were 'NOT consistent' when the fit stopped at the log error)."""
    settings = MeasurementSettings(f_max_hz=500.0, resolution_hz=2.0, periods=4,
                                   noise_x_m=1e-6, noise_theta_rad=1e-4, seed=seed)
    frf = measure_frf(TABLE1, FixedHeight(-0.033), settings=settings)
    ident = identify(frf, known=TABLE1)
    assert ident.converged and ident.consistent is True, ident.fit


def test_standard_deviations_without_their_periods_are_weighted_but_not_judged() -> None:
    noisy = measured(TABLE1, 0.0)
    assert noisy.periods_averaged is not None and identify(noisy, TABLE1).consistent is True
    unjudged = FRF(noisy.frequency_hz, noisy.response, coherence=noisy.coherence, L_fx=0.0,
                   sample_rate_hz=noisy.sample_rate_hz, std=noisy.std)
    ident = identify(unjudged, known=TABLE1)
    assert ident.consistent is None
    assert any("periods_averaged" in w for w in ident.warnings), ident.warnings

"""The FRF from recorded logs (issue 12): the log format, the indirect estimator, the excitation.

The estimator is checked against physics, not against itself: without noise, on the
virtual closed loop and on an open-loop record of the zero-order-hold plant, it gives
the sampled model's FRF; the excitation files are the very signals the virtual
experiment adds, and excitation.toml defines them (rebuilt from its lines, amplitudes
and phases).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from stagedecouple.drive.drives import FixedHeight, Hybrid, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.experiment.estimate import estimate_frf, excited_lines
from stagedecouple.experiment.logs import (
    LOG_SIGNALS,
    ExperimentLog,
    check_signals,
    read_log,
    write_log,
)
from stagedecouple.experiment.measurement import (
    MeasurementSettings,
    measure_frf,
    noiseless,
    run_experiment,
    sampled_model_frf,
    simulate,
)
from stagedecouple.experiment.program import write_excitation
from stagedecouple.model.lti import zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

SMALL = MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=2)
"""2000 samples a period, 10 lines: fast."""


@pytest.fixture(scope="module")
def small_log() -> ExperimentLog:
    return run_experiment(StageParameters(), FixedHeight(-0.033), settings=SMALL)


def test_measure_is_the_estimator_on_its_own_records(small_log: ExperimentLog) -> None:
    measured = measure_frf(StageParameters(), FixedHeight(-0.033), settings=SMALL)
    estimated = estimate_frf(small_log, skip_periods=1)  # lines found from r_fx, r_tau
    assert np.array_equal(estimated.frequency_hz, measured.frequency_hz)
    assert np.array_equal(estimated.response, measured.response)
    assert np.array_equal(estimated.coherence, measured.coherence)
    assert estimated.L_fx == measured.L_fx == -0.033
    assert estimated.sample_rate_hz == measured.sample_rate_hz


@pytest.mark.parametrize("drive", [FixedHeight("cor"), FixedHeight(-0.033), Hybrid()],
                         ids=["cor", "fixed", "hybrid"])
def test_noiseless_closed_loop_estimate_is_the_sampled_plant(drive: object) -> None:
    # 1 s periods: the loop's transient (poles at 20 Hz) is gone after the skipped one
    cfg = noiseless(MeasurementSettings(f_max_hz=300.0, resolution_hz=1.0, periods=1,
                                        spacing="log"))
    p = StageParameters()
    frf = estimate_frf(run_experiment(p, drive, settings=cfg), skip_periods=1)  # type: ignore[arg-type]
    model = sampled_model_frf(p, drive, frf.frequency_hz, cfg.sample_rate_hz)  # type: ignore[arg-type]
    assert np.max(np.abs(frf.response - model) / np.abs(model)) < 1e-9
    assert np.all(frf.coherence == 1.0)  # one period: no spread to see


def open_loop_log(params: StageParameters, height: float, cfg: MeasurementSettings
                  ) -> ExperimentLog:
    """The ZOH plant driven directly: f_x1, f_x2 split at a fixed height, no controller."""
    plant = zoh(plant_state_space(params), 1.0 / cfg.sample_rate_hz)
    a = ratio_for_height(params, height)
    records = []
    for r_fx, r_tau in cfg.excitations():
        u = np.vstack([a * r_fx, (1.0 - a) * r_fx, r_tau])
        records.append(np.vstack([r_fx, r_tau, u, simulate(plant, u)]))
    n = cfg.multisine("f_x").samples_per_period
    return ExperimentLog(cfg.sample_rate_hz, n, (records[0], records[1]), L_fx=height)


def test_open_loop_records_are_valid_input() -> None:
    p = StageParameters().replace(C_y=20.0)  # damped: the free response dies in a 1 s period
    cfg = noiseless(MeasurementSettings(f_max_hz=20.0, resolution_hz=1.0, periods=1))
    frf = estimate_frf(open_loop_log(p, -0.033, cfg), skip_periods=1)
    model = sampled_model_frf(p, FixedHeight(-0.033), frf.frequency_hz, cfg.sample_rate_hz)
    assert np.max(np.abs(frf.response - model) / np.abs(model)) < 1e-8


def test_lines_are_found_from_the_excitation() -> None:
    cfg = MeasurementSettings(f_max_hz=200.0, resolution_hz=2.0, spacing="log")
    (r_fx, _), (_, r_tau) = cfg.excitations()
    n = cfg.multisine("f_x").samples_per_period
    assert np.array_equal(excited_lines(r_fx, n), cfg.multisine("f_x").lines)
    assert np.array_equal(excited_lines(r_tau, n), cfg.multisine("tau_y").lines)


def test_csv_and_mat_logs_read_back_bit_for_bit(small_log: ExperimentLog,
                                                tmp_path: Path) -> None:
    for name in ("log.csv", "log.mat"):
        again = read_log(write_log(small_log, tmp_path / name))
        assert again.sample_rate_hz == small_log.sample_rate_hz
        assert again.period_samples == small_log.period_samples
        assert again.L_fx == small_log.L_fx
        for j in (0, 1):
            assert np.array_equal(again.records[j], small_log.records[j])


def test_excitation_files_are_the_signals_measure_adds(tmp_path: Path,
                                                       small_log: ExperimentLog) -> None:
    write_excitation(SMALL, tmp_path)
    table = np.loadtxt(tmp_path / "excitation.csv", delimiter=",", comments="#", skiprows=5)
    mat = loadmat(tmp_path / "excitation.mat")
    for j, (r_fx, r_tau) in enumerate(SMALL.excitations(), start=1):
        rows = table[:, 1] == j
        assert np.array_equal(table[rows, 2], r_fx)
        assert np.array_equal(table[rows, 3], r_tau)
        assert np.array_equal(table[rows, 2], small_log.signal(j, "r_fx"))
        assert np.array_equal(table[rows, 3], small_log.signal(j, "r_tau"))
        mat_rows = mat["experiment"].ravel() == j
        assert np.array_equal(mat["r_fx"].ravel()[mat_rows], r_fx)
        assert np.array_equal(mat["r_tau"].ravel()[mat_rows], r_tau)
        n = np.arange(r_fx.size)
        assert np.array_equal(table[rows, 0], n / SMALL.sample_rate_hz)
    assert float(mat["sample_rate_hz"][0, 0]) == SMALL.sample_rate_hz


def test_excitation_toml_defines_the_signals(tmp_path: Path) -> None:
    write_excitation(SMALL, tmp_path)
    spec = tomllib.loads((tmp_path / "excitation.toml").read_text())
    head = spec["excitation"]
    n = head["period_samples"]
    assert n == SMALL.sample_rate_hz / SMALL.resolution_hz
    assert head["periods"] == SMALL.periods + SMALL.transient_periods
    k = np.arange(n * head["periods"])
    for j, signals in enumerate(SMALL.excitations(), start=1):
        e = spec[f"experiment_{j}"]
        lines = np.array(e["lines"])
        assert np.allclose(lines * head["resolution_hz"], e["frequency_hz"], rtol=0, atol=1e-12)
        rebuilt = e["amplitude"] * np.cos(
            2 * np.pi * np.outer(k, lines) / n + np.array(e["phase_rad"])).sum(axis=1)
        assert np.max(np.abs(rebuilt - signals[j - 1])) < 1e-12 * e["rms"] * math.sqrt(n)
        assert math.isclose(float(np.sqrt(np.mean(rebuilt**2))), e["rms"], rel_tol=1e-12)


# --------------------------------------------------------------------------- refusals


def _record(j: int, n: int = 8, periods: int = 2) -> np.ndarray:
    t = np.arange(n * periods)
    wave = np.sin(2 * np.pi * t / n) + 0.3 * np.cos(4 * np.pi * t / n)
    zero = np.zeros_like(wave)
    r_fx, r_tau = (wave, zero) if j == 1 else (zero, wave)
    return np.vstack([r_fx, r_tau, 0.7 * r_fx, 0.3 * r_fx, r_tau, wave, 0.5 * wave])


def test_a_record_of_partial_periods_is_refused() -> None:
    with pytest.raises(InputError, match=r"experiment 2 .*15 samples, not a whole number"):
        ExperimentLog(8.0, 8, (_record(1), _record(2)[:, :15]))


def test_constant_and_clipped_signals_are_refused() -> None:
    still = _record(1)
    still[LOG_SIGNALS.index("x_m")] = 1e-6
    with pytest.raises(InputError, match=r"column x_m is constant .* in experiment 1"):
        check_signals(ExperimentLog(8.0, 8, (still, _record(2))))
    n = 200
    clipped = _record(2, n=n)
    theta = clipped[LOG_SIGNALS.index("theta_y")]
    clipped[LOG_SIGNALS.index("theta_y")] = np.clip(theta, -0.4, 0.4)
    with pytest.raises(InputError, match="column theta_y is clipped in experiment 2"):
        check_signals(ExperimentLog(float(n), n, (_record(1, n=n), clipped)))
    # an open-loop record: tau_y still in experiment 1, the forces still in experiment 2
    check_signals(ExperimentLog(8.0, 8, (_record(1), _record(2))))


def test_an_excitation_that_does_not_repeat_is_refused() -> None:
    first = _record(1)
    first[0, 9:] *= 1.5  # a wrong period_samples looks like this
    with pytest.raises(InputError, match=r"r_fx of experiment 1 .* does not repeat"):
        estimate_frf(ExperimentLog(8.0, 8, (first, _record(2))), skip_periods=0)


def test_experiments_exciting_different_lines_are_refused() -> None:
    second = _record(2)
    second[1] = second[4] = np.sin(2 * np.pi * 3 * np.arange(16) / 8)
    with pytest.raises(InputError, match="not the same ones"):
        estimate_frf(ExperimentLog(8.0, 8, (_record(1), second)), skip_periods=0)


def test_too_many_skipped_periods() -> None:
    with pytest.raises(InputError, match="skipping 2 periods leaves none"):
        estimate_frf(ExperimentLog(8.0, 8, (_record(1), _record(2))), skip_periods=2)

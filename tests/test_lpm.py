"""The Local Polynomial Method on non-periodic records (issue 12, item 6), checked against
the sampled model and against the multisine estimate of the same loop."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight
from stagedecouple.errors import InputError
from stagedecouple.experiment.logs import ExperimentLog
from stagedecouple.experiment.lpm import lpm_frf
from stagedecouple.experiment.measurement import (
    MeasurementSettings,
    measure_frf,
    noiseless,
    run_experiment,
    sampled_model_frf,
)
from stagedecouple.model.parameters import StageParameters

RATE = 2000.0
CFG = noiseless(MeasurementSettings(sample_rate_hz=RATE, f_max_hz=200.0, periods=1))
DRIVE = FixedHeight(-0.033)


@pytest.fixture(scope="module")
def noise_log() -> ExperimentLog:
    """8 s of white noise on f_x*, then on τ_y*, through the sampled closed loop."""
    s = np.random.default_rng(1).normal(size=round(8 * RATE))
    z = np.zeros_like(s)
    return run_experiment(StageParameters(), DRIVE, settings=CFG, excitations=((s, z), (z, s)))


def test_lpm_is_the_sampled_plant_and_the_multisine_estimate(noise_log: ExperimentLog) -> None:
    frf = lpm_frf(noise_log, 2.0, 200.0)
    model = sampled_model_frf(StageParameters(), DRIVE, frf.frequency_hz, RATE)
    error = np.abs(frf.response - model) / np.abs(model)
    # the bias (Δf/B)^3 peaks at the lightly damped pitch mode, Δf = 0.125 Hz
    assert np.median(error) < 1e-6 and error.max() < 2e-3
    multisine = measure_frf(StageParameters(), DRIVE, settings=CFG)
    common, a, b = np.intersect1d(frf.frequency_hz, multisine.frequency_hz,
                                  return_indices=True)
    assert common.size == 199
    diff = np.abs(frf.response[:, :, a] - multisine.response[:, :, b])
    assert np.max(diff / np.abs(multisine.response[:, :, b])) < 2e-3


def test_the_transient_term_is_what_removes_the_leakage(noise_log: ExperimentLog) -> None:
    """A plain ratio to the reference per bin (no local transient polynomial) leaks."""
    frf = lpm_frf(noise_log, 2.0, 200.0)
    model = sampled_model_frf(StageParameters(), DRIVE, frf.frequency_hz, RATE)
    bins = np.round(frf.frequency_hz * noise_log.records[0].shape[1] / RATE).astype(int)
    g_y, g_u = [], []
    for j in (1, 2):
        x = np.fft.rfft(noise_log.records[j - 1], axis=-1)[:, bins]  # LOG_SIGNALS order
        ref = x[j - 1]  # r_fx in experiment 1, r_tau in experiment 2
        g_y.append(x[[5, 6]] / ref)
        g_u.append(np.vstack([x[2] + x[3], x[4]]) / ref)
    y, u = (np.moveaxis(np.stack(g, axis=1), -1, 0) for g in (g_y, g_u))
    naive = np.moveaxis(y @ np.linalg.inv(u), 0, -1)
    naive_error = np.median(np.abs(naive - model) / np.abs(model))
    lpm_error = np.median(np.abs(frf.response - model) / np.abs(model))
    assert naive_error > 100 * lpm_error


def test_lpm_refusals(noise_log: ExperimentLog) -> None:
    with pytest.raises(InputError, match="no DFT bin"):
        lpm_frf(noise_log, 10.01, 10.1)  # between two bins
    short = ExperimentLog(RATE, 2, (noise_log.records[0], noise_log.records[1][:, :8000]))
    with pytest.raises(InputError, match="of one length"):
        lpm_frf(short, 2.0, 200.0)

"""Shared fixtures: the paper's stage (Table I) and a clearly different second stage.

The physics tests run on both, so that nothing passes only because of the
particular numbers of Table I.
"""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.model.parameters import StageParameters

SECOND_STAGE = StageParameters(
    M_x1=0.2,
    C_x1=300.0,
    K_x1=8000.0,
    M_x2=12.0,
    J_y=0.3,
    C_y=3.0,
    K_y=2500.0,
    L_m=0.01,
    L_g2=-0.02,
    L_fx1=0.03,
    L_fx2=-0.06,
)
"""Heavier, stiffer in pitch, CoG closer to the CoR, measurement point above the CoR."""

STAGE_FIXTURES = ["table1", "second_stage"]


@pytest.fixture
def table1() -> StageParameters:
    """The stage of Table I (the package defaults)."""
    return StageParameters()


@pytest.fixture
def second_stage() -> StageParameters:
    """A physically different stage (every parameter changed)."""
    return SECOND_STAGE


@pytest.fixture(params=STAGE_FIXTURES)
def stage(request: pytest.FixtureRequest) -> StageParameters:
    """Each of the two stages in turn."""
    params: StageParameters = request.getfixturevalue(request.param)
    return params


@pytest.fixture
def freqs() -> np.ndarray:
    """200 log-spaced frequencies from 0.1 Hz to 10 kHz."""
    return np.logspace(-1.0, 4.0, 200)


def max_rel_err(got: np.ndarray, want: np.ndarray) -> float:
    """Largest elementwise relative error ``|got - want| / |want|``."""
    got = np.asarray(got)
    want = np.asarray(want)
    assert got.shape == want.shape, (got.shape, want.shape)
    return float(np.max(np.abs(got - want) / np.abs(want)))


def loglog_slope(f: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """d log|G| / d log f between neighbouring points."""
    return np.diff(np.log(np.abs(mag))) / np.diff(np.log(f))

"""task_responses: many drives at once are each drive's task_response, to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    task_response,
    task_responses,
)
from stagedecouple.errors import InputError
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import example_stage
from test_rigid_body import random_stage

DRIVES = (PointDrive("cor"), PointDrive("cog"), PointDrive("combined"),
          PointDrive((0.01, -0.02, 0.03)), HybridPointDrive(),
          HybridPointDrive(low="combined", high=(0.0, 0.01, -0.04), cutoff_hz=(5.0, 9.0, 40.0),
                           order=3, form="c"), ExactPointDrive(),
          ExactPointDrive(model=random_stage(np.random.default_rng(4))))
F = np.geomspace(0.1, 3000.0, 70)


@pytest.mark.parametrize("stage", [example_stage(), random_stage(np.random.default_rng(21))],
                         ids=["example", "random21"])
def test_the_batch_is_each_drives_task_response(stage: RigidStage) -> None:
    batch = task_responses(stage, DRIVES, F)
    assert len(batch) == len(DRIVES)
    for drive, got in zip(DRIVES, batch, strict=True):
        want = task_response(stage, drive, F)
        assert (got.outputs, got.inputs, got.label) == (want.outputs, want.inputs, want.label)
        np.testing.assert_array_equal(got.frequency_hz, F)
        scale = np.abs(np.einsum("jjf->jf", want.response))[None, :, :]  # each column's own
        assert np.max(np.abs(got.response - want.response) / scale) < 1e-12, drive.label


def test_the_exact_drive_still_cancels_every_force_to_rotation_entry() -> None:
    stage = random_stage(np.random.default_rng(22))
    exact, cor = task_responses(stage, [ExactPointDrive(), PointDrive("cor")], F)
    assert np.max(np.abs(exact.response[3:, :3]) / np.abs(cor.response[3:, :3])) < 1e-12


def test_no_drives_and_bad_frequencies() -> None:
    assert task_responses(example_stage(), [], F) == []
    with pytest.raises(InputError, match="frequencies"):
        task_responses(example_stage(), DRIVES[:1], [0.0, 1.0])

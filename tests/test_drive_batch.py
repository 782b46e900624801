"""A drive kind is one module: its object face and its batch face (drive/base.py's DriveBatch).

``ConstantRatio`` below is a drive kind defined here and nowhere else: the motors share
the force ``a : 1 − a`` whatever the stage (a controller with fixed gains), so on a stage
with motors at L_fx1, L_fx2 it is the fixed height ``L_fx2 + a (L_fx1 − L_fx2)``. Without
a line changed in the package it runs through every face that used to ask a drive its
kind: ``designs_from`` / ``closed_loops`` / ``evaluate`` / ``peak_g21``, the sweep's
``run_chunk``, ``virtual_heights`` / ``drive_frequency_response``, and it stacks beside the
package's own kinds. Each face must agree with the fixed height it stands for on each
stage (the physics: eq. 2), and the package's kinds must agree between their object and
batch faces.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import (
    Drive,
    DriveBatch,
    DriveKind,
    ExactDecoupling,
    FixedHeight,
    Hybrid,
    RepeatedStage,
    height_for_ratio,
)
from stagedecouple.drive.implemented import implemented
from stagedecouple.errors import InputError
from stagedecouple.loop.batch import designs_from, evaluate, peak_g21, split_of
from stagedecouple.loop.frequency import drive_frequency_response, virtual_heights
from stagedecouple.loop.settings import StepTest
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, stacked
from stagedecouple.studies.sweep import SweepSpec, parse_axis, run_chunk

# ------------------------------------------------------------------ the new kind, in one place


@dataclass(frozen=True)
class RatioBatch(DriveBatch):
    """N constant ratios (dimensionless)."""

    a: FloatArray

    @property
    def kind(self) -> DriveKind:
        return DriveKind.FIXED  # drawn in the fixed heights' style

    @property
    def n(self) -> int:
        return int(self.a.shape[0])

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> RatioBatch:
        return RatioBatch(np.array([d.a for d in drives if isinstance(d, ConstantRatio)]))

    @classmethod
    def from_axes(cls, drive: Drive, stage: Mapping[str, FloatArray],
                  axes: Mapping[str, FloatArray]) -> RatioBatch:
        assert isinstance(drive, ConstantRatio)
        return RatioBatch(np.full(stage["L_g2"].size, drive.a))

    def select(self, index: slice | NDArray[np.int64]) -> RatioBatch:
        return RatioBatch(self.a[index])

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return kernel.static_split(self.a)

    def ratio(self, stage: Mapping[str, FloatArray], s: ComplexArray) -> FloatArray:
        return self.a[:, None]


@dataclass(frozen=True)
class ConstantRatio(Drive):
    """f_x1 = a f_x whatever the stage."""

    a: float
    kind: ClassVar[DriveKind] = DriveKind.FIXED
    batch_type: ClassVar[type[DriveBatch]] = RatioBatch

    @property
    def label(self) -> str:
        return f"a = {self.a:g}"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "ratio", "a": self.a}

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        return (self.a,)

    def split(self, params: StageParameters) -> StateSpace:
        return kernel.static_split(self.a)

    def resolved(self, params: StageParameters) -> ConstantRatio:
        return self


# ------------------------------------------------------------------ the faces it runs through

P = StageParameters()
STAGES = [P, P.replace(L_fx1=0.03), P.replace(L_fx2=-0.09, L_g2=-0.06)]
A = 0.6
SHORT = StepTest(duration_s=0.1)


def _same_height(stage: StageParameters) -> FixedHeight:
    return FixedHeight(height_for_ratio(stage, A))


def test_a_new_kind_runs_through_the_engine_as_the_fixed_height_it_stands_for() -> None:
    ours = designs_from(STAGES, [ConstantRatio(A)] * 3, pole_hz=20.0)
    theirs = designs_from(STAGES, [_same_height(p) for p in STAGES], pole_hz=20.0)
    metrics = ("peak_theta_error_urad", "x_final_um", "peak_g21_rad_per_n")
    got, want = (evaluate(ours, metrics=metrics, test=SHORT),
                 evaluate(theirs, metrics=metrics, test=SHORT))
    for name in metrics:
        np.testing.assert_allclose(got[name], want[name], rtol=1e-9)
    # the same ratio gives a different height (so a different g21) on each stage's motors
    assert len(set(np.round(peak_g21(ours), 15))) == 3
    assert ours.select(np.array([2])).drive.n == 1


def test_a_new_kind_sweeps_and_gives_its_frequency_response() -> None:
    spec = SweepSpec((parse_axis("L_fx1=0.015:0.03:4"),), drive=ConstantRatio(A), test=SHORT)
    rows = run_chunk(spec, 0)
    stages = [P.replace(L_fx1=float(h)) for h in rows["L_fx1"]]
    want = evaluate(designs_from(stages, [_same_height(p) for p in stages], pole_hz=20.0),
                    test=SHORT)
    np.testing.assert_allclose(rows["peak_theta_error_urad"], want["peak_theta_error_urad"],
                               rtol=1e-9)
    with pytest.raises(InputError, match="--vary cutoff: does not apply"):
        SweepSpec((parse_axis("cutoff=5:30:3"),), drive=ConstantRatio(A))
    f = np.geomspace(1.0, 1000.0, 7)
    mixed = drive_frequency_response(P, [Hybrid(), ConstantRatio(A), FixedHeight("cog")], f)
    alone = drive_frequency_response(P, [_same_height(P)], f)
    np.testing.assert_allclose(mixed.response[1], alone.response[0], rtol=1e-12)
    assert mixed.labels[1] == "a = 0.6"


# ------------------------------------------------------------------ the package's kinds


KINDS = {
    "fixed": [FixedHeight("cor"), FixedHeight("cog"), FixedHeight(-0.02)],
    "hybrid": [Hybrid(), Hybrid(cutoff_hz=25.0), Hybrid(low="cog", high=0.01)],
    "hybrid3c": [Hybrid(filter_order=3, form="c")] * 3,
    "exact": [ExactDecoupling(), ExactDecoupling(P.replace(L_g2=-0.06)), ExactDecoupling()],
    "implemented": [implemented(Hybrid(), P.replace(C_x1=380.0))] * 3,
}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_batch_face_is_the_object_face(kind: str) -> None:
    """Each design's batch split and virtual height are the drive's own on its stage."""
    drives = KINDS[kind]
    s = 2j * np.pi * np.geomspace(0.3, 3000.0, 25)
    split = split_of(designs_from(STAGES, drives, pole_hz=20.0))
    for i, (d, p) in enumerate(zip(drives, STAGES, strict=True)):
        np.testing.assert_allclose(split.evaluate(s)[i], d.split(p).evaluate(s), rtol=1e-12,
                                   atol=1e-15)
    for p in STAGES:
        batch = virtual_heights(p, drives, s)
        for i, d in enumerate(drives):
            np.testing.assert_allclose(np.broadcast_to(batch[i], s.shape),
                                       d.virtual_height(p, s), rtol=1e-10, atol=1e-15)


def test_a_batch_takes_one_kind_and_says_which() -> None:
    with pytest.raises(InputError, match="designs_from: all drives must be of one kind"):
        designs_from([P, P], [Hybrid(), FixedHeight("cor")], pole_hz=20.0)
    with pytest.raises(InputError, match=r"designs_from: .*one filter order and form"):
        designs_from([P, P], [Hybrid(), Hybrid(filter_order=2)], pole_hz=20.0)
    # the exact drive's batch keeps each design's model: one built on another stage is
    # the same split as the object's on the stage it drives
    other = P.replace(M_x2=6.0)
    split = split_of(designs_from([P], [ExactDecoupling(other)], pole_hz=20.0))
    s = np.array([2j * np.pi * 13.0])
    np.testing.assert_allclose(split.evaluate(s)[0], ExactDecoupling(other).split(P).evaluate(s),
                               rtol=1e-12)


def test_one_stage_repeated_is_the_stacked_stage() -> None:
    """virtual_heights reads one stage as N designs' arrays: exactly ``stacked``'s numbers."""
    q = P.replace(L_g2=-0.0613, K_x1=1.23e4)
    lazy, full = RepeatedStage(q, 3), stacked([q] * 3)
    assert list(lazy) == list(full)
    for k in full:
        np.testing.assert_array_equal(lazy[k], full[k])
    with pytest.raises(KeyError):
        lazy["cutoff"]

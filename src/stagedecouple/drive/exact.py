"""The exact decoupling drive: one module says all of it.

``L_fx(s) = M_x2 L_g2 s² / (M_t s² + C_x1 s + K_x1)`` makes g21 vanish at every
frequency on the stage model it is computed from (eq. 4).
:class:`ExactDecoupling` is the one-design face, :class:`ExactBatch` the batch
face (a model stage per design). Everything that builds, splits, sweeps or
evaluates this drive, one design or a million, comes from here; nothing outside
this module asks whether a drive is exact.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.base import Drive, DriveBatch, DriveKind, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, stacked

__all__ = ["EXACT_LABEL", "ExactBatch", "ExactDecoupling"]


@dataclass(frozen=True)
class ExactBatch(DriveBatch):
    """N exact drives, each computed on its model stage (its design's own stage by default).

    Parameters
    ----------
    model : mapping of str to ndarray
        The model stage of every design: each StageParameters field, shape (N,), SI units.

    Examples
    --------
    >>> p = StageParameters()
    >>> b = ExactBatch.stack([ExactDecoupling()] * 2, [p, p.replace(L_g2=-0.06)])
    >>> b.n, b.model["L_g2"]
    (2, array([-0.051, -0.06 ]))
    """

    model: Mapping[str, FloatArray]

    @property
    def kind(self) -> DriveKind:
        return DriveKind.EXACT

    @property
    def n(self) -> int:
        return int(self.model["L_g2"].shape[0])

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> ExactBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """
        models = [_exact(d).resolved(p).model for d, p in zip(drives, stages, strict=True)]
        return ExactBatch(stacked([m for m in models if m is not None]))

    @classmethod
    def from_axes(cls, drive: Drive, stage: Mapping[str, FloatArray],
                  axes: Mapping[str, FloatArray]) -> ExactBatch:
        """A sweep's drives: ``drive`` on every design, its numbers replaced by the axes given.

        Parameters
        ----------
        drive : Drive
            The sweep's drive (names and a default cutoff resolved on each design's stage).
        stage : mapping of str to ndarray
            The designs' stage arrays, shape (N,), SI units.
        axes : mapping of str to ndarray
            The swept values of :attr:`sweep_axes` given (m or Hz), shape (N,).
        """
        model = _exact(drive).model
        if model is None:
            return ExactBatch(stage)
        n = stage["L_g2"].size
        return ExactBatch({k: np.full(n, v) for k, v in model.to_dict().items()})

    def select(self, index: slice | NDArray[np.int64]) -> ExactBatch:
        return ExactBatch({k: v[index] for k, v in self.model.items()})

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return kernel.exact_split(self.model, stage["L_fx1"], stage["L_fx2"])


def _exact(drive: Drive) -> ExactDecoupling:
    if not isinstance(drive, ExactDecoupling):
        raise InputError(f"a batch of exact drives cannot take the drive {drive.label}")
    return drive


EXACT_LABEL = "exact"


@dataclass(frozen=True)
class ExactDecoupling(Drive):
    """The exact dynamic decoupling drive: g21 ≡ 0 for the stage model it is built on.

    The numerator of eq. (4) is linear in the virtual height,
    ``L_fx (M_t s² + C_x1 s + K_x1) − M_x2 L_g2 s²`` with ``M_t = M_x1 + M_x2``,
    so it vanishes at every frequency when the height follows

        L_fx(s) = M_x2 L_g2 s² / (M_t s² + C_x1 s + K_x1),

    which is 0 (the CoR) at DC and ``M_x2 L_g2 / M_t`` at high frequency —
    slightly *below* the CoG's height magnitude, since the air bearing's mass
    moves with the stage. It is proper, and stable because its poles are those
    of the damped x suspension. The ratio ``a(s) = (L_fx(s) − L_fx2)/(L_fx1 −
    L_fx2)`` is realized like any drive. ``model`` is the stage the filter is
    computed from; ``None`` means the stage it drives (perfect knowledge).

    Parameters
    ----------
    model : StageParameters or None
        The stage model (SI: kg, m, N·s/m, N/m) the filter uses; ``None``: the stage driven.

    Examples
    --------
    >>> p = StageParameters()
    >>> h = ExactDecoupling().virtual_height(p, np.array([1e-3j, 1e6j]))
    >>> np.round(h.real, 5)
    array([ 0.     , -0.05027])
    """

    model: StageParameters | None = None

    kind: ClassVar[DriveKind] = DriveKind.EXACT
    batch_type: ClassVar[type[DriveBatch]] = ExactBatch

    @property
    def label(self) -> str:
        return EXACT_LABEL if self.model is None else f"{EXACT_LABEL} (on a model)"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value}

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        m = self.model or params
        return (ratio_for_height(params, 0.0),
                ratio_for_height(params, m.M_x2 * m.L_g2 / m.total_mass))

    def split(self, params: StageParameters) -> StateSpace:
        model = (self.model or params).to_dict()
        return kernel.exact_split(model, params.L_fx1, params.L_fx2)

    def resolved(self, params: StageParameters) -> ExactDecoupling:
        return ExactDecoupling(self.model or params)


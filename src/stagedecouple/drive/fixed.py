"""The fixed-height drive, Fig. 7(a) and (b): one module says all of it.

A constant virtual actuation height ``L_fx``: ``"cor"`` (L_fx = 0, Fig. 7a),
``"cog"`` (L_fx = L_g2, Fig. 7b) or metres, realized by the constant ratio
``a = (L_fx − L_fx2)/(L_fx1 − L_fx2)`` (a static split). :class:`FixedHeight` is
the one-design face, :class:`FixedBatch` the batch face (a height per design).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.base import (
    Drive,
    DriveBatch,
    DriveKind,
    Height,
    _check_height,
    _height_value,
    format_height,
    heights_of,
    ratio_for_height,
    ratios_of,
    resolve_height,
)
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters

__all__ = ["FixedBatch", "FixedHeight"]


@dataclass(frozen=True)
class FixedBatch(DriveBatch):
    """N fixed heights, resolved on their designs' stages (no ``"cog"`` left).

    Parameters
    ----------
    height : ndarray, shape (N,)
        The virtual actuation height of every design above the CoR, m.

    Examples
    --------
    >>> p = StageParameters()
    >>> b = FixedBatch.stack([FixedHeight("cor"), FixedHeight("cog")], [p, p])
    >>> b.height, b.kind.value
    (array([ 0.   , -0.051]), 'fixed')
    """

    height: FloatArray
    sweep_axes = frozenset({"lfx"})

    @property
    def kind(self) -> DriveKind:
        return DriveKind.FIXED

    @property
    def n(self) -> int:
        return int(self.height.shape[0])

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> FixedBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """
        return FixedBatch(np.array([resolve_height(p, _fixed(d).height)
                                    for d, p in zip(drives, stages, strict=True)]))

    @classmethod
    def from_axes(cls, drive: Drive, stage: Mapping[str, FloatArray],
                  axes: Mapping[str, FloatArray]) -> FixedBatch:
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
        return FixedBatch(axes["lfx"] if "lfx" in axes else heights_of(stage, _fixed(drive).height))

    def select(self, index: slice | NDArray[np.int64]) -> FixedBatch:
        return FixedBatch(self.height[index])

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return kernel.static_split(ratios_of(stage, self.height))

    def ratio(self, stage: Mapping[str, FloatArray], s: ComplexArray) -> FloatArray:
        return ratios_of(stage, self.height)[:, None]

    def virtual_height(self, stage: Mapping[str, FloatArray], s: ComplexArray) -> FloatArray:
        """The height itself, ``[N, 1]``, m (constant in frequency).

        Parameters
        ----------
        stage : mapping of str to ndarray
            The designs' stage arrays (unused: the height is already resolved).
        s : ndarray of complex, shape (F,)
            Complex frequencies, rad/s (unused).
        """
        return np.asarray(self.height, dtype=float).reshape(-1, 1)


def _fixed(drive: Drive) -> FixedHeight:
    if not isinstance(drive, FixedHeight):
        raise InputError(f"a batch of fixed heights cannot take the drive {drive.label}")
    return drive


@dataclass(frozen=True)
class FixedHeight(Drive):
    """A constant virtual actuation height: ``"cor"`` (Fig. 7a), ``"cog"`` (Fig. 7b) or metres.

    Parameters
    ----------
    height : float or {"cor", "cog"}
        The virtual actuation height above the CoR in m, or the name of a point.

    Examples
    --------
    >>> p = StageParameters()
    >>> d = FixedHeight("cor")
    >>> d.label, round(float(d.ratio(p, 1j).real), 4)
    ('CoR', 0.7879)
    """

    height: Height
    kind: ClassVar[DriveKind] = DriveKind.FIXED
    batch_type: ClassVar[type[DriveBatch]] = FixedBatch

    def __post_init__(self) -> None:
        _check_height("height", self.height)

    @property
    def label(self) -> str:
        if isinstance(self.height, str):
            return format_height(self.height)
        return f"L_fx = {format_height(self.height)}"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "lfx_m": _height_value(self.height)}

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        return (ratio_for_height(params, resolve_height(params, self.height)),)

    def split(self, params: StageParameters) -> StateSpace:
        return kernel.static_split(self.constant_ratios(params)[0])

    def resolved(self, params: StageParameters) -> FixedHeight:
        return FixedHeight(resolve_height(params, self.height))


"""The drive as the controller implements it: its force split computed on the nominal model.

A drive is tuned on a *model* of the stage (the nominal parameters) but runs on the
*true* stage. :class:`ImplementedDrive` computes the thrust split ``f_x* → (f_x1*, f_x2*)``
entirely on that model, motor heights included, as a real controller that knows only the
model does; the virtual height it produces on a true stage then follows from that stage's
motor heights (:meth:`~stagedecouple.drive.base.Drive.virtual_height`).
:class:`ImplementedBatch` is its batch form (the tuned drives' own batch form, on their
models), so :func:`~stagedecouple.loop.batch.designs_from`, the frequency responses and the
step tester take implemented drives like any other kind. The generic ``--plant`` option
(a true stage beside the model) and the robustness studies build on it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive.base import Drive, DriveBatch, DriveKind
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, stacked

__all__ = ["ImplementedBatch", "ImplementedDrive", "implemented"]


@dataclass(frozen=True)
class ImplementedDrive(Drive):
    """A drive as the controller implements it: its force split computed on ``model``.

    Whatever stage it is asked about, the ratio a(s) and the split come from
    ``model`` (the nominal model), as in a real controller that knows only the
    model. The virtual height on a true stage then follows from that stage's
    motor heights (:meth:`~stagedecouple.drive.drives.Drive.virtual_height`).

    Parameters
    ----------
    drive : Drive
        The drive as tuned.
    model : StageParameters
        The nominal model the controller computes the split on, SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> nominal = StageParameters()
    >>> d = ImplementedDrive(FixedHeight("cog"), nominal)
    >>> true = nominal.replace(L_g2=-0.06)
    >>> round(float(d.virtual_height(true, np.array([1j])).real[0]), 4)   # not -0.06
    -0.051
    """

    drive: Drive
    model: StageParameters
    batch_type: ClassVar[type[DriveBatch]]  # ImplementedBatch, below

    @property
    def label(self) -> str:
        return self.drive.label

    @property
    def kind(self) -> DriveKind:  # type: ignore[override]
        return self.drive.kind

    def to_dict(self) -> dict[str, Any]:
        return self.drive.resolved(self.model).to_dict()

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        """The drive's constant ratios on ``model``, whatever stage is asked about.

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored: the ratios come from ``model``).
        """
        return self.drive.constant_ratios(self.model)

    def split(self, params: StageParameters) -> StateSpace:
        """The drive's force split on ``model``, input f_x*, outputs (f_x1*, f_x2*).

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored: the split comes from ``model``).
        """
        return self.drive.split(self.model)

    def resolved(self, params: StageParameters) -> ImplementedDrive:
        """This drive itself: it is already resolved, on ``model``.

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored).
        """
        return self


@dataclass(frozen=True)
class ImplementedBatch(DriveBatch):
    """N implemented drives: their drives' own batch form, computed on the models.

    Splits and ratios are the tuned drives' (:attr:`inner`) on :attr:`model`,
    whatever stage they are asked about; the virtual height on a stage then
    follows from that stage's motor heights, as for :class:`ImplementedDrive`.

    Parameters
    ----------
    inner : DriveBatch
        The drives as tuned, stacked (resolved) on their models.
    model : mapping of str to ndarray
        The models the splits are computed on: every stage field, shape (N,), SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> nominal = StageParameters()
    >>> b = ImplementedBatch.stack([implemented(FixedHeight("cog"), nominal)], [nominal])
    >>> b.kind.value, b.n
    ('fixed', 1)
    """

    inner: DriveBatch
    model: Mapping[str, FloatArray]

    @property
    def kind(self) -> DriveKind:
        return self.inner.kind

    @property
    def n(self) -> int:
        return self.inner.n

    @classmethod
    def group(cls, drive: Drive) -> tuple[Any, ...]:
        """What drives of this kind must share to be stacked together (e.g. a filter order).

        Parameters
        ----------
        drive : Drive
            A drive of this kind.
        """
        inner = _implemented(drive).drive
        return (inner.batch_type, *inner.batch_type.group(inner))

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> ImplementedBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """
        inner = [_implemented(d).drive for d in drives]
        kinds = {d.batch_type for d in inner}
        if len(kinds) != 1:
            raise InputError("a batch of implemented drives must implement drives of one kind")
        models = [_implemented(d).model for d in drives]
        return ImplementedBatch(kinds.pop().stack(inner, models), stacked(models))

    def select(self, index: slice | NDArray[np.int64]) -> ImplementedBatch:
        return ImplementedBatch(self.inner.select(index),
                                {k: v[index] for k, v in self.model.items()})

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return self.inner.split(self.model)


ImplementedDrive.batch_type = ImplementedBatch


def _implemented(drive: Drive) -> ImplementedDrive:
    if not isinstance(drive, ImplementedDrive):
        raise InputError(f"a batch of implemented drives cannot take the drive {drive.label}")
    return drive


def implemented(drive: Drive, nominal: StageParameters) -> ImplementedDrive:
    """``drive`` resolved on the nominal model and implemented from it.

    Parameters
    ----------
    drive : Drive
        The drive as tuned.
    nominal : StageParameters
        The nominal model, SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> implemented(Hybrid(), StageParameters()).label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    if isinstance(drive, ImplementedDrive):
        return drive
    return ImplementedDrive(drive.resolved(nominal), nominal)

"""What every drive shares: heights, the :class:`Drive` rule and its batch form :class:`DriveBatch`.

A drive kind lives in one module of its own (:mod:`~stagedecouple.drive.fixed`,
:mod:`~stagedecouple.drive.hybrid`, :mod:`~stagedecouple.drive.exact`), which
says everything about it:

* the one-design face, a :class:`Drive`: its label, its JSON form, how it is
  resolved on a stage (:meth:`Drive.resolved`) and its force split
  (:meth:`Drive.split`);
* the batch face, a :class:`DriveBatch` (the drive's ``batch_type``): N drives of
  that kind stacked into arrays along a design axis, either from N objects on their
  stages (:meth:`DriveBatch.stack`, what :func:`~stagedecouple.loop.batch.designs_from`
  calls) or from a sweep's axis values (:meth:`DriveBatch.from_axes`, what
  :func:`~stagedecouple.studies.sweep.run_chunk` calls), its split
  (:meth:`DriveBatch.split`, the engine's ``split_of``) and its virtual height at
  each frequency (:meth:`DriveBatch.virtual_height`, the frequency responses').

Nothing outside the kind's module asks which kind a drive is to build, split or
evaluate it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from enum import StrEnum
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, parameter_names

_STAGE_NAMES = parameter_names()

Height = float | Literal["cor", "cog"]
"""A virtual actuation height in metres above the CoR, or the name of one of the two points."""

__all__ = [
    "Drive",
    "DriveBatch",
    "DriveKind",
    "Height",
    "RepeatedStage",
    "format_cutoff",
    "format_height",
    "height_for_ratio",
    "heights_of",
    "ratio_for_height",
    "ratios_of",
    "resolve_height",
]



def ratio_for_height(params: StageParameters, height: float) -> float:
    """The ratio ``a`` that puts the virtual actuation point at ``height`` (eq. 2).

    Parameters
    ----------
    params : StageParameters
        The stage whose motor heights L_fx1, L_fx2 (m) are used.
    height : float
        The virtual actuation height above the CoR, m.

    Examples
    --------
    >>> p = StageParameters()
    >>> round(ratio_for_height(p, 0.0), 4), round(ratio_for_height(p, p.L_g2), 4)
    (0.7879, 0.2727)
    """
    return float(kernel.ratio_between(height, params.L_fx1, params.L_fx2))


def height_for_ratio(params: StageParameters, ratio: float) -> float:
    """The virtual actuation height ``a L_fx1 + (1 − a) L_fx2`` in metres (eq. 2).

    Parameters
    ----------
    params : StageParameters
        The stage whose motor heights L_fx1, L_fx2 (m) are used.
    ratio : float
        The f_x1 share ``a`` of the total x-force, dimensionless.

    Examples
    --------
    >>> height_for_ratio(StageParameters(), 1.0)
    0.021
    """
    return float(kernel.height_between(ratio, params.L_fx1, params.L_fx2))


def resolve_height(params: StageParameters, height: Height) -> float:
    """A height in metres: numbers pass through, ``"cor"`` is 0 and ``"cog"`` is ``L_g2``.

    Parameters
    ----------
    params : StageParameters
        The stage whose CoG height L_g2 (m) ``"cog"`` stands for.
    height : float or {"cor", "cog"}
        A height above the CoR in m, or the name of a point.

    Examples
    --------
    >>> resolve_height(StageParameters(), "cog")
    -0.051
    """
    if height == "cor":
        return 0.0
    if height == "cog":
        return params.L_g2
    if isinstance(height, str) or not math.isfinite(height):
        raise InputError(f"virtual height must be 'cor', 'cog' or a finite number, got {height!r}")
    return float(height)


def heights_of(stage: Mapping[str, FloatArray], height: Height) -> FloatArray:
    """:func:`resolve_height` for every design of a batch: metres, each CoR (0) or CoG (L_g2).

    Parameters
    ----------
    stage : mapping of str to ndarray
        The designs' stage arrays, shape (N,); ``L_g2`` (m) is used.
    height : float or {"cor", "cog"}
        One height above the CoR in m, or the name of a point.

    Examples
    --------
    >>> heights_of({"L_g2": np.array([-0.051, -0.06])}, "cog")
    array([-0.051, -0.06 ])
    >>> heights_of({"L_g2": np.array([-0.051, -0.06])}, "cor")
    array([0., 0.])
    """
    if height == "cog":
        return np.array(stage["L_g2"], dtype=np.float64)
    value = 0.0 if height == "cor" else float(height)
    return np.full(stage["L_g2"].size, value, dtype=np.float64)


def ratios_of(stage: Mapping[str, FloatArray], height: ArrayLike) -> FloatArray:
    """:func:`ratio_for_height` for every design of a batch, on its own motors (eq. 2).

    Parameters
    ----------
    stage : mapping of str to ndarray
        The designs' stage arrays, shape (N,); ``L_fx1`` and ``L_fx2`` (m) are used.
    height : array_like, shape (N,)
        The virtual heights above the CoR, m (resolved: numbers only).

    Examples
    --------
    >>> p = StageParameters()
    >>> stage = {"L_fx1": np.array([p.L_fx1] * 2), "L_fx2": np.array([p.L_fx2] * 2)}
    >>> ratios_of(stage, np.array([0.0, p.L_g2])).round(4)
    array([0.7879, 0.2727])
    """
    return kernel.ratio_between(height, stage["L_fx1"], stage["L_fx2"])


class RepeatedStage(Mapping[str, FloatArray]):
    """One stage as the stage arrays of ``n`` designs, each field made when first read.

    What a batch method takes as ``stage`` when every design drives the same stage
    (the frequency responses of many drives): the same numbers as
    :func:`~stagedecouple.model.parameters.stacked` of ``[params] * n``, without building
    the fields a drive kind never reads.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    n : int
        The number of designs (dimensionless).

    Examples
    --------
    >>> stage = RepeatedStage(StageParameters(), 2)
    >>> stage["L_g2"], list(stage) == list(parameter_names())
    (array([-0.051, -0.051]), True)
    """

    def __init__(self, params: StageParameters, n: int) -> None:
        self._params, self._n = params, n
        self._arrays: dict[str, FloatArray] = {}

    def __getitem__(self, key: str) -> FloatArray:
        if key not in self._arrays:
            if key not in _STAGE_NAMES:
                raise KeyError(key)
            self._arrays[key] = np.full(self._n, float(getattr(self._params, key)))
        return self._arrays[key]

    def __iter__(self) -> Iterator[str]:
        return iter(_STAGE_NAMES)

    def __len__(self) -> int:
        return len(_STAGE_NAMES)


def _check_height(name: str, height: Height) -> None:
    if height in ("cor", "cog"):
        return
    if isinstance(height, bool) or not isinstance(height, int | float) or not math.isfinite(height):
        raise InputError(f"{name} must be 'cor', 'cog' or a finite height in m, got {height!r}")


class DriveKind(StrEnum):
    """The three families of drive; CoR and CoG are fixed heights by name."""

    FIXED = "fixed"
    HYBRID = "hybrid"
    EXACT = "exact"


def format_height(height: Height) -> str:
    """A height for a label: ``CoR``, ``CoG``, or millimetres to 0.1 mm.

    Parameters
    ----------
    height : float or {"cor", "cog"}
        A height above the CoR in m, or the name of a point.

    Examples
    --------
    >>> format_height("cog"), format_height(-0.0330004), format_height(-0.0)
    ('CoG', '-33.0 mm', '0.0 mm')
    """
    if height == "cor":
        return "CoR"
    if height == "cog":
        return "CoG"
    return f"{round(float(height) * 1e3, 1) + 0.0:.1f} mm"  # + 0.0 turns -0.0 into 0.0


def format_cutoff(cutoff_hz: float) -> str:
    """A cutoff for a label, in Hz to 0.01 Hz.

    Parameters
    ----------
    cutoff_hz : float
        The cutoff, Hz.

    Examples
    --------
    >>> format_cutoff(13.4372)
    '13.44 Hz'
    """
    return f"{cutoff_hz:.2f} Hz"


def _height_value(height: Height) -> float | str:
    return height if isinstance(height, str) else float(height)


class Drive(ABC):
    """A thrust-distribution rule: the ratio a(s) and its force-split realization."""

    kind: ClassVar[DriveKind]
    batch_type: ClassVar[type[DriveBatch]]
    """The batch form of this kind: N such drives as arrays (:class:`DriveBatch`)."""

    @property
    @abstractmethod
    def label(self) -> str:
        """A short name for legends and tables (heights in mm to 0.1, cutoffs in Hz to 0.01)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The one JSON (and TOML ``[drive]``) form; :func:`drive_from_dict` reads it back.

        Heights are metres or the names ``"cor"``/``"cog"``, a cutoff of
        ``None`` is the break frequency; :meth:`resolved` first gives numbers.
        """

    def ratio(self, params: StageParameters, s: ArrayLike) -> ComplexArray:
        """a(s) at the complex frequencies ``s`` (rad/s): the f_x1 share of :meth:`split`.

        Parameters
        ----------
        params : StageParameters
            The stage the drive acts on.
        s : array_like
            Complex frequencies, rad/s.
        """
        a = self.split(params).evaluate(s)[0, 0]
        return np.asarray(a.reshape(np.shape(s)), dtype=complex)

    @abstractmethod
    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        """The constant ratios blended: one for a fixed height, a_r and a_g for a hybrid.

        Parameters
        ----------
        params : StageParameters
            The stage the drive acts on.
        """

    @abstractmethod
    def split(self, params: StageParameters) -> StateSpace:
        """The force split as a state-space system, input f_x*, outputs (f_x1*, f_x2*).

        Parameters
        ----------
        params : StageParameters
            The stage the drive acts on.
        """

    @abstractmethod
    def resolved(self, params: StageParameters) -> Drive:
        """The same drive with everything it takes from a stage taken from ``params``.

        ``"cog"`` becomes that stage's L_g2, a default cutoff its break
        frequency, the exact drive's model that stage: the result no longer
        follows the stage it drives. This is how a drive tuned on a *model* is
        applied to a different *true* stage.

        Parameters
        ----------
        params : StageParameters
            The stage the drive's defaults (L_g2 in m, break frequency in Hz) are taken from.
        """

    def virtual_height(self, params: StageParameters, s: ArrayLike) -> ComplexArray:
        """L_fx(s) = L_fx2 + a(s) (L_fx1 − L_fx2), in metres.

        Parameters
        ----------
        params : StageParameters
            The stage the drive acts on.
        s : array_like
            Complex frequencies, rad/s.
        """
        return params.L_fx2 + self.ratio(params, s) * (params.L_fx1 - params.L_fx2)

    def split_notes(self, params: StageParameters) -> list[str]:
        """Plain-language notes on a split whose motors push against each other.

        A ratio outside [0, 1] is allowed (it reaches heights outside the two
        motors) but costs force: one motor pushes while the other pulls.

        Parameters
        ----------
        params : StageParameters
            The stage the drive acts on.

        Examples
        --------
        >>> from stagedecouple.drive.fixed import FixedHeight
        >>> FixedHeight(0.05).split_notes(StageParameters())
        ['a = 1.293 (L_fx = 0.05 m) is outside [0, 1]: the two motors push against each other']
        """
        notes = []
        for a in self.constant_ratios(params):
            if not 0.0 <= a <= 1.0:
                h = height_for_ratio(params, a)
                notes.append(
                    f"a = {a:.4g} (L_fx = {h:.4g} m) is outside [0, 1]: "
                    f"the two motors push against each other"
                )
        return notes



class DriveBatch(ABC):
    """N drives of one kind as arrays along a leading design axis, each resolved on its stage.

    The batch face of a drive kind (its :attr:`Drive.batch_type`), defined in the
    kind's own module beside the drive. ``stage`` arguments are the designs'
    stage arrays: every :class:`~stagedecouple.model.parameters.StageParameters`
    field, shape (N,), SI units (:func:`~stagedecouple.model.parameters.stacked`).
    """

    sweep_axes: ClassVar[frozenset[str]] = frozenset()
    """The sweep axes (:mod:`stagedecouple.studies.sweep`) that set numbers of this kind."""

    @property
    @abstractmethod
    def kind(self) -> DriveKind:
        """The drive kind of every design."""

    @property
    @abstractmethod
    def n(self) -> int:
        """The number of drives (designs)."""

    @classmethod
    def group(cls, drive: Drive) -> tuple[Any, ...]:
        """What drives of this kind must share to be stacked together (e.g. a filter order).

        Parameters
        ----------
        drive : Drive
            A drive of this kind.
        """
        return ()

    @classmethod
    @abstractmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> DriveBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """

    @classmethod
    def from_axes(cls, drive: Drive, stage: Mapping[str, FloatArray],
                  axes: Mapping[str, FloatArray]) -> DriveBatch:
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
        raise InputError(f"the drive {drive.label} cannot be swept")

    @abstractmethod
    def select(self, index: slice | NDArray[np.int64]) -> DriveBatch:
        """A subset of the drives (a chunk).

        Parameters
        ----------
        index : slice or ndarray of int
            Which drives to keep (positions along the design axis).
        """

    @abstractmethod
    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        """The force split of every design, batch shape (N,), input f_x*, outputs (f_x1*, f_x2*).

        Parameters
        ----------
        stage : mapping of str to ndarray
            The designs' stage arrays, shape (N,), SI units (motor heights L_fx1, L_fx2 in m).
        """

    def ratio(self, stage: Mapping[str, FloatArray], s: ComplexArray) -> FloatArray | ComplexArray:
        """a(s) of every design: ``[N, F]`` complex, or ``[N, 1]`` real where it is constant.

        By default the split's f_x1 share, evaluated; a kind with a closed form overrides it.

        Parameters
        ----------
        stage : mapping of str to ndarray
            The designs' stage arrays, shape (N,), SI units.
        s : ndarray of complex, shape (F,)
            Complex frequencies, rad/s.
        """
        return np.asarray(self.split(stage).evaluate(s)[:, 0, 0], dtype=complex)

    def virtual_height(self, stage: Mapping[str, FloatArray],
                       s: ComplexArray) -> FloatArray | ComplexArray:
        """L_fx(s) = L_fx2 + a(s) (L_fx1 − L_fx2) of every design, m: ``[N, F]`` or ``[N, 1]``.

        Parameters
        ----------
        stage : mapping of str to ndarray
            The designs' stage arrays, shape (N,), SI units.
        s : ndarray of complex, shape (F,)
            Complex frequencies, rad/s.
        """
        low, high = stage["L_fx2"][:, None], stage["L_fx1"][:, None]
        return low + self.ratio(stage, s) * (high - low)

"""The CoR/CoG hybrid drive, Fig. 7(c) and (d): one module says all of it.

``a(s) = a_r + (a_g − a_r) f_h(s)``: the ratio of the height ``low`` below the
cutoff, of ``high`` above it, blended by the high-pass f_h of a complementary
pair (:mod:`stagedecouple.drive.filters`). :class:`Hybrid` is the one-design
face, :class:`HybridBatch` the batch face (heights and a cutoff per design, one
filter order and block diagram for the batch).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, ClassVar, Literal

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
    format_cutoff,
    format_height,
    heights_of,
    ratio_for_height,
    ratios_of,
    resolve_height,
)
from stagedecouple.drive.filters import (
    ComplementaryFilter,
    complementary_denominator,
    highpass_numerator,
)
from stagedecouple.drive.split import Form
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz, break_frequency_of

__all__ = ["Hybrid", "HybridBatch"]


@dataclass(frozen=True)
class HybridBatch(DriveBatch):
    """N hybrids of one filter order and form, resolved on their designs' stages.

    Parameters
    ----------
    low : ndarray, shape (N,)
        The height below the cutoff above the CoR, m (resolved: no ``"cog"``).
    high : ndarray, shape (N,)
        The height above the cutoff above the CoR, m (resolved).
    cutoff_hz : ndarray, shape (N,)
        The cutoff of the complementary pair, Hz (resolved: a default is the break frequency).
    filter_order : int
        The order of the complementary pair, 1 to 4 (dimensionless).
    form : {"c", "d"}
        The block diagram, Fig. 7(c) or Fig. 7(d) (no unit).

    Examples
    --------
    >>> p = StageParameters()
    >>> b = HybridBatch.stack([Hybrid(), Hybrid(cutoff_hz=16.0)], [p, p])
    >>> b.high, b.cutoff_hz.round(2)
    (array([-0.051, -0.051]), array([13.44, 16.  ]))
    """

    low: FloatArray
    high: FloatArray
    cutoff_hz: FloatArray
    _: KW_ONLY
    filter_order: int = 1
    form: Form = "d"
    sweep_axes = frozenset({"cutoff", "low", "high"})

    @property
    def kind(self) -> DriveKind:
        return DriveKind.HYBRID

    @property
    def n(self) -> int:
        return int(self.low.shape[0])

    @classmethod
    def group(cls, drive: Drive) -> tuple[Any, ...]:
        """What drives of this kind must share to be stacked together (e.g. a filter order).

        Parameters
        ----------
        drive : Drive
            A drive of this kind.
        """
        h = _hybrid(drive)
        return (h.filter_order, h.form)

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> HybridBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """
        hybrids = [_hybrid(d) for d in drives]
        shapes = {(d.filter_order, d.form) for d in hybrids}
        if len(shapes) != 1:
            raise InputError("a batch of hybrids must have one filter order and form")
        order, form = shapes.pop()
        pairs = list(zip(hybrids, stages, strict=True))  # the numbers of d.resolved(p)
        return HybridBatch(np.array([resolve_height(p, d.low) for d, p in pairs]),
                           np.array([resolve_height(p, d.high) for d, p in pairs]),
                           np.array([d.cutoff(p) for d, p in pairs]), filter_order=order, form=form)

    @classmethod
    def from_axes(cls, drive: Drive, stage: Mapping[str, FloatArray],
                  axes: Mapping[str, FloatArray]) -> HybridBatch:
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
        h = _hybrid(drive)
        default_cutoff = (break_frequency_of(stage["M_x1"], stage["M_x2"], stage["C_x1"],
                                             stage["K_x1"]) if h.cutoff_hz is None
                          else np.full(stage["M_x1"].size, h.cutoff_hz))
        return HybridBatch(axes.get("low", heights_of(stage, h.low)),
                           axes.get("high", heights_of(stage, h.high)),
                           axes.get("cutoff",
                                    default_cutoff), filter_order=h.filter_order, form=h.form)

    def select(self, index: slice | NDArray[np.int64]) -> HybridBatch:
        return HybridBatch(self.low[index], self.high[index], self.cutoff_hz[index],
                           filter_order=self.filter_order, form=self.form)

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return kernel.hybrid_split(ratios_of(stage, self.low), ratios_of(stage, self.high),
                                   self.cutoff_hz, filter_order=self.filter_order, form=self.form)

    def ratio(self, stage: Mapping[str, FloatArray], s: ComplexArray) -> ComplexArray:
        """``a_r + (a_g − a_r) f_h(s)``, ``[N, F]``, from the filter polynomials.

        ``f_h = num/den`` by Horner's rule (the expanded ``(s + ω_c)^n`` is well
        conditioned on the imaginary axis: at most 2^(n/2)), not by a state-space
        solve per design and frequency; Fig. 7(c) and 7(d) are the same a(s).

        Parameters
        ----------
        stage : mapping of str to ndarray
            The designs' stage arrays, shape (N,); L_fx1, L_fx2 (m) are used.
        s : ndarray of complex, shape (F,)
            Complex frequencies, rad/s.
        """
        order, n = self.filter_order, self.n
        den = complementary_denominator(self.cutoff_hz, order)  # [n, order + 1]
        num = highpass_numerator(den, order)
        top = np.broadcast_to(num[:, :1], (n, s.size)).astype(complex)
        bottom = np.broadcast_to(den[:, :1], (n, s.size)).astype(complex)
        for k in range(1, order + 1):  # Horner, all hybrids at once
            top *= s
            top += num[:, k:k + 1]
            bottom *= s
            bottom += den[:, k:k + 1]
        a_r, a_g = ratios_of(stage, self.low)[:, None], ratios_of(stage, self.high)[:, None]
        return np.asarray(a_r + (a_g - a_r) * (top / bottom), dtype=complex)


def _hybrid(drive: Drive) -> Hybrid:
    if not isinstance(drive, Hybrid):
        raise InputError(f"a batch of hybrids cannot take the drive {drive.label}")
    return drive


@dataclass(frozen=True)
class Hybrid(Drive):
    """The CoR/CoG hybrid drive: height ``low`` below the cutoff, ``high`` above it.

    ``a(s) = a_r + (a_g − a_r) f_h(s)``, with f_h the high-pass of a
    complementary pair of order ``filter_order`` at ``cutoff_hz``. A cutoff of
    ``None`` means the break frequency of g21 of the stage it drives
    (:func:`stagedecouple.model.plant.break_frequency_hz`). ``form`` chooses the block
    diagram: ``"d"`` (Fig. 7d, one high-pass filter) or ``"c"`` (Fig. 7c, four);
    both give the same motor forces.

    Parameters
    ----------
    low : float or {"cor", "cog"}
        The virtual height below the cutoff, m above the CoR, or a point's name.
    high : float or {"cor", "cog"}
        The virtual height above the cutoff, m above the CoR, or a point's name.
    cutoff_hz : float or None
        The cutoff of the complementary pair, Hz; ``None`` for the break frequency of g21.
    form : {"d", "c"}
        The block diagram: Fig. 7(d) (one high-pass filter) or Fig. 7(c) (four).
    filter_order : int
        The order of the complementary pair, 1 to 4 (1 is the paper's).

    Examples
    --------
    >>> p = StageParameters()
    >>> d = Hybrid()                       # CoR at low, CoG at high frequency
    >>> round(d.cutoff(p), 2)
    13.44
    >>> a = d.ratio(p, [1e-3j, 1e9j])      # → a_r at DC, → a_g at high frequency
    >>> np.round(a.real, 4)
    array([0.7879, 0.2727])
    """

    _: KW_ONLY
    low: Height = "cor"
    high: Height = "cog"
    cutoff_hz: float | None = None
    form: Literal["c", "d"] = "d"
    filter_order: int = 1

    def __post_init__(self) -> None:
        if self.form not in ("c", "d"):
            raise InputError(f"hybrid form must be 'c' or 'd' (Fig. 7), got {self.form!r}")
        # a placeholder cutoff checks the order now, not at the first use
        ComplementaryFilter(1.0 if self.cutoff_hz is None else self.cutoff_hz, self.filter_order)
        _check_height("low", self.low)
        _check_height("high", self.high)

    kind: ClassVar[DriveKind] = DriveKind.HYBRID
    batch_type: ClassVar[type[DriveBatch]] = HybridBatch

    @property
    def label(self) -> str:
        cut = "" if self.cutoff_hz is None else f", {format_cutoff(self.cutoff_hz)}"
        order = "" if self.filter_order == 1 else f", order {self.filter_order}"
        form = "" if self.form == "d" else ", Fig. 7(c)"
        return f"hybrid ({format_height(self.low)}, {format_height(self.high)}{cut}{order}{form})"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "low_m": _height_value(self.low),
                "high_m": _height_value(self.high), "cutoff_hz": self.cutoff_hz,
                "order": self.filter_order, "form": self.form}

    def cutoff(self, params: StageParameters) -> float:
        """The cutoff in Hz: the given one, or the break frequency of g21.

        Parameters
        ----------
        params : StageParameters
            The stage whose break frequency of g21 (Hz) a default cutoff is.
        """
        return break_frequency_hz(params) if self.cutoff_hz is None else self.cutoff_hz

    def complementary_filter(self, params: StageParameters) -> ComplementaryFilter:
        """The complementary pair at this drive's cutoff.

        Parameters
        ----------
        params : StageParameters
            The stage whose break frequency of g21 (Hz) a default cutoff is.
        """
        return ComplementaryFilter(self.cutoff(params), self.filter_order)

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        return (
            ratio_for_height(params, resolve_height(params, self.low)),
            ratio_for_height(params, resolve_height(params, self.high)),
        )

    def split(self, params: StageParameters) -> StateSpace:
        a_r, a_g = self.constant_ratios(params)
        return kernel.hybrid_split(a_r, a_g, self.cutoff(params), filter_order=self.filter_order,
                                   form=self.form)

    def resolved(self, params: StageParameters) -> Hybrid:
        return Hybrid(
            low=resolve_height(params, self.low), high=resolve_height(params, self.high),
            cutoff_hz=self.cutoff(params), form=self.form, filter_order=self.filter_order,
        )


"""Thrust distribution (eqs. 1–2) and the drives built on it (Fig. 7).

Two x voice coil motors at heights ``L_fx1`` and ``L_fx2`` share the total
x-force ``f_x`` with the ratio ``a``:

    f_x1 = a f_x,    f_x2 = (1 − a) f_x,    L_fx = a L_fx1 + (1 − a) L_fx2,

which places a *virtual* actuation point at ``L_fx`` (eq. 2). A drive is a
rule for ``a``, possibly frequency dependent:

* :class:`FixedHeight` — a constant virtual height; ``"cor"`` (L_fx = 0,
  Fig. 7a) and ``"cog"`` (L_fx = L_g2, Fig. 7b) are its named cases;
* :class:`Hybrid` — the paper's CoR/CoG hybrid,
  ``a(s) = a_r + (a_g − a_r) f_h(s)`` with a complementary high-pass f_h,
  realized either as Fig. 7(c) (four high-pass filters) or Fig. 7(d) (one).

Each drive gives its ratio a(s) for frequency responses and a state-space
realization of the force split ``f_x* → (f_x1*, f_x2*)`` for closed loops.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import finite, integer, positive
from stagedecouple._typing import ComplexArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.filters import MAX_ORDER, ComplementaryFilter
from stagedecouple.drive.split import SPLIT_INPUTS, SPLIT_OUTPUTS
from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz

Height = float | Literal["cor", "cog"]
"""A virtual actuation height in metres above the CoR, or the name of one of the two points."""

__all__ = [
    "DRIVE_NAMES",
    "SPLIT_INPUTS",
    "SPLIT_OUTPUTS",
    "Drive",
    "DriveKind",
    "ExactDecoupling",
    "FixedHeight",
    "Height",
    "Hybrid",
    "design_label",
    "drive_from_dict",
    "format_cutoff",
    "format_height",
    "height_for_ratio",
    "parse_drive",
    "ratio_for_height",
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
    return float(kernel.ratio_for_height(height, params.L_fx1, params.L_fx2))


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
    return float(kernel.height_for_ratio(ratio, params.L_fx1, params.L_fx2))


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
        return kernel.hybrid_split(a_r, a_g, self.cutoff(params), self.filter_order, self.form)

    def resolved(self, params: StageParameters) -> Hybrid:
        return Hybrid(
            low=resolve_height(params, self.low), high=resolve_height(params, self.high),
            cutoff_hz=self.cutoff(params), form=self.form, filter_order=self.filter_order,
        )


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


def design_label(drive: Drive, params: StageParameters) -> str:
    """The one label of a design on a stage: tables, figures, the CLI, JSON and the explorer.

    A fixed height keeps its own label (``CoR``, ``CoG``, ``L_fx = -33.0 mm``); a hybrid
    is labelled as resolved on ``params`` (heights in mm, the cutoff in Hz, the break
    frequency's value when none was given), so the hybrid of the paper's rule is
    ``hybrid (0.0 mm, -51.0 mm, 13.44 Hz)`` on Table I wherever it appears, whether it
    was named ``hybrid`` (CoR, CoG, the break frequency) or given by its numbers.

    Parameters
    ----------
    drive : Drive
        The drive.
    params : StageParameters
        The stage it drives (its L_g2 in m and break frequency in Hz fill a hybrid's
        defaults).

    Examples
    --------
    >>> p = StageParameters()
    >>> design_label(Hybrid(), p), design_label(Hybrid(0.0, -0.051), p)
    ('hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)')
    >>> design_label(FixedHeight("cor"), p), design_label(FixedHeight(-0.033), p)
    ('CoR', 'L_fx = -33.0 mm')
    """
    if isinstance(drive, Hybrid):
        return drive.resolved(params).label
    return drive.label


DRIVE_NAMES = ("cor", "cog", "hybrid", "exact")
"""What ``--drive`` takes (or a fixed height with ``--lfx``)."""

_KEYS = {DriveKind.FIXED: {"kind", "lfx_m"},
         DriveKind.HYBRID: {"kind", "low_m", "high_m", "cutoff_hz", "order", "form"},
         DriveKind.EXACT: {"kind"}}


def parse_drive(
    name: str | None = None,
    *,
    lfx: float | None = None,
    low: Height | None = None,
    high: Height | None = None,
    cutoff_hz: float | None = None,
    filter_order: int | None = None,
    form: str | None = None,
    options: Mapping[str, str] | None = None,
) -> Drive:
    """The drive a user names: ``"cor"``, ``"cog"``, ``"hybrid"``, ``"exact"``, or a height ``lfx``.

    The one parser of every command and of sweeps. A hybrid takes ``low``
    (default the CoR), ``high`` (default the CoG), ``cutoff_hz`` (default the
    break frequency of g21), ``filter_order`` (1) and ``form`` (``"d"``); the
    others refuse them, naming the option as the user typed it.

    Parameters
    ----------
    name : str, optional
        ``cor``, ``cog``, ``hybrid`` or ``exact`` (any case).
    lfx : float, optional
        A fixed virtual height in m, instead of ``name``.
    low, high : float or {"cor", "cog"}, optional
        The hybrid's low- and high-frequency heights, m.
    cutoff_hz : float, optional
        The hybrid's cutoff, Hz.
    filter_order : int, optional
        The order of the complementary pair, 1 to 4.
    form : {"d", "c"}, optional
        The block diagram of Fig. 7.
    options : mapping, optional
        The option names to use in messages, e.g. ``{"lfx": "--lfx"}``; by
        default the parameter names.

    Examples
    --------
    >>> parse_drive("hybrid", cutoff_hz=16.0).label
    'hybrid (CoR, CoG, 16.00 Hz)'
    >>> parse_drive(lfx=-0.033).to_dict()
    {'kind': 'fixed', 'lfx_m': -0.033}
    >>> parse_drive("cor", cutoff_hz=16.0)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: cutoff_hz applies to a hybrid drive only
    """
    names = {"name": "drive", "lfx": "lfx", "low": "low", "high": "high",
             "cutoff_hz": "cutoff_hz", "filter_order": "filter_order", "form": "form",
             **(options or {})}
    if (name is None) == (lfx is None):
        raise InputError(f"give exactly one of {names['name']} ({', '.join(DRIVE_NAMES)}) "
                         f"and {names['lfx']}")
    key = "fixed" if lfx is not None else str(name).lower()
    if key not in (*DRIVE_NAMES, "fixed"):
        raise InputError(f"{names['name']}: unknown drive {name!r}; choose "
                         f"{', '.join(DRIVE_NAMES)} (or give {names['lfx']})")
    hybrid_only = {"low": low, "high": high, "cutoff_hz": cutoff_hz,
                   "filter_order": filter_order, "form": form}
    if key != "hybrid":
        for option, value in hybrid_only.items():
            if value is not None:
                raise InputError(f"{names[option]} applies to a hybrid drive only")
    if key == "fixed":
        return FixedHeight(finite(names["lfx"], lfx))
    if key in ("cor", "cog"):
        return FixedHeight("cor" if key == "cor" else "cog")
    if key == "exact":
        return ExactDecoupling()
    if form is not None and form not in ("c", "d"):
        raise InputError(f"{names['form']} must be 'c' or 'd' (Fig. 7), got {form!r}")
    checked = {h: v if v in (None, "cor", "cog") else finite(names[h], v)
               for h, v in (("low", low), ("high", high))}
    return Hybrid(
        low="cor" if checked["low"] is None else checked["low"],
        high="cog" if checked["high"] is None else checked["high"],
        cutoff_hz=None if cutoff_hz is None else positive(names["cutoff_hz"], cutoff_hz),
        form="c" if form == "c" else "d",
        filter_order=1 if filter_order is None else integer(
            names["filter_order"], filter_order, low=1, high=MAX_ORDER),
    )


def drive_from_dict(data: Mapping[str, Any], where: str = "drive") -> Drive:
    """The drive of its one JSON/TOML form (:meth:`Drive.to_dict`); errors name ``where`` and key.

    Parameters
    ----------
    data : mapping
        ``{"kind": "fixed", "lfx_m": …}``, ``{"kind": "hybrid", "low_m": …,
        "high_m": …, "cutoff_hz": …, "order": …, "form": …}`` (all but ``kind``
        optional) or ``{"kind": "exact"}``.
    where : str
        The file and table, for messages (e.g. ``"tuned.toml: [drive]"``).

    Examples
    --------
    >>> d = drive_from_dict({"kind": "hybrid", "low_m": 0.0, "high_m": -0.051, "cutoff_hz": 13.44})
    >>> d.label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    >>> drive_from_dict(d.to_dict()) == d
    True
    """
    try:
        kind = DriveKind(str(data.get("kind")))
    except ValueError:
        raise InputError(f"{where}: kind must be one of fixed, hybrid, exact, "
                         f"got {data.get('kind')!r}") from None
    unknown = sorted(set(data) - _KEYS[kind])
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} for a {kind.value} drive")
    try:
        if kind is DriveKind.FIXED:
            if "lfx_m" not in data:
                raise InputError("missing key 'lfx_m'")
            h = data["lfx_m"]
            return FixedHeight(h if h in ("cor", "cog") else finite("lfx_m", h))
        if kind is DriveKind.EXACT:
            return ExactDecoupling()
        return parse_drive("hybrid", low=data.get("low_m"), high=data.get("high_m"),
                           cutoff_hz=data.get("cutoff_hz"), filter_order=data.get("order"),
                           form=data.get("form"),
                           options={"low": "low_m", "high": "high_m", "filter_order": "order"})
    except InputError as err:
        raise InputError(f"{where}: {err}") from None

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

* :class:`ExactDecoupling` — the exact decoupling of g21 on a stage model.

Each drive gives its ratio a(s) for frequency responses and a state-space
realization of the force split ``f_x* → (f_x1*, f_x2*)`` for closed loops.

This module is the vocabulary's front door: the user's names (:func:`parse_drive`),
the JSON/TOML form (:func:`drive_from_dict`) and the labels. Each kind lives in a
module of its own, its one-design and its batch face together
(:mod:`~stagedecouple.drive.fixed`, :mod:`~stagedecouple.drive.hybrid`,
:mod:`~stagedecouple.drive.exact`, on :mod:`~stagedecouple.drive.base`); their names
are re-exported here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stagedecouple._checks import finite, integer, positive
from stagedecouple.drive.base import (
    Drive,
    DriveBatch,
    DriveKind,
    Height,
    RepeatedStage,
    format_cutoff,
    format_height,
    height_for_ratio,
    heights_of,
    ratio_for_height,
    ratios_of,
    resolve_height,
)
from stagedecouple.drive.exact import ExactBatch, ExactDecoupling
from stagedecouple.drive.filters import MAX_ORDER
from stagedecouple.drive.fixed import FixedBatch, FixedHeight
from stagedecouple.drive.hybrid import Hybrid, HybridBatch
from stagedecouple.drive.split import SPLIT_INPUTS, SPLIT_OUTPUTS
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters

__all__ = [
    "DRIVE_AXES",
    "DRIVE_NAMES",
    "SPLIT_INPUTS",
    "SPLIT_OUTPUTS",
    "Drive",
    "DriveBatch",
    "DriveKind",
    "ExactBatch",
    "ExactDecoupling",
    "FixedBatch",
    "FixedHeight",
    "Height",
    "Hybrid",
    "HybridBatch",
    "RepeatedStage",
    "design_label",
    "drive_from_dict",
    "format_cutoff",
    "format_height",
    "height_for_ratio",
    "heights_of",
    "parse_drive",
    "ratio_for_height",
    "ratios_of",
    "resolve_height",
]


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
    >>> design_label(Hybrid(), p), design_label(Hybrid(low=0.0, high=-0.051), p)
    ('hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)')
    >>> design_label(FixedHeight("cor"), p), design_label(FixedHeight(-0.033), p)
    ('CoR', 'L_fx = -33.0 mm')
    """
    if isinstance(drive, Hybrid):
        return drive.resolved(params).label
    return drive.label


DRIVE_NAMES = ("cor", "cog", "hybrid", "exact")
"""What ``--drive`` takes (or a fixed height with ``--lfx``)."""

DRIVE_AXES = tuple(sorted(FixedBatch.sweep_axes | HybridBatch.sweep_axes | ExactBatch.sweep_axes))
"""The sweep axes that set a drive's numbers (each kind's ``batch_type.sweep_axes``)."""

_KEYS = {DriveKind.FIXED: {"kind", "lfx_m"},
         DriveKind.HYBRID: {"kind", "low_m", "high_m", "cutoff_hz", "order", "form"},
         DriveKind.EXACT: {"kind"}}


def parse_drive(
    *,
    name: str | None = None,
    height: float | None = None,
    low: Height | None = None,
    high: Height | None = None,
    cutoff_hz: float | None = None,
    filter_order: int | None = None,
    form: str | None = None,
    options: Mapping[str, str] | None = None,
) -> Drive:
    """The drive a user names: ``"cor"``, ``"cog"``, ``"hybrid"``, ``"exact"``, or a ``height``.

    The one parser of every command and of sweeps. A hybrid takes ``low``
    (default the CoR), ``high`` (default the CoG), ``cutoff_hz`` (default the
    break frequency of g21), ``filter_order`` (1) and ``form`` (``"d"``); the
    others refuse them, naming the option as the user typed it.

    Parameters
    ----------
    name : str, optional
        ``cor``, ``cog``, ``hybrid`` or ``exact`` (any case).
    height : float, optional
        A fixed virtual height in m (``FixedHeight.height``; ``--lfx`` of the command line),
        instead of ``name``.
    low, high : float or {"cor", "cog"}, optional
        The hybrid's low- and high-frequency heights, m.
    cutoff_hz : float, optional
        The hybrid's cutoff, Hz.
    filter_order : int, optional
        The order of the complementary pair, 1 to 4.
    form : {"d", "c"}, optional
        The block diagram of Fig. 7.
    options : mapping, optional
        The option names to use in messages, e.g. ``{"height": "--lfx"}``; by
        default the parameter names.

    Examples
    --------
    >>> parse_drive(name="hybrid", cutoff_hz=16.0).label
    'hybrid (CoR, CoG, 16.00 Hz)'
    >>> parse_drive(height=-0.033).to_dict()
    {'kind': 'fixed', 'lfx_m': -0.033}
    >>> parse_drive(name="cor", cutoff_hz=16.0)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: cutoff_hz applies to a hybrid drive only
    """
    names = {"name": "drive", "height": "height", "low": "low", "high": "high",
             "cutoff_hz": "cutoff_hz", "filter_order": "filter_order", "form": "form",
             **(options or {})}
    if (name is None) == (height is None):
        raise InputError(f"give exactly one of {names['name']} ({', '.join(DRIVE_NAMES)}) "
                         f"and {names['height']}")
    key = "fixed" if height is not None else str(name).lower()
    if key not in (*DRIVE_NAMES, "fixed"):
        raise InputError(f"{names['name']}: unknown drive {name!r}; choose "
                         f"{', '.join(DRIVE_NAMES)} (or give {names['height']})")
    hybrid_only = {"low": low, "high": high, "cutoff_hz": cutoff_hz,
                   "filter_order": filter_order, "form": form}
    if key != "hybrid":
        for option, value in hybrid_only.items():
            if value is not None:
                raise InputError(f"{names[option]} applies to a hybrid drive only")
    if key == "fixed":
        return FixedHeight(finite(names["height"], height))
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
        return parse_drive(name="hybrid", low=data.get("low_m"), high=data.get("high_m"),
                           cutoff_hz=data.get("cutoff_hz"), filter_order=data.get("order"),
                           form=data.get("form"),
                           options={"low": "low_m", "high": "high_m", "filter_order": "order"})
    except InputError as err:
        raise InputError(f"{where}: {err}") from None

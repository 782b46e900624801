"""Validation of user values, written once: every front end refuses the same values alike.

Each check takes the name the user knows the value by (a parameter of the
Python API, or the CLI option, e.g. ``"--pole-hz"``) and the value, and either
returns it as a plain Python number or raises
:class:`~stagedecouple.errors.InputError` with one sentence naming it:

>>> positive("pole_hz", 20)
20.0
>>> positive("--pole-hz", -5.0)
Traceback (most recent call last):
...
stagedecouple.errors.InputError: --pole-hz must be a positive, finite number, got -5.0
"""

from __future__ import annotations

import math
import operator
import re
from typing import Any

from stagedecouple.errors import InputError

__all__ = [
    "HEIGHT_LIMIT_M",
    "MEMORY_BUDGET_BYTES",
    "RAD_PER_S_TOLERANCE",
    "count",
    "finite",
    "height_doubt",
    "height_unit",
    "integer",
    "memory",
    "non_negative",
    "positive",
    "quantity",
    "rad_per_s_doubt",
]

MEMORY_BUDGET_BYTES = 4 * 1024**3
"""The largest working set one computation may ask for (4 GiB); above it a run is refused."""

_LARGEST = 1e150
"""Magnitudes above this are refused even when finite: squared or multiplied they overflow."""


def _number(name: str, value: Any) -> float:
    import numpy as np  # here: --help and --version start without numpy

    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise InputError(f"{name} is too large, got a number of {len(str(value))} digits") from None


def finite(name: str, value: Any, *, largest: float = _LARGEST) -> float:
    """A finite number of sane magnitude (|x| <= 1e150), as a float.

    Parameters
    ----------
    name : str
        What the user calls the value (parameter or option).
    value : float
        The value.
    largest : float
        The largest magnitude accepted.

    Examples
    --------
    >>> finite("L_fx", -0.033)
    -0.033
    """
    x = _number(name, value)
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    if abs(x) > largest:
        raise InputError(f"{name} must be at most {largest:g} in magnitude, got {value!r}")
    return x


def positive(name: str, value: Any, *, largest: float = _LARGEST, smallest: float = 0.0) -> float:
    """A positive, finite number.

    Parameters
    ----------
    name : str
        What the user calls the value.
    value : float
        The value.
    largest : float
        The largest value accepted.
    smallest : float
        The smallest value accepted (0: any positive number).

    Examples
    --------
    >>> positive("cutoff_hz", 13.44)
    13.44
    """
    x = _number(name, value)
    if not (math.isfinite(x) and x > 0.0):
        raise InputError(f"{name} must be a positive, finite number, got {value!r}")
    if x > largest:
        raise InputError(f"{name} must be at most {largest:g}, got {value!r}")
    if x < smallest:
        raise InputError(f"{name} must be at least {smallest:g}, got {value!r}")
    return x


def non_negative(name: str, value: Any, *, largest: float = _LARGEST) -> float:
    """A finite number >= 0.

    Parameters
    ----------
    name : str
        What the user calls the value.
    value : float
        The value.
    largest : float
        The largest value accepted.

    Examples
    --------
    >>> non_negative("C_y", 0)
    0.0
    """
    x = _number(name, value)
    if not (math.isfinite(x) and x >= 0.0):
        raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
    if x > largest:
        raise InputError(f"{name} must be at most {largest:g}, got {value!r}")
    return x


def integer(name: str, value: Any, *, low: int, high: int) -> int:
    """An integer in ``[low, high]`` (booleans and floats refused).

    Parameters
    ----------
    name : str
        What the user calls the value.
    value : int
        The value.
    low, high : int
        The inclusive bounds.

    Examples
    --------
    >>> integer("filter_order", 2, low=1, high=4)
    2
    """
    if isinstance(value, bool):
        raise InputError(f"{name} must be an integer, got {value!r}")
    try:
        n = operator.index(value)
    except TypeError:
        raise InputError(f"{name} must be an integer, got {value!r}") from None
    if not low <= n <= high:
        shown = str(n) if len(str(n)) <= 30 else f"a number of {len(str(n))} digits"
        raise InputError(f"{name} must be an integer from {low} to {high}, got {shown}")
    return n


def count(name: str, value: Any, *, high: int, low: int = 1) -> int:
    """A count of things (samples, periods, designs): an integer from ``low`` (1) to ``high``.

    Parameters
    ----------
    name : str
        What the user calls the value.
    value : int
        The value.
    high : int
        The largest count accepted.
    low : int
        The smallest count accepted.

    Examples
    --------
    >>> count("samples", 200, high=10**6)
    200
    """
    return integer(name, value, low=low, high=high)


def memory(what: str, n_bytes: float, *, budget: float = MEMORY_BUDGET_BYTES) -> None:
    """Refuse a computation whose working set would exceed ``budget`` bytes, with the estimate.

    Parameters
    ----------
    what : str
        The computation and the values that size it, for the message.
    n_bytes : float
        The estimated working set, bytes.
    budget : float
        The limit, bytes.

    Examples
    --------
    >>> memory("a step test", 1e6)
    >>> memory("a step test of --duration 1e5", 5.6e10)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: a step test of --duration 1e5 would need about 52.2 GiB \
of memory, more than the limit of 4.0 GiB
    """
    if not n_bytes <= budget:
        raise InputError(f"{what} would need about {n_bytes / 1024**3:.1f} GiB of memory, "
                         f"more than the limit of {budget / 1024**3:.1f} GiB")


HEIGHT_LIMIT_M = 1.0
"""A height (above or below the CoR) beyond this is never meant: it is refused, naming the unit
that fits (a stage is centimetres tall; its heights are millimetres to decimetres)."""

RAD_PER_S_TOLERANCE = 0.02
"""A frequency ``f`` in Hz whose ``f / 2π`` lies within this relative distance (2 %) of a
frequency the stage makes plausible is taken as possibly typed in rad/s (a warning)."""

_NUMBER = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)\s*")
_PREFIXES = {"": 1.0, "k": 1e3, "c": 1e-2, "m": 1e-3, "u": 1e-6, "µ": 1e-6, "μ": 1e-6,
             "n": 1e-9}
"""The SI prefixes a length takes (km to nm)."""
_FREQUENCY_PREFIXES = {"": 1.0, "k": 1e3, "K": 1e3, "M": 1e6, "G": 1e9, "m": 1e-3}
"""The SI prefixes a frequency takes (mHz to GHz; ``M`` is mega, ``m`` milli)."""
_UNIT_NAMES = {"m": "metres", "Hz": "Hz"}


def _factor(unit: str, dimension: str) -> float | None:
    """What one ``unit`` is in ``dimension``'s SI unit (m or Hz); None: another dimension."""
    if dimension == "m":
        if unit.endswith("m") and unit[:-1] in _PREFIXES:
            return _PREFIXES[unit[:-1]]
        return None
    if unit.lower() in ("rad/s", "rad/sec"):
        return 1.0 / (2.0 * math.pi)
    if unit.lower().endswith("hz") and unit[:-2] in _FREQUENCY_PREFIXES:
        return _FREQUENCY_PREFIXES[unit[:-2]]
    return None


def quantity(name: str, value: Any, unit: str) -> float:
    """A number as a person types it, with or without a unit, in ``unit`` (``"m"`` or ``"Hz"``).

    A bare number is in ``unit``; a number followed by a unit of the same dimension is
    converted: lengths in km, m, cm, mm, um (µm) or nm; frequencies in mHz, Hz, kHz, MHz, GHz
    or rad/s. A unit of another dimension, or none known, is refused naming the option.
    The value is not checked further (see :func:`finite`, :func:`positive`).

    Parameters
    ----------
    name : str
        What the user calls the value (the option).
    value : str or float
        The value as typed (a number passes through).
    unit : str
        The unit the value is wanted in: ``"m"`` or ``"Hz"``.

    Examples
    --------
    >>> quantity("--lfx", "-51mm", "m")
    -0.051
    >>> quantity("--sample-rate", "10kHz", "Hz")
    10000.0
    >>> round(quantity("--cutoff", "84.4rad/s", "Hz"), 3)
    13.433
    >>> quantity("--cutoff", "5mm", "Hz")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: --cutoff 5mm: a frequency, in Hz (e.g. 5 or 5Hz; \
kHz and rad/s are converted), not a length
    """
    if not isinstance(value, str):
        return _number(name, value)
    try:
        return float(value)
    except ValueError:
        pass
    wanted = _UNIT_NAMES[unit]
    match = _NUMBER.fullmatch(value)
    if match is None:
        raise InputError(f"{name} must be a number in {wanted}, got {value!r}")
    number, typed = float(match[1]), match[2]
    factor = _factor(typed, unit)
    if factor is not None:
        return number * factor
    example = f"e.g. {match[1]} or {match[1]}{unit}"
    if unit == "Hz":
        other = " not a length" if _factor(typed, "m") is not None else f" not {typed!r}"
        raise InputError(f"{name} {value}: a frequency, in Hz ({example}; kHz and rad/s are "
                         f"converted),{other}")
    other = " not a frequency" if _factor(typed, "Hz") is not None else f" not {typed!r}"
    raise InputError(f"{name} {value}: a length, in metres ({example}; mm, um, cm are "
                     f"converted),{other}")


def height_doubt(value_m: float) -> str | None:
    """For a height beyond :data:`HEIGHT_LIMIT_M` of the CoR, the unit that fits it; else None.

    The smallest of mm, µm, nm that brings the value within ±1 m, as
    ``"is it in mm? -0.051 m"`` (a value beyond ±10⁹ m, or not finite: ``None``
    as well, since no unit explains it; the caller refuses it anyway).

    Parameters
    ----------
    value_m : float
        The height as read, taken as metres.

    Examples
    --------
    >>> height_doubt(-51.0)
    'is it in mm? -0.051 m'
    >>> height_doubt(-0.051) is None
    True
    """
    unit = height_unit(value_m)
    return None if unit is None else f"is it in {unit[0]}? {value_m * unit[1]:g} m"


def height_unit(value_m: float) -> tuple[str, float] | None:
    """The unit :func:`height_doubt` names for ``value_m``, and its size in m; or None.

    Parameters
    ----------
    value_m : float
        The height as read, taken as metres.

    Examples
    --------
    >>> height_unit(51000.0)
    ('µm', 1e-06)
    """
    if not (math.isfinite(value_m) and abs(value_m) > HEIGHT_LIMIT_M):
        return None
    for unit, factor in (("mm", 1e-3), ("µm", 1e-6), ("nm", 1e-9)):
        if abs(value_m * factor) <= HEIGHT_LIMIT_M:
            return unit, factor
    return None


def rad_per_s_doubt(value_hz: float, plausible_hz: Any) -> float | None:
    """The frequency ``value_hz / 2π`` when it lies within :data:`RAD_PER_S_TOLERANCE` (2 %) of
    one of ``plausible_hz``: the value was likely typed in rad/s. Else None.

    Parameters
    ----------
    value_hz : float
        The frequency as given, Hz.
    plausible_hz : iterable of float
        Frequencies the value would plausibly be in Hz (a stage's break frequency, the
        default pole frequency).

    Examples
    --------
    >>> round(rad_per_s_doubt(84.4, [13.437, 20.0]), 2)
    13.43
    >>> rad_per_s_doubt(13.4, [13.437, 20.0]) is None
    True
    """
    hz = value_hz / (2.0 * math.pi)
    for reference in plausible_hz:
        if reference > 0.0 and abs(hz - reference) <= RAD_PER_S_TOLERANCE * reference:
            return hz
    return None

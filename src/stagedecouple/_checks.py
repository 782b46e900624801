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
from typing import Any

from stagedecouple.errors import InputError

__all__ = [
    "MEMORY_BUDGET_BYTES",
    "count",
    "finite",
    "integer",
    "memory",
    "non_negative",
    "positive",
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

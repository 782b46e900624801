"""Design files: a stage file that also carries the drive and the loop it was tuned for.

A design file is a stage file (``[stage]``, :func:`~stagedecouple.model.parameters.load_stage`)
with two optional tables, so what ``tune`` writes, ``step`` runs::

    [stage]
    M_x1 = 0.077
    ...
    [drive]                  # the one form of a drive (Drive.to_dict)
    kind = "hybrid"
    low_m = 0.0
    high_m = -0.051
    cutoff_hz = 13.44
    order = 1
    form = "d"
    [loop]
    pole_hz = 20.0
    sample_rate_hz = 10000.0 # or: continuous = true
    nominal_model = "suspended"
    delay_samples = 1        # computation delay of the sampled loop; 0 when absent
    [limits]                 # the real-time target's actuators (``export``); each optional
    force_max_n = 40.0       # |f_x1|, |f_x2| of each x motor at most this, N
    torque_max_nm = 2.0      # |tau_y| at most this, N m

Every key is checked where it enters, and an error names the file, the table and the key.
Options on the command line override the file.
"""

from __future__ import annotations

import os
from dataclasses import KW_ONLY, dataclass
from typing import Any

import tomli_w

from stagedecouple._checks import positive
from stagedecouple.drive.drives import Drive, drive_from_dict
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import write_text_atomic
from stagedecouple.loop.settings import LoopSettings, delay_samples
from stagedecouple.model.parameters import StageParameters, read_stage_tables

__all__ = ["Design", "Limits", "LoopSettings", "load_design", "save_design"]

_LOOP_KEYS = ("pole_hz", "sample_rate_hz", "continuous", "nominal_model", "delay_samples")
_LIMIT_KEYS = ("force_max_n", "torque_max_nm")
_LARGEST_LIMIT = 1e30
"""A limit above this would not be a number in a single-precision build of the exported code."""


@dataclass(frozen=True)
class Limits:
    """The actuator limits of the real-time target: the ``[limits]`` table (``export``).

    Parameters
    ----------
    force_max_n : float or None
        The largest force of each x motor, ``|f_x1|, |f_x2| <= force_max_n``, N;
        ``None`` for no limit.
    torque_max_nm : float or None
        The largest torque of the τ_y actuator, N·m; ``None`` for no limit.
    """

    _: KW_ONLY
    force_max_n: float | None = None
    torque_max_nm: float | None = None

    def __post_init__(self) -> None:
        for name in _LIMIT_KEYS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, positive(name, value, largest=_LARGEST_LIMIT))

    def to_dict(self) -> dict[str, Any]:
        """The ``[limits]`` table: the limits that are set.

        Examples
        --------
        >>> Limits(force_max_n=40).to_dict()
        {'force_max_n': 40.0}
        """
        return {name: getattr(self, name) for name in _LIMIT_KEYS
                if getattr(self, name) is not None}


@dataclass(frozen=True)
class Design:
    """A stage, and the drive and loop settings a design file gives for it (or None).

    Parameters
    ----------
    stage : StageParameters
        The stage model.
    drive : Drive or None
        The ``[drive]`` table, if the file has one.
    loop : LoopSettings or None
        The ``[loop]`` table, if the file has one.
    limits : Limits or None
        The ``[limits]`` table, if the file has one.
    """

    stage: StageParameters
    _: KW_ONLY
    drive: Drive | None = None
    loop: LoopSettings | None = None
    limits: Limits | None = None


def _loop(table: Any, where: str) -> LoopSettings:
    if not isinstance(table, dict):
        raise InputError(f"{where}: 'loop' must be a table [loop]")
    unknown = sorted(set(table) - set(_LOOP_KEYS))
    if unknown:
        raise InputError(f"{where}: [loop] unknown key {unknown[0]!r}; "
                         f"choose from {', '.join(_LOOP_KEYS)}")
    continuous = table.get("continuous", False)
    if not isinstance(continuous, bool):
        raise InputError(f"{where}: [loop] continuous must be true or false, got {continuous!r}")
    if continuous and "sample_rate_hz" in table:
        raise InputError(f"{where}: [loop] give sample_rate_hz or continuous = true, not both")
    defaults = LoopSettings()
    try:
        delay = delay_samples(table.get("delay_samples", defaults.delay_samples))
    except InputError as err:
        raise InputError(f"{where}: [loop] {err}") from None
    if continuous and delay:
        raise InputError(f"{where}: [loop] delay_samples needs a sampled loop, not "
                         f"continuous = true")
    try:
        return LoopSettings(
            pole_hz=table.get("pole_hz", defaults.pole_hz),
            sample_rate_hz=None if continuous else table.get("sample_rate_hz",
                                                             defaults.sample_rate_hz),
            nominal_model=table.get("nominal_model", defaults.nominal_model),
            delay_samples=delay,
        )
    except InputError as err:
        raise InputError(f"{where}: [loop] {err}") from None


def _limits(table: Any, where: str) -> Limits:
    if not isinstance(table, dict):
        raise InputError(f"{where}: 'limits' must be a table [limits]")
    unknown = sorted(set(table) - set(_LIMIT_KEYS))
    if unknown:
        raise InputError(f"{where}: [limits] unknown key {unknown[0]!r}; "
                         f"choose from {', '.join(_LIMIT_KEYS)}")
    try:
        return Limits(**table)
    except InputError as err:
        raise InputError(f"{where}: [limits] {err}") from None


def load_design(path: str | os.PathLike[str], *, force_units: bool = False) -> Design:
    """Read a design file: ``[stage]``, and ``[drive]``, ``[loop]``, ``[limits]`` where present.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.
    force_units : bool
        Read heights beyond ±1 m as they are (as
        :func:`~stagedecouple.model.parameters.load_stage`).

    Raises
    ------
    InputError
        As :func:`~stagedecouple.model.parameters.load_stage`, and for a bad
        ``[drive]``, ``[loop]`` or ``[limits]`` key; the message names the file and key.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from stagedecouple.drive.drives import Hybrid
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "tuned.toml"
    ...     _ = save_design(StageParameters(), f, drive=Hybrid(cutoff_hz=12.0), loop=LoopSettings())
    ...     load_design(f).drive
    Hybrid(low='cor', high='cog', cutoff_hz=12.0, form='d', filter_order=1)
    """
    where = os.fspath(path)
    stage, tables = read_stage_tables(path, extra=("drive", "loop", "limits"),
                                      force_units=force_units)
    drive = None
    if "drive" in tables:
        if not isinstance(tables["drive"], dict):
            raise InputError(f"{where}: 'drive' must be a table [drive]")
        drive = drive_from_dict(tables["drive"], f"{where}: [drive]")
    loop = _loop(tables["loop"], where) if "loop" in tables else None
    limits = _limits(tables["limits"], where) if "limits" in tables else None
    return Design(stage, drive=drive, loop=loop, limits=limits)


def save_design(
    params: StageParameters,
    path: str | os.PathLike[str],
    *,
    drive: Drive | None = None,
    loop: LoopSettings | None = None,
    limits: Limits | None = None,
) -> os.PathLike[str]:
    """Write a design file atomically: the stage, and the drive and loop if given.

    Parameters
    ----------
    params : StageParameters
        The stage (first, as in :func:`~stagedecouple.model.parameters.save_stage`).
    path : str or os.PathLike
        The file to write.
    drive : Drive, optional
        The drive, written in its one form (resolve it first to write numbers).
    loop : LoopSettings, optional
        The loop settings.
    limits : Limits, optional
        The actuator limits of the target (a ``[limits]`` table when any is set).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = save_design(StageParameters(), pathlib.Path(d) / "s.toml")
    ...     f.read_text().splitlines()[0]
    '[stage]'
    """
    data: dict[str, Any] = {"stage": params.to_dict()}
    if drive is not None:
        data["drive"] = {k: v for k, v in drive.to_dict().items() if v is not None}
    if loop is not None:
        data["loop"] = loop.to_dict()
    if limits is not None and limits.to_dict():
        data["limits"] = limits.to_dict()
    return write_text_atomic(path, tomli_w.dumps(data))

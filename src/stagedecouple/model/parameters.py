"""Stage parameters (Table I of the paper), payloads, and stage files in TOML.

All values are SI: kg, N/(m/s), N/m, kg·m², N·m/(rad/s), N·m/rad, m, m/s².
Heights are measured upward from the center of rotation (CoR) set by the air
gyro, with the signs of Fig. 5: the paper's CoG sits *below* the CoR, so
``L_g2 = -0.051``.

The paper does not state the heights of the two x voice coil motors. We take
``L_fx1 = +0.021 m`` and ``L_fx2 = -0.078 m``: the two ends of the Fig. 6 sweep,
so that every virtual height of the paper is reachable with a ratio ``a`` in
[0, 1].
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.io.inputs import MIB, read_toml_file

STANDARD_GRAVITY = 9.80665
"""m/s², the default ``g``."""

STAGE_FILE_LIMIT = MIB
"""The largest stage file :func:`load_stage` reads, bytes (1 MiB; one is about 300 bytes)."""

_POSITIVE = ("M_x1", "K_x1", "M_x2", "J_y", "K_y")
_NON_NEGATIVE = ("C_x1", "C_y")


@dataclass(frozen=True, kw_only=True)
class StageParameters:
    """The x / θ_y model of the fine stage (Fig. 5, Table I), in SI units.

    Parameters
    ----------
    M_x1 : float
        Mass of the planar air bearing and the air gyro, kg.
    C_x1 : float
        Viscous damping of the x_g1 motion, N/(m/s).
    K_x1 : float
        Stiffness of the x_g1 motion, N/m.
    M_x2 : float
        Mass of the fine stage, kg.
    J_y : float
        Pitch moment of inertia of the fine stage about its own CoG, kg·m².
    C_y : float
        Viscous damping of the θ_y motion, N·m/(rad/s).
    K_y : float
        Stiffness of the θ_y motion, N·m/rad (before the gravity term).
    L_m : float
        Height of the x measurement point above the CoR, m.
    L_g2 : float
        Height of the fine stage's CoG above the CoR, m.
    L_fx1, L_fx2 : float
        Heights of the two x voice coil motors above the CoR, m (not given in
        the paper; see the module docstring).
    g : float
        Gravitational acceleration, m/s².

    Raises
    ------
    InputError
        A value that is not finite, a mass, inertia or stiffness that is not
        positive, a negative damping, two motors at one height, or a pitch that
        is statically unstable (``K_y - M_x2 g L_g2 <= 0``).

    Examples
    --------
    >>> p = StageParameters()
    >>> p.M_x2, p.L_g2
    (5.3, -0.051)
    >>> round(p.pitch_stiffness, 2)
    1202.65
    >>> StageParameters(M_x2=-1.0)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: M_x2 must be positive, got -1.0
    """

    M_x1: float = 0.077
    C_x1: float = 430.0
    K_x1: float = 11000.0
    M_x2: float = 5.3
    J_y: float = 0.10
    C_y: float = 1.6
    K_y: float = 1200.0
    L_m: float = -0.028
    L_g2: float = -0.051
    L_fx1: float = 0.021
    L_fx2: float = -0.078
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for name in _NAMES:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for holds, message in _rules(self.__dict__):
            if not holds:
                raise InputError(message())

    @property
    def pitch_stiffness(self) -> float:
        """Net pitch stiffness ``K_y - M_x2 g L_g2`` in N·m/rad, gravity included."""
        return self.K_y - self.M_x2 * self.g * self.L_g2

    @property
    def total_mass(self) -> float:
        """Mass moved in x, ``M_x1 + M_x2``, kg."""
        return self.M_x1 + self.M_x2

    def replace(self, **changes: float) -> StageParameters:
        """A copy with some values changed (validated again).

        Parameters
        ----------
        **changes : float
            New values by field name (Table I names, SI units, as in the class
            docstring); the others are kept.

        Examples
        --------
        >>> StageParameters().replace(L_g2=-0.04).L_g2
        -0.04
        """
        unknown = sorted(set(changes) - set(_NAMES))
        if unknown:
            raise InputError(f"unknown stage parameter {unknown[0]!r}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """The parameters as a plain ``{name: value}`` dictionary (for JSON and TOML)."""
        return {name: getattr(self, name) for name in _NAMES}


_NAMES = tuple(f.name for f in fields(StageParameters))
"""The Table I names in order (:func:`parameter_names`)."""


_LARGEST = 1e150
"""The largest magnitude of a stage value (as :mod:`stagedecouple._checks` takes for options)."""


def stage_rules(stage: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """Every rule a stage must obey, as (message, holds) — the one statement of validity.

    ``holds`` is a bool for numbers and a mask for arrays (a sweep's designs):
    :class:`StageParameters` raises the first message whose rule fails,
    :func:`stage_valid` ANDs the masks. The rules: every magnitude at most 1e150,
    masses, inertia and stiffnesses positive, dampings and ``g`` not negative, two
    motors at two heights, and a statically stable pitch, ``K_y − M_x2 g L_g2 > 0``.

    Parameters
    ----------
    stage : mapping
        Every Table I name to a number or an array (one shape).

    Examples
    --------
    >>> [m for m, ok in stage_rules({**StageParameters().to_dict(), "C_y": -1.0}) if not ok]
    ['C_y must not be negative, got -1.0']
    """
    return [(message(), holds) for holds, message in _rules(stage)]


def _rules(v: Mapping[str, Any]) -> Iterator[tuple[Any, Callable[[], str]]]:
    """:func:`stage_rules` in order, each message a function: formatted only where shown.

    A valid stage formats none (a stage is built a few thousand times in ``reproduce``).
    """
    for name in _NAMES:  # finite but beyond this, products of them overflow
        yield abs(v[name]) <= _LARGEST, _message(
            v, name, f"{{name}} must be at most {_LARGEST:g} in magnitude, got {{value}}")
    for name in _POSITIVE:
        yield v[name] > 0.0, _message(v, name, "{name} must be positive, got {value}")
    for name in (*_NON_NEGATIVE, "g"):
        yield v[name] >= 0.0, _message(v, name, "{name} must not be negative, got {value}")
    yield v["L_fx1"] != v["L_fx2"], _message(
        v, "L_fx1", "L_fx1 and L_fx2 must differ (two motors at one height cannot move the "
        "virtual actuation point), both are {value}")
    with np.errstate(invalid="ignore", over="ignore"):
        pitch = v["K_y"] - v["M_x2"] * v["g"] * v["L_g2"]

    def unstable() -> str:
        return (f"the pitch is statically unstable: K_y - M_x2*g*L_g2 = {_shown(pitch, '.6g')} "
                f"N·m/rad <= 0 (the CoG, L_g2 = {_shown(v['L_g2'])} m, is too high above the "
                f"CoR for K_y = {_shown(v['K_y'])} N·m/rad)")

    yield pitch > 0.0, unstable


def _message(v: Mapping[str, Any], name: str, template: str) -> Callable[[], str]:
    """The message of a rule on ``name``: ``template`` with its ``{name}`` and ``{value}``."""
    return lambda: template.format(name=name, value=_shown(v[name]))


def _shown(value: Any, spec: str = "!r") -> str:
    if np.ndim(value):
        return "(array)"
    return format(float(value), spec[1:]) if spec != "!r" else repr(float(value))


def stage_valid(stage: Mapping[str, Any]) -> BoolArray:
    """Which designs of a stack are valid stages: finite values and every :func:`stage_rules`.

    Parameters
    ----------
    stage : mapping
        Every Table I name to an array (one shape).

    Examples
    --------
    >>> s = {k: np.array([v, v]) for k, v in StageParameters().to_dict().items()}
    >>> s["M_x2"] = np.array([5.3, -1.0])
    >>> stage_valid(s)
    array([ True, False])
    """
    ok = np.ones(np.shape(stage["M_x1"]), dtype=bool)
    for name in parameter_names():
        ok &= np.isfinite(stage[name])
    for _, holds in stage_rules(stage):
        ok &= holds
    return np.asarray(ok, dtype=bool)


def parameter_names() -> tuple[str, ...]:
    """The stage file keys, in Table I order.

    Examples
    --------
    >>> parameter_names()[:3]
    ('M_x1', 'C_x1', 'K_x1')
    """
    return _NAMES


def stacked(stages: Sequence[StageParameters]) -> dict[str, FloatArray]:
    """Every Table I value of a list of stages as one array, batch shape ``(len(stages),)``.

    The form the batched face takes (:func:`stagedecouple.model.plant.plant_system`,
    :func:`stagedecouple.model.plant.compliance`, the designs of a sweep).

    Parameters
    ----------
    stages : sequence of StageParameters
        The stages, SI units.

    Examples
    --------
    >>> p = StageParameters()
    >>> stacked([p, p.replace(L_g2=-0.06)])["L_g2"]
    array([-0.051, -0.06 ])
    """
    return {k: np.array([getattr(p, k) for p in stages], dtype=float) for k in parameter_names()}


def combine_payload(
    M_x2: Any, L_g2: Any, J_y: Any, mass: Any, height: Any, inertia: Any = 0.0
) -> tuple[Any, Any, Any]:
    """The fine stage and a rigid payload as one body: mass, CoG height, inertia about the CoG.

    Plain arithmetic, so it takes floats or numpy arrays alike (sweeps use
    arrays); :func:`with_payload` checks its inputs and calls it.

    Parameters
    ----------
    M_x2 : float or ndarray
        Mass of the fine stage, kg.
    L_g2 : float or ndarray
        Height of the fine stage's CoG above the CoR, m.
    J_y : float or ndarray
        Pitch moment of inertia of the fine stage about its CoG, kg·m².
    mass : float or ndarray
        Payload mass, kg.
    height : float or ndarray
        Height of the payload's CoG above the CoR, m.
    inertia : float or ndarray, optional
        Pitch moment of inertia of the payload about its own CoG, kg·m²
        (default 0: a point mass).

    Examples
    --------
    >>> [round(v, 4) for v in combine_payload(5.3, -0.051, 0.1, 1.0, 0.02)]
    [6.3, -0.0397, 0.1042]
    """
    m_total = M_x2 + mass
    cog = (M_x2 * L_g2 + mass * height) / m_total
    j = J_y + M_x2 * (L_g2 - cog) ** 2 + inertia + mass * (height - cog) ** 2
    return m_total, cog, j


def with_payload(
    params: StageParameters, mass: float, height: float, inertia: float = 0.0
) -> StageParameters:
    """The stage carrying a payload: new ``M_x2``, ``L_g2`` and ``J_y``.

    The payload (mass ``mass`` kg with its CoG ``height`` m above the CoR and
    its own pitch inertia ``inertia`` kg·m² about that CoG) is rigidly added to
    the fine stage. The combined CoG is the mass-weighted mean height, and the
    inertia about it follows from the parallel-axis theorem:
    ``J' = J_y + M_x2 (L_g2 - L')² + inertia + mass (height - L')²``.
    This is the paper's "CoG shifts with load mass variation".

    Parameters
    ----------
    params : StageParameters
        The stage without the payload.
    mass : float
        Payload mass, kg (positive).
    height : float
        Height of the payload's CoG above the CoR, m.
    inertia : float, optional
        Pitch moment of inertia of the payload about its own CoG, kg·m²
        (default 0: a point mass).

    Examples
    --------
    >>> p = with_payload(StageParameters(), mass=1.0, height=0.02)
    >>> round(p.M_x2, 3), round(p.L_g2, 4)
    (6.3, -0.0397)
    """
    if not math.isfinite(mass) or mass < 0.0:
        raise InputError(f"payload mass must be a finite, non-negative number, got {mass!r}")
    if not math.isfinite(height):
        raise InputError(f"payload height must be a finite number, got {height!r}")
    if not math.isfinite(inertia) or inertia < 0.0:
        raise InputError(f"payload inertia must be finite and non-negative, got {inertia!r}")
    m_total, cog, j = combine_payload(params.M_x2, params.L_g2, params.J_y, mass, height, inertia)
    return params.replace(M_x2=m_total, L_g2=cog, J_y=j)


DESIGN_TABLES = ("drive", "loop", "limits")
"""The tables a stage file may carry besides ``[stage]`` (:mod:`stagedecouple.loop.design_file`)."""


def _parse_stage_table(data: dict[str, Any], where: str,
                       extra: tuple[str, ...] = DESIGN_TABLES,
                       force_units: bool = False) -> StageParameters:
    unknown = sorted(set(data) - {"stage", *extra})
    if unknown:
        allowed = ", ".join(f"[{name}]" for name in ("stage", *extra))
        raise InputError(f"{where}: unknown table or key {unknown[0]!r}; allowed: {allowed}")
    if "stage" not in data:
        raise InputError(f"{where}: missing table [stage]")
    table = data["stage"]
    if not isinstance(table, dict):
        raise InputError(f"{where}: 'stage' must be a table [stage]")
    names = parameter_names()
    for key in table:
        if key not in names:
            hint = difflib.get_close_matches(key, names, n=1)
            also = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise InputError(f"{where}: [stage] unknown key {key!r}{also}")
    for name in names:
        if name not in table and name != "g":
            raise InputError(f"{where}: [stage] missing key {name!r}")
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where}: [stage] {key} must be a number, got {value!r}")
        try:
            float(value)
        except OverflowError:
            raise InputError(f"{where}: [stage] {key} is too large a number") from None
    doubts = height_doubts(table, where)
    if doubts and not force_units:
        others = [line.split(" ", 1)[0] for line in doubts[1:]]
        more = f" (and {', '.join(others)} likewise)" if others else ""
        raise InputError(f"{doubts[0]}{more}; stage files are in SI units, heights in m "
                         f"(--force-units reads them as they are)")
    try:
        return StageParameters(**{k: float(v) for k, v in table.items()})
    except InputError as err:
        raise InputError(f"{where}: [stage] {err}") from None


HEIGHT_NAMES = ("L_m", "L_g2", "L_fx1", "L_fx2")
"""The heights of a stage, m above the CoR: a stage file's value beyond ±1 m is refused."""


def height_doubts(stage: Mapping[str, Any], where: str = "the stage") -> list[str]:
    """One line for each height of ``stage`` beyond ±1 m of the CoR, naming the unit that fits.

    A stage is centimetres tall: such a value was written in another unit (mm for a
    drawing's -51) or is a typo. Reading a stage file refuses the first (unless
    ``force_units``); the command line prints them all as warnings when forced.

    Parameters
    ----------
    stage : mapping
        Table I names to numbers (a ``[stage]`` table, or :meth:`StageParameters.to_dict`).
    where : str
        The file the values come from, for the message.

    Examples
    --------
    >>> height_doubts({**StageParameters().to_dict(), "L_g2": -51}, "stage.toml")
    ['L_g2 = -51 m in stage.toml [stage]: is it in mm? -0.051 m']
    """
    from stagedecouple._checks import HEIGHT_LIMIT_M, height_doubt

    lines = []
    for name in HEIGHT_NAMES:
        value = stage.get(name)
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(
                value) and abs(value) > HEIGHT_LIMIT_M:
            doubt = height_doubt(float(value))
            hint = doubt or f"beyond ±{HEIGHT_LIMIT_M:g} m of the CoR"
            lines.append(f"{name} = {value:g} m in {where} [stage]: {hint}")
    return lines


def load_stage(path: str | os.PathLike[str], *, force_units: bool = False) -> StageParameters:
    """Read a stage file: one TOML table ``[stage]`` with the Table I keys.

    Every key of :class:`StageParameters` is required except ``g``; unknown
    keys are refused, so a typo does not pass silently, and so is a height
    beyond ±1 m of the CoR (:func:`height_doubts`: a file in mm). A design file's
    ``[drive]`` and ``[loop]`` tables may stand beside it (read by
    :func:`stagedecouple.loop.design_file.load_design`).

    Parameters
    ----------
    path : str or os.PathLike
        The stage file to read (TOML, at most :data:`STAGE_FILE_LIMIT` bytes).
    force_units : bool
        Read heights beyond ±1 m as they are (:func:`height_doubts` tells them).

    Raises
    ------
    InputError
        Missing file, malformed TOML, missing or unknown key, bad value, a height
        beyond ±1 m; the message names the file and the key.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "stage.toml"
    ...     save_stage(StageParameters(M_x2=6.0), f)
    ...     load_stage(f).M_x2
    6.0
    """
    return read_stage_tables(path, force_units=force_units)[0]


def read_stage_tables(
    path: str | os.PathLike[str], *, extra: tuple[str, ...] = DESIGN_TABLES,
    force_units: bool = False,
) -> tuple[StageParameters, dict[str, Any]]:
    """The stage of a stage file, and its other tables (only those named in ``extra``).

    Parameters
    ----------
    path : str or os.PathLike
        The stage file to read (TOML, at most :data:`STAGE_FILE_LIMIT` bytes).
    extra : tuple of str
        The tables allowed besides ``[stage]``.
    force_units : bool
        Read heights beyond ±1 m as they are (see :func:`load_stage`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "stage.toml"
    ...     save_stage(StageParameters(), f)
    ...     read_stage_tables(f)[1]
    {}
    """
    where = os.fspath(path)
    data = read_toml_file(path, STAGE_FILE_LIMIT, what="stage file")
    stage = _parse_stage_table(data, where, extra, force_units)
    return stage, {k: v for k, v in data.items() if k != "stage"}


def save_stage(params: StageParameters, path: str | os.PathLike[str]) -> None:
    """Write a stage file atomically (a temporary file, then a rename).

    Parameters
    ----------
    params : StageParameters
        The stage to write, SI units.
    path : str or os.PathLike
        The stage file to write (TOML); an existing file is replaced.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "stage.toml"
    ...     save_stage(StageParameters(), f)
    ...     f.read_text().splitlines()[0]
    '[stage]'
    """
    import tomli_w

    from stagedecouple.io.atomic import write_text_atomic

    write_text_atomic(path, tomli_w.dumps({"stage": params.to_dict()}))

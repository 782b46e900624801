"""6-DOF stage files (a TOML file with a ``[body]`` table), the example stage, Table I in 6-DOF.

The contract of issue 23::

    g = 9.80665                                  # optional
    [body]                                       # the fine stage
    mass_kg = 5.3
    cog_m = [0.0, 0.0, -0.051]                   # from the CoR, m
    inertia_kg_m2 = [0.10, 0.12, 0.15]           # about the CoG: 3 values or a 3×3 list
    [carrier]                                    # planar air bearing + air gyro
    mass_kg = [0.077, 0.077, 0.077]
    stiffness_n_per_m = [11000.0, 11000.0, 2.0e5]
    damping_n_s_per_m = [430.0, 430.0, 2000.0]
    [rotation]                                   # about the CoR
    stiffness_nm_per_rad = [1200.0, 1200.0, 900.0]   # 3 values or 3×3
    damping_nm_s_per_rad = [1.6, 1.6, 1.2]
    [control]
    point_m = [0.0, 0.0, -0.028]                 # the controlled point (default the CoR)
    [[actuator]]                                 # one table an actuator
    name = "x1"
    position_m = [0.0, 0.06, 0.021]
    direction = [1.0, 0.0, 0.0]
    [[sensor]]                                   # one table a sensor
    name = "x_a"
    position_m = [0.0, 0.05, -0.028]
    direction = [1.0, 0.0, 0.0]
    kind = "translation"                         # or "rotation"

Every error names the file and the key (``six.toml: [body] mass_kg must be positive, got
-1.0``; ``six.toml: [[actuator]] 3 (z1): direction must not be zero``).
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from stagedecouple.errors import InputError
from stagedecouple.io.inputs import MIB, read_toml_file
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_body import (
    STANDARD_GRAVITY,
    Actuator,
    RigidStage,
    Sensor,
    box_actuators,
    box_sensors,
)

__all__ = [
    "example_stage",
    "example_stage_text",
    "is_six_dof",
    "length_doubts",
    "load_rigid_stage",
    "rigid_stage_from_tables",
    "rigid_stage_text",
    "symmetric_stage",
]

_KEYS: dict[str, dict[str, str]] = {
    "body": {"mass_kg": "mass_kg", "cog_m": "cog_m", "inertia_kg_m2": "inertia_kg_m2"},
    "carrier": {"mass_kg": "carrier_mass_kg", "stiffness_n_per_m": "carrier_stiffness_n_per_m",
                "damping_n_s_per_m": "carrier_damping_n_s_per_m"},
    "rotation": {"stiffness_nm_per_rad": "rotation_stiffness_nm_per_rad",
                 "damping_nm_s_per_rad": "rotation_damping_nm_s_per_rad"},
    "control": {"point_m": "control_point_m"},
}
"""File table → file key → :class:`RigidStage` field."""

_REQUIRED = {"body": ("mass_kg", "cog_m", "inertia_kg_m2"),
             "carrier": ("mass_kg", "stiffness_n_per_m", "damping_n_s_per_m"),
             "rotation": ("stiffness_nm_per_rad", "damping_nm_s_per_rad"), "control": ()}
_ITEM_KEYS = {"actuator": ("name", "position_m", "direction"),
              "sensor": ("name", "position_m", "direction", "kind")}
_TOP = ("g", *_KEYS, *_ITEM_KEYS)
_FIELD_WHERE = {field: f"[{table}] {key}" for table, keys in _KEYS.items()
                for key, field in keys.items()}

RIGID_FILE_LIMIT = MIB
"""The largest 6-DOF stage file :func:`load_rigid_stage` reads, bytes."""


def is_six_dof(data: Mapping[str, Any]) -> bool:
    """Whether parsed stage-file tables describe a 6-DOF stage (they have ``[body]``).

    Parameters
    ----------
    data : mapping
        The parsed TOML file.

    Examples
    --------
    >>> is_six_dof({"body": {}}), is_six_dof({"stage": {}})
    (True, False)
    """
    return "body" in data


def _unknown(where: str, key: str, allowed: tuple[str, ...]) -> InputError:
    close = difflib.get_close_matches(key, allowed, n=1)
    also = f" (did you mean {close[0]!r}?)" if close else ""
    return InputError(f"{where} unknown key {key!r}{also}; allowed: {', '.join(allowed)}")


def _numbers(value: Any, where: str) -> Any:
    """A number or a (nested) list of numbers, as floats; bools and strings refused."""
    if isinstance(value, list):
        return [_numbers(v, where) for v in value]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where} must be a number or a list of numbers, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise InputError(f"{where} is too large a number") from None


def _items(data: Mapping[str, Any], kind: str, where: str) -> list[Any]:
    raw = data.get(kind, [])
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise InputError(f"{where}: '{kind}' must be tables [[{kind}]]")
    out: list[Any] = []
    for i, table in enumerate(raw):
        name = table.get("name")
        label = f"{where}: [[{kind}]] {i + 1}" + (f" ({name})" if isinstance(name, str) else "")
        for key in table:
            if key not in _ITEM_KEYS[kind]:
                raise _unknown(label, key, _ITEM_KEYS[kind])
        for key in _ITEM_KEYS[kind][:3]:
            if key not in table:
                raise InputError(f"{label}: missing key {key!r}")
        if not isinstance(name, str) or not name:
            raise InputError(f"{label}: name must be a non-empty string, got {name!r}")
        position = _numbers(table["position_m"], f"{label}: position_m")
        direction = _numbers(table["direction"], f"{label}: direction")
        try:
            if kind == "actuator":
                out.append(Actuator(name, position, direction))
            else:
                sensor_kind = table.get("kind", "translation")
                out.append(Sensor(name, position, direction, sensor_kind))
        except InputError as err:
            text = str(err).removeprefix(f"{kind} {name} ")
            raise InputError(f"{label}: {text}") from None
    return out


def length_doubts(stage: RigidStage, where: str = "the stage") -> list[str]:
    """One line for each length of a 6-DOF stage beyond ±1 m of the CoR, naming the unit
    that fits: the CoG, the control point, every actuator's and sensor's position.

    A fine stage is centimetres across: such a value was written in another unit (mm for a
    drawing's -51) or is a typo. Reading a stage file refuses the first (unless
    ``force_units``); the command line prints them all as warnings when forced.

    Parameters
    ----------
    stage : RigidStage
        The stage, its lengths as read (taken as m).
    where : str, optional
        The file the values come from, for the message.

    Examples
    --------
    >>> import dataclasses
    >>> st = dataclasses.replace(example_stage(), cog_m=(0.003, -0.002, -51.0))
    >>> length_doubts(st, "six.toml")
    ['six.toml: [body] cog_m z = -51 m: is it in mm? -0.051 m']
    """
    from stagedecouple._checks import HEIGHT_LIMIT_M, height_doubt

    places = [("[body] cog_m", stage.cog_m), ("[control] point_m", stage.control_point_m)]
    places += [(f"[[actuator]] {i + 1} ({a.name}) position_m", a.position_m)
               for i, a in enumerate(stage.actuators)]
    places += [(f"[[sensor]] {i + 1} ({s.name}) position_m", s.position_m)
               for i, s in enumerate(stage.sensors)]
    lines = []
    for label, vector in places:
        for axis, value in zip("xyz", np.asarray(vector, dtype=float).tolist(), strict=True):
            if abs(value) > HEIGHT_LIMIT_M:
                hint = height_doubt(value) or f"beyond ±{HEIGHT_LIMIT_M:g} m of the CoR"
                lines.append(f"{where}: {label} {axis} = {value:g} m: {hint}")
    return lines


def rigid_stage_from_tables(data: Mapping[str, Any], *, where: str = "the stage",
                            force_units: bool = False) -> RigidStage:
    """A :class:`RigidStage` from the parsed tables of a 6-DOF stage file.

    Parameters
    ----------
    data : mapping
        The parsed TOML: ``g``, ``[body]``, ``[carrier]``, ``[rotation]``, ``[control]``,
        ``[[actuator]]``, ``[[sensor]]``.
    where : str, optional
        The file name the error messages start with.
    force_units : bool, optional
        Read lengths beyond ±1 m of the CoR as they are (:func:`length_doubts` tells them).

    Raises
    ------
    InputError
        A missing or unknown table or key, a bad value, a length beyond ±1 m (a file in
        mm), or sensors that do not see all six degrees of freedom; the message names the
        file and the key.

    Examples
    --------
    >>> import tomllib
    >>> st = rigid_stage_from_tables(tomllib.loads(example_stage_text()), where="six.toml")
    >>> len(st.actuators), len(st.sensors)
    (8, 6)
    >>> rigid_stage_from_tables({**tomllib.loads(example_stage_text()), "body": {}},
    ...                         where="six.toml")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: six.toml: [body] missing key 'mass_kg'
    """
    for key in data:
        if key not in _TOP and key in ("loop", "drive", "plant"):
            raise InputError(f"{where}: [{key}] is a 2-DOF stage file's table; a 6-DOF file "
                             f"([body]) takes the loop and drive from the options (--pole-hz, "
                             f"--sample-rate, --drive, ...; --plant FILE for a true stage)")
        if key not in _TOP:
            raise _unknown(f"{where}:", key, _TOP)
    for table in ("body", "carrier", "rotation"):
        if table not in data:
            raise InputError(f"{where}: missing table [{table}]")
    kwargs: dict[str, Any] = {}
    for table, keys in _KEYS.items():
        raw = data.get(table, {})
        if not isinstance(raw, dict):
            raise InputError(f"{where}: '{table}' must be a table [{table}]")
        for key in raw:
            if key not in keys:
                raise _unknown(f"{where}: [{table}]", key, tuple(keys))
        for key in _REQUIRED[table]:
            if key not in raw:
                raise InputError(f"{where}: [{table}] missing key {key!r}")
        for key, value in raw.items():
            number = _numbers(value, f"{where}: [{table}] {key}")
            if table == "body" and key == "mass_kg" and isinstance(number, list):
                raise InputError(f"{where}: [body] mass_kg must be one number, got {value!r}")
            kwargs[keys[key]] = number
    g = _numbers(data.get("g", STANDARD_GRAVITY), f"{where}: g")
    if isinstance(g, list):
        raise InputError(f"{where}: g must be one number, got {g!r}")
    actuators = _items(data, "actuator", where)
    sensors = _items(data, "sensor", where)
    try:
        stage = RigidStage(**kwargs, actuators=tuple(actuators), sensors=tuple(sensors), g=g)
    except InputError as err:
        text = str(err)
        for field, label in _FIELD_WHERE.items():
            if text.startswith(field + " "):
                text = label + text[len(field):]
                break
        raise InputError(f"{where}: {text}") from None
    doubts = length_doubts(stage, where)
    if doubts and not force_units:
        more = f" (and {len(doubts) - 1} more)" if len(doubts) > 1 else ""
        raise InputError(f"{doubts[0]}{more}; stage files are in SI units, lengths in m "
                         f"(--force-units reads them as they are)")
    if not sensors:
        raise InputError(f"{where}: no [[sensor]] tables: the pose of the stage needs sensors "
                         f"that see all 6 degrees of freedom")
    try:
        stage.sensor_pose_map()
    except InputError as err:
        raise InputError(f"{where}: [[sensor]] {err}") from None
    return stage


def load_rigid_stage(path: str | os.PathLike[str], *, force_units: bool = False) -> RigidStage:
    """Read a 6-DOF stage file (TOML with a ``[body]`` table; see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file to read (at most :data:`RIGID_FILE_LIMIT` bytes).
    force_units : bool, optional
        Read lengths beyond ±1 m of the CoR as they are (:func:`length_doubts`).

    Raises
    ------
    InputError
        A missing or unreadable file, malformed TOML, or a bad table, key or value; the
        message names the file and the key.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "six.toml"
    ...     _ = f.write_text(example_stage_text())
    ...     load_rigid_stage(f).mass_kg
    5.3
    """
    data = read_toml_file(path, RIGID_FILE_LIMIT, what="stage file")
    return rigid_stage_from_tables(data, where=os.fspath(path), force_units=force_units)


def _toml(value: Any) -> str:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return repr(float(a))
    if np.allclose(a, np.diag(np.diag(a))) and a.ndim == 2:
        a = np.diag(a)
    if a.ndim == 1:
        return "[" + ", ".join(repr(float(v)) for v in a) + "]"
    return "[" + ", ".join(_toml(row) for row in a) + "]"


def rigid_stage_text(stage: RigidStage, title: str = "a 6-DOF stage") -> str:
    """The stage file of a stage (:func:`load_rigid_stage` reads it back exactly).

    Parameters
    ----------
    stage : RigidStage
        The stage, SI units.
    title : str, optional
        The first comment line.

    Examples
    --------
    >>> print(rigid_stage_text(example_stage()).splitlines()[2])
    [body]                                       # the fine stage
    """
    lines = [f"# {title}: SI units, positions from the CoR (z up)",
             f"g = {stage.g!r}",
             "[body]                                       # the fine stage",
             f"mass_kg = {stage.mass_kg!r}",
             f"cog_m = {_toml(stage.cog_m)}",
             f"inertia_kg_m2 = {_toml(stage.inertia_kg_m2)}   # about the CoG",
             "[carrier]                                    # planar air bearing + air gyro",
             f"mass_kg = {_toml(stage.carrier_mass_kg)}",
             f"stiffness_n_per_m = {_toml(stage.carrier_stiffness_n_per_m)}",
             f"damping_n_s_per_m = {_toml(stage.carrier_damping_n_s_per_m)}",
             "[rotation]                                   # about the CoR",
             f"stiffness_nm_per_rad = {_toml(stage.rotation_stiffness_nm_per_rad)}",
             f"damping_nm_s_per_rad = {_toml(stage.rotation_damping_nm_s_per_rad)}",
             "[control]",
             f"point_m = {_toml(stage.control_point_m)}   # the controlled point"]
    for a in stage.actuators:
        lines += ["", "[[actuator]]", f"name = {a.name!r}".replace("'", '"'),
                  f"position_m = {_toml(a.position_m)}", f"direction = {_toml(a.direction)}"]
    for s in stage.sensors:
        lines += ["", "[[sensor]]", f"name = {s.name!r}".replace("'", '"'),
                  f"position_m = {_toml(s.position_m)}", f"direction = {_toml(s.direction)}",
                  f'kind = "{s.kind}"']
    return "\n".join(lines) + "\n"


def example_stage() -> RigidStage:
    """The example stage of ``params --six-dof``: a plausible stage of the Fig. 1 kind.

    Table I's values on x and y, a stiffer z suspension, a CoG 51 mm below the CoR and a
    few mm off its axis, a full inertia tensor; 8 actuators (:func:`box_actuators`: two x
    motors at two heights, two y motors at two heights, four z motors) and 6 sensors
    (:func:`box_sensors`); the control point 28 mm below the CoR (the paper's L_m).

    Examples
    --------
    >>> st = example_stage()
    >>> [a.name for a in st.actuators], st.cog_m.tolist()
    (['x1', 'x2', 'y1', 'y2', 'z1', 'z2', 'z3', 'z4'], [0.003, -0.002, -0.051])
    """
    return RigidStage(
        mass_kg=5.3, cog_m=(0.003, -0.002, -0.051),
        inertia_kg_m2=((0.10, 0.002, -0.001), (0.002, 0.12, 0.0015), (-0.001, 0.0015, 0.15)),
        carrier_mass_kg=(0.077, 0.077, 0.077),
        carrier_stiffness_n_per_m=(11000.0, 11000.0, 2.0e5),
        carrier_damping_n_s_per_m=(430.0, 430.0, 2000.0),
        rotation_stiffness_nm_per_rad=(1200.0, 1200.0, 900.0),
        rotation_damping_nm_s_per_rad=(1.6, 1.6, 1.2),
        actuators=box_actuators(), sensors=box_sensors(),
        control_point_m=(0.0, 0.0, -0.028))


def example_stage_text() -> str:
    """The text of ``params --six-dof --out six.toml``: :func:`example_stage` as a file.

    Examples
    --------
    >>> "[[actuator]]" in example_stage_text()
    True
    """
    return rigid_stage_text(example_stage(), "the example 6-DOF stage (stagedecouple)")


def symmetric_stage(params: StageParameters, *, z_mass_kg: float | None = None,
                    z_stiffness_n_per_m: float = 2.0e5, z_damping_n_s_per_m: float = 2000.0,
                    yaw_inertia_kg_m2: float = 0.15, yaw_stiffness_nm_per_rad: float = 900.0,
                    yaw_damping_nm_s_per_rad: float = 1.2) -> RigidStage:
    """The 6-DOF stage whose x/θ_y slice is the 2-DOF stage ``params`` exactly.

    Table I's values on x and on y (carrier mass, stiffness, damping; J_y, K_y, C_y also
    about x), the CoG on the z axis at L_g2, a diagonal inertia, the control point at L_m;
    the 8 actuators of :func:`box_actuators` with the x and y motors at L_fx1 and L_fx2, the
    6 sensors of :func:`box_sensors` at L_m.

    Parameters
    ----------
    params : StageParameters
        The 2-DOF stage (Table I by default in the tests).
    z_mass_kg : float, optional
        The carrier's z mass, kg (default M_x1).
    z_stiffness_n_per_m : float, optional
        The carrier's z stiffness, N/m.
    z_damping_n_s_per_m : float, optional
        The carrier's z damping, N·s/m.
    yaw_inertia_kg_m2 : float, optional
        The inertia about z, kg·m².
    yaw_stiffness_nm_per_rad : float, optional
        The rotational stiffness about z, N·m/rad.
    yaw_damping_nm_s_per_rad : float, optional
        The rotational damping about z, N·m·s/rad.

    Examples
    --------
    >>> st = symmetric_stage(StageParameters())
    >>> round(float(st.stiffness()[4, 4]), 2), st.control_point_m.tolist()
    (1202.65, [0.0, 0.0, -0.028])
    """
    p = params
    mz = p.M_x1 if z_mass_kg is None else z_mass_kg
    return RigidStage(
        mass_kg=p.M_x2, cog_m=(0.0, 0.0, p.L_g2),
        inertia_kg_m2=(p.J_y, p.J_y, yaw_inertia_kg_m2),
        carrier_mass_kg=(p.M_x1, p.M_x1, mz),
        carrier_stiffness_n_per_m=(p.K_x1, p.K_x1, z_stiffness_n_per_m),
        carrier_damping_n_s_per_m=(p.C_x1, p.C_x1, z_damping_n_s_per_m),
        rotation_stiffness_nm_per_rad=(p.K_y, p.K_y, yaw_stiffness_nm_per_rad),
        rotation_damping_nm_s_per_rad=(p.C_y, p.C_y, yaw_damping_nm_s_per_rad),
        actuators=box_actuators(x_heights_m=(p.L_fx1, p.L_fx2), y_heights_m=(p.L_fx1, p.L_fx2)),
        sensors=box_sensors(height_m=p.L_m), control_point_m=(0.0, 0.0, p.L_m), g=p.g)

r"""What a real stage has that the 2-DOF model does not: the ``[plant]`` table of a stage file.

The controller is designed on ``[stage]`` alone; a ``--plant`` file's ``[plant]`` table
adds, to the true plant only, the effects the designer does not know
(:class:`PlantEffects`):

**a cable** — a spring (stiffness k, damping c) from ground to the stage at the height
h above the CoR. Its point moves by ``x_g1 + h θ_y`` (linearized as the model is), so its
potential ``½ k (x_g1 + h θ)²`` and dissipation ``½ c (ẋ_g1 + h θ̇)²`` add, with
``b = (1, h)`` in ``q = (x_g1, θ_y)``,

    K ← K + k b bᵀ = K + k [[1, h], [h, h²]],      C ← C + c b bᵀ;

**motor gains** — the two x motors deliver ``g_1 f_x1`` and ``g_2 f_x2`` of what is
commanded (B's first two columns scaled);

**an actuator lag** — first order, ``ω/(s + ω)`` at ``actuator_lag_hz``, on every
plant input (three states more);

**a sensor delay** — whole samples ``z^-N`` on x_m and θ_y of the sampled loop (the
loop's outputs x_m, θ_y are then the readings the controller gets, N samples late).

:func:`effects_plant` is the continuous plant with the first three,
:func:`sampled_effects_plant` the zero-order-hold plant with all four; a file without a
``[plant]`` table, or :data:`NO_EFFECTS`, leaves every plant as
:func:`~stagedecouple.model.plant.plant_system` builds it (callers keep that path).
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Mapping
from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple.errors import InputError
from stagedecouple.model.lti import StateSpace, output_delay, zoh
from stagedecouple.model.parameters import DESIGN_TABLES, StageParameters, read_stage_tables
from stagedecouple.model.plant import PLANT_INPUTS, PLANT_OUTPUTS, PLANT_STATES, stage_matrices

__all__ = [
    "MAX_SENSOR_DELAY",
    "NO_EFFECTS",
    "PLANT_KEYS",
    "PlantEffects",
    "effects_plant",
    "load_plant",
    "output_delayed",
    "parse_plant_table",
    "sampled_effects_plant",
]

PLANT_KEYS = ("cable_stiffness_n_per_m", "cable_damping_n_s_per_m", "cable_height_m",
              "actuator_lag_hz", "sensor_delay_samples", "motor_gain")
"""The keys of a ``[plant]`` table."""

MAX_SENSOR_DELAY = 100
"""The largest ``sensor_delay_samples``."""


@dataclass(frozen=True)
class PlantEffects:
    """The true plant's effects beyond the model (all off by default).

    Parameters
    ----------
    cable_stiffness_n_per_m : float
        k of a spring from ground to the stage, N/m (0: none).
    cable_damping_n_s_per_m : float
        c of the same attachment, N·s/m.
    cable_height_m : float
        h, the attachment's height above the CoR, m.
    actuator_lag_hz : float or None
        The corner of a first-order lag on every plant input, Hz (None: none).
    sensor_delay_samples : int
        Whole samples of delay on x_m and θ_y (sampled loops only).
    motor_gain : (float, float)
        The factors the two x motors deliver of their commands.

    Examples
    --------
    >>> PlantEffects().none, PlantEffects(actuator_lag_hz=200.0).none
    (True, False)
    """

    _: KW_ONLY
    cable_stiffness_n_per_m: float = 0.0
    cable_damping_n_s_per_m: float = 0.0
    cable_height_m: float = 0.0
    actuator_lag_hz: float | None = None
    sensor_delay_samples: int = 0
    motor_gain: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("cable_stiffness_n_per_m", "cable_damping_n_s_per_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise InputError(f"{name} must be finite and non-negative, got {v!r}")
        if not math.isfinite(self.cable_height_m):
            raise InputError(f"cable_height_m must be finite, got {self.cable_height_m!r}")
        lag = self.actuator_lag_hz
        if lag is not None and not (math.isfinite(lag) and lag > 0.0):
            raise InputError(f"actuator_lag_hz must be positive and finite, got {lag!r}")
        n = self.sensor_delay_samples
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_SENSOR_DELAY:
            raise InputError(f"sensor_delay_samples must be a whole number from 0 to "
                             f"{MAX_SENSOR_DELAY}, got {n!r}")
        if len(self.motor_gain) != 2 or not all(math.isfinite(g) and g > 0.0
                                               for g in self.motor_gain):
            raise InputError(f"motor_gain must be two positive numbers, got "
                             f"{list(self.motor_gain)!r}")

    @property
    def none(self) -> bool:
        """True when the plant is the model's (no effect on)."""
        return self == NO_EFFECTS

    @property
    def continuous_only(self) -> bool:
        """True when every effect exists in continuous time (no sensor delay)."""
        return self.sensor_delay_samples == 0

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the ``[plant]`` keys; ``actuator_lag_hz`` null when there is none).

        Examples
        --------
        >>> PlantEffects(motor_gain=(0.9, 1.0)).to_dict()["motor_gain"]
        [0.9, 1.0]
        """
        return {"cable_stiffness_n_per_m": self.cable_stiffness_n_per_m,
                "cable_damping_n_s_per_m": self.cable_damping_n_s_per_m,
                "cable_height_m": self.cable_height_m,
                "actuator_lag_hz": self.actuator_lag_hz,
                "sensor_delay_samples": self.sensor_delay_samples,
                "motor_gain": list(self.motor_gain)}


NO_EFFECTS = PlantEffects()
"""The model's plant: no effect on."""


def effects_plant(stage: Mapping[str, ArrayLike], effects: PlantEffects) -> StateSpace:
    """The continuous true plant with the cable, the motor gains and the actuator lag.

    Inputs (f_x1, f_x2, τ_y) as commanded, outputs (x_m, θ_y); states those of
    :func:`~stagedecouple.model.plant.plant_system`, then the three lag states (the
    force each input delivers) when there is a lag. The sensor delay is not here (it
    exists only sampled: :func:`sampled_effects_plant`).

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value, a number or arrays of one shape (a stack).
    effects : PlantEffects
        The effects.

    Examples
    --------
    >>> from stagedecouple.model.plant import plant_system
    >>> p = StageParameters().to_dict()
    >>> bool(np.allclose(effects_plant(p, NO_EFFECTS).A, plant_system(p).A))
    True
    >>> effects_plant(p, PlantEffects(actuator_lag_hz=200.0)).n_states
    7
    """
    mats = stage_matrices(stage)
    batch = mats.M.shape[:-2]
    b = np.array([1.0, effects.cable_height_m])
    outer = np.outer(b, b)
    k = mats.K + effects.cable_stiffness_n_per_m * outer
    c = mats.C + effects.cable_damping_n_s_per_m * outer
    gain = np.array([*effects.motor_gain, 1.0])
    m_inv = np.linalg.inv(mats.M)
    lag = effects.actuator_lag_hz
    n = 4 if lag is None else 7
    a = np.zeros((*batch, n, n))
    a[..., :2, 2:4] = np.eye(2)
    a[..., 2:4, :2] = -m_inv @ k
    a[..., 2:4, 2:4] = -m_inv @ c
    forces = m_inv @ (mats.B * gain)
    bb = np.zeros((*batch, n, 3))
    states: tuple[str, ...] = PLANT_STATES
    if lag is None:
        bb[..., 2:4, :] = forces
    else:
        w = 2.0 * math.pi * lag
        a[..., 2:4, 4:] = forces
        a[..., 4:, 4:] = -w * np.eye(3)
        bb[..., 4:, :] = w * np.eye(3)
        states = (*PLANT_STATES, *(f"{u}_delivered" for u in PLANT_INPUTS))
    cc = np.zeros((*batch, 2, n))
    cc[..., :, :2] = mats.E
    return StateSpace(a, bb, cc, np.zeros((*batch, 2, 3)), dt=None, inputs=PLANT_INPUTS,
                      outputs=PLANT_OUTPUTS,
                      states=states)


def output_delayed(system: StateSpace, samples: int) -> StateSpace:
    """A strictly proper sampled system followed by ``z^-N`` on every output.

    ``w_1[n+1] = C x[n]``, ``w_i[n+1] = w_(i−1)[n]``, ``y[n] = w_N[n]``: the outputs
    ``N`` samples late; ``N = 0`` returns ``system`` itself. Any batch shape.

    Parameters
    ----------
    system : StateSpace
        Sampled, ``D = 0``.
    samples : int
        N, samples.

    Examples
    --------
    >>> s = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
    ...                dt=1.0)
    >>> from stagedecouple.model.simulation import simulate_from_rest
    >>> simulate_from_rest(output_delayed(s, 2), np.ones((1, 5)))[0].tolist()
    [0.0, 0.0, 0.0, 1.0, 1.0]
    """
    return output_delay(system, samples, what="a sensor delay", suffix="late")


def sampled_effects_plant(stage: Mapping[str, ArrayLike], effects: PlantEffects,
                          dt: float) -> StateSpace:
    """The true plant as the sampled loop sees it: ZOH of :func:`effects_plant`, then the
    sensor delay.

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value (a stack allowed).
    effects : PlantEffects
        The effects.
    dt : float
        The sample time, s.

    Examples
    --------
    >>> p = StageParameters().to_dict()
    >>> sampled_effects_plant(p, PlantEffects(sensor_delay_samples=1), 1e-4).n_states
    6
    """
    return output_delayed(zoh(effects_plant(stage, effects), dt), effects.sensor_delay_samples)


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: [plant] {key} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise InputError(f"{where}: [plant] {key} is too large a number") from None


def parse_plant_table(table: Any, where: str) -> PlantEffects:
    """The :class:`PlantEffects` of a ``[plant]`` table; errors name the file, table and key.

    Parameters
    ----------
    table : Any
        The parsed TOML value of ``plant``.
    where : str
        The file, for messages.

    Examples
    --------
    >>> parse_plant_table({"actuator_lag_hz": 200, "motor_gain": [0.9, 1.1]}, "f.toml")
    ... # doctest: +ELLIPSIS
    PlantEffects(..., actuator_lag_hz=200.0, sensor_delay_samples=0, motor_gain=(0.9, 1.1))
    >>> parse_plant_table({"cable_height": 0.1}, "f.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: f.toml: [plant] unknown key 'cable_height' (did you ...
    """
    if not isinstance(table, dict):
        raise InputError(f"{where}: 'plant' must be a table [plant]")
    for key in table:
        if key not in PLANT_KEYS:
            hint = difflib.get_close_matches(key, PLANT_KEYS, n=1)
            also = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise InputError(f"{where}: [plant] unknown key {key!r}{also}")
    values: dict[str, Any] = {}
    for key in ("cable_stiffness_n_per_m", "cable_damping_n_s_per_m", "cable_height_m",
                "actuator_lag_hz"):
        if key in table:
            values[key] = _number(where, key, table[key])
    if "sensor_delay_samples" in table:
        n = table["sensor_delay_samples"]
        if isinstance(n, bool) or not isinstance(n, int):
            raise InputError(f"{where}: [plant] sensor_delay_samples must be a whole number, "
                             f"got {n!r}")
        values["sensor_delay_samples"] = n
    if "motor_gain" in table:
        g = table["motor_gain"]
        if not isinstance(g, list) or len(g) != 2:
            raise InputError(f"{where}: [plant] motor_gain must be two numbers [g1, g2] "
                             f"(f_x1, f_x2), got {g!r}")
        values["motor_gain"] = tuple(_number(where, "motor_gain", v) for v in g)
    try:
        return PlantEffects(**values)
    except InputError as err:
        raise InputError(f"{where}: [plant] {err}") from None


def load_plant(path: str | os.PathLike[str], *, force_units: bool = False
               ) -> tuple[StageParameters, PlantEffects]:
    """A true plant's file: its ``[stage]`` and the effects of its ``[plant]`` table.

    A file without ``[plant]`` is the model's plant (:data:`NO_EFFECTS`).

    Parameters
    ----------
    path : str or os.PathLike
        The stage file (TOML).
    force_units : bool
        Read heights beyond ±1 m as they are (as
        :func:`~stagedecouple.model.parameters.load_stage`).

    Examples
    --------
    >>> import tempfile, pathlib, tomli_w
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "true.toml"
    ...     _ = f.write_text(tomli_w.dumps({"stage": StageParameters().to_dict(),
    ...                                     "plant": {"sensor_delay_samples": 2}}))
    ...     load_plant(f)[1].sensor_delay_samples
    2
    """
    stage, tables = read_stage_tables(path, extra=(*DESIGN_TABLES, "plant"),
                                      force_units=force_units)
    if "plant" not in tables:
        return stage, NO_EFFECTS
    return stage, parse_plant_table(tables["plant"], os.fspath(path))

"""The x / θ_y stage of Fig. 5 as the first :class:`~stagedecouple.model.protocol.StageModel`.

Three actuators (the two x motors at heights ``L_fx1``, ``L_fx2`` and the pitch torque),
two sensors (x at the sensor height ``L_m`` and the pitch), two task axes (x at ``L_m`` and
θ_y) driven by the virtual wrench (``f_x``, ``τ_y``). The plant is
:func:`~stagedecouple.model.plant.plant_system` of a stage or of a stack of stages (every
Table I name to a number or to arrays of one shape, the batch shape); its closed forms,
eqs. (3)–(7) of :mod:`stagedecouple.model.plant`, are what the tests check it against.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters, parameter_names
from stagedecouple.model.plant import PLANT_INPUTS, PLANT_OUTPUTS, plant_system
from stagedecouple.model.protocol import Signal, ratio_unit, signal_names

__all__ = ["ACTUATORS", "AXES", "ENTRY_ALIASES", "ENTRY_UNITS", "SENSORS", "WRENCH",
           "TwoDofStage"]

ACTUATORS = (Signal("f_x1", "N", "x motor 1 force"), Signal("f_x2", "N", "x motor 2 force"),
             Signal("tau_y", "N·m", "pitch torque"))
"""The actuators, in the order of ``model.plant.PLANT_INPUTS``."""
SENSORS = (Signal("x_m", "m", "x at the sensor height L_m"),
           Signal("theta_y", "rad", "pitch of the fine stage"))
"""The sensors, in the order of ``model.plant.PLANT_OUTPUTS``."""
AXES = (Signal("x", "m", "x of the control point (the sensor height L_m)"),
        Signal("theta_y", "rad", "pitch"))
"""The task axes the loop controls."""
WRENCH = (Signal("f_x", "N", "total x force"), Signal("tau_y", "N·m", "pitch torque"))
"""The virtual generalized forces, one per task axis."""
ENTRY_ALIASES = {"g11": ("x_m", "f_x"), "g12": ("x_m", "tau_y"),
                 "g21": ("theta_y", "f_x"), "g22": ("theta_y", "tau_y")}
"""The paper's names of the task plant's entries (wrench → sensors), each as its ``(output,
input)``: ``g21`` is θ_y over f_x. The only place the names' digits mean signals; every
response resolves them here, then indexes by signal name."""

ENTRY_UNITS = {g: ratio_unit(next(s.unit for s in SENSORS if s.name == out),
                             next(w.unit for w in WRENCH if w.name == inp))
               for g, (out, inp) in ENTRY_ALIASES.items()}
"""The unit of each of :data:`ENTRY_ALIASES` (``"rad/N"`` for ``g21``)."""

assert signal_names(ACTUATORS) == PLANT_INPUTS and signal_names(SENSORS) == PLANT_OUTPUTS
assert {out for out, _ in ENTRY_ALIASES.values()} == set(signal_names(SENSORS))
assert {inp for _, inp in ENTRY_ALIASES.values()} == set(signal_names(WRENCH))


@dataclass(frozen=True)
class TwoDofStage:
    """The 2-DOF stage (one or a stack of Table I stages) as a stage model.

    Parameters
    ----------
    stage : mapping of str to array_like
        Every Table I name to its value in SI units: numbers, or arrays of one shape
        (the model's batch shape, one design an element).

    Examples
    --------
    >>> from stagedecouple.model.protocol import StageModel
    >>> model = TwoDofStage.of(StageParameters())
    >>> isinstance(model, StageModel), signal_names(model.actuators)
    (True, ('f_x1', 'f_x2', 'tau_y'))
    >>> model.plant().outputs, model.pose_map().shape
    (('x_m', 'theta_y'), (2, 2))
    """

    stage: Mapping[str, ArrayLike] = field(default_factory=lambda: StageParameters().to_dict())

    @classmethod
    def of(cls, *stages: StageParameters) -> TwoDofStage:
        """One stage (batch shape ``()``) or a stack of them (``(N,)``).

        Parameters
        ----------
        *stages : StageParameters
            The stages, SI units.

        Examples
        --------
        >>> TwoDofStage.of(StageParameters(), StageParameters()).batch_shape
        (2,)
        """
        if len(stages) == 1:
            return cls(stages[0].to_dict())
        names = parameter_names()
        return cls({k: np.array([float(getattr(p, k)) for p in stages]) for k in names})

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The designs' axes, ``()`` for one stage."""
        return tuple(np.broadcast_shapes(*(np.shape(v) for v in self.stage.values())))

    @property
    def actuators(self) -> tuple[Signal, ...]:
        """f_x1, f_x2 (N) and τ_y (N·m)."""
        return ACTUATORS

    @property
    def sensors(self) -> tuple[Signal, ...]:
        """x_m (m) and θ_y (rad)."""
        return SENSORS

    @property
    def axes(self) -> tuple[Signal, ...]:
        """x (m) and θ_y (rad) of the control point."""
        return AXES

    @property
    def wrench(self) -> tuple[Signal, ...]:
        """f_x (N) and τ_y (N·m)."""
        return WRENCH

    def plant(self) -> StateSpace:
        """:func:`~stagedecouple.model.plant.plant_system`: actuators → sensors, continuous.

        Examples
        --------
        >>> TwoDofStage.of(StageParameters()).plant().inputs
        ('f_x1', 'f_x2', 'tau_y')
        """
        return plant_system(self.stage)

    def pose_map(self) -> FloatArray:
        """The identity: the sensors read the task axes (x at L_m, θ_y), ``[..., 2, 2]``.

        Examples
        --------
        >>> TwoDofStage.of(StageParameters()).pose_map()
        array([[1., 0.],
               [0., 1.]])
        """
        return np.broadcast_to(np.eye(2), (*self.batch_shape, 2, 2)).copy()

    def nominal_axes(self, nominal_model: str = "suspended") -> FloatArray:
        """``(inertia, damping, stiffness)`` of the x and θ_y axis models, ``[..., 2, 3]``.

        :func:`~stagedecouple.loop.design.nominal_axis_coefficients` (c1's and c2's models),
        in the form of :meth:`~stagedecouple.model.rigid_body.RigidStage.nominal_axes`.

        Parameters
        ----------
        nominal_model : {"suspended", "rigid"}
            Which model the controllers are designed on.

        Examples
        --------
        >>> TwoDofStage.of(StageParameters()).nominal_axes("rigid").tolist()
        [[5.377, 0.0, 0.0], [0.1, 0.0, 0.0]]
        """
        from stagedecouple.loop.design import nominal_axis_coefficients

        x, pitch = nominal_axis_coefficients(self.stage, nominal_model)  # type: ignore[arg-type]
        return np.stack([np.stack(np.broadcast_arrays(*x), -1),
                         np.stack(np.broadcast_arrays(*pitch), -1)], -2)

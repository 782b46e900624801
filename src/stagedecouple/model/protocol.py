"""What every stage model gives the rest of the toolkit: its plant, and its signals by name.

A stage model is anything with the members of :class:`StageModel`: the plant from its
actuators to its sensors as a (possibly batched) :class:`~stagedecouple.model.lti.StateSpace`
whose input and output names are those of :attr:`StageModel.actuators` and
:attr:`StageModel.sensors`; the task axes the loop controls (the pose of the control point)
and the virtual generalized forces, one per axis, that a drive distributes over the
actuators; and the static map from the sensors to the task axes. The loop, the step test,
the frequency responses and the simulation connect and index signals by these names,
never by position, so a model with other signals (the 6-DOF stage of Fig. 1) needs no
second copy of them.

Examples
--------
>>> Signal("f_x1", "N").name
'f_x1'
>>> signal_names((Signal("x_m", "m"), Signal("theta_y", "rad")))
('x_m', 'theta_y')
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from stagedecouple._typing import FloatArray
from stagedecouple.model.lti import StateSpace

__all__ = ["Signal", "StageModel", "ratio_unit", "signal_names"]


@dataclass(frozen=True)
class Signal:
    """One named signal of a model, in SI units.

    Parameters
    ----------
    name : str
        The name every connection and every table uses (``"f_x1"``, ``"theta_y"``).
    unit : str
        Its SI unit (``"N"``, ``"N·m"``, ``"m"``, ``"rad"``).
    description : str
        What it is, in a few words, for help texts and figure labels.

    Examples
    --------
    >>> Signal("tau_y", "N·m", "pitch torque").unit
    'N·m'
    """

    name: str
    unit: str
    description: str = ""


def signal_names(signals: Sequence[Signal]) -> tuple[str, ...]:
    """The names of some signals, in order.

    Parameters
    ----------
    signals : sequence of Signal
        The signals.

    Examples
    --------
    >>> signal_names([Signal("f_x", "N"), Signal("tau_y", "N·m")])
    ('f_x', 'tau_y')
    """
    return tuple(s.name for s in signals)


def ratio_unit(top: str, bottom: str) -> str:
    """The unit of a ratio of two signals, ``top/bottom``, a product below in parentheses.

    Parameters
    ----------
    top : str
        The numerator's unit (an output's, ``"rad"``); empty for dimensionless.
    bottom : str
        The denominator's unit (an input's, ``"N·m"``); empty for dimensionless.

    Examples
    --------
    >>> ratio_unit("rad", "N"), ratio_unit("m", "N·m"), ratio_unit("", "")
    ('rad/N', 'm/(N·m)', '')
    """
    if not top and not bottom:
        return ""
    if any(c in bottom for c in "·/*"):
        bottom = f"({bottom})"
    return f"{top or '1'}/{bottom or '1'}"


@runtime_checkable
class StageModel(Protocol):
    """The members a stage model has; the 2-DOF stage of the paper is the first.

    ``plant()`` is continuous, strictly proper, and named: its inputs are
    ``signal_names(actuators)``, its outputs ``signal_names(sensors)``. Its leading
    batch axes (if any) are the model's designs. ``axes`` and ``wrench`` have one
    entry each per controlled degree of freedom, in matching order (``wrench[k]`` is
    the generalized force that drives ``axes[k]``); ``pose_map()`` is the static
    ``[..., len(axes), len(sensors)]`` map from the sensor signals to the task axes.
    """

    @property
    def actuators(self) -> tuple[Signal, ...]:
        """The plant's inputs: one force or torque per actuator."""
        ...

    @property
    def sensors(self) -> tuple[Signal, ...]:
        """The plant's outputs: one reading per sensor."""
        ...

    @property
    def axes(self) -> tuple[Signal, ...]:
        """The task axes the loop controls: the pose of the control point."""
        ...

    @property
    def wrench(self) -> tuple[Signal, ...]:
        """The virtual generalized forces, one per task axis, that a drive distributes."""
        ...

    def plant(self) -> StateSpace:
        """The plant, actuators → sensors, continuous, with signal names."""
        ...

    def pose_map(self) -> FloatArray:
        """The static map from the sensor readings to the task axes, ``[..., axes, sensors]``."""
        ...

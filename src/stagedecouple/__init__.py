"""stagedecouple: CoR/CoG hybrid-driven decoupling for high-precision scan stages.

The x / θ_y model of Ohnishi, Fujimoto et al. (Fig. 5, Table I, eqs. 1–7), the
thrust distribution between two x voice coil motors, the drives built on it, the
closed loop of Fig. 9 and the studies around it. SI units inside; frequencies in
Hz at every interface.

The curated namespace below is the everyday API; every name comes from the module
that defines it (listed in :data:`_HOME`). The names are imported on first use,
so importing the package (as the command line does first) loads nothing heavy
and Ctrl-C while the command line starts can end in one line, not a traceback.

>>> import stagedecouple as sd
>>> loop = sd.closed_loop(sd.StageParameters(), sd.Hybrid())   # sampled at 10 kHz
>>> round(sd.loop_step_response(loop).metrics.peak_theta_error_urad, 2)
15.07
>>> cont = sd.closed_loop(sd.StageParameters(), sd.Hybrid(), loop=sd.CONTINUOUS)
>>> round(sd.loop_step_response(cont).metrics.peak_theta_error_urad, 2)
14.99

python-control both ways: every system-like object has ``to_control()`` (named
signals), and controllers may be given as python-control systems, continuous or
sampled at the loop's rate (:func:`as_state_space` converts them):

>>> import control
>>> c1, c2 = sd.design_axis_controllers(sd.StageParameters())
>>> pid = control.tf(c1.numerator, c1.denominator)
>>> same = sd.closed_loop(sd.StageParameters(), sd.Hybrid(), controllers=(pid, c2))
>>> round(sd.loop_step_response(same).metrics.peak_theta_error_urad, 1)
15.1
>>> same.to_control().output_labels[:5]
['x_m', 'theta_y', 'f_x1', 'f_x2', 'tau_y']
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stagedecouple.drive.drives import (
        Drive,
        DriveKind,
        ExactDecoupling,
        FixedHeight,
        Hybrid,
        drive_from_dict,
        parse_drive,
    )
    from stagedecouple.drive.filters import ComplementaryFilter
    from stagedecouple.errors import InputError
    from stagedecouple.experiment.frf import FRF, read_frf, write_frf
    from stagedecouple.loop.batch import Designs, designs_from, evaluate
    from stagedecouple.loop.closed import ClosedLoop, closed_loop
    from stagedecouple.loop.design import Controller, PIDController, design_axis_controllers
    from stagedecouple.loop.frequency import FrequencyResponse, drive_frequency_response
    from stagedecouple.loop.settings import CONTINUOUS, LoopSettings, StepTest
    from stagedecouple.loop.timeresp import StepResponse, loop_step_response, loop_step_responses
    from stagedecouple.model.lti import StateSpace, as_state_space
    from stagedecouple.model.parameters import (
        StageParameters,
        load_stage,
        save_stage,
        with_payload,
    )
    from stagedecouple.model.plant import break_frequency_hz, plant_state_space

_HOME = {
    "InputError": "stagedecouple.errors",
    "StageParameters": "stagedecouple.model.parameters",
    "load_stage": "stagedecouple.model.parameters",
    "save_stage": "stagedecouple.model.parameters",
    "with_payload": "stagedecouple.model.parameters",
    "StateSpace": "stagedecouple.model.lti",
    "as_state_space": "stagedecouple.model.lti",
    "plant_state_space": "stagedecouple.model.plant",
    "break_frequency_hz": "stagedecouple.model.plant",
    "Drive": "stagedecouple.drive.drives",
    "DriveKind": "stagedecouple.drive.drives",
    "FixedHeight": "stagedecouple.drive.drives",
    "Hybrid": "stagedecouple.drive.drives",
    "ExactDecoupling": "stagedecouple.drive.drives",
    "parse_drive": "stagedecouple.drive.drives",
    "drive_from_dict": "stagedecouple.drive.drives",
    "ComplementaryFilter": "stagedecouple.drive.filters",
    "Controller": "stagedecouple.loop.design",
    "PIDController": "stagedecouple.loop.design",
    "design_axis_controllers": "stagedecouple.loop.design",
    "ClosedLoop": "stagedecouple.loop.closed",
    "closed_loop": "stagedecouple.loop.closed",
    "CONTINUOUS": "stagedecouple.loop.settings",
    "LoopSettings": "stagedecouple.loop.settings",
    "StepTest": "stagedecouple.loop.settings",
    "StepResponse": "stagedecouple.loop.timeresp",
    "loop_step_response": "stagedecouple.loop.timeresp",
    "loop_step_responses": "stagedecouple.loop.timeresp",
    "FrequencyResponse": "stagedecouple.loop.frequency",
    "drive_frequency_response": "stagedecouple.loop.frequency",
    "Designs": "stagedecouple.loop.batch",
    "designs_from": "stagedecouple.loop.batch",
    "evaluate": "stagedecouple.loop.batch",
    "FRF": "stagedecouple.experiment.frf",
    "read_frf": "stagedecouple.experiment.frf",
    "write_frf": "stagedecouple.experiment.frf",
}
"""Where each name of the namespace is defined."""

__all__ = [  # noqa: RUF022 (plain sorted(), the order tests/test_docstrings.py checks)
    "CONTINUOUS",
    "ClosedLoop",
    "ComplementaryFilter",
    "Controller",
    "Designs",
    "Drive",
    "DriveKind",
    "ExactDecoupling",
    "FRF",
    "FixedHeight",
    "FrequencyResponse",
    "Hybrid",
    "InputError",
    "LoopSettings",
    "PIDController",
    "StageParameters",
    "StateSpace",
    "StepResponse",
    "StepTest",
    "as_state_space",
    "break_frequency_hz",
    "closed_loop",
    "design_axis_controllers",
    "designs_from",
    "drive_frequency_response",
    "drive_from_dict",
    "evaluate",
    "load_stage",
    "loop_step_response",
    "loop_step_responses",
    "parse_drive",
    "plant_state_space",
    "read_frf",
    "save_stage",
    "with_payload",
    "write_frf",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'stagedecouple' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])

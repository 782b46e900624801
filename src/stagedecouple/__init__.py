"""stagedecouple: CoR/CoG hybrid-driven decoupling for high-precision scan stages.

The x / θ_y model of Ohnishi, Fujimoto et al. (Fig. 5, Table I, eqs. 1–7), the
thrust distribution between two x voice coil motors, and the drives built on it.
SI units inside; frequencies in Hz at every interface.

The names below are imported on first use, so that importing the package (as
the command line does first) loads nothing heavy and Ctrl-C while the command
line starts can end in one line rather than a traceback.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stagedecouple.errors import InputError
    from stagedecouple.model.parameters import (
        StageParameters,
        load_stage,
        save_stage,
        with_payload,
    )

__all__ = ["InputError", "StageParameters", "load_stage", "save_stage", "with_payload"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name == "InputError":
        from stagedecouple.errors import InputError

        return InputError
    if name in __all__:
        from stagedecouple.model import parameters

        return getattr(parameters, name)
    raise AttributeError(f"module 'stagedecouple' has no attribute {name!r}")

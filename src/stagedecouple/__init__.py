"""stagedecouple: CoR/CoG hybrid-driven decoupling for high-precision scan stages.

The x / θ_y model of Ohnishi, Fujimoto et al. (Fig. 5, Table I, eqs. 1–7), the
thrust distribution between two x voice coil motors, and the drives built on it.
SI units inside; frequencies in Hz at every interface.
"""

from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters, load_stage, save_stage, with_payload

__all__ = ["InputError", "StageParameters", "load_stage", "save_stage", "with_payload"]
__version__ = "0.1.0"

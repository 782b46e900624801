"""The project's compiled extensions, each optional: the module, or None where it was not built.

``pip install`` builds them with the machine's C compiler (``setup.py``); where it cannot,
numpy computes the same numbers, so every caller asks here and falls back.
"""

from __future__ import annotations

import importlib
from types import ModuleType


def extension(name: str) -> ModuleType | None:
    """The extension ``stagedecouple.<name>``, or None where it was not built.

    Examples
    --------
    >>> module = extension("loop._stepkernel")
    >>> module is None or hasattr(module, "step_extremes")
    True
    """
    try:
        return importlib.import_module(f"stagedecouple.{name}")
    except ImportError:
        return None

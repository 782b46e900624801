"""The project's compiled extensions, each optional: the module, or None where it was not built.

``pip install`` builds them with the machine's C compiler (``setup.py``); where it cannot,
numpy computes the same numbers, so every caller asks here and falls back.
:func:`in_use` says which runs (``stagedecouple --version`` and the report's header print it).
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

UNITS = ("loop._stepkernel", "model._simkernel", "studies._lag", "loop._freqkernel")
"""The compiled units, each ``stagedecouple.<name>``: the step-test kernel, the sample loop
of sampled systems from rest, the online estimator's first-order lag, one stage's frequency
responses."""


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


def built(name: str) -> bool:
    """Whether the extension ``stagedecouple.<name>`` is built, found without importing it.

    :func:`importlib.util.find_spec` looks for the file the import would load (with this
    interpreter's extension suffixes) and loads nothing; only the parent package is
    imported, and the packages of :data:`UNITS` import nothing.

    Examples
    --------
    >>> built("loop._stepkernel") == (extension("loop._stepkernel") is not None)
    True
    >>> built("loop._no_such_kernel")
    False
    """
    try:
        return importlib.util.find_spec(f"stagedecouple.{name}") is not None
    except (ImportError, ValueError):
        return False


def in_use() -> tuple[str, ...]:
    """One line a compiled unit: its name and what runs, the unit or the numpy fallback.

    The step-test kernel's line names the SIMD unit it chose when it was loaded
    (``target()``: ``avx512``, ``avx2`` or ``baseline``); loading it imports no numpy (the
    kernel reads its arrays through the buffer protocol), so ``--version`` stays fast. The
    other units are only looked for (:func:`built`).

    Examples
    --------
    >>> lines = in_use()
    >>> [line.split(":")[0] for line in lines] == list(UNITS)
    True
    >>> all(line.endswith("numpy fallback") != built(u) for line, u in zip(lines, UNITS))
    True
    """
    lines = []
    for name in UNITS:
        if not built(name):
            lines.append(f"{name}: numpy fallback")
        elif name == "loop._stepkernel":
            module = extension(name)
            lines.append(f"{name}: numpy fallback" if module is None
                         else f"{name}: compiled, SIMD target {module.target()}")
        else:
            lines.append(f"{name}: compiled")
    return tuple(lines)

"""Array aliases shared by every module (one definition, so annotations agree)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "ComplexArray", "FloatArray", "StageArrays"]

FloatArray = NDArray[np.float64]
"""Real arrays (SI units unless a name says otherwise)."""
ComplexArray = NDArray[np.complex128]
"""Complex arrays: frequency responses, poles."""
BoolArray = NDArray[np.bool_]
"""Masks: which designs are stable, valid, …"""
StageArrays = Mapping[str, FloatArray]
"""Stage parameters as arrays, one key a Table I name, one element a design (the batch face)."""

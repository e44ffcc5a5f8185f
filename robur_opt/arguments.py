"""Checks of the Python API's argument values, as strict as the command line's: each refusal is one
:class:`~robur_opt.errors.UserInputError` naming the argument and what is allowed, raised before any work."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError


def whole_number(value: Any, low: int, high: int, name: str) -> int:
    """``value`` as an int if it is a whole number (an int or numpy integer, not a bool nor a float) in
    ``[low, high]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise UserInputError(f"{name}={value!r} must lie in [{low}, {high}] (a whole number)")
    return int(value)


def real_number(value: Any, low: float, high: float, name: str, unit: str = "") -> float:
    """``value`` as a float if it is a finite real number (not a bool) in ``[low, high]``."""
    suffix = f" {unit}" if unit else ""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise UserInputError(f"{name}={value!r} must lie in [{low:g}, {high:g}]{suffix} (a finite number)")
    return float(value)

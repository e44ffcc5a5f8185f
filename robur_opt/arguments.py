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


def ga_budget(population: Any, generations: Any, epsilon: Any,
              names: tuple[str, str, str] = ("population", "generations", "epsilon")) -> None:
    """The GA's budget and archive boxes, as every caller (``evolve``, ``study``, ``ro.evolve``,
    ``StudySettings``) allows them: an even population in [4, 10000], generations in [0, 100000], and two
    positive finite box sizes (horizontality [m], power [W/kg]; ``None``: checked by the caller, as the command
    line's ``--epsilon`` is); ``names``: how the caller calls them."""
    if whole_number(population, 4, 10000, names[0]) % 2:
        raise UserInputError(f"{names[0]}={population} must be even (the GA mates pairs)")
    whole_number(generations, 0, 100000, names[1])
    if epsilon is None:
        return
    if not isinstance(epsilon, (tuple, list)) or len(epsilon) != 2:
        raise UserInputError(f"{names[2]}={epsilon!r} must be two box sizes: horizontality [m], power [W/kg]")
    for value in epsilon:
        real_number(value, 1e-9, 1e6, names[2])


def real_number(value: Any, low: float, high: float, name: str, unit: str = "") -> float:
    """``value`` as a float if it is a finite real number (not a bool) in ``[low, high]``."""
    suffix = f" {unit}" if unit else ""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise UserInputError(f"{name}={value!r} must lie in [{low:g}, {high:g}]{suffix} (a finite number)")
    return float(value)

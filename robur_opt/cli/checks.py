"""Checks of command-line values shared by the subcommands (every message names the argument)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from robur_opt.errors import UserInputError


def finite_number(text: str) -> float:
    """argparse ``type`` for a real number: refuses nan and inf at parse time."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def in_range(value: float, low: float, high: float, argument: str, unit: str = "") -> float:
    """``value`` if ``low <= value <= high``, else one line naming ``argument`` and the range."""
    if not low <= value <= high:
        suffix = f" {unit}" if unit else ""
        raise UserInputError(f"{argument}={value:g}{suffix} must lie in [{low:g}, {high:g}]{suffix}")
    return value


def speed_list(speeds: Sequence[float], low: float, high: float, argument: str = "--speeds") -> list[float]:
    """Every speed in range and none twice (checked before any work)."""
    for speed in speeds:
        in_range(speed, low, high, argument, "m/s")
    repeated = sorted({s for s in speeds if list(speeds).count(s) > 1})
    if repeated:
        raise UserInputError(f"{argument} lists {', '.join(f'{s:g}' for s in repeated)} m/s more than once")
    return list(speeds)

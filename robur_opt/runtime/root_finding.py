"""Brent's bracketing root search of a scalar function, without importing :mod:`scipy.optimize`.

``scipy.optimize`` takes most of a second to import on this project's machine (it brings linear
programming, FFTs and special functions along), and the seed's trim and the airfoil fit's Reynolds law need
only a bracketed root.  :func:`bracketed_root` is Brent's method in the variant :func:`scipy.optimize.brentq`
runs (secant and inverse-quadratic steps inside the bracket, bisection when they are not short enough),
step for step: it evaluates the function at the same points and returns the same root, bit for bit
(tested against ``brentq``), so no result that rests on it moves.
"""

from __future__ import annotations

import math
from typing import Callable

DEFAULT_XTOL = 2e-12
"""Absolute tolerance on the root (``brentq``'s default)."""
DEFAULT_RTOL = 4.0 * 2.220446049250313e-16
"""Relative tolerance on the root: four machine epsilons (``brentq``'s default, its smallest allowed)."""
DEFAULT_MAX_ITERATIONS = 100


class NoRootBracketed(ValueError):
    """The function has the same sign at both ends of the interval (or is NaN somewhere on the way)."""


def bracketed_root(function: Callable[[float], float], lower: float, upper: float, xtol: float = DEFAULT_XTOL,
                   rtol: float = DEFAULT_RTOL, max_iterations: int = DEFAULT_MAX_ITERATIONS) -> float:
    """A root of ``function`` in ``[lower, upper]``, where its signs at the two ends differ, to within
    ``xtol + rtol |root|``.

    Raises
    ------
    NoRootBracketed
        The signs at the two ends do not differ, or the function returned NaN.
    RuntimeError
        No convergence within ``max_iterations`` steps.
    """
    if not (xtol > 0.0 and rtol >= DEFAULT_RTOL):
        raise ValueError(f"xtol={xtol!r} must be positive and rtol={rtol!r} at least {DEFAULT_RTOL!r}")

    def value(x: float) -> float:
        y = float(function(x))
        if math.isnan(y):
            raise NoRootBracketed(f"the function is NaN at x = {x!r}")
        return y

    # ``best`` is the latest estimate, ``previous`` the one before, ``contra`` the end of the bracket
    # on the other side of the root; ``step`` the last step taken and ``step_before`` the one before it.
    previous, best = float(lower), float(upper)
    f_previous, f_best = value(previous), value(best)
    if f_previous * f_best > 0.0:
        raise NoRootBracketed(f"the function has the same sign at {lower!r} and {upper!r}")
    if f_previous == 0.0:
        return previous
    if f_best == 0.0:
        return best
    contra = f_contra = step = step_before = 0.0
    for _ in range(max_iterations):
        if f_previous != 0.0 and f_best != 0.0 and math.copysign(1.0, f_previous) != math.copysign(1.0, f_best):
            contra, f_contra = previous, f_previous   # the root now lies between best and previous
            step = step_before = best - previous
        if abs(f_contra) < abs(f_best):   # keep the smaller residual as the estimate
            previous, best, contra = best, contra, best
            f_previous, f_best, f_contra = f_best, f_contra, f_best
        half_tolerance = (xtol + rtol * abs(best)) / 2.0
        half_bracket = (contra - best) / 2.0
        if f_best == 0.0 or abs(half_bracket) < half_tolerance:
            return best
        if abs(step_before) > half_tolerance and abs(f_best) < abs(f_previous):
            if previous == contra:   # two points: the secant
                trial = -f_best * (best - previous) / (f_best - f_previous)
            else:   # three points: inverse quadratic through the slopes to previous and to contra
                slope_previous = (f_previous - f_best) / (previous - best)
                slope_contra = (f_contra - f_best) / (contra - best)
                trial = (-f_best * (f_contra * slope_contra - f_previous * slope_previous)
                         / (slope_contra * slope_previous * (f_contra - f_previous)))
            if 2.0 * abs(trial) < min(abs(step_before), 3.0 * abs(half_bracket) - half_tolerance):
                step_before, step = step, trial   # short enough: taken
            else:
                step_before = step = half_bracket
        else:
            step_before = step = half_bracket
        previous, f_previous = best, f_best
        if abs(step) > half_tolerance:
            best += step
        else:   # never a step below the tolerance: at least half of it, towards the bracket's other end
            best += half_tolerance if half_bracket > 0.0 else -half_tolerance
        f_best = value(best)
    raise RuntimeError(f"no root to within {xtol:g} + {rtol:g} |x| after {max_iterations} steps")

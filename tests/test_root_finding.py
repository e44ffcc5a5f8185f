"""The bracketed root search is scipy's brentq step for step: the same points evaluated, the same root bit
for bit (so the trim pitch and the airfoil fit that rest on it did not move when it replaced brentq), and it
refuses what brentq refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from robur_opt.runtime.root_finding import NoRootBracketed, bracketed_root

FUNCTIONS = {
    "cubic": (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
    "cosine fixed point": (lambda x: math.cos(x) - x, 0.0, 1.0),
    "steep exponential": (lambda x: math.exp(20.0 * x) - 3.0, -1.0, 1.0),
    "flat near the root": (lambda x: (x - 0.3) ** 5, -1.0, 2.0),
    "root at an end": (lambda x: x * (x + 1.0), 0.0, 3.0),
    "reversed bracket": (lambda x: math.atan(x - 0.7), 4.0, -2.0),
    "step-like": (lambda x: math.tanh(200.0 * (x - 0.123)), -1.0, 1.0),
    "Reynolds-law shape": (lambda c: (0.1 + 0.9 / (1 + (c / 4e4) ** 4)) / (0.1 + 0.9 / (1 + (c / 2e5) ** 4)) - 0.4,
                           1e2, 1e5),
}


def _evaluations(search, function, lower, upper, **tolerances):
    points = []

    def recorded(x):
        points.append(x)
        return function(x)
    return search(recorded, lower, upper, **tolerances), points


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@pytest.mark.parametrize("xtol", [2e-12, 1e-4, 1e-8])
def test_the_same_points_and_root_as_brentq(name, xtol):
    function, lower, upper = FUNCTIONS[name]
    ours, our_points = _evaluations(bracketed_root, function, lower, upper, xtol=xtol)
    theirs, their_points = _evaluations(brentq, function, lower, upper, xtol=xtol)
    assert our_points == their_points and ours == theirs
    assert abs(function(ours)) <= abs(function(ours + 10 * xtol)) or function(ours) == 0.0


def test_random_cubics_root_for_root():
    rng = np.random.default_rng(7)
    for _ in range(200):
        roots = np.sort(rng.uniform(-3.0, 3.0, 3))
        def cubic(x):
            return float((x - roots[0]) * (x - roots[1]) * (x - roots[2]))
        lower, upper = roots[1] - rng.uniform(0.01, 1.0), roots[1] + rng.uniform(0.01, 1.0)
        if cubic(lower) * cubic(upper) > 0:
            continue
        assert bracketed_root(cubic, lower, upper) == brentq(cubic, lower, upper)


def test_refused_as_brentq_refuses_them():
    with pytest.raises(NoRootBracketed, match="same sign"):
        bracketed_root(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(NoRootBracketed, match="NaN"):
        bracketed_root(lambda x: math.nan if x > 0.5 else x - 0.7, 0.0, 1.0)
    with pytest.raises(RuntimeError, match="no root"):
        bracketed_root(lambda x: math.tanh(200.0 * (x - 0.123)), -1.0, 1.0, max_iterations=3)
    with pytest.raises(ValueError, match="xtol"):
        bracketed_root(lambda x: x, -1.0, 1.0, xtol=0.0)

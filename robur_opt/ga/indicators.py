"""Quality indicators of a two-objective front (minimisation): hypervolume and IGD+."""

from __future__ import annotations

import numpy as np


def nondominated(F: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of ``F`` that no other row dominates."""
    F = np.asarray(F, dtype=float)
    better_or_equal = np.all(F[:, None, :] <= F[None, :, :], axis=2)
    strictly_better = np.any(F[:, None, :] < F[None, :, :], axis=2)
    dominated = np.any(better_or_equal & strictly_better, axis=0)
    return ~dominated


def hypervolume_2d(F: np.ndarray, reference: tuple[float, float]) -> float:
    """Area dominated by the points ``F`` (n x 2) and bounded by ``reference``."""
    F = np.asarray(F, dtype=float).reshape(-1, 2)
    F = F[np.all(F < np.asarray(reference), axis=1)]
    if F.size == 0:
        return 0.0
    F = F[np.lexsort((F[:, 1], F[:, 0]))]           # by f1, then f2
    running_min = np.minimum.accumulate(F[:, 1])
    keep = np.concatenate([[True], F[1:, 1] < running_min[:-1]])   # the non-dominated staircase, O(n log n)
    F = F[keep]
    widths = np.diff(np.append(F[:, 0], reference[0]))
    return float(np.sum(widths * (reference[1] - F[:, 1])))


def igd_plus(F: np.ndarray, reference_front: np.ndarray) -> float:
    """IGD+ (Ishibuchi et al. 2015): mean over the reference points z of min_a ||max(a - z, 0)||."""
    F = np.asarray(F, dtype=float)
    gaps = np.maximum(F[None, :, :] - np.asarray(reference_front)[:, None, :], 0.0)
    return float(np.mean(np.min(np.sqrt(np.sum(gaps**2, axis=2)), axis=1)))

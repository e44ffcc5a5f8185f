"""Constrained non-dominated sorting, crowding distance and binary tournament (Deb et al. 2002, NSGA-II).

Constraint domination: a feasible individual beats an infeasible one; of two infeasible ones the smaller
violation wins; of two feasible ones Pareto dominance decides.
"""

from __future__ import annotations

import numpy as np


def constrained_domination(F: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """``D[i, j]`` is True when individual i constrained-dominates j."""
    feasible = violation <= 0
    le = np.all(F[:, None, :] <= F[None, :, :], axis=2)
    lt = np.any(F[:, None, :] < F[None, :, :], axis=2)
    pareto = le & lt & feasible[:, None] & feasible[None, :]
    feasible_beats = feasible[:, None] & ~feasible[None, :]
    less_violation = ~feasible[:, None] & ~feasible[None, :] & (violation[:, None] < violation[None, :])
    return pareto | feasible_beats | less_violation


def nondominated_ranks(F: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Front index (0 = best) of each individual under constraint domination."""
    dominates = constrained_domination(np.asarray(F, float), np.asarray(violation, float))
    remaining = np.ones(len(F), dtype=bool)
    ranks = np.full(len(F), -1)
    count = dominates.sum(axis=0)
    front = 0
    while remaining.any():
        current = remaining & (count == 0)
        ranks[current] = front
        remaining &= ~current
        count = count - dominates[current].sum(axis=0)
        front += 1
    return ranks


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """Crowding distance of the rows of one front (boundary points: infinity)."""
    n, m = F.shape
    distance = np.zeros(n)
    if n <= 2:
        return np.full(n, np.inf)
    for k in range(m):
        order = np.argsort(F[:, k], kind="stable")
        span = F[order[-1], k] - F[order[0], k]
        distance[order[0]] = distance[order[-1]] = np.inf
        if span > 0:
            distance[order[1:-1]] += (F[order[2:], k] - F[order[:-2], k]) / span
    return distance


def rank_and_crowding(F: np.ndarray, violation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ranks and crowding distances (crowding computed within each front of feasible individuals;
    infeasible ones get minus their violation, so less violation is preferred)."""
    ranks = nondominated_ranks(F, violation)
    crowding = np.zeros(len(F))
    feasible = violation <= 0
    for front in np.unique(ranks):
        members = np.flatnonzero((ranks == front) & feasible)
        if members.size:
            crowding[members] = crowding_distance(F[members])
    crowding[~feasible] = -violation[~feasible]
    return ranks, crowding


def survival(F: np.ndarray, violation: np.ndarray, size: int) -> np.ndarray:
    """Indices of the ``size`` best individuals: by front, then by crowding distance (NSGA-II)."""
    ranks, crowding = rank_and_crowding(F, violation)
    order = np.lexsort((-crowding, ranks))
    return order[:size]


def binary_tournament(rng: np.random.Generator, ranks: np.ndarray, crowding: np.ndarray, count: int) -> np.ndarray:
    """``count`` winners of binary tournaments: lower rank, then larger crowding, then a coin."""
    a = rng.integers(0, len(ranks), count)
    b = rng.integers(0, len(ranks), count)
    coin = rng.uniform(size=count) < 0.5
    a_wins = (ranks[a] < ranks[b]) | ((ranks[a] == ranks[b]) & (crowding[a] > crowding[b])) | (
        (ranks[a] == ranks[b]) & (crowding[a] == crowding[b]) & coin)
    return np.where(a_wins, a, b)

"""Shared test helpers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest


def _assembled_and_direct_hessians(problem, block_index: int = 1, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """An interval block's assembled Lagrangian Hessian and CasADi's Hessian of the whole interval, both at a
    perturbed guess with random multipliers."""
    block = problem.local_blocks[block_index]
    f = block.function
    z, timing, p = f.sx_in(0), f.sx_in(1), f.sx_in(2)
    c = f(z, timing, p)
    lam = ca.SX.sym("lam", c.shape[0])
    direct = ca.Function("direct", [z, timing, p, lam], [ca.triu(ca.hessian(ca.dot(lam, c), ca.vertcat(z, p))[0])])
    rng = np.random.default_rng(seed)
    w = np.concatenate(problem.w_guess) / np.concatenate(problem.w_scale)
    args = [w[block.z_indices] * (1 + 0.05 * rng.normal(size=len(block.z_indices))), list(block.timing),
            w[block.p_indices], rng.normal(size=c.shape[0])]
    return np.array(ca.densify(block.hessian(*args))), np.array(ca.densify(direct(*args)))


@pytest.fixture
def interval_hessians():
    """``problem -> (assembled, direct)`` Hessians of one interval (see :func:`_assembled_and_direct_hessians`)."""
    return _assembled_and_direct_hessians

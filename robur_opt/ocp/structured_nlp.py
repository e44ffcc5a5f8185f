"""The structured NLP a transcription fills: variable blocks, local (per-interval) and global constraints.

Local blocks share one interval Function whose Jacobian and Hessian are derived once and mapped over the
intervals (:meth:`TranscribedProblem.mapped_nlp`); global constraints (continuity, periodicity, phase, cycle
means) are linear in the decision variables.  All bounds are physical; every variable and constraint carries
the scale it is divided by.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.runtime import interval_threads_setting, runs_lane_programs
from robur_opt.ocp.interval_derivatives import IntervalFunctions, compiled_interval_functions


@dataclass
class LocalBlock:
    """Nonlinear constraints that involve one interval's variables and the global parameters only."""

    function: ca.Function       # (z_scaled, timing, p_scaled, scales) -> constraint values (divided by their scales)
    z_indices: np.ndarray       # global indices of z in w
    p_indices: np.ndarray       # global indices of p in w
    timing: tuple[float, float]  # (start, width) of the interval in normalised time: inputs, so that one
                                 # Function (and its compiled library) serves every N
    scales: np.ndarray           # the variables' and constraints' scales, an input for the same reason
    derivatives: IntervalFunctions   # its Jacobian and Lagrangian Hessian (assembled from the points)

    @property
    def jacobian(self) -> ca.Function:
        """``(z, timing, p, scales) ->`` the constraint Jacobian in ``(z, p)``."""
        return self.derivatives.jacobian

    @property
    def hessian(self) -> ca.Function:
        """``(z, timing, p, lam, scales) ->`` the upper triangle of the Lagrangian's Hessian in ``(z, p)``."""
        return self.derivatives.hessian


def interval_threads(compiled: bool, lane_programs: bool = False) -> int:
    """Threads the interval functions are mapped on: ``$ROBUR_OPT_THREADS`` when set (a pool's worker sets
    one), else two (at most the machine's cores) in CasADi's virtual machine, where two threads nearly halve
    the callbacks' time with the same iterates, and with lane programs (1.25x faster a mechanism solve), and
    one for the straight-line library, where they gained 0-10 % (docs/measurements.md)."""
    threads = interval_threads_setting()
    if threads is not None:
        return threads
    return 1 if compiled and not lane_programs else min(2, os.cpu_count() or 1)


def _mapped(function: ca.Function, n: int, threads: int) -> ca.Function:
    """``function`` mapped over ``n`` intervals on ``threads`` threads (the same values on any number)."""
    return function.map(n, "thread", threads) if threads > 1 else function.map(n)


@dataclass
class TranscribedProblem:
    """A structured NLP in scaled variables ``w_scaled`` (physical ``w = scale * w_scaled``).

    Constraints come in two kinds: *local* blocks (each interval's collocation, path and integral
    equations, which depend on that interval's variables and the global parameters only: their Jacobian
    and Hessian are derived once per interval and reused, so building the NLP is cheap), and *global*
    constraints (continuity, periodicity, phase, cycle means: linear in ``w``).  Bounds are physical;
    each constraint carries the scale it is divided by.
    """

    symbols: list[ca.SX] = field(default_factory=list)
    w_lower: list[np.ndarray] = field(default_factory=list)
    w_upper: list[np.ndarray] = field(default_factory=list)
    w_guess: list[np.ndarray] = field(default_factory=list)
    w_scale: list[np.ndarray] = field(default_factory=list)
    blocks: dict[str, tuple[int, int]] = field(default_factory=dict)
    local_blocks: list[LocalBlock] = field(default_factory=list)
    local_lower: list[np.ndarray] = field(default_factory=list)
    local_upper: list[np.ndarray] = field(default_factory=list)
    local_scale: list[np.ndarray] = field(default_factory=list)
    local_groups: list[tuple[str, int]] = field(default_factory=list)
    g: list[Any] = field(default_factory=list)
    g_lower: list[np.ndarray] = field(default_factory=list)
    g_upper: list[np.ndarray] = field(default_factory=list)
    g_scale: list[np.ndarray] = field(default_factory=list)
    g_groups: list[tuple[str, int]] = field(default_factory=list)
    compiled: bool = False   # set by mapped_nlp: whether the interval functions run as compiled C
    lane_programs: bool = False   # set by mapped_nlp: that C's point maps are lane programs (a cache miss's stand-in)

    @property
    def size(self) -> int:
        return sum(v.shape[0] for v in self.symbols)

    def variable(self, name: str, size: int, lower: Any, upper: Any, guess: Any, scale: Any) -> ca.SX:
        """A new block of decision variables; returns its physical expression ``scale * symbol``."""
        v = ca.SX.sym(name, size)
        self.blocks[name] = (self.size, size)
        self.symbols.append(v)
        for store, value in ((self.w_lower, lower), (self.w_upper, upper), (self.w_guess, guess), (self.w_scale, scale)):
            array = np.asarray(value, float)
            store.append(np.broadcast_to(array.ravel(order="F") if array.ndim > 1 else array, (size,)).copy())
        return self.physical(name)

    def position(self, name: str) -> int:
        """Where block ``name`` lies in the per-block lists (``symbols``, ``w_guess``, ``w_scale``, ...)."""
        return list(self.blocks).index(name)

    def physical(self, name: str) -> ca.SX:
        """The physical expression ``scale * symbol`` of variable block ``name`` (what :meth:`variable` returned)."""
        k = self.position(name)
        return self.symbols[k] * ca.DM(self.w_scale[k])

    def indices(self, name: str) -> np.ndarray:
        """Global indices of block ``name``."""
        start, size = self.blocks[name]
        return np.arange(start, start + size)

    def block_values(self, w: np.ndarray, name: str) -> np.ndarray:
        """The physical values of block ``name`` in a full physical vector ``w``."""
        return np.asarray(w)[self.indices(name)]

    def constrain(self, group: str, expression: Any, lower: Any, upper: Any, scale: Any = 1.0) -> None:
        """A global constraint ``lower <= expression <= upper`` (physical units, divided by ``scale``)."""
        expression = ca.vec(expression)
        n = expression.shape[0]
        self.g.append(expression)
        for store, value in ((self.g_lower, lower), (self.g_upper, upper), (self.g_scale, scale)):
            array = np.asarray(value, float)
            store.append(np.broadcast_to(array.ravel(order="F") if array.ndim > 1 else array, (n,)).copy())
        self.g_groups.append((group, n))

    def add_local(self, block: LocalBlock, lower: np.ndarray, upper: np.ndarray, scale: np.ndarray,
                  groups: list[tuple[str, int]]) -> None:
        """A local block with physical bounds and the scales its function divides by."""
        self.local_blocks.append(block)
        self.local_lower.append(lower)
        self.local_upper.append(upper)
        self.local_scale.append(scale)
        self.local_groups.extend(groups)

    # -- the NLP as IPOPT sees it ----------------------------------------------------------------
    def constraint_scale(self) -> np.ndarray:
        """The scale each constraint is divided by: locals first, then globals."""
        return np.concatenate(self.local_scale + ([np.concatenate(self.g_scale)] if self.g else []))

    def scaled_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the scaled constraints, in the order of :meth:`mapped_nlp`'s ``g``."""
        lower = np.concatenate(self.local_lower + ([np.concatenate(self.g_lower)] if self.g else []))
        upper = np.concatenate(self.local_upper + ([np.concatenate(self.g_upper)] if self.g else []))
        scale = self.constraint_scale()
        return lower / scale, upper / scale

    def constraint_groups(self) -> list[tuple[str, int]]:
        return self.local_groups + self.g_groups

    def interval_functions(self, compile: str = "never") -> list[ca.Function]:
        """The interval Function, its Jacobian and its Lagrangian Hessian as IPOPT's calls run them: compiled
        by ``compile`` (see :func:`compiled_interval_functions`; a library is generated, or the derivatives
        derived for the virtual machine, the first time only)."""
        block = self.local_blocks[0]
        return compiled_interval_functions(
            block.function, lambda: [block.function, block.jacobian, block.hessian], compile,
            lambda derived: [derived[0], *block.derivatives.derivatives_to_compile])

    def mapped_nlp(self, objective: Any, compile: str = "never") -> tuple[dict[str, Any], dict[str, ca.Function]]:
        """The NLP and its derivative functions as an MX graph that maps one interval Function, its Jacobian
        and its Lagrangian Hessian over the intervals: derived once, never copied N times (building takes
        under a second at any N).  The global constraints and the objective are linear and stay small SX
        Functions.

        ``compile`` (``never`` | ``cached`` | ``always``): run the three interval functions as compiled C
        (see :func:`compiled_interval_functions`).  The NLP's own ``g`` runs the interval Function as IPOPT's
        other calls do (compiled, it is 10x faster than the virtual machine); CasADi cannot differentiate a
        compiled library, so the solver gets the derivative functions returned here and is told not to build
        its own Lagrangian gradient (``no_nlp_grad``).
        """
        blocks = self.local_blocks
        f = blocks[0].function
        if any(b.function is not f or not np.array_equal(b.scales, blocks[0].scales) for b in blocks):
            raise ValueError("mapped_nlp needs one shared interval Function and scales")
        n_blocks = len(blocks)
        w_sx = ca.vertcat(*self.symbols)
        n = w_sx.shape[0]
        interval, interval_jac, interval_hess = self.interval_functions(compile)
        self.compiled = interval is not f   # what ran: compiled C, or CasADi's virtual machine
        self.lane_programs = runs_lane_programs(interval_hess)
        m, n_z = f.size1_out(0), f.size1_in(0)
        w = ca.MX.sym("w", n)
        z_index = np.column_stack([b.z_indices for b in blocks])
        local_index = np.vstack([z_index, np.tile(blocks[0].p_indices[:, None], (1, n_blocks))])
        Z = ca.reshape(w[z_index.ravel(order="F").tolist()], n_z, n_blocks)
        P = w[blocks[0].p_indices.tolist()]
        S0 = ca.DM([list(b.timing) for b in blocks]).T
        SC = ca.DM(blocks[0].scales)   # one column: broadcast to every interval by map
        self.threads = threads = interval_threads(self.compiled, self.lane_programs)
        g_local = ca.vec(_mapped(interval, n_blocks, threads)(Z, S0, P, SC))
        g_scale = np.concatenate(self.g_scale) if self.g else np.zeros(0)
        global_g = ca.vertcat(*self.g) / ca.DM(g_scale) if self.g else ca.SX(0, 1)
        if ca.depends_on(ca.jacobian(global_g, w_sx), w_sx) or ca.depends_on(ca.jacobian(objective, w_sx), w_sx):
            raise ValueError("global constraints and the objective must be linear in the decision variables")
        g_global, j_global = ca.Function("global_constraints", [w_sx], [global_g, ca.jacobian(global_g, w_sx)])(w)
        g = ca.vertcat(g_local, g_global)

        def scatter(sparsity: ca.Sparsity, values: Any, shape: tuple[int, int], upper: bool) -> Any:
            r, cc = (np.asarray(a) for a in sparsity.get_triplet())
            rows, cols = [], []
            for k in range(n_blocks):
                gc = local_index[cc, k]
                if upper:
                    gr = local_index[r, k]
                    rows.append(np.minimum(gr, gc))
                    cols.append(np.maximum(gr, gc))
                else:
                    rows.append(r + k * m)
                    cols.append(gc)
            keys = np.concatenate(cols) * shape[0] + np.concatenate(rows)   # column-major order = CCS order
            unique = np.unique(keys)
            # (Python ints: CasADi converts a list of numpy integers one by one, 20x slower at these sizes)
            summation = ca.DM.triplet(np.searchsorted(unique, keys).tolist(), list(range(len(keys))),
                                      ca.DM.ones(len(keys)), len(unique), len(keys))
            pattern = ca.Sparsity.triplet(shape[0], shape[1], (unique % shape[0]).tolist(),
                                          (unique // shape[0]).tolist())
            result = ca.MX.zeros(pattern)
            result.nz[:] = ca.mtimes(summation, values)   # sums the entries intervals share (parameters)
            return result

        J_local = scatter(interval_jac.sparsity_out(0), _mapped(interval_jac, n_blocks, threads)(Z, S0, P, SC).nz[:],
                          (m * n_blocks, n), False)
        lam_g, lam_f = ca.MX.sym("lam_g", g.shape[0]), ca.MX.sym("lam_f")
        LAM = ca.reshape(lam_g[: m * n_blocks], m, n_blocks)
        hessians = _mapped(interval_hess, n_blocks, threads)(Z, S0, P, LAM, SC)
        H = scatter(interval_hess.sparsity_out(0), hessians.nz[:], (n, n), True)
        f_value, f_gradient = ca.Function("objective", [w_sx], [objective, ca.gradient(objective, w_sx)])(w)
        p_empty = ca.MX.sym("p", 0)
        nlp = {"x": w, "f": f_value, "g": g}
        derivatives = {
            "grad_f": ca.Function("grad_f", [w, p_empty], [f_value, f_gradient]),
            "jac_g": ca.Function("jac_g", [w, p_empty], [g, ca.vertcat(J_local, j_global)]),
            "hess_lag": ca.Function("hess_lag", [w, p_empty, lam_f, lam_g], [H]),
        }
        return nlp, derivatives

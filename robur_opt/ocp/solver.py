"""IPOPT on a transcribed problem: scaling, options, HSL detection with fallback, warm starts, status.

Variables are scaled by their nominal magnitudes (``w = scale * w_scaled``) and constraints divided by
theirs, so that IPOPT sees quantities of order one.  The barrier strategy is the problem's unless set
(``FlightMode.cold_start_mu_strategy`` from a seed: monotone for free flight, adaptive for the others, which
converged in fewer iterations with it; adaptive from a warm start); the linear solver is MUMPS, or an HSL
solver when asked for and present, else the fallback to MUMPS is logged.  A warm start passes primal *and* dual values
(``warm_start_init_point``) with a small ``mu_init``: primal values alone help little.

An interrupt (SIGINT from Ctrl-C, or SIGTERM) during a solve is noted by a signal handler and answered at
the next iteration by an ``iteration_callback`` that asks IPOPT to stop; the solve then raises
``KeyboardInterrupt``, so no caller ever takes the interrupted iterate for a result.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.runtime import COMPILE_POLICIES, analyses_ordered, mumps_pivot_order, prepare_solve
from robur_opt.ocp.structured_nlp import TranscribedProblem

LOG = logging.getLogger(__name__)

@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT options exposed to users (``extra`` is passed through as ``ipopt.<key>``; ``mu_strategy`` None
    leaves the barrier strategy to the problem, :data:`MU_STRATEGIES`), and ``compile``: how
    the interval functions run (:data:`robur_opt.runtime.codegen.COMPILE_POLICIES`; ``auto``, the default, compiles
    the free-joint, sinusoid and wind-tunnel problems once each, in the background from their first use,
    and runs the mechanism in the loop in CasADi's virtual machine unless its library is cached)."""

    linear_solver: str = "mumps"
    tol: float = 1e-6
    max_iter: int = 1500
    mu_strategy: str | None = None
    print_level: int = 0
    max_cpu_time: float = 1800.0
    compile: str = "auto"
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.linear_solver not in LINEAR_SOLVERS:
            raise UserInputError(f"linear_solver={self.linear_solver!r} must be one of {', '.join(LINEAR_SOLVERS)}")
        if self.mu_strategy not in MU_STRATEGIES:
            raise UserInputError(f"mu_strategy={self.mu_strategy!r} must be one of "
                                 f"{', '.join(str(m) for m in MU_STRATEGIES)}")
        if self.compile not in COMPILE_POLICIES:
            raise UserInputError(f"compile={self.compile!r} must be one of {', '.join(COMPILE_POLICIES)}")

    def as_dict(self) -> dict[str, Any]:
        return {"linear_solver": self.linear_solver, "tol": self.tol, "max_iter": self.max_iter,
                "mu_strategy": self.mu_strategy, "max_cpu_time": self.max_cpu_time, "compile": self.compile,
                **self.extra}


MU_STRATEGIES = (None, "adaptive", "monotone")
"""IPOPT's barrier strategies; None: the problem's (:func:`robur_opt.ocp.run.problem_ipopt_settings`)."""
WARM_START_MU_STRATEGY = "adaptive"
"""The barrier strategy of a warm start (unless set): from a neighbouring speed's answer the monotone
strategy took 178-710 iterations a speed, the adaptive one a few tens (docs/ocp.md)."""

LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso", "pardisomkl", "spral", "wsmp")
"""IPOPT's ``linear_solver`` values.  The casadi wheel ships MUMPS and SPRAL (MUMPS is the faster:
docs/measurements.md); the HSL solvers, Pardiso and WSMP need a library it does not ship."""


@functools.lru_cache(maxsize=8)
def linear_solver_available(name: str) -> bool:
    """True when IPOPT can load ``name`` (MUMPS always; HSL ma27/ma57/ma77/ma86/ma97 only if installed)."""
    if name == "mumps":
        return True
    prepare_solve()   # MUMPS's BLAS and ordering: before the IPOPT plugin is loaded
    x = ca.SX.sym("x")
    try:
        solver = ca.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1) ** 2},
                           {"ipopt.print_level": 0, "print_time": False, "ipopt.linear_solver": name,
                            "ipopt.sb": "yes"})
        solver(x0=0)
    except RuntimeError:
        return False
    return solver.stats()["return_status"] != "Invalid_Option" and bool(solver.stats()["success"])


class _InterruptWatch(ca.Callback):
    """IPOPT's iteration callback: returns 1 (stop) once :attr:`requested` is set by a signal handler."""

    def __init__(self, sizes: dict[str, int]) -> None:
        ca.Callback.__init__(self)
        self.sizes = sizes
        self.requested = False
        self.construct("interrupt_watch", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes.get(ca.nlpsol_out(i), 0), 1)

    def eval(self, arguments: list[Any]) -> list[Any]:
        return [1 if self.requested else 0]


@contextlib.contextmanager
def _interruptible(watch: _InterruptWatch) -> Iterator[None]:
    """SIGINT and SIGTERM set ``watch.requested`` for the length of the block (main thread only); on leaving,
    the handlers are restored and a noted interrupt is raised as ``KeyboardInterrupt``."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    def note(signum: int, frame: Any) -> None:
        watch.requested = True
    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if watch.requested:
        raise KeyboardInterrupt


@dataclass
class NlpResult:
    """Outcome of one IPOPT solve (physical units)."""

    w: np.ndarray
    objective: float
    g: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    status: str
    converged: bool
    iterations: int
    build_time_s: float
    solve_time_s: float
    linear_solver: str
    violations: dict[str, float]
    compiled: bool = False   # the interval functions ran as compiled C (else CasADi's virtual machine)
    lane_programs: bool = False   # ... with their point maps as lane programs (runtime.lane_programs)
    interval_threads: int = 1   # threads the interval functions were mapped on
    ipopt_timings_s: dict[str, float] = field(default_factory=dict)   # IPOPT's t_wall_* statistics: total and
                                                                       # each callback's (nlp_f, nlp_jac_g, ...)
    analyses_ordered: int | None = None   # MUMPS analyses the compressed-ordering library ordered in this solve


WARM_START_SAME = (1e-5, 1e-8)
"""IPOPT's ``mu_init`` and warm-start bound pushes for a start from the same problem's solution (a re-solve,
a resume): it stays where it is, 0-1 iterations."""
WARM_START_NEIGHBOUR = (1e-1, 1e-2)
"""The same for a start from a neighbouring problem's solution (``warm_start["neighbour"]``: continuation
over speed): :data:`WARM_START_SAME`'s tiny pushes pin the multipliers of the other problem and took 2-6x the
iterations (docs/measurements.md)."""


def _warm_vector(warm_start: dict[str, Any], name: str, size: int, source: str) -> np.ndarray:
    """The warm start's vector ``name`` as ``size`` finite floats, or one line naming what is wrong."""
    try:
        vector = np.asarray(warm_start[name], dtype=float)
    except (KeyError, TypeError, ValueError):
        vector = None
    if vector is None or vector.shape != (size,) or not np.all(np.isfinite(vector)):
        raise UserInputError(f"--warm-start {source}: {name} must be {size} finite numbers for this problem "
                             "(a solve with the same mode, N, degree and scheme)")
    return vector


def solve_transcribed(
    problem: TranscribedProblem, objective: Any, settings: IpoptSettings | None = None,
    warm_start: dict[str, np.ndarray] | None = None,
) -> NlpResult:
    """Solve; ``warm_start`` may hold ``w``, ``lam_g``, ``lam_x`` of a previous solution (physical units), and
    ``neighbour`` (true when that solution is of another problem: see :data:`WARM_START_NEIGHBOUR`)."""
    settings = settings or IpoptSettings()
    prepare_solve()   # BLAS threads, allocator, MUMPS's BLAS and ordering: before the IPOPT plugin loads
    build_start = time.perf_counter()
    w_scale = np.concatenate(problem.w_scale)
    lbg, ubg = problem.scaled_bounds()
    g_scale = problem.constraint_scale()
    nlp, derivatives = problem.mapped_nlp(objective, settings.compile)
    linear_solver = settings.linear_solver
    if not linear_solver_available(linear_solver):
        LOG.warning("linear solver %s is not available here; falling back to MUMPS", linear_solver)
        linear_solver = "mumps"
    options = {
        "ipopt.linear_solver": linear_solver, "ipopt.tol": settings.tol, "ipopt.max_iter": settings.max_iter,
        "ipopt.mu_strategy": settings.mu_strategy or "adaptive",   # None: no problem chose (run.solve_ocp does)
        "ipopt.print_level": settings.print_level,
        "ipopt.max_cpu_time": settings.max_cpu_time, "ipopt.sb": "yes", "print_time": False, "record_time": True,
        "no_nlp_grad": True,   # the NLP's g may run a compiled library CasADi cannot differentiate; IPOPT's
                               # derivatives are the functions given here, and lam_x is IPOPT's own
        **derivatives,
    }
    if linear_solver == "mumps":
        options["ipopt.mumps_pivot_order"] = mumps_pivot_order()   # AMF on MUMPS's compressed graph, else
        # METIS (robur_opt.runtime.mumps_ordering); IpoptSettings(extra={"mumps_pivot_order": ...}) overrides it
    options.update({f"ipopt.{k}": v for k, v in settings.extra.items()})
    arguments = {"x0": np.concatenate(problem.w_guess) / w_scale, "lbx": np.concatenate(problem.w_lower) / w_scale,
                 "ubx": np.concatenate(problem.w_upper) / w_scale, "lbg": lbg, "ubg": ubg}
    if warm_start is not None:
        source = warm_start.get("source", "the warm start")
        arguments["x0"] = _warm_vector(warm_start, "w", len(w_scale), source) / w_scale
        arguments["lam_g0"] = _warm_vector(warm_start, "lam_g", len(lbg), source) * g_scale
        arguments["lam_x0"] = _warm_vector(warm_start, "lam_x", len(w_scale), source) * w_scale
        mu, push = WARM_START_NEIGHBOUR if warm_start.get("neighbour") else WARM_START_SAME
        options.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": mu,
                        "ipopt.warm_start_bound_push": push, "ipopt.warm_start_mult_bound_push": push,
                        "ipopt.warm_start_slack_bound_push": push})
    watch = _InterruptWatch({"x": len(w_scale), "f": 1, "g": len(lbg), "lam_x": len(w_scale), "lam_g": len(lbg)})
    options["iteration_callback"] = watch
    solver = ca.nlpsol("periodic_ocp", "ipopt", nlp, options)
    build_time = time.perf_counter() - build_start
    start, ordered = time.perf_counter(), analyses_ordered()
    with _interruptible(watch):
        out = solver(**arguments)
    solve_time, ordered = time.perf_counter() - start, analyses_ordered() - ordered
    stats = solver.stats()
    g_scaled = np.asarray(out["g"]).ravel()
    return NlpResult(
        w=np.asarray(out["x"]).ravel() * w_scale, objective=float(out["f"]), g=g_scaled * g_scale,
        lam_g=np.asarray(out["lam_g"]).ravel() / g_scale, lam_x=np.asarray(out["lam_x"]).ravel() / w_scale,
        status=str(stats["return_status"]), converged=bool(stats["success"]),
        iterations=int(stats.get("iter_count", -1)), build_time_s=build_time, solve_time_s=solve_time,
        linear_solver=linear_solver, violations=constraint_violations(problem, g_scaled, lbg, ubg),
        compiled=problem.compiled, lane_programs=problem.lane_programs, interval_threads=problem.threads,
        ipopt_timings_s={k[len('t_wall_'):]: float(v) for k, v in stats.items() if k.startswith('t_wall_')},
        analyses_ordered=ordered,
    )


def constraint_violations(problem: TranscribedProblem, g_scaled: np.ndarray, lower: np.ndarray,
                          upper: np.ndarray) -> dict[str, float]:
    """Largest scaled violation of each constraint group (what an infeasible solve reports)."""
    excess = np.maximum(lower - g_scaled, 0.0) + np.maximum(g_scaled - upper, 0.0)
    out: dict[str, float] = {}
    start = 0
    # local groups repeat interval by interval; globals follow
    for group, n in problem.constraint_groups():
        out[group] = max(out.get(group, 0.0), float(np.max(excess[start:start + n])) if n else 0.0)
        start += n
    return out

"""Direct collocation: the transcription object a periodic OCP is handed (swappable, as in rockit).

On each of ``N`` intervals of normalised time ``s in [0, 1]`` (physical time ``t = T s``) the state is the
Lagrange polynomial through its start value ``X_k0`` and ``degree`` collocation values ``X_kr`` at
``tau_r`` (Gauss-Legendre or Gauss-Radau points, CasADi's tables).  With ``L_j`` the basis on
``{0, tau_1..tau_d}`` and ``h = 1/N``::

    sum_j C[j, r] X_kj = h T f(X_kr, U_kr, p)          collocation equations (r = 1..d)
    X_(k+1)0 = sum_j D[j] X_kj                          continuity (D[j] = L_j(1))
    integral over [0, 1] of g  ~  sum_k sum_r W[r] h g(X_kr, U_kr, p)

where ``C[j, r] = L_j'(tau_r)`` and ``W`` are the quadrature weights of the collocation points alone (Gauss
weights for Legendre, exact for degree 2d-1; Radau IIA weights, exact for 2d-2).  ``U_kr`` are free
point variables (controls, algebraic variables, slacks) defined at the collocation points.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from robur_opt.arguments import whole_number
from robur_opt.errors import UserInputError
from robur_opt.ocp.interval_assembly import (
    interval_constraint_jacobian,
    interval_hessian_in_lanes,
    interval_jacobian_in_lanes,
    interval_lagrangian_hessian,
)
from robur_opt.ocp.interval_derivatives import IntervalFunctions, ScaleLayout, interval_functions
from robur_opt.ocp.layout import IntervalLayout, Layout
from robur_opt.ocp.structured_nlp import LocalBlock, TranscribedProblem

SCHEMES = ("radau", "legendre")
@dataclass(frozen=True)
class Collocation:
    """Collocation scheme: ``scheme`` in {radau, legendre}, ``degree`` 1..5, ``intervals`` N >= 2."""

    intervals: int = 50
    degree: int = 3
    scheme: str = "radau"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise UserInputError(f"scheme={self.scheme!r} must be one of {', '.join(SCHEMES)}")
        whole_number(self.degree, 1, 5, "degree")
        whole_number(self.intervals, 2, 2000, "intervals N")

    @property
    def tau(self) -> np.ndarray:
        """Collocation points in (0, 1]."""
        return np.asarray(ca.collocation_points(self.degree, self.scheme))

    @property
    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``C`` ((d+1) x d), ``D`` (d+1) and quadrature weights ``W`` (d)."""
        basis = [np.poly1d(row) for row in self.basis_coefficients]
        C = np.array([np.polyder(b)(self.tau) for b in basis])
        D = np.array([b(1.0) for b in basis])
        W = np.zeros(self.degree)
        for r in range(self.degree):
            point_basis = np.poly1d([1.0])
            for m in range(self.degree):
                if m != r:
                    point_basis *= np.poly1d([1.0, -self.tau[m]]) / (self.tau[r] - self.tau[m])
            W[r] = np.polyint(point_basis)(1.0)
        return C, D, W

    def times(self) -> np.ndarray:
        """Normalised times of every collocation point (N*d), interval by interval."""
        h = 1.0 / self.intervals
        return np.concatenate([(k + self.tau) * h for k in range(self.intervals)])

    @property
    def basis_coefficients(self) -> np.ndarray:
        """Polynomial coefficients (highest power first) of the Lagrange basis on ``{0, tau_1..tau_d}``:
        row j holds ``L_j``."""
        nodes = np.concatenate([[0.0], self.tau])
        rows = []
        for j in range(self.degree + 1):
            basis = np.poly1d([1.0])
            for m in range(self.degree + 1):
                if m != j:
                    basis *= np.poly1d([1.0, -nodes[m]]) / (nodes[j] - nodes[m])
            rows.append(np.pad(basis.coeffs, (self.degree + 1 - len(basis.coeffs), 0)))
        return np.array(rows)

    def check_point_basis(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """Where path constraints are checked between the collocation points: the interval's start (where
        piecewise-constant controls jump: the right-hand values) and the midpoints of consecutive nodes
        ``{0, tau_1..tau_d}``; with the basis values ``L_j`` and slopes ``L_j'`` there."""
        nodes = np.concatenate([[0.0], self.tau])
        basis = [np.poly1d(row) for row in self.basis_coefficients]
        points = np.concatenate([[0.0], 0.5 * (nodes[:-1] + nodes[1:])])
        return [(float(m), np.array([b(m) for b in basis]), np.array([np.polyder(b)(m) for b in basis]))
                for m in points]

    @functools.lru_cache(maxsize=8)
    def _derivative_coefficients(self, derivative: int) -> np.ndarray:
        coefficients = self.basis_coefficients
        for _ in range(derivative):
            coefficients = np.array([np.polyder(np.poly1d(c), 1).coeffs if np.poly1d(c).order > 0 else [0.0]
                                     for c in coefficients], dtype=object)
            width = max(len(c) for c in coefficients)
            coefficients = np.array([np.pad(np.asarray(c, float), (width - len(c), 0)) for c in coefficients])
        return coefficients

    def polynomial(self, start: np.ndarray, points: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Per-interval polynomial coefficients (N x (p+1) x n, highest power of the local time first) of the
        states' ``derivative``-th derivative with respect to normalised time."""
        values = np.concatenate([start[:, None, :], points], axis=1)  # N x (d+1) x n
        coefficients = self._derivative_coefficients(derivative) * float(self.intervals) ** derivative
        return np.einsum("jp,kjn->kpn", coefficients, values)

    def interval_of(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interval index and local time of normalised times ``s``; a boundary belongs to the interval that
        ends there (derivatives jump at the boundaries)."""
        N = self.intervals
        # np.minimum(np.maximum(.)) is np.clip's result without its wrapper's cost (re-simulations call this
        # for one point at every right-hand side)
        s = np.minimum(np.maximum(np.atleast_1d(np.asarray(s, float)), 0.0), 1.0)
        x = s * N
        # a boundary computed as (k + 1) / N (Radau's last point, a dense grid's) lands an ulp either side of
        # k + 1: taken as the boundary, so that it stays in the interval that ends there
        nearest = np.round(x)
        x = np.where(np.abs(x - nearest) < BOUNDARY_TOLERANCE, nearest, x)
        k = np.minimum(np.maximum(np.ceil(x).astype(int) - 1, 0), N - 1)
        return k, x - k

    def evaluate(self, coefficients: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Polynomials of :meth:`polynomial`'s ``coefficients`` (N x (p+1) x n) at normalised times ``s``."""
        k, local = self.interval_of(s)
        powers = local[:, None] ** np.arange(coefficients.shape[1] - 1, -1, -1)[None, :]
        return np.einsum("sp,spn->sn", powers, coefficients[k])


BOUNDARY_TOLERANCE = 1e-12
"""How close to an interval boundary (in units of intervals) a normalised time is taken as the boundary: above
the rounding of ``(k + 1) / N`` times N (an ulp of N, 4.5e-13 at N = 2000), below the 1e-9 by which a
re-simulation starts inside an interval (:mod:`robur_opt.ocp.verification`)."""

@dataclass(frozen=True)
class PointModel:
    """What happens at one collocation point: ``function(x, u, t, P, K) -> (dx/dt, path, integrands)`` (an SX
    Function; ``K`` the model's constants, valued :attr:`constants`), the path constraints' bounds and
    scales, and the sizes."""

    function: ca.Function
    path_lower: np.ndarray
    path_upper: np.ndarray
    path_scale: np.ndarray
    check: ca.Function | None = None     # (x, dx/ds, t, P, K) -> values bounded *between* the collocation points
    check_lower: np.ndarray | None = None
    check_upper: np.ndarray | None = None
    check_scale: np.ndarray | None = None
    path_rows: Layout | None = None      # which path rows each constraint name holds, when named
    check_rows: Layout | None = None
    constants: np.ndarray = field(default_factory=lambda: np.zeros(0))   # K's values (named model parameters)

    def __post_init__(self) -> None:
        """A point model of no constants may give its Functions without ``K`` (``(x, u, t, P)``): they are
        wrapped with an empty ``K``, so that the transcription calls every model alike."""
        for name in ("function", "check"):
            function = getattr(self, name)
            if function is not None and function.n_in() == 4:
                if len(self.constants):
                    raise ValueError(f"PointModel.{name} takes no constants K but {len(self.constants)} are given")
                sx = function.is_a("SXFunction")
                inputs = function.sx_in() if sx else function.mx_in()
                empty = (ca.SX if sx else ca.MX).sym("K", 0)
                object.__setattr__(self, name, ca.Function(function.name(), [*inputs, empty], function(*inputs),
                                                           [*function.name_in(), "K"], function.name_out()))

    @property
    def n_constants(self) -> int:
        return len(self.constants)

    @property
    def n_check(self) -> int:
        return 0 if self.check is None else self.check.size1_out(0)

    @property
    def nx(self) -> int:
        return self.function.size1_in(0)

    @property
    def nu(self) -> int:
        return self.function.size1_in(1)

    @property
    def n_path(self) -> int:
        return self.function.size1_out(1)

    @property
    def n_integrands(self) -> int:
        return self.function.size1_out(2)


@dataclass(frozen=True)
class GridVariables:
    """What the collocation grid carries besides the point model: the states' and point variables' bounds and
    scales (``lower``, ``upper``, ``scale`` vectors), their guesses at normalised times (``s -> n x nx``,
    ``s -> n x nu``), the lifted integrals' scales and the point variables ``held`` constant over each interval
    (piecewise-constant controls: with free values at every collocation point an optimiser can make a cost
    that is sampled at the points vanish there and hide it in between)."""

    state_info: dict[str, np.ndarray]
    point_info: dict[str, np.ndarray]
    state_guess: Callable[[np.ndarray], np.ndarray]
    point_guess: Callable[[np.ndarray], np.ndarray]
    integral_scale: np.ndarray
    held: np.ndarray | None = None


def transcribe(problem: TranscribedProblem, collocation: Collocation, model: PointModel, params: tuple[str, ...],
               grid: GridVariables) -> dict[str, Any]:
    """Add the collocation variables and equations over one period.

    ``params`` names the variable blocks that form the global parameter vector ``P`` (``P[0]`` the period).
    Each interval gets lifted integral variables ``I_k = integral over the interval of the integrands``, so
    that every nonlinear equation is local to one interval.  Returns the physical expressions ``X0``
    (nx x N start states), ``Xc`` (nx x N d), ``Uc`` (nu x N d), ``X_end`` (the state at s = 1) and
    ``means`` (the integrals over normalised time, i.e. period means).
    """
    C, D, W = collocation.coefficients
    N, d = collocation.intervals, collocation.degree
    nx, nu, n_int = model.nx, model.nu, model.n_integrands
    state_info, point_info, integral_scale = grid.state_info, grid.point_info, grid.integral_scale
    width = 1.0 / N   # of an interval, in normalised time (the SX ``h`` below is the same as an input)
    starts = np.arange(N) * width
    s_points = collocation.times()
    X0 = ca.reshape(problem.variable("X0", nx * N, np.tile(state_info["lower"], N), np.tile(state_info["upper"], N),
                                     grid.state_guess(starts).T, np.tile(state_info["scale"], N)), nx, N)
    Xc = ca.reshape(problem.variable("Xc", nx * N * d, np.tile(state_info["lower"], N * d),
                                     np.tile(state_info["upper"], N * d), grid.state_guess(s_points).T,
                                     np.tile(state_info["scale"], N * d)), nx, N * d)
    Uc = ca.reshape(problem.variable("Uc", nu * N * d, np.tile(point_info["lower"], N * d),
                                     np.tile(point_info["upper"], N * d), grid.point_guess(s_points).T,
                                     np.tile(point_info["scale"], N * d)), nu, N * d)
    integral_guess = np.zeros((n_int, N))
    for k in range(N):
        for r in range(d):
            s = (k + collocation.tau[r]) * width
            x, u = grid.state_guess(np.array([s]))[0], grid.point_guess(np.array([s]))[0]
            value = model.function(x, u, 0.0, np.concatenate([problem.w_guess[problem.position(name)]
                                                               for name in params]), model.constants)[2]
            integral_guess[:, k] += W[r] * width * np.asarray(value).ravel()
    Ik = ca.reshape(problem.variable("I", n_int * N, -np.inf, np.inf, integral_guess, np.tile(integral_scale, N)),
                    n_int, N)
    # the local function of one interval, in scaled variables
    sx0, sxc, suc, sI = ca.SX.sym("x0", nx), ca.SX.sym("xc", nx, d), ca.SX.sym("uc", nu, d), ca.SX.sym("I", n_int)
    timing = ca.SX.sym("timing", 2)   # (start, width) of the interval: inputs, so one Function serves every N
    s0, h = timing[0], timing[1]
    p_scale = np.concatenate([problem.w_scale[problem.position(name)] for name in params])
    sp = ca.SX.sym("p", len(p_scale))
    # the scales are an input of the interval functions (one Function and library for every seed and speed)
    layout = ScaleLayout.of(model, len(p_scale))
    scales = layout.vector(state=state_info["scale"], point=point_info["scale"], params=p_scale,
                           integrals=integral_scale, path=model.path_scale,
                           check=model.check_scale if model.n_check else np.zeros(0), constants=model.constants)
    sc = ca.SX.sym("scales", layout.size)
    S = layout.split(sc)
    x0 = sx0 * S["state"]
    xc = sxc * ca.repmat(S["state"], 1, d)
    uc = suc * ca.repmat(S["point"], 1, d)
    P = sp * S["params"]
    period = P[0]
    held = np.asarray(grid.held if grid.held is not None else [], dtype=int)
    local = IntervalLayout(nx, nu, model.n_path, n_int, d, held.size, model.n_check)

    def equations(with_model: bool) -> ca.SX:
        """The interval's equations in the order of ``local.rows``; without the model terms, what is left is
        linear in (z, p)."""
        residuals, paths, integral, checks = [], [], 0, []
        for r in range(d):
            slope = C[0, r] * x0
            for j in range(d):
                slope = slope + C[j + 1, r] * xc[:, j]
            rate, path, integrand = (model.function(xc[:, r], uc[:, r], period * (s0 + collocation.tau[r] * h), P,
                                                    S["constants"])
                                     if with_model else (0, ca.SX.zeros(model.n_path), 0))
            residuals.append((slope / h - period * rate) / S["state"])
            if model.n_path:
                paths.append(path / S["path"])
            integral = integral + W[r] * h * integrand
        holds = [suc[held, r] - suc[held, 0] for r in range(1, d)] if held.size else []
        if model.n_check:
            nodes = [x0] + [xc[:, j] for j in range(d)]
            for mid, values, slopes in collocation.check_point_basis():
                x_mid = sum(values[j] * nodes[j] for j in range(d + 1))
                dxds_mid = sum(slopes[j] * nodes[j] for j in range(d + 1)) / h
                checks.append(model.check(x_mid, dxds_mid, period * (s0 + mid * h), P, S["constants"]) / S["check"]
                              if with_model else ca.SX.zeros(model.n_check))
        return ca.vertcat(*residuals, *paths, (sI * S["integrals"] - integral) / S["integrals"], *holds, *checks)

    z = ca.vertcat(sx0, ca.vec(sxc), ca.vec(suc), sI)   # in the order of local.z

    def derive(key: str) -> IntervalFunctions:
        function = ca.Function("collocation_interval", [z, timing, sp, sc], [ca.cse(equations(with_model=True))])

        def derivatives() -> tuple[ca.Function, ca.Function]:
            linear_jacobian = ca.Function("collocation_linear_jac", [timing, sc],
                                          [ca.jacobian(equations(False), ca.vertcat(z, sp))])
            return (interval_constraint_jacobian(model, collocation, layout, local, linear_jacobian),
                    interval_lagrangian_hessian(model, collocation, layout, local))

        def in_lanes(jacobian: ca.Function, hessian: ca.Function) -> tuple[ca.Function, ca.Function]:
            return (interval_jacobian_in_lanes(jacobian, model, collocation, layout, local),
                    interval_hessian_in_lanes(hessian, model, collocation, layout, local))
        return IntervalFunctions(function, derivatives, key, in_lanes)

    functions = interval_functions(derive, model, collocation, (held,))
    function = functions.function
    p_indices = np.concatenate([problem.indices(name) for name in params])
    x0_idx, xc_idx, uc_idx, i_idx = (problem.indices(n) for n in ("X0", "Xc", "Uc", "I"))
    rows = local.rows
    check = [np.tile(b, d + 1) if model.n_check else np.zeros(0)
             for b in (model.check_lower, model.check_upper, model.check_scale)]

    def rows_of(collocation_rows: Any, path: np.ndarray, integrals: Any, holds: float,
                checks: np.ndarray) -> np.ndarray:
        return rows.assemble(**{"collocation": collocation_rows, "path": np.tile(path, d),
                                "interval integrals": integrals, "piecewise-constant controls": holds,
                                "path between collocation points": checks})

    lower = rows_of(0.0, model.path_lower, 0.0, 0.0, check[0])
    upper = rows_of(0.0, model.path_upper, 0.0, 0.0, check[1])
    scale = rows_of(np.tile(state_info["scale"], d), model.path_scale, integral_scale, 1.0, check[2])
    groups = [(name, rows[name].stop - rows[name].start) for name in rows.names if rows[name].stop > rows[name].start]
    for k in range(N):
        z_indices = np.concatenate([x0_idx[k * nx:(k + 1) * nx], xc_idx[k * d * nx:(k + 1) * d * nx],
                                    uc_idx[k * d * nu:(k + 1) * d * nu], i_idx[k * n_int:(k + 1) * n_int]])
        problem.add_local(LocalBlock(function, z_indices, p_indices, (float(starts[k]), width), scales, functions),
                          lower, upper, scale, groups)
    x_end = []
    for k in range(N):
        end = D[0] * X0[:, k]
        for j in range(d):
            end = end + D[j + 1] * Xc[:, k * d + j]
        x_end.append(end)
    if N > 1:
        problem.constrain("continuity", X0[:, 1:] - ca.horzcat(*x_end[:-1]), 0.0, 0.0,
                          np.tile(state_info["scale"], N - 1))
    return {"X0": X0, "Xc": Xc, "Uc": Uc, "X_end": x_end[-1], "means": ca.sum2(Ik), "interval": function}


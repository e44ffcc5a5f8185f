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
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from robur_opt.codegen import compiled_group
from robur_opt.errors import UserInputError

SCHEMES = ("radau", "legendre")
INTERVAL_COMPILE_FLAGS = tuple(os.environ.get("ROBUR_OPT_OCP_CFLAGS", "-O1").split()) + ("-fPIC", "-shared")
"""gcc flags for the interval functions.  Measured here on the free-flight interval (degree 3): at -O1 the
point-assembled Hessian (4 MB of C) compiles in 31 s and runs 4x faster than in CasADi's virtual machine,
the Jacobian in 23 s and 5x; the Hessian derived of the whole interval (15 MB) took 175 s at -O1 and
6.5 minutes at -O2, and -O0 ran only 1.5x faster than the virtual machine."""
INTERVAL_DERIVATIVES_VERSION = "point-jacobian-hessian-2"
"""Part of the cache key of compiled interval functions: change it when the way the Jacobian or Hessian is
built from the interval Function changes."""


@dataclass(frozen=True)
class Collocation:
    """Collocation scheme: ``scheme`` in {radau, legendre}, ``degree`` 1..5, ``intervals`` N >= 2."""

    intervals: int = 50
    degree: int = 3
    scheme: str = "radau"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise UserInputError(f"scheme={self.scheme!r} must be one of {', '.join(SCHEMES)}")
        if not 1 <= self.degree <= 5:
            raise UserInputError(f"degree={self.degree} must lie in [1, 5]")
        if not 2 <= self.intervals <= 2000:
            raise UserInputError(f"intervals N={self.intervals} must lie in [2, 2000]")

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
        s = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, 1.0)
        k = np.clip(np.ceil(s * N).astype(int) - 1, 0, N - 1)
        return k, s * N - k

    def interpolate(self, start: np.ndarray, points: np.ndarray, s: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Evaluate the state polynomials (or their ``derivative``-th s-derivative) at normalised times ``s``.

        ``start``: N x n (X_k0), ``points``: N x d x n (X_kr).
        """
        coefficients = self.polynomial(start, points, derivative)
        k, local = self.interval_of(s)
        powers = local[:, None] ** np.arange(coefficients.shape[1] - 1, -1, -1)[None, :]
        return np.einsum("sp,spn->sn", powers, coefficients[k])


@dataclass
class LocalBlock:
    """Nonlinear constraints that involve one interval's variables and the global parameters only."""

    function: ca.Function       # (z_scaled, timing, p_scaled) -> constraint values (divided by their scales)
    z_indices: np.ndarray       # global indices of z in w
    p_indices: np.ndarray       # global indices of p in w
    timing: tuple[float, float]  # (start, width) of the interval in normalised time: inputs, so that one
                                 # Function (and its compiled library) serves every N
    hessian: ca.Function | None = None  # (z, timing, p, lam) -> upper triangle of the Lagrangian's Hessian
                                        # in (z, p); derived from ``function`` when None
    jacobian: ca.Function | None = None  # (z, timing, p) -> Jacobian in (z, p); derived when None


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
        return v * ca.DM(self.w_scale[-1])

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

    def mapped_nlp(self, objective: Any, compile: str = "never") -> tuple[dict[str, Any], dict[str, ca.Function]]:
        """The NLP and its derivative functions as an MX graph that maps one interval Function, its Jacobian
        and its Lagrangian Hessian over the intervals: derived once, never copied N times (building takes
        under a second at any N).  The global constraints and the objective are linear and stay small SX
        Functions.

        ``compile`` (``never`` | ``cached`` | ``always``): run the three interval functions as compiled C
        (see :func:`compiled_interval_functions`).  The NLP's own ``g`` keeps the SX interval Function, which
        CasADi can differentiate; IPOPT's calls go through the given ``jac_g``/``hess_lag``/``grad_f``.
        """
        blocks = self.local_blocks
        f = blocks[0].function
        if any(b.function is not f for b in blocks):
            raise ValueError("mapped_nlp needs one shared interval Function")
        n_blocks = len(blocks)
        w_sx = ca.vertcat(*self.symbols)
        n = w_sx.shape[0]
        z, timing, p = f.sx_in(0), f.sx_in(1), f.sx_in(2)
        c = f(z, timing, p)
        zp = ca.vertcat(z, p)
        lam = ca.SX.sym("lam", c.shape[0])
        interval_jac = blocks[0].jacobian or ca.Function(f"{f.name()}_jac", [z, timing, p], [ca.jacobian(c, zp)])
        interval_hess = blocks[0].hessian or ca.Function(f"{f.name()}_hess", [z, timing, p, lam],
                                                         [ca.triu(ca.hessian(ca.dot(lam, c), zp)[0])])
        interval, interval_jac, interval_hess = compiled_interval_functions(f, interval_jac, interval_hess, compile)
        m, n_z = c.shape[0], z.shape[0]
        w = ca.MX.sym("w", n)
        z_index = np.column_stack([b.z_indices for b in blocks])
        local_index = np.vstack([z_index, np.tile(blocks[0].p_indices[:, None], (1, n_blocks))])
        Z = ca.reshape(w[list(z_index.ravel(order="F"))], n_z, n_blocks)
        P = w[list(blocks[0].p_indices)]
        S0 = ca.DM([list(b.timing) for b in blocks]).T
        g_local = ca.vec(interval.map(n_blocks)(Z, S0, P))
        g_local_exact = ca.vec(f.map(n_blocks)(Z, S0, P))   # differentiable, for CasADi's own use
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
            summation = ca.DM.triplet(list(np.searchsorted(unique, keys)), list(range(len(keys))),
                                      ca.DM.ones(len(keys)), len(unique), len(keys))
            pattern = ca.Sparsity.triplet(shape[0], shape[1], list(unique % shape[0]), list(unique // shape[0]))
            result = ca.MX.zeros(pattern)
            result.nz[:] = ca.mtimes(summation, values)   # sums the entries intervals share (parameters)
            return result

        J_local = scatter(interval_jac.sparsity_out(0), interval_jac.map(n_blocks)(Z, S0, P).nz[:],
                          (m * n_blocks, n), False)
        lam_g, lam_f = ca.MX.sym("lam_g", g.shape[0]), ca.MX.sym("lam_f")
        LAM = ca.reshape(lam_g[: m * n_blocks], m, n_blocks)
        H = scatter(interval_hess.sparsity_out(0), interval_hess.map(n_blocks)(Z, S0, P, LAM).nz[:], (n, n), True)
        f_value, f_gradient = ca.Function("objective", [w_sx], [objective, ca.gradient(objective, w_sx)])(w)
        p_empty = ca.MX.sym("p", 0)
        nlp = {"x": w, "f": f_value, "g": ca.vertcat(g_local_exact, g_global)}
        derivatives = {
            "grad_f": ca.Function("grad_f", [w, p_empty], [f_value, f_gradient]),
            "jac_g": ca.Function("jac_g", [w, p_empty], [g, ca.vertcat(J_local, j_global)]),
            "hess_lag": ca.Function("hess_lag", [w, p_empty, lam_f, lam_g], [H]),
        }
        return nlp, derivatives


@dataclass(frozen=True)
class PointModel:
    """What happens at one collocation point: ``function(x, u, t, P) -> (dx/dt, path, integrands)`` (an SX
    Function), the path constraints' bounds and scales, and the sizes."""

    function: ca.Function
    path_lower: np.ndarray
    path_upper: np.ndarray
    path_scale: np.ndarray
    check: ca.Function | None = None     # (x, dx/ds, t, P) -> values bounded *between* the collocation points
    check_lower: np.ndarray | None = None
    check_upper: np.ndarray | None = None
    check_scale: np.ndarray | None = None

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


def compiled_interval_functions(interval: ca.Function, jacobian: ca.Function, hessian: ca.Function,
                                policy: str) -> list[ca.Function]:
    """The interval Function, its Jacobian and its Lagrangian Hessian as one compiled library, cached under
    the interval Function's serialisation (which determines the other two), by ``policy`` (``never`` |
    ``cached`` | ``always``, see :data:`robur_opt.codegen.COMPILE_POLICIES`)."""
    key = f"{INTERVAL_DERIVATIVES_VERSION}:{interval.serialize()}"
    return compiled_group(interval.name(), [interval, jacobian, hessian], key, policy, INTERVAL_COMPILE_FLAGS)


def _point_terms(model: PointModel, state_scale: np.ndarray, point_scale: np.ndarray, p_scale: np.ndarray,
                 integral_scale: np.ndarray) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """The nonlinear terms one collocation point puts into its interval's equations, on scaled symbols
    ``(x, u, p, sigma, weight)`` (``sigma`` its normalised time, ``weight`` = ``W_r h``): ``-T f / scale``
    (collocation residual), ``path / scale`` and ``-weight g / scale`` (lifted integral), in that order."""
    xs, us, ps = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("p", len(p_scale))
    sigma, weight = ca.SX.sym("sigma"), ca.SX.sym("weight")
    P = ps * ca.DM(p_scale)
    rate, path, integrand = model.function(xs * ca.DM(state_scale), us * ca.DM(point_scale), P[0] * sigma, P)
    terms = ca.vertcat(-P[0] * rate / ca.DM(state_scale),
                       path / ca.DM(model.path_scale) if model.n_path else ca.SX(0, 1),
                       -weight * integrand / ca.DM(integral_scale))
    return (xs, us, ps, sigma, weight), terms


def _check_terms(model: PointModel, state_scale: np.ndarray, p_scale: np.ndarray) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """A check point's scaled values on scaled symbols ``(x, dx/ds, p, sigma)``."""
    xs, ds, ps, sigma = ca.SX.sym("x", model.nx), ca.SX.sym("dxds", model.nx), ca.SX.sym("p", len(p_scale)), \
        ca.SX.sym("sigma")
    P = ps * ca.DM(p_scale)
    values = model.check(xs * ca.DM(state_scale), ds * ca.DM(state_scale), P[0] * sigma, P) / ca.DM(model.check_scale)
    return (xs, ds, ps, sigma), values


def interval_lagrangian_hessian(model: PointModel, collocation: Collocation, state_scale: np.ndarray,
                                point_scale: np.ndarray, p_scale: np.ndarray, integral_scale: np.ndarray,
                                n_z: int, n_constraints: int) -> ca.Function:
    """The interval Lagrangian's Hessian assembled from one *point* Hessian called at each collocation point.

    Of an interval's equations only the model terms are nonlinear, and each involves one collocation point
    (its state, point variables and the parameters): ``-T f(x_r, u_r, t_r, P) / scale`` in the collocation
    residuals, the path constraints, and ``-W_r h g(x_r, u_r, t_r, P) / scale`` in the lifted integral.  So
    ``d^2(lam . c)`` is the sum over the points of the Hessian of the point Lagrangian in ``(x_r, u_r, P)``:
    a Function a ``degree``-th the size of the interval's, which is what makes compiling it affordable
    (gcc's time grows faster than linearly with a function's size).  Same inputs and meaning as the
    Hessian :meth:`TranscribedProblem.mapped_nlp` derives directly (checked equal in the tests).
    """
    nx, nu, n_path, n_int, d = model.nx, model.nu, model.n_path, model.n_integrands, collocation.degree
    n_p = len(p_scale)
    _, _, W = collocation.coefficients
    (xs, us, ps, sigma, weight), terms = _point_terms(model, state_scale, point_scale, p_scale, integral_scale)
    mu_rate, mu_path, mu_integral = ca.SX.sym("mu_rate", nx), ca.SX.sym("mu_path", n_path), ca.SX.sym("mu_I", n_int)
    lagrangian = ca.dot(ca.vertcat(mu_rate, mu_path, mu_integral), terms)
    point_hessian = ca.Function("collocation_point_hess", [xs, us, ps, sigma, weight, mu_rate, mu_path, mu_integral],
                                [ca.cse(ca.triu(ca.hessian(lagrangian, ca.vertcat(xs, us, ps))[0]))])
    z, timing, p, lam = ca.MX.sym("z", n_z), ca.MX.sym("timing", 2), ca.MX.sym("p", n_p), ca.MX.sym("lam", n_constraints)
    n_zp, n_y = n_z + n_p, nx + nu + n_p
    hessian = ca.MX(n_zp, n_zp)
    for r in range(d):
        x_index = nx + r * nx + np.arange(nx)
        u_index = nx + d * nx + r * nu + np.arange(nu)
        index = np.concatenate([x_index, u_index, n_z + np.arange(n_p)])   # increasing: triu maps to triu
        selection = ca.DM.triplet(list(index), list(range(n_y)), ca.DM.ones(n_y), n_zp, n_y)
        H_r = point_hessian(z[list(x_index)], z[list(u_index)], p, timing[0] + collocation.tau[r] * timing[1],
                            W[r] * timing[1], lam[r * nx:(r + 1) * nx],
                            lam[d * nx + r * n_path:d * nx + (r + 1) * n_path],
                            lam[d * (nx + n_path):d * (nx + n_path) + n_int])
        hessian = hessian + ca.mtimes([selection, H_r, selection.T])
    if model.n_check:
        hessian = hessian + _check_hessian(model, collocation, state_scale, p_scale, z, timing, p, lam,
                                           n_constraints - (d + 1) * model.n_check)
    return ca.Function("collocation_interval_hess", [z, timing, p, lam], [hessian])


def interval_constraint_jacobian(model: PointModel, collocation: Collocation, state_scale: np.ndarray,
                                 point_scale: np.ndarray, p_scale: np.ndarray, integral_scale: np.ndarray,
                                 n_z: int, linear_jacobian: ca.Function) -> ca.Function:
    """The interval equations' Jacobian assembled like the Hessian (see :func:`interval_lagrangian_hessian`):
    the linear part (``linear_jacobian``, a function of the interval's width only) plus, at each collocation
    point, the Jacobian of its model terms in ``(x_r, u_r, P)`` and, at each check point, the check's
    Jacobian mapped through the interpolation.  Checked equal to CasADi's Jacobian of the whole interval."""
    nx, nu, n_path, n_int, d = model.nx, model.nu, model.n_path, model.n_integrands, collocation.degree
    n_p, n_check = len(p_scale), model.n_check
    _, _, W = collocation.coefficients
    (xs, us, ps, sigma, weight), terms = _point_terms(model, state_scale, point_scale, p_scale, integral_scale)
    point_jacobian = ca.Function("collocation_point_jac", [xs, us, ps, sigma, weight],
                                 [ca.cse(ca.jacobian(terms, ca.vertcat(xs, us, ps)))])
    m, n_zp, n_y, n_terms = linear_jacobian.size1_out(0), n_z + n_p, nx + nu + n_p, terms.shape[0]
    z, timing, p = ca.MX.sym("z", n_z), ca.MX.sym("timing", 2), ca.MX.sym("p", n_p)
    jacobian = linear_jacobian(timing)
    for r in range(d):
        x_index = nx + r * nx + np.arange(nx)
        u_index = nx + d * nx + r * nu + np.arange(nu)
        columns = ca.DM.triplet(list(range(n_y)), list(np.concatenate([x_index, u_index, n_z + np.arange(n_p)])),
                                ca.DM.ones(n_y), n_y, n_zp)
        rows = np.concatenate([r * nx + np.arange(nx), d * nx + r * n_path + np.arange(n_path),
                               d * (nx + n_path) + np.arange(n_int)])
        placement = ca.DM.triplet(list(rows), list(range(n_terms)), ca.DM.ones(n_terms), m, n_terms)
        J_r = point_jacobian(z[list(x_index)], z[list(u_index)], p, timing[0] + collocation.tau[r] * timing[1],
                             W[r] * timing[1])
        jacobian = jacobian + ca.mtimes([placement, J_r, columns])
    if n_check:
        (cx, cds, cps, check_sigma), values = _check_terms(model, state_scale, p_scale)
        check_jacobian = ca.Function("collocation_check_jac", [cx, cds, cps, check_sigma],
                                     [ca.cse(ca.jacobian(values, ca.vertcat(cx, cds, cps)))])
        first = m - (d + 1) * n_check
        for e, (mid, M, x_mid, d_mid) in enumerate(_check_maps(collocation, nx, n_z, n_p, z, timing, p)):
            placement = ca.DM.triplet(list(first + e * n_check + np.arange(n_check)), list(range(n_check)),
                                      ca.DM.ones(n_check), m, n_check)
            J_e = check_jacobian(x_mid, d_mid, p, timing[0] + mid * timing[1])
            jacobian = jacobian + ca.mtimes([placement, J_e, M])
    return ca.Function("collocation_interval_jac", [z, timing, p], [jacobian])


def _check_maps(collocation: Collocation, nx: int, n_z: int, n_p: int, z: ca.MX, timing: ca.MX, p: ca.MX
                ) -> list[tuple[float, ca.MX, ca.MX, ca.MX]]:
    """Per check point: its local time, the linear map ``M`` from ``(z, p)`` to ``(x, dx/ds, p)`` there, and
    the interpolated state and slope."""
    d = collocation.degree
    n_zp = n_z + n_p
    rows = np.repeat(np.arange(nx), d + 1)   # node j's component i lies at z[j nx + i] (x0, then Xc)
    cols = (np.arange(d + 1)[None, :] * nx + np.arange(nx)[:, None]).ravel()
    p_map = ca.DM.triplet(list(range(n_p)), list(n_z + np.arange(n_p)), ca.DM.ones(n_p), n_p, n_zp)
    maps = []
    for mid, basis, slopes in collocation.check_point_basis():
        value_map = ca.DM.triplet(list(rows), list(cols), ca.DM(np.tile(basis, nx)), nx, n_zp)
        slope_map = ca.DM.triplet(list(rows), list(cols), ca.DM(np.tile(slopes, nx)), nx, n_zp)
        zp = ca.vertcat(z, p)
        maps.append((mid, ca.vertcat(value_map, slope_map / timing[1], p_map), ca.mtimes(value_map, zp),
                     ca.mtimes(slope_map, zp) / timing[1]))
    return maps


def _check_hessian(model: PointModel, collocation: Collocation, state_scale: np.ndarray, p_scale: np.ndarray,
                   z: ca.MX, timing: ca.MX, p: ca.MX, lam: ca.MX, first: int) -> ca.MX:
    """Hessian (upper triangle, in (z, p)) of the between-point checks' Lagrangian: each check is a function
    of the interpolated state ``x = sum_j L_j X_j``, its slope ``sum_j L_j' X_j / h`` and the parameters,
    all linear in the interval's start and collocation states, so its Hessian is ``M^T H_y M``."""
    nx, n_check, n_p = model.nx, model.n_check, len(p_scale)
    (xs, ds, ps, sigma), values = _check_terms(model, state_scale, p_scale)
    mu = ca.SX.sym("mu", n_check)
    y = ca.vertcat(xs, ds, ps)
    check_hessian = ca.Function("collocation_check_hess", [xs, ds, ps, sigma, mu],
                                [ca.cse(ca.hessian(ca.dot(mu, values), y)[0])])
    n_zp = z.shape[0] + n_p
    total = ca.MX(n_zp, n_zp)
    for e, (mid, M, x_mid, d_mid) in enumerate(_check_maps(collocation, nx, z.shape[0], n_p, z, timing, p)):
        H_y = check_hessian(x_mid, d_mid, p, timing[0] + mid * timing[1], lam[first + e * n_check:first + (e + 1) * n_check])
        total = total + ca.triu(ca.mtimes([M.T, H_y, M]))
    return total


def transcribe(
    problem: TranscribedProblem,
    collocation: Collocation,
    model: PointModel,
    params: tuple[str, ...],
    state_info: dict[str, np.ndarray],
    point_info: dict[str, np.ndarray],
    state_guess: Callable[[np.ndarray], np.ndarray],
    point_guess: Callable[[np.ndarray], np.ndarray],
    integral_scale: np.ndarray,
    constant_per_interval: np.ndarray | None = None,
) -> dict[str, Any]:
    """Add the collocation variables and equations over one period.

    ``constant_per_interval`` lists point variables held constant over each interval (piecewise-constant
    controls): with free values at every collocation point an optimiser can make a cost that is sampled at
    the points vanish there and hide it in between.

    ``params`` names the variable blocks that form the global parameter vector ``P`` (``P[0]`` the period).
    Each interval gets lifted integral variables ``I_k = integral over the interval of the integrands``, so
    that every nonlinear equation is local to one interval.  Returns the physical expressions ``X0``
    (nx x N start states), ``Xc`` (nx x N d), ``Uc`` (nu x N d), ``X_end`` (the state at s = 1) and
    ``means`` (the integrals over normalised time, i.e. period means).
    """
    C, D, W = collocation.coefficients
    N, d = collocation.intervals, collocation.degree
    nx, nu, n_int = model.nx, model.nu, model.n_integrands
    h = 1.0 / N
    starts = np.arange(N) * h
    s_points = collocation.times()
    X0 = ca.reshape(problem.variable("X0", nx * N, np.tile(state_info["lower"], N), np.tile(state_info["upper"], N),
                                     state_guess(starts).T, np.tile(state_info["scale"], N)), nx, N)
    Xc = ca.reshape(problem.variable("Xc", nx * N * d, np.tile(state_info["lower"], N * d),
                                     np.tile(state_info["upper"], N * d), state_guess(s_points).T,
                                     np.tile(state_info["scale"], N * d)), nx, N * d)
    Uc = ca.reshape(problem.variable("Uc", nu * N * d, np.tile(point_info["lower"], N * d),
                                     np.tile(point_info["upper"], N * d), point_guess(s_points).T,
                                     np.tile(point_info["scale"], N * d)), nu, N * d)
    integral_guess = np.zeros((n_int, N))
    for k in range(N):
        for r in range(d):
            s = (k + collocation.tau[r]) * h
            x, u = state_guess(np.array([s]))[0], point_guess(np.array([s]))[0]
            value = model.function(x, u, 0.0, np.concatenate([problem.w_guess[problem_index(problem, name)]
                                                               for name in params]))[2]
            integral_guess[:, k] += W[r] * h * np.asarray(value).ravel()
    Ik = ca.reshape(problem.variable("I", n_int * N, -np.inf, np.inf, integral_guess, np.tile(integral_scale, N)),
                    n_int, N)
    # the local function of one interval, in scaled variables
    sx0, sxc, suc, sI = ca.SX.sym("x0", nx), ca.SX.sym("xc", nx, d), ca.SX.sym("uc", nu, d), ca.SX.sym("I", n_int)
    timing = ca.SX.sym("timing", 2)   # (start, width) of the interval: inputs, so one Function serves every N
    s0, h = timing[0], timing[1]
    p_scale = np.concatenate([problem.w_scale[problem_index(problem, name)] for name in params])
    sp = ca.SX.sym("p", len(p_scale))
    x0 = sx0 * ca.DM(state_info["scale"])
    xc = sxc * ca.repmat(ca.DM(state_info["scale"]), 1, d)
    uc = suc * ca.repmat(ca.DM(point_info["scale"]), 1, d)
    P = sp * ca.DM(p_scale)
    period = P[0]
    held = np.asarray(constant_per_interval if constant_per_interval is not None else [], dtype=int)

    def equations(with_model: bool) -> ca.SX:
        """The interval's equations; without the model terms, what is left is linear in (z, p)."""
        residuals, paths, integral, checks = [], [], 0, []
        for r in range(d):
            slope = C[0, r] * x0
            for j in range(d):
                slope = slope + C[j + 1, r] * xc[:, j]
            rate, path, integrand = (model.function(xc[:, r], uc[:, r], period * (s0 + collocation.tau[r] * h), P)
                                     if with_model else (0, ca.SX.zeros(model.n_path), 0))
            residuals.append((slope / h - period * rate) / ca.DM(state_info["scale"]))
            if model.n_path:
                paths.append(path / ca.DM(model.path_scale))
            integral = integral + W[r] * h * integrand
        holds = [suc[held, r] - suc[held, 0] for r in range(1, d)] if held.size else []
        if model.n_check:
            nodes = [x0] + [xc[:, j] for j in range(d)]
            for mid, values, slopes in collocation.check_point_basis():
                x_mid = sum(values[j] * nodes[j] for j in range(d + 1))
                dxds_mid = sum(slopes[j] * nodes[j] for j in range(d + 1)) / h
                checks.append(model.check(x_mid, dxds_mid, period * (s0 + mid * h), P) / ca.DM(model.check_scale)
                              if with_model else ca.SX.zeros(model.n_check))
        return ca.vertcat(*residuals, *paths, (sI * ca.DM(integral_scale) - integral) / ca.DM(integral_scale),
                          *holds, *checks)

    local = equations(with_model=True)
    z = ca.vertcat(sx0, ca.vec(sxc), ca.vec(suc), sI)
    function = ca.Function("collocation_interval", [z, timing, sp], [ca.cse(local)])
    linear_jacobian = ca.Function("collocation_linear_jac", [timing], [ca.jacobian(equations(False), ca.vertcat(z, sp))])
    jacobian = interval_constraint_jacobian(model, collocation, state_info["scale"], point_info["scale"], p_scale,
                                            integral_scale, z.shape[0], linear_jacobian)
    hessian = interval_lagrangian_hessian(model, collocation, state_info["scale"], point_info["scale"], p_scale,
                                          integral_scale, z.shape[0], local.shape[0])
    p_indices = np.concatenate([problem.indices(name) for name in params])
    x0_idx, xc_idx, uc_idx, i_idx = (problem.indices(n) for n in ("X0", "Xc", "Uc", "I"))
    n_res, n_path = d * nx, d * model.n_path
    for k in range(N):
        z_indices = np.concatenate([x0_idx[k * nx:(k + 1) * nx], xc_idx[k * d * nx:(k + 1) * d * nx],
                                    uc_idx[k * d * nu:(k + 1) * d * nu], i_idx[k * n_int:(k + 1) * n_int]])
        n_hold = held.size * (d - 1)
        n_check = (d + 1) * model.n_check
        check_bounds = [np.tile(b, d + 1) if model.n_check else np.zeros(0)
                        for b in (model.check_lower, model.check_upper, model.check_scale)]
        lower = np.concatenate([np.zeros(n_res), np.tile(model.path_lower, d), np.zeros(n_int + n_hold),
                                check_bounds[0]])
        upper = np.concatenate([np.zeros(n_res), np.tile(model.path_upper, d), np.zeros(n_int + n_hold),
                                check_bounds[1]])
        scale = np.concatenate([np.tile(state_info["scale"], d), np.tile(model.path_scale, d), integral_scale,
                                np.ones(n_hold), check_bounds[2]])
        groups = [("collocation", n_res), ("path", n_path), ("interval integrals", n_int),
                  ("piecewise-constant controls", n_hold), ("path between collocation points", n_check)]
        problem.add_local(LocalBlock(function, z_indices, p_indices, (float(starts[k]), 1.0 / N), hessian, jacobian),
                          lower, upper, scale,
                          [g for g in groups if g[1]])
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


def problem_index(problem: TranscribedProblem, name: str) -> int:
    """Position of block ``name`` in the problem's lists."""
    return list(problem.blocks).index(name)

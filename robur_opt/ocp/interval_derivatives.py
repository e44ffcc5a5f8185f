"""The derivatives of one collocation interval, assembled from its points, derived once and reused.

Of an interval's equations only the model terms are nonlinear, and each involves one collocation point (or
one between-point check): the interval's Jacobian and Lagrangian Hessian are sums of small point Jacobians
and Hessians placed by constant maps (:func:`interval_constraint_jacobian`,
:func:`interval_lagrangian_hessian`).  :func:`interval_functions` keeps what it derived for a point model,
scales and scheme in memory, so the crank-mode combinations of a mechanism solve, a sweep's speeds with one
seed, or repeated solves derive them once (the derivation of the mechanism's point Hessians takes 10-15 s);
:func:`compiled_interval_functions` runs them as compiled C, cached on disk.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import logging
import os
import sys
import tempfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import casadi as ca
import numpy as np

from robur_opt import lane_maps
from robur_opt.codegen import cache_folder, compiled_group
from robur_opt.lane_maps import call_in_lanes

if TYPE_CHECKING:
    from robur_opt.ocp.collocation import Collocation, PointModel
    from robur_opt.ocp.layout import IntervalLayout

LOG = logging.getLogger(__name__)

INTERVAL_COMPILE_FLAGS = tuple(os.environ.get("ROBUR_OPT_OCP_CFLAGS", "-Og").split()) + ("-fPIC", "-shared")
"""gcc flags for the interval functions: -Og, as fast a library as -O1 (the same iterates, bit for bit) for
two thirds of gcc's time, the best trade of those measured (docs/measurements.md);
``$ROBUR_OPT_OCP_CFLAGS`` overrides it."""
INTERVAL_DERIVATIVES_VERSION = "point-jacobian-hessian-5-lane-maps"
"""Part of the cache key of compiled interval functions, with the digest of the code that builds them
(this module and the transcription: :func:`_derivation_source`) and of the code that writes the lane code
(:func:`robur_opt.lane_maps.cache_key`): a library is rebuilt whenever the way its Functions are built
changes."""



_DERIVED: OrderedDict[str, "IntervalFunctions"] = OrderedDict()
DERIVED_KEPT = 4
"""How many derived interval functions stay in memory (least recently used dropped)."""


@dataclass(frozen=True)
class ScaleLayout:
    """Where each group of scales lies in the ``scales`` input of the interval functions: the states', the
    point variables', the parameters', the lifted integrals', the path constraints' and the checks' (the
    scales are inputs, not constants, so one Function, and one compiled library, serves every seed, speed
    and vehicle whose scales differ)."""

    sizes: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, model: "PointModel", n_params: int) -> "ScaleLayout":
        return cls((("state", model.nx), ("point", model.nu), ("params", n_params),
                    ("integrals", model.n_integrands), ("path", model.n_path), ("check", model.n_check)))

    @property
    def size(self) -> int:
        return sum(n for _, n in self.sizes)

    @property
    def n_params(self) -> int:
        return dict(self.sizes)["params"]

    def split(self, scales: Any) -> dict[str, Any]:
        """The groups of a ``scales`` vector (symbolic or numeric), by name."""
        out, start = {}, 0
        for name, n in self.sizes:
            out[name] = scales[start:start + n]
            start += n
        return out

    def vector(self, **groups: np.ndarray) -> np.ndarray:
        """The ``scales`` vector of named groups."""
        return np.concatenate([np.broadcast_to(np.asarray(groups[name], float), (n,)) for name, n in self.sizes])


@functools.lru_cache(maxsize=1)
def _derivation_source() -> str:
    """The source of the code that derives the interval functions (this module and the transcription): part
    of the disk cache's key, so that a change of the derivation never loads what the old code derived."""
    from robur_opt.ocp import collocation

    return hashlib.sha256((inspect.getsource(collocation) + inspect.getsource(sys.modules[__name__])).encode()
                          ).hexdigest()


DERIVATIVES_FILES_KEPT = 8
"""How many ``derivatives_*.casadi`` files the cache keeps (the least recently used beyond are deleted when
another is written): each solve kind, scheme and code version makes its own, the mechanism's near 90 MB."""


def prune_derivatives(folder: Path, keep: int = DERIVATIVES_FILES_KEPT) -> list[Path]:
    """Delete all but the ``keep`` most recently used derivatives files in ``folder`` (files this module
    made, by their name); returns those deleted."""
    files = sorted(folder.glob("derivatives_*.casadi"), key=lambda f: f.stat().st_mtime, reverse=True)
    removed = []
    for stale in files[keep:]:
        try:
            stale.unlink()
            removed.append(stale)
        except OSError:   # another process removed or holds it: leave it
            pass
    return removed


class IntervalFunctions:
    """An interval Function with its Jacobian and Lagrangian Hessian, derived on first use.

    Their derivation (mostly the point Hessians' ``ca.cse``) takes seconds, for the mechanism in the loop
    most of its build (docs/measurements.md); a compiled library in the cache is keyed by the interval
    Function alone and needs neither, so a solve with the library cached does not derive them.  When they
    are needed (the virtual machine runs them, or a library is generated) they come from the disk cache
    when a process derived them before (``derivatives_<key>.casadi`` beside the compiled libraries,
    CasADi's own serialisation, which loads about ten times faster than it derives), else they are derived
    and stored there."""

    def __init__(self, function: ca.Function,
                 derive_derivatives: Callable[[], tuple[ca.Function, ca.Function]], key: str | None = None,
                 in_lanes: Callable[[ca.Function, ca.Function], tuple[ca.Function, ca.Function]] | None = None
                 ) -> None:
        self.function = function
        self._derive = derive_derivatives
        self._key = key
        self._in_lanes = in_lanes
        self._derivatives: tuple[ca.Function, ca.Function] | None = None

    def _cache_path(self) -> Path | None:
        if self._key is None:
            return None
        digest = hashlib.sha256(f"{self._key}:{ca.__version__}:{_derivation_source()}".encode()).hexdigest()[:20]
        return cache_folder() / f"derivatives_{digest}.casadi"

    def _pair(self) -> tuple[ca.Function, ca.Function]:
        if self._derivatives is None:
            self._derivatives = self._load() or self._derive_and_store()
        return self._derivatives

    def _load(self) -> tuple[ca.Function, ca.Function] | None:
        path = self._cache_path()
        if path is None or not path.exists():
            return None
        try:
            jacobian, hessian = ca.FileDeserializer(str(path)).unpack()
        except Exception as error:   # a damaged or foreign file: derive again (and replace it)
            LOG.warning("ignoring the cached interval derivatives %s (%s): deriving them again", path, error)
            return None
        names = (f"{self.function.name()}_jac", f"{self.function.name()}_hess")
        if (jacobian.name(), hessian.name()) != names or jacobian.n_in() != 4 or hessian.n_in() != 5:
            LOG.warning("ignoring the cached interval derivatives %s: not this interval's", path)
            return None
        try:
            os.utime(path)   # recently used: kept by the pruning
        except OSError:
            pass
        return jacobian, hessian

    def _derive_and_store(self) -> tuple[ca.Function, ca.Function]:
        pair = self._derive()
        path = self._cache_path()
        if path is None:
            return pair
        scratch: Path | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path.parent, prefix=path.stem, suffix=".part", delete=False) as handle:
                scratch = Path(handle.name)
            serializer = ca.FileSerializer(str(scratch))
            serializer.pack(list(pair))
            del serializer   # flushes and closes the file
            os.replace(scratch, path)
            prune_derivatives(path.parent)
        except (OSError, RuntimeError) as error:   # a full disk or a read-only cache: the solve goes on
            LOG.warning("could not cache the interval derivatives in %s: %s", path, error)
            if scratch is not None:
                scratch.unlink(missing_ok=True)
        return pair

    @property
    def derived(self) -> bool:
        """Whether the Jacobian and Hessian are in memory (derived or loaded)."""
        return self._derivatives is not None

    @property
    def jacobian(self) -> ca.Function:
        """``(z, timing, p, scales) -> `` the interval's constraint Jacobian in ``(z, p)``."""
        return self._pair()[0]

    @property
    def hessian(self) -> ca.Function:
        """``(z, timing, p, lam, scales) ->`` the upper triangle of the interval Lagrangian's Hessian."""
        return self._pair()[1]

    @property
    def derivatives_to_compile(self) -> tuple[ca.Function, ca.Function]:
        """The Jacobian and Hessian a compiled library is generated from: :attr:`jacobian` and
        :attr:`hessian` with their point functions called through lane maps (``in_lanes``:
        :func:`interval_jacobian_in_lanes`, :func:`interval_hessian_in_lanes`), unless lanes are off
        (:func:`robur_opt.lane_maps.enabled`) or no ``in_lanes`` was given."""
        if self._in_lanes is None or not lane_maps.enabled():
            return self.jacobian, self.hessian
        return self._in_lanes(self.jacobian, self.hessian)


def interval_functions(derive: Callable[[str], IntervalFunctions], model: "PointModel", collocation: "Collocation",
                       arrays: tuple[np.ndarray, ...]) -> IntervalFunctions:
    """``derive(key)`` (the interval Function, its derivatives derived on first use and cached on disk under
    ``key``), or what it gave before
    for the same point model (its serialised functions), the same held controls (``arrays``) and the same
    scheme and degree.  The functions take the interval's timing and the scales as inputs, so neither N nor
    the scales are part of the key."""
    digest = hashlib.sha256(f"{INTERVAL_DERIVATIVES_VERSION}:{collocation.scheme}:{collocation.degree}".encode())
    for function in (model.function, model.check):
        digest.update(function.serialize().encode() if function is not None else b"-")
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=float).tobytes() + b"|")
    key = digest.hexdigest()
    if key in _DERIVED:
        _DERIVED.move_to_end(key)
        return _DERIVED[key]
    _DERIVED[key] = derived = derive(key)
    while len(_DERIVED) > DERIVED_KEPT:
        _DERIVED.popitem(last=False)
    return derived


def compiled_interval_functions(interval: ca.Function, derive: Callable[[], list[ca.Function]],
                                policy: str, to_compile: Callable[[list[ca.Function]], list[ca.Function]] | None = None
                                ) -> list[ca.Function]:
    """The interval Function, its Jacobian and its Lagrangian Hessian (``derive()``, named
    ``<interval>_jac`` and ``<interval>_hess``, called only when the library must be generated or the
    policy runs the virtual machine) as one compiled library, cached under the interval Function's
    serialisation (which determines the other two), by ``policy`` (``never`` | ``cached`` | ``always``, see
    :data:`robur_opt.codegen.COMPILE_POLICIES`).  ``to_compile(derived)``: the same three as the library is
    generated from (the derivatives with their points in lane maps:
    :attr:`IntervalFunctions.derivatives_to_compile`)."""
    lanes = lane_maps.enabled()
    key = (f"{INTERVAL_DERIVATIVES_VERSION}:{_derivation_source()}:lanes={lane_maps.cache_key()}:"
           f"{interval.serialize()}")
    names = [interval.name(), f"{interval.name()}_jac", f"{interval.name()}_hess"]
    flags = INTERVAL_COMPILE_FLAGS + (lane_maps.compile_flags() if lanes else ())
    return compiled_group(interval.name(), derive, key, policy, flags, names, to_compile)


def _point_terms(model: PointModel, layout: ScaleLayout) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """The nonlinear terms one collocation point puts into its interval's equations, on scaled symbols
    ``(x, u, p, sigma, weight, scales)`` (``sigma`` its normalised time, ``weight`` = ``W_r h``):
    ``-T f / scale`` (collocation residual), ``path / scale`` and ``-weight g / scale`` (lifted integral)."""
    xs, us, ps = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("p", layout.n_params)
    sigma, weight, sc = ca.SX.sym("sigma"), ca.SX.sym("weight"), ca.SX.sym("scales", layout.size)
    S = layout.split(sc)
    P = ps * S["params"]
    rate, path, integrand = model.function(xs * S["state"], us * S["point"], P[0] * sigma, P)
    terms = ca.vertcat(-P[0] * rate / S["state"], path / S["path"] if model.n_path else ca.SX(0, 1),
                       -weight * integrand / S["integrals"])
    return (xs, us, ps, sigma, weight, sc), terms


def _check_terms(model: PointModel, layout: ScaleLayout) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """A check point's scaled values on scaled symbols ``(x, dx/ds, p, sigma, scales)``."""
    xs, ds, ps = ca.SX.sym("x", model.nx), ca.SX.sym("dxds", model.nx), ca.SX.sym("p", layout.n_params)
    sigma, sc = ca.SX.sym("sigma"), ca.SX.sym("scales", layout.size)
    S = layout.split(sc)
    P = ps * S["params"]
    values = model.check(xs * S["state"], ds * S["state"], P[0] * sigma, P) / S["check"]
    return (xs, ds, ps, sigma, sc), values


def interval_lagrangian_hessian(model: PointModel, collocation: Collocation, layout: ScaleLayout,
                                interval: IntervalLayout) -> ca.Function:
    """The interval Lagrangian's Hessian assembled from one *point* Hessian called at each collocation point.

    Of an interval's equations only the model terms are nonlinear, and each involves one collocation point
    (its state, point variables and the parameters): ``-T f(x_r, u_r, t_r, P) / scale`` in the collocation
    residuals, the path constraints, and ``-W_r h g(x_r, u_r, t_r, P) / scale`` in the lifted integral.  So
    ``d^2(lam . c)`` is the sum over the points of the Hessian of the point Lagrangian in ``(x_r, u_r, P)``:
    a Function a ``degree``-th the size of the interval's, which is what makes compiling it affordable
    (gcc's time grows faster than linearly with a function's size).  Same inputs and meaning as the
    Hessian :meth:`TranscribedProblem.mapped_nlp` derives directly (checked equal in the tests).
    """
    nx, n_path, n_int = model.nx, model.n_path, model.n_integrands
    (xs, us, ps, sigma, weight, sc), terms = _point_terms(model, layout)
    mu_rate, mu_path, mu_integral = ca.SX.sym("mu_rate", nx), ca.SX.sym("mu_path", n_path), ca.SX.sym("mu_I", n_int)
    lagrangian = ca.dot(ca.vertcat(mu_rate, mu_path, mu_integral), terms)
    point_hessian = ca.Function("collocation_point_hess",
                                [xs, us, ps, sigma, weight, mu_rate, mu_path, mu_integral, sc],
                                [ca.cse(ca.triu(ca.hessian(lagrangian, ca.vertcat(xs, us, ps))[0]))])
    check_hessian = _check_point_hessian(model, layout) if model.n_check else None
    return _assembled_hessian(point_hessian, check_hessian, model, collocation, layout, interval, lanes=False)


def interval_hessian_in_lanes(hessian: ca.Function, model: PointModel, collocation: Collocation,
                              layout: ScaleLayout, interval: IntervalLayout) -> ca.Function:
    """The same Hessian as ``hessian`` (:func:`interval_lagrangian_hessian`'s) with its point Hessians
    called through maps of :data:`robur_opt.lane_maps.LANES` points (:func:`robur_opt.lane_maps.call_in_lanes`),
    which a compiled library evaluates in SIMD lanes: what is compiled.  The virtual machine runs
    ``hessian`` itself (a map evaluates its padding lane too)."""
    point_hessian = hessian.find_function("collocation_point_hess")
    check_hessian = hessian.find_function("collocation_check_hess") if model.n_check else None
    return _assembled_hessian(point_hessian, check_hessian, model, collocation, layout, interval, lanes=True)


def _assembled_hessian(point_hessian: ca.Function, check_hessian: ca.Function | None, model: PointModel,
                       collocation: Collocation, layout: ScaleLayout, interval: IntervalLayout,
                       lanes: bool) -> ca.Function:
    """The interval Hessian from its point Hessians (see :func:`interval_lagrangian_hessian`), each point's
    called on its own or, with ``lanes``, the points' calls grouped into lane maps; the sums are the same,
    in the same order."""
    nx, nu, d = model.nx, model.nu, collocation.degree
    n_p, n_z = layout.n_params, interval.z.size
    _, _, W = collocation.coefficients
    z, timing, p = ca.MX.sym("z", n_z), ca.MX.sym("timing", 2), ca.MX.sym("p", n_p)
    lam = ca.MX.sym("lam", interval.rows.size)
    scales = ca.MX.sym("scales", layout.size)
    n_zp, n_y = n_z + n_p, nx + nu + n_p
    calls, selections = [], []
    for r in range(d):
        x_index, u_index, rows = interval.point_state(r), interval.point_variables(r), interval.point_rows(r)
        index = np.concatenate([x_index, u_index, n_z + np.arange(n_p)])   # increasing: triu maps to triu
        selections.append(ca.DM.triplet(list(index), list(range(n_y)), ca.DM.ones(n_y), n_zp, n_y))
        calls.append([z[list(x_index)], z[list(u_index)], p, timing[0] + collocation.tau[r] * timing[1],
                      W[r] * timing[1], lam[rows["collocation"]], lam[rows["path"]], lam[rows["interval integrals"]],
                      scales])
    hessian = ca.MX(n_zp, n_zp)
    for selection, H_r in zip(selections, _point_calls(point_hessian, calls, lanes)):
        hessian = hessian + ca.mtimes([selection, H_r, selection.T])
    if check_hessian is not None:
        hessian = hessian + _check_hessian(check_hessian, model, collocation, layout, interval, z, timing, p, lam,
                                           scales, lanes)
    return ca.Function("collocation_interval_hess", [z, timing, p, lam, scales], [hessian])


def _point_calls(point: ca.Function, calls: list[list[Any]], lanes: bool) -> list[ca.MX]:
    """The first output of ``point`` at each of ``calls``: one call each, or through lane maps."""
    if lanes:
        return [outputs[0] for outputs in call_in_lanes(point, calls)]
    return [point(*call) for call in calls]


def interval_constraint_jacobian(model: PointModel, collocation: Collocation, layout: ScaleLayout,
                                 interval: IntervalLayout, linear_jacobian: ca.Function) -> ca.Function:
    """The interval equations' Jacobian assembled like the Hessian (see :func:`interval_lagrangian_hessian`):
    the linear part (``linear_jacobian``, a function of the interval's width and the scales) plus, at each collocation
    point, the Jacobian of its model terms in ``(x_r, u_r, P)`` and, at each check point, the check's
    Jacobian mapped through the interpolation.  Checked equal to CasADi's Jacobian of the whole interval."""
    (xs, us, ps, sigma, weight, sc), terms = _point_terms(model, layout)
    point_jacobian = ca.Function("collocation_point_jac", [xs, us, ps, sigma, weight, sc],
                                 [ca.cse(ca.jacobian(terms, ca.vertcat(xs, us, ps)))])
    check_jacobian = None
    if model.n_check:
        (cx, cds, cps, check_sigma, csc), values = _check_terms(model, layout)
        check_jacobian = ca.Function("collocation_check_jac", [cx, cds, cps, check_sigma, csc],
                                     [ca.cse(ca.jacobian(values, ca.vertcat(cx, cds, cps)))])
    return _assembled_jacobian(point_jacobian, check_jacobian, linear_jacobian, model, collocation, layout, interval,
                               lanes=False)


def interval_jacobian_in_lanes(jacobian: ca.Function, model: PointModel, collocation: Collocation,
                               layout: ScaleLayout, interval: IntervalLayout) -> ca.Function:
    """``jacobian`` (:func:`interval_constraint_jacobian`'s) with its point Jacobians called through lane
    maps, as :func:`interval_hessian_in_lanes` does for the Hessian."""
    check_jacobian = jacobian.find_function("collocation_check_jac") if model.n_check else None
    return _assembled_jacobian(jacobian.find_function("collocation_point_jac"), check_jacobian,
                               jacobian.find_function("collocation_linear_jac"), model, collocation, layout, interval,
                               lanes=True)


def _assembled_jacobian(point_jacobian: ca.Function, check_jacobian: ca.Function | None,
                        linear_jacobian: ca.Function, model: PointModel, collocation: Collocation,
                        layout: ScaleLayout, interval: IntervalLayout, lanes: bool) -> ca.Function:
    """The interval Jacobian from its point Jacobians (see :func:`interval_constraint_jacobian`), called one
    by one or in lane maps; the same sums in the same order."""
    nx, nu, d = model.nx, model.nu, collocation.degree
    n_p, n_check, n_z = layout.n_params, model.n_check, interval.z.size
    _, _, W = collocation.coefficients
    m, n_zp, n_y, n_terms = linear_jacobian.size1_out(0), n_z + n_p, nx + nu + n_p, point_jacobian.size1_out(0)
    z, timing, p = ca.MX.sym("z", n_z), ca.MX.sym("timing", 2), ca.MX.sym("p", n_p)
    scales = ca.MX.sym("scales", layout.size)
    jacobian = linear_jacobian(timing, scales)
    calls, placements = [], []
    for r in range(d):
        x_index, u_index, point_rows = interval.point_state(r), interval.point_variables(r), interval.point_rows(r)
        columns = ca.DM.triplet(list(range(n_y)), list(np.concatenate([x_index, u_index, n_z + np.arange(n_p)])),
                                ca.DM.ones(n_y), n_y, n_zp)
        rows = np.concatenate([np.arange(b.start, b.stop) for b in point_rows.values()])   # the terms' order
        placements.append((ca.DM.triplet(list(rows), list(range(n_terms)), ca.DM.ones(n_terms), m, n_terms), columns))
        calls.append([z[list(x_index)], z[list(u_index)], p, timing[0] + collocation.tau[r] * timing[1],
                      W[r] * timing[1], scales])
    for (placement, columns), J_r in zip(placements, _point_calls(point_jacobian, calls, lanes)):
        jacobian = jacobian + ca.mtimes([placement, J_r, columns])
    if check_jacobian is not None:
        maps = _check_maps(collocation, nx, n_z, n_p, z, timing, p)
        calls = [[x_mid, d_mid, p, timing[0] + mid * timing[1], scales] for mid, _, x_mid, d_mid in maps]
        for e, ((_, M, _, _), J_e) in enumerate(zip(maps, _point_calls(check_jacobian, calls, lanes))):
            check_rows = interval.check_rows(e)
            placement = ca.DM.triplet(list(range(check_rows.start, check_rows.stop)), list(range(n_check)),
                                      ca.DM.ones(n_check), m, n_check)
            jacobian = jacobian + ca.mtimes([placement, J_e, M])
    return ca.Function("collocation_interval_jac", [z, timing, p, scales], [jacobian])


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


def _check_point_hessian(model: PointModel, layout: ScaleLayout) -> ca.Function:
    """The Hessian of a check point's Lagrangian in ``(x, dx/ds, p)``."""
    (xs, ds, ps, sigma, sc), values = _check_terms(model, layout)
    mu = ca.SX.sym("mu", model.n_check)
    return ca.Function("collocation_check_hess", [xs, ds, ps, sigma, mu, sc],
                       [ca.cse(ca.hessian(ca.dot(mu, values), ca.vertcat(xs, ds, ps))[0])])


def _check_hessian(check_hessian: ca.Function, model: PointModel, collocation: Collocation, layout: ScaleLayout,
                   interval: IntervalLayout, z: ca.MX, timing: ca.MX, p: ca.MX, lam: ca.MX, scales: ca.MX,
                   lanes: bool) -> ca.MX:
    """Hessian (upper triangle, in (z, p)) of the between-point checks' Lagrangian: each check is a function
    of the interpolated state ``x = sum_j L_j X_j``, its slope ``sum_j L_j' X_j / h`` and the parameters,
    all linear in the interval's start and collocation states, so its Hessian is ``M^T H_y M``."""
    maps = _check_maps(collocation, model.nx, z.shape[0], layout.n_params, z, timing, p)
    calls = [[x_mid, d_mid, p, timing[0] + mid * timing[1], lam[interval.check_rows(e)], scales]
             for e, (mid, _, x_mid, d_mid) in enumerate(maps)]
    total = ca.MX(z.shape[0] + layout.n_params, z.shape[0] + layout.n_params)
    for (_, M, _, _), H_y in zip(maps, _point_calls(check_hessian, calls, lanes)):
        total = total + ca.triu(ca.mtimes([M.T, H_y, M]))
    return total

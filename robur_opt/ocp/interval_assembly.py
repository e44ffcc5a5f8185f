"""An interval's Jacobian and Lagrangian Hessian assembled from the derivatives of its points.

Of an interval's equations only the model terms are nonlinear, and each involves one collocation point (its
state, point variables and the parameters) or one between-point check (the interpolated state and slope):
the interval's Jacobian and Hessian are sums of small point Jacobians and Hessians placed by constant maps.
Each point Function is derived once; it is called at every point, one call at a time (what CasADi's virtual
machine runs), or in lane maps (what is compiled: :mod:`robur_opt.runtime.lane_maps`), with the same sums in the same
order.

The point derivatives are not passed through ``ca.cse``: the model Functions they differentiate are
(``models/dynamics.py``), and on their derivatives it merged 1-6 % of the instructions (the free-flight point
Hessian 192,650 against 196,259, as fast a call in the virtual machine, bit for bit the same values) for
2.2 s of a free-flight derivation and 11 s of the mechanism's (docs/measurements.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from robur_opt.runtime import call_in_lanes

if TYPE_CHECKING:
    from robur_opt.ocp.collocation import Collocation, PointModel
    from robur_opt.ocp.interval_derivatives import ScaleLayout
    from robur_opt.ocp.layout import IntervalLayout


def _point_terms(model: PointModel, layout: ScaleLayout) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """The nonlinear terms one collocation point puts into its interval's equations, on scaled symbols
    ``(x, u, p, sigma, weight, scales)`` (``sigma`` its normalised time, ``weight`` = ``W_r h``):
    ``-T f / scale`` (collocation residual), ``path / scale`` and ``-weight g / scale`` (lifted integral)."""
    xs, us, ps = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("p", layout.n_params)
    sigma, weight, sc = ca.SX.sym("sigma"), ca.SX.sym("weight"), ca.SX.sym("scales", layout.size)
    S = layout.split(sc)
    P = ps * S["params"]
    rate, path, integrand = model.function(xs * S["state"], us * S["point"], P[0] * sigma, P, S["constants"])
    terms = ca.vertcat(-P[0] * rate / S["state"], path / S["path"] if model.n_path else ca.SX(0, 1),
                       -weight * integrand / S["integrals"])
    return (xs, us, ps, sigma, weight, sc), terms


def _check_terms(model: PointModel, layout: ScaleLayout) -> tuple[tuple[ca.SX, ...], ca.SX]:
    """A check point's scaled values on scaled symbols ``(x, dx/ds, p, sigma, scales)``."""
    xs, ds, ps = ca.SX.sym("x", model.nx), ca.SX.sym("dxds", model.nx), ca.SX.sym("p", layout.n_params)
    sigma, sc = ca.SX.sym("sigma"), ca.SX.sym("scales", layout.size)
    S = layout.split(sc)
    P = ps * S["params"]
    values = model.check(xs * S["state"], ds * S["state"], P[0] * sigma, P, S["constants"]) / S["check"]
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
                                [ca.triu(ca.hessian(lagrangian, ca.vertcat(xs, us, ps))[0])])
    check_hessian = _check_point_hessian(model, layout) if model.n_check else None
    return _assembled_hessian(point_hessian, check_hessian, model, collocation, layout, interval, lanes=False)


def interval_hessian_in_lanes(hessian: ca.Function, model: PointModel, collocation: Collocation,
                              layout: ScaleLayout, interval: IntervalLayout) -> ca.Function:
    """The same Hessian as ``hessian`` (:func:`interval_lagrangian_hessian`'s) with its point Hessians
    called through maps of :data:`robur_opt.runtime.lane_maps.LANES` points (:func:`robur_opt.runtime.lane_maps.call_in_lanes`),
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
                                 [ca.jacobian(terms, ca.vertcat(xs, us, ps))])
    check_jacobian = None
    if model.n_check:
        (cx, cds, cps, check_sigma, csc), values = _check_terms(model, layout)
        check_jacobian = ca.Function("collocation_check_jac", [cx, cds, cps, check_sigma, csc],
                                     [ca.jacobian(values, ca.vertcat(cx, cds, cps))])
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
    """The upper triangle of the Hessian of a check point's Lagrangian in ``(x, dx/ds, p)``.

    CasADi's Hessian is symmetric node for node (entry ``(j, i)`` is the expression of ``(i, j)``), so the
    triangle holds every value, and :func:`symmetric_from_upper` rebuilds the matrix bit for bit.  Written as
    the full matrix, column by column, the Function needed five times the work array (the mechanism's check:
    26,941 values against 5,343), too large for SIMD lanes (:data:`robur_opt.runtime.lane_maps.WORK_BYTES_LIMIT`):
    each column's entries below the diagonal reach into every other column's derivative at once."""
    (xs, ds, ps, sigma, sc), values = _check_terms(model, layout)
    mu = ca.SX.sym("mu", model.n_check)
    return ca.Function("collocation_check_hess", [xs, ds, ps, sigma, mu, sc],
                       [ca.triu(ca.hessian(ca.dot(mu, values), ca.vertcat(xs, ds, ps))[0])])


def symmetric_from_upper(upper: ca.MX) -> ca.MX:
    """The symmetric matrix whose upper triangle is ``upper``: the strict upper triangle transposed and added
    on a disjoint pattern, so no entry is rounded."""
    return upper + ca.triu(upper, False).T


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
    for (_, M, _, _), U_y in zip(maps, _point_calls(check_hessian, calls, lanes)):
        total = total + ca.triu(ca.mtimes([M.T, symmetric_from_upper(U_y), M]))
    return total

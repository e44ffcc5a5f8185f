"""robur-opt's periodic free-flight OCP against the same problem written in rockit from robur-opt's own
CasADi model, both solved in one run: build time (up to IPOPT's start; rockit's SX expansion happens inside
its solve call and counts in neither), IPOPT iterations, solve time (IPOPT's wall time), IPOPT's own time
per iteration (its wall time less the time in the NLP callbacks), objective, the whole wall time, and the
ratios.

    pip install -e ".[benchmark]"      # rockit-meco, pymoo
    python benchmarks/rockit_peer.py [--N 25 50] [--speed 10] [--rockit-mx]

The same problem on both sides: states (Q, Qdot), joint accelerations piecewise constant (a rockit control;
robur-opt holds three collocation-point values equal), body accelerations and the power split as algebraic
variables at the collocation points (body rows of the inverse dynamics = 0, ``p+ - p- = tau qdot``,
``p+, p- >= 0``), the same bounds at the interval starts and collocation points, periodicity but ``x``
(advancing ``V T``), ``x(0) = z(0) = 0``, ``dihedral_rate(0) = 0``, free period within the config's
frequency range, objective ``(1/T) int 2 sum(p+ + p-) + rho sum qddot_j^2 dt``, Radau collocation of degree
3, the same scales, the same IPOPT options (MUMPS with the problem's ordering, the problem's barrier strategy:
monotone from this seed, tol 1e-6), and the same start: the default
sinusoid seed at the collocation points.  rockit runs with ``expand`` (its SX graph; its default MX graph
is an order of magnitude slower, ``--rockit-mx`` adds it).
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, N_COORDINATES, default_flight_model
from robur_opt.models.wingbeat import joint_motion, stroke_top_time
from robur_opt.runtime.mumps_blas import ensure_mumps_blas
from robur_opt.runtime.mumps_ordering import ensure_mumps_ordering
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.run import problem_ipopt_settings, solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings

CALLBACKS = ("nlp_f", "nlp_g", "nlp_grad", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "callback_fun")


def ipopt_own_time(timings: dict[str, float]) -> float:
    """IPOPT's wall time outside the NLP callbacks (its linear algebra, MUMPS, line search) [s]."""
    return timings["total"] - sum(timings.get(name, 0.0) for name in CALLBACKS)


def rockit_problem(ocp_ours: PeriodicFlightOCP, expand: bool, ipopt: IpoptSettings):
    """The free-flight problem of ``ocp_ours`` in rockit (imported here: a benchmark dependency only)."""
    from rockit import DirectCollocation, FreeTime, Ocp

    model, seed, settings, mode = ocp_ours.model, ocp_ours.seed, ocp_ours.settings, ocp_ours.mode
    state, point = mode.state_info(), mode.point_info()
    period0 = 1.0 / seed.genes[2]
    speed = settings.speed_m_s
    morphology = ca.DM(seed.genes[:2])
    n_acc = N_COORDINATES
    held = mode.points.indices("joint_acc")                                          # the controls
    algebraic = mode.points.indices("body_acc", "power_plus", "power_minus")

    ocp = Ocp(T=FreeTime(period0))
    X = ocp.state(2 * n_acc, scale=ca.DM(state["scale"]))
    U = ocp.control(len(held), scale=ca.DM(point["scale"][held]))
    # rockit's collocation scales the algebraic equations by the algebraic variables' scales, so it needs as
    # many equations as variables (7 here for 11): the variables are scaled by hand instead
    z_scale = ca.DM(point["scale"][algebraic])
    Z = ocp.algebraic(len(algebraic))
    Q, Qd = X[:n_acc], X[n_acc:]
    Z_physical = Z * z_scale
    body_acc, p_plus, p_minus = Z_physical[:N_BODY], Z_physical[N_BODY:N_BODY + 4], Z_physical[N_BODY + 4:]
    Qdd = ca.vertcat(body_acc, U)
    ocp.set_der(X, ca.vertcat(Qd, Qdd))
    reaction, tau, _ = model.body_reaction_and_torque(Q, Qd, Qdd, morphology, model.parameter_values)
    ocp.add_alg(reaction / ca.DM(mode.reaction_scale))
    ocp.add_alg((p_plus - p_minus - tau * Qd[N_BODY:]) / 5.0)
    ocp.subject_to(Z[N_BODY:] >= 0, grid="integrator_roots")
    bounded = np.flatnonzero(np.isfinite(state["lower"]) | np.isfinite(state["upper"]))
    lower, upper = ca.DM(state["lower"][bounded]), ca.DM(state["upper"][bounded])
    for grid in ("control", "integrator_roots"):   # robur-opt's box bounds hold at starts and collocation points
        ocp.subject_to(lower <= (X[list(bounded)] <= upper), grid=grid)
    ocp.subject_to(mode.period_bounds[0] <= (ocp.T <= mode.period_bounds[1]))
    shift = ca.vertcat(speed * ocp.T, ca.DM.zeros(2 * n_acc - 1))
    ocp.subject_to(ocp.at_tf(X) - ocp.at_t0(X) == shift)
    ocp.subject_to(ocp.at_t0(Q[0:2]) == 0)
    ocp.subject_to(ocp.at_t0(Qd[N_BODY]) == 0)      # dihedral rate: the phase
    ocp.add_objective((ocp.integral(2.0 * ca.sum1(ca.vertcat(p_plus, p_minus)))
                       + ocp.integral(mode.rho * ca.sumsqr(U))) / ocp.T)
    # the seed: robur-opt's guess (the default sinusoid from the top of the stroke, clipped to the joint ranges)
    t = ocp.t
    q, qd, qdd = joint_motion(t + stroke_top_time(period0), ca.DM(seed.genes))
    q = ca.fmin(ca.fmax(q, ca.DM(mode.joint_ranges[:, 0])), ca.DM(mode.joint_ranges[:, 1]))
    Q0 = ca.vertcat(speed * t, 0.0, seed.pitch_rad, q)
    Qd0 = ca.vertcat(speed, 0.0, 0.0, qd)
    ocp.set_initial(X, ca.vertcat(Q0, Qd0))
    ocp.set_initial(U, qdd)
    _, tau0, _ = model.body_reaction_and_torque(ca.vertcat(0.0, 0.0, seed.pitch_rad, q), Qd0, ca.vertcat(0.0, 0.0, 0.0, qdd),
                                           morphology, model.parameter_values)
    power0 = tau0 * qd
    ocp.set_initial(Z, ca.vertcat(0.0, 0.0, 0.0, ca.fmax(power0, 0.0), ca.fmax(-power0, 0.0)) / z_scale)
    ocp.solver("ipopt", {"expand": expand, "print_time": False, "record_time": True, "ipopt.print_level": 0,
                         "ipopt.sb": "yes",
                         "ipopt.tol": ipopt.tol, "ipopt.max_iter": ipopt.max_iter,
                         "ipopt.mu_strategy": ipopt.mu_strategy, "ipopt.linear_solver": "mumps",
                         "ipopt.mumps_pivot_order": ipopt.extra["mumps_pivot_order"]})
    return ocp, DirectCollocation(N=ocp_ours.transcription.intervals, degree=ocp_ours.transcription.degree,
                                  scheme=ocp_ours.transcription.scheme)


def solve_rockit(ocp_ours: PeriodicFlightOCP, expand: bool, ipopt: IpoptSettings) -> dict[str, float]:
    start = time.perf_counter()
    ocp, method = rockit_problem(ocp_ours, expand, ipopt)
    ocp.method(method)
    ocp._transcribe()                       # rockit's transcription (built lazily by solve otherwise)
    build = time.perf_counter() - start
    try:
        solution = ocp.solve()
        stats = solution.stats
        objective = float(solution.value(ocp._method.opti.f))
    except RuntimeError:                     # rockit raises when IPOPT fails; its stats are still there
        stats = ocp._method.opti.stats()
        objective = float("nan")
    timings = {k[len("t_wall_"):]: float(v) for k, v in stats.items() if k.startswith("t_wall_")}
    n_x = int(ocp._method.opti.nx)
    n_g = int(ocp._method.opti.ng)
    return {"build_s": build, "iterations": int(stats["iter_count"]),
            "solve_s": timings["total"], "own_s": ipopt_own_time(timings), "objective": objective,
            "status": str(stats["return_status"]), "variables": n_x, "constraints": n_g,
            "wall_s": time.perf_counter() - start}


def solve_ours(ocp_ours: PeriodicFlightOCP, ipopt: IpoptSettings) -> dict[str, float]:
    start = time.perf_counter()
    solution, record = solve_wingbeat(ocp_ours.model, ocp_ours.settings, ocp_ours.transcription, ocp_ours.seed,
                                      ipopt, verify_solution=False)
    timings = solution.result.ipopt_timings_s
    problem, _ = PeriodicFlightOCP(ocp_ours.model, ocp_ours.settings, ocp_ours.transcription,
                                   ocp_ours.seed).build()
    n_g = len(problem.scaled_bounds()[0])
    return {"build_s": record["build_time_s"], "iterations": record["iterations"], "solve_s": timings["total"],
            "own_s": ipopt_own_time(timings), "objective": solution.result.objective,
            "status": record["status"], "variables": problem.size, "constraints": n_g,
            "wall_s": time.perf_counter() - start}


def per_iteration(row: dict[str, float], key: str) -> float:
    """``row[key]`` [s] per IPOPT iteration."""
    return row[key] / max(row["iterations"], 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, nargs="+", default=[25, 50])
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--rockit-mx", action="store_true", help="also rockit's default MX graph (slow)")
    args = parser.parse_args()
    model = default_flight_model()
    seed = default_seed(model, args.speed)
    ipopt = IpoptSettings(compile="always")
    print(f"MUMPS's BLAS: {ensure_mumps_blas()}; its ordering: {ensure_mumps_ordering()} (both solvers: one IPOPT "
          "plugin per process)")
    print(f"{'N':>4s} {'solver':>14s} {'status':>18s} {'vars':>6s} {'cons':>6s} {'build [s]':>9s} {'iter':>5s} "
          f"{'solve [s]':>9s} {'ms/iter':>8s} {'IPOPT own ms/iter':>17s} {'objective [W]':>14s} {'wall [s]':>9s}")
    for n in args.N:
        ours_ocp = PeriodicFlightOCP(model, FlightOCPSettings(args.speed), Collocation(n, 3, "radau"), seed)
        problem_ipopt = problem_ipopt_settings(ours_ocp, ipopt)   # the ordering and barrier ours gets, for both
        rows = {"robur-opt": solve_ours(ours_ocp, problem_ipopt),
                "rockit-expand": solve_rockit(ours_ocp, True, problem_ipopt)}
        if args.rockit_mx:
            rows["rockit-mx"] = solve_rockit(ours_ocp, False, problem_ipopt)
        for name, r in rows.items():
            print(f"{n:4d} {name:>14s} {r['status']:>18s} {r['variables']:6d} {r['constraints']:6d} "
                  f"{r['build_s']:9.2f} {r['iterations']:5d} {r['solve_s']:9.2f} "
                  f"{1000 * per_iteration(r, 'solve_s'):8.1f} "
                  f"{1000 * per_iteration(r, 'own_s'):17.1f} {r['objective']:14.5f} {r['wall_s']:9.2f}", flush=True)
        ours = rows["robur-opt"]
        for name, r in rows.items():
            if name != "robur-opt":
                print(f"{n:4d} {name} / robur-opt: build x{r['build_s'] / ours['build_s']:.2f}, solve "
                      f"x{r['solve_s'] / ours['solve_s']:.2f}, per iteration "
                      f"x{per_iteration(r, 'solve_s') / per_iteration(ours, 'solve_s'):.2f} (IPOPT's own "
                      f"x{per_iteration(r, 'own_s') / per_iteration(ours, 'own_s'):.2f}), "
                      f"objective {100 * (r['objective'] / ours['objective'] - 1):+.3f} %")

if __name__ == "__main__":
    main()

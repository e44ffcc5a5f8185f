"""robur-opt's periodic free-flight OCP against FATROP, the structure-exploiting interior-point solver in the
casadi wheel (``nlpsol(..., "fatrop")``), on the same NLP recast stage by stage; IPOPT solves that recast
too, and robur-opt's own solve runs beside them.  Printed for each: iterations, the solve's wall time, the
time in the NLP callbacks, the solver's own time (the rest) per iteration, and the objective.

    python benchmarks/fatrop_peer.py [--N 25 50] [--speed 10]

FATROP factorises the KKT system by a Riccati recursion over stages ``x_{k+1} = F(x_k, u_k)`` with no
coupling between the first and the last stage, so the recast carries what couples them as states:

* ``x_k = [X0_k, P, C]``: the interval's start state (14), the global parameters ``P`` (period,
  morphology, pitch; constant: ``P_{k+1} = P_k``) and ``C``, a copy of the first start state (constant);
* ``u_k = [Xc_k, Uc_k, I_k]``: the interval's collocation states, point variables and lifted integrals;
* the gap ``X0_{k+1} = end_k(X0_k, Xc_k)``: robur-opt's continuity rows, which are linear (their
  Jacobian is the map); the last stage's start state is the end of the period;
* stage k's path constraints: robur-opt's interval block (the same Function, bounds and scales) and the
  variable bounds as constraint rows; stage 0 adds ``C = X0_0``, the phase and the start position; the last
  stage adds the periodicity ``X0_N - C - shift(T) = 0``;
* the objective: robur-opt's (linear in the lifted integrals); the start: robur-opt's seed.

The recast is expanded to one SX graph on both solvers' side (CasADi's virtual machine, not robur-opt's
compiled interval functions), so compare the solvers' own times, not the callbacks'.  At N = 25 the recast
ends at robur-opt's optimum to all printed digits.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
from rockit_peer import ipopt_own_time  # the sibling benchmark's (rockit itself is imported there lazily)

from robur_opt.models.dynamics import N_COORDINATES, default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.run import problem_ipopt_settings, solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings

START_STATE = 2 * N_COORDINATES
"""The collocated state's size (the body's and the joints' coordinates and rates)."""


def stage_recast(ocp: PeriodicFlightOCP) -> dict:
    """The NLP of ``ocp`` in FATROP's stage order (the module docstring): ``x``, ``f``, ``g``, bounds, the
    start, and the stage sizes ``nx``, ``nu``, ``ng``."""
    problem, objective = ocp.build()
    w = ca.vertcat(*problem.symbols)                      # the scaled decision variables
    scale = np.concatenate(problem.w_scale)
    lower, upper = np.concatenate(problem.w_lower) / scale, np.concatenate(problem.w_upper) / scale
    guess = np.concatenate(problem.w_guess) / scale
    blocks = problem.local_blocks
    intervals, p_idx, ns = len(blocks), blocks[0].p_indices, START_STATE
    start_idx = [b.z_indices[:ns] for b in blocks]
    u_idx = [b.z_indices[ns:] for b in blocks]
    n_p, nu = p_idx.size, u_idx[0].size
    nx = ns + n_p + ns
    globals_ = {name: (g, lo / sc, up / sc, sc) for (name, _), g, lo, up, sc
                in zip(problem.g_groups, problem.g, problem.g_lower, problem.g_upper, problem.g_scale)}
    continuity, periodicity = globals_["continuity"][0], globals_["periodicity"]
    # end_k = A X0_k + B u_k (physical units, scaled arguments): the first interval's continuity rows
    first = continuity[0:ns]
    A = -np.array(ca.evalf(ca.jacobian(first, w[start_idx[0].tolist()])))
    B = -np.array(ca.evalf(ca.jacobian(first, w[u_idx[0].tolist()])))
    shift = np.array(ca.evalf(ca.jacobian(periodicity[0], w[p_idx.tolist()])))   # d periodicity / d P
    start_scale = scale[start_idx[0]]
    X = [ca.SX.sym(f"x{k}", nx) for k in range(intervals + 1)]
    U = [ca.SX.sym(f"u{k}", nu) for k in range(intervals)]
    old = ca.vertcat(*[w[int(i)] for k in range(intervals) for i in (*start_idx[k], *u_idx[k])])
    new = ca.vertcat(*[v for k in range(intervals) for v in (X[k][:ns], U[k])])
    end_guess = (A @ guess[start_idx[-1]] + B @ guess[u_idx[-1]]) / start_scale   # the last stage's start
    variables, start, constraints, lbg, ubg, ng = [], [], [], [], [], []
    for k in range(intervals + 1):
        last = k == intervals
        variables.append(X[k])
        start.append(np.concatenate([end_guess if last else guess[start_idx[k]], guess[p_idx],
                                     guess[start_idx[0]]]))
        rows, lo, up = [], [], []
        if not last:
            variables.append(U[k])
            start.append(guess[u_idx[k]])
            end = (ca.mtimes(ca.DM(A), X[k][:ns]) + ca.mtimes(ca.DM(B), U[k])) / ca.DM(start_scale)
            constraints.append(ca.vertcat(X[k + 1][:ns] - end, X[k + 1][ns:] - X[k][ns:]))   # the gap first
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            block = blocks[k]
            rows.append(block.function(ca.vertcat(X[k][:ns], U[k]), ca.DM(list(block.timing)), X[k][ns:ns + n_p],
                                       ca.DM(block.scales)))
            lo.append(problem.local_lower[k] / problem.local_scale[k])
            up.append(problem.local_upper[k] / problem.local_scale[k])
            bounded = np.flatnonzero(np.isfinite(lower[u_idx[k]]) | np.isfinite(upper[u_idx[k]]))
            rows.append(U[k][bounded.tolist()])
            lo.append(lower[u_idx[k]][bounded])
            up.append(upper[u_idx[k]][bounded])
        bounds_of = start_idx[min(k, intervals - 1)]   # the end state within the starts' bounds
        bounded = np.flatnonzero(np.isfinite(lower[bounds_of]) | np.isfinite(upper[bounds_of]))
        rows.append(X[k][bounded.tolist()])
        lo.append(lower[bounds_of][bounded])
        up.append(upper[bounds_of][bounded])
        if k == 0:
            rows += [X[0][ns:ns + n_p], X[0][ns + n_p:] - X[0][:ns]]
            lo += [lower[p_idx], np.zeros(ns)]
            up += [upper[p_idx], np.zeros(ns)]
            for name in ("phase", "start position"):
                g, g_lo, g_up, g_scale = globals_[name]
                rows.append(ca.substitute(g / ca.DM(g_scale), old, new))
                lo.append(g_lo)
                up.append(g_up)
        if last:
            _, p_lo, p_up, p_scale = periodicity
            rows.append((ca.DM(start_scale) * (X[k][:ns] - X[k][ns + n_p:]) + ca.mtimes(ca.DM(shift), X[k][ns:ns + n_p]))
                        / ca.DM(p_scale))
            lo.append(p_lo)
            up.append(p_up)
        path = ca.vertcat(*rows)
        constraints.append(path)
        lbg.append(np.concatenate(lo))
        ubg.append(np.concatenate(up))
        ng.append(path.shape[0])
    x = ca.vertcat(*variables)
    return {"x": x, "f": ca.substitute(objective, old, new), "g": ca.vertcat(*constraints),
            "lbg": np.concatenate(lbg), "ubg": np.concatenate(ubg), "x0": np.concatenate(start),
            "nx": [nx] * (intervals + 1), "nu": [nu] * intervals + [0], "ng": ng, "N": intervals}


def solve_recast(recast: dict, solver: str, ipopt: IpoptSettings) -> dict:
    """Solve the recast with FATROP or IPOPT (IPOPT with the problem's own MUMPS and barrier options)."""
    nlp = {k: recast[k] for k in ("x", "f", "g")}
    if solver == "fatrop":
        options = {"structure_detection": "manual", "nx": recast["nx"], "nu": recast["nu"], "ng": recast["ng"],
                   "N": recast["N"], "expand": True, "fatrop": {"tol": ipopt.tol, "max_iter": ipopt.max_iter,
                                                                "print_level": 0}}
    else:   # MUMPS's library was loaded by problem_ipopt_settings, before the first IPOPT solver
        options = {"expand": True, "ipopt": {"tol": ipopt.tol, "max_iter": ipopt.max_iter, "print_level": 0,
                                             "sb": "yes", "mu_strategy": ipopt.mu_strategy, **ipopt.extra}}
    options.update({"print_time": False, "record_time": True})
    function = ca.nlpsol(f"recast_{solver}", solver, nlp, options)
    out = function(x0=recast["x0"], lbg=recast["lbg"], ubg=recast["ubg"])
    stats = function.stats()
    times = {k[len("t_wall_"):]: float(v) for k, v in stats.items() if k.startswith("t_wall_")}
    return {"iterations": int(stats.get("iter_count", -1)), "solve_s": times["total"], "own_s": ipopt_own_time(times),
            "objective": float(out["f"]),
            "status": f"{stats.get('return_status')} ({'converged' if stats.get('success') else 'NOT converged'})"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, nargs="+", default=[25, 50])
    parser.add_argument("--speed", type=float, default=10.0)
    args = parser.parse_args()
    model = default_flight_model()
    print(f"{'N':>3s} {'solver':>24s} {'iter':>5s} {'solve [s]':>10s} {'callbacks [s]':>14s} "
          f"{'own ms/iter':>12s} {'objective':>10s}  status")
    for n in args.N:
        ocp = PeriodicFlightOCP(model, FlightOCPSettings(args.speed), Collocation(n, 3, "radau"),
                                default_seed(model, args.speed))
        ipopt = problem_ipopt_settings(ocp)
        solution, record = solve_wingbeat(ocp.model, ocp.settings, ocp.transcription, ocp.seed, ipopt,
                                          verify_solution=False)
        timings = solution.result.ipopt_timings_s
        ours = {"iterations": record["iterations"], "solve_s": timings["total"], "own_s": ipopt_own_time(timings),
                "objective": solution.result.objective, "status": record["status"]}
        started = time.perf_counter()
        recast = stage_recast(ocp)
        build = time.perf_counter() - started
        rows = [("robur-opt (IPOPT)", ours), ("recast, FATROP", solve_recast(recast, "fatrop", ipopt)),
                ("recast, IPOPT", solve_recast(recast, "ipopt", ipopt))]
        for label, r in rows:
            own = 1000 * r["own_s"] / max(r["iterations"], 1)
            print(f"{n:3d} {label:>24s} {r['iterations']:5d} {r['solve_s']:10.2f} {r['solve_s'] - r['own_s']:14.2f} "
                  f"{own:12.1f} {r['objective']:10.6f}  {r['status']}", flush=True)
        print(f"    (the recast's SX graph built in {build:.1f} s)")


if __name__ == "__main__":
    main()

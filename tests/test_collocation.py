"""Direct collocation on a periodic problem with a known optimum: a forced linear oscillator."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from robur_opt.errors import UserInputError
from robur_opt.ocp.collocation import Collocation, GridVariables, PointModel, transcribe
from robur_opt.ocp.solver import IpoptSettings, solve_transcribed
from robur_opt.ocp.structured_nlp import TranscribedProblem

OMEGA0, OMEGA, RHO = 3.0, 2.0, 0.1
PERIOD = 2 * math.pi / OMEGA


def exact_optimum() -> float:
    """min mean((x - cos w t)^2 + rho u^2), x'' + w0^2 x = u, T-periodic: x = A cos(w t) with
    A = 1/(1 + rho k^2), k = w0^2 - w^2, so the optimum is rho k^2 / (2 (1 + rho k^2))."""
    k = OMEGA0**2 - OMEGA**2
    return RHO * k**2 / (2 * (1 + RHO * k**2))


def solve_oscillator(collocation: Collocation, compile: str = "never") -> tuple[float, np.ndarray, TranscribedProblem]:
    x, u, t, P = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("t"), ca.SX.sym("P", 1)
    integrand = (x[0] - ca.cos(2 * math.pi * t / P[0])) ** 2 + RHO * u[0] ** 2
    model = PointModel(ca.Function("oscillator", [x, u, t, P], [ca.vertcat(x[1], u - OMEGA0**2 * x[0]),
                                                               ca.SX(0, 1), integrand]),
                       np.zeros(0), np.zeros(0), np.zeros(0))
    problem = TranscribedProblem()
    problem.variable("T", 1, PERIOD, PERIOD, PERIOD, 1.0)
    info = {"lower": -np.inf * np.ones(2), "upper": np.inf * np.ones(2), "scale": np.ones(2)}
    control = {"lower": -np.inf * np.ones(1), "upper": np.inf * np.ones(1), "scale": np.ones(1)}
    grid = GridVariables(info, control, lambda s: np.zeros((len(s), 2)), lambda s: np.zeros((len(s), 1)), np.ones(1))
    symbols = transcribe(problem, collocation, model, ("T",), grid)
    problem.constrain("periodicity", symbols["X_end"] - symbols["X0"][:, 0], 0.0, 0.0)
    result = solve_transcribed(problem, symbols["means"][0], IpoptSettings(tol=1e-10, compile=compile))
    assert result.converged, result.status
    return result.objective, problem.block_values(result.w, "X0").reshape(collocation.intervals, 2), problem


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_collocation_finds_the_known_periodic_optimum(scheme):
    objective, start, _ = solve_oscillator(Collocation(20, 3, scheme))
    assert objective == pytest.approx(exact_optimum(), rel=1e-6)
    k = OMEGA0**2 - OMEGA**2
    t = np.arange(20) * PERIOD / 20
    np.testing.assert_allclose(start[:, 0], np.cos(OMEGA * t) / (1 + RHO * k**2), atol=1e-5)


def test_objective_converges_as_n_grows():
    errors = [abs(solve_oscillator(Collocation(n, 2, "radau"))[0] - exact_optimum()) for n in (4, 8, 16)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] > 4    # radau degree 2: third-order convergence of the state


def test_collocation_coefficients_are_exact_on_polynomials():
    for scheme in ("radau", "legendre"):
        for degree in range(1, 6):
            col = Collocation(4, degree, scheme)
            C, D, W = col.coefficients
            nodes = np.concatenate([[0.0], col.tau])
            p = np.poly1d(np.arange(1, degree + 2, dtype=float))   # a polynomial of the basis' degree
            np.testing.assert_allclose(C.T @ p(nodes), np.polyder(p)(col.tau), rtol=1e-9, atol=1e-9)
            assert D @ p(nodes) == pytest.approx(p(1.0))
            exactness = 2 * degree - 1 if scheme == "legendre" else 2 * degree - 2
            q = np.poly1d(np.ones(exactness + 1))
            assert W @ q(col.tau) == pytest.approx(np.polyint(q)(1.0), rel=1e-12)


def test_a_boundary_belongs_to_the_interval_that_ends_there_however_it_was_computed():
    # derivatives jump at the boundaries, so a collocation point at tau = 1 (Radau's last) must be evaluated
    # with its own interval's polynomial: computed as (k + 1) / N it can land an ulp past k + 1
    for N in range(2, 101):
        col = Collocation(N, 3, "radau")
        for boundary in ((np.arange(N) + 1) / N, (np.arange(N) + 1) * (1.0 / N),
                         np.linspace(0.0, 1.0, N * 20 + 1)[20::20], col.times()[2::3]):
            k, local = col.interval_of(boundary)
            np.testing.assert_array_equal(k, np.arange(N))
            np.testing.assert_array_equal(local, 1.0)
        k, _ = col.interval_of(col.times())
        np.testing.assert_array_equal(k, np.repeat(np.arange(N), 3))
        # just inside an interval (a re-simulation's start, 1e-9 of an interval past its left end) is inside
        np.testing.assert_array_equal(col.interval_of((np.arange(N) + 1e-9) / N)[0], np.arange(N))
        assert col.interval_of(np.array([0.0]))[0][0] == 0
    # a piecewise-linear state whose slope jumps: at a boundary, the slope of the interval that ends there
    col = Collocation(25, 3, "radau")
    slope = np.arange(25.0)
    start = np.cumsum(np.concatenate([[0.0], slope[:-1]])) / 25
    points = start[:, None] + slope[:, None] * col.tau[None, :] / 25
    rates = col.evaluate(col.polynomial(start[:, None], points[:, :, None], derivative=1), col.times())[:, 0]
    np.testing.assert_allclose(rates, np.repeat(slope, 3), atol=1e-9)


def test_bad_transcription_rejected():
    with pytest.raises(ValueError, match="degree=6 must lie in"):
        Collocation(10, 6)
    with pytest.raises(ValueError, match="scheme='gauss'"):
        Collocation(10, 3, "gauss")


def test_compiled_interval_functions_solve_the_same_problem(tmp_path, monkeypatch):
    """The interval Function, Jacobian and point-assembled Hessian compiled to C (into a fresh cache) give the
    virtual machine's optimum, and a second build loads the cached library instead of compiling again."""
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    monkeypatch.delenv("ROBUR_OPT_NO_COMPILE", raising=False)
    reference, start_vm, _ = solve_oscillator(Collocation(12, 3, "radau"), compile="never")
    objective, start_c, problem = solve_oscillator(Collocation(12, 3, "radau"), compile="always")
    libraries = list(tmp_path.glob("collocation_interval_*.so"))
    assert len(libraries) == 1
    assert objective == pytest.approx(reference, rel=1e-10)
    np.testing.assert_allclose(start_c, start_vm, atol=1e-9)
    # the compiled Hessian (its points in SIMD lanes) is the virtual machine's, bit for bit
    compiled, machine = problem.interval_functions("cached")[2], problem.interval_functions("never")[2]
    assert compiled is not machine
    rng = np.random.default_rng(3)
    for _ in range(20):
        arguments = [rng.normal(size=machine.size1_in(i)) for i in range(machine.n_in())]
        np.testing.assert_array_equal(np.asarray(compiled(*arguments)), np.asarray(machine(*arguments)))
    stamp = libraries[0].stat().st_mtime_ns
    solve_oscillator(Collocation(30, 3, "radau"), compile="cached")   # another N: the same library serves it
    assert [p.stat().st_mtime_ns for p in tmp_path.glob("collocation_interval_*.so")] == [stamp]


@pytest.mark.parametrize("mode", ["free_flight", "wind_tunnel", "sinusoid"])
def test_point_assembled_derivatives_equal_the_interval_derivatives(interval_derivatives, mode):
    """The Lagrangian Hessian and the Jacobian assembled from per-point derivatives equal CasADi's Hessian and
    Jacobian of the whole interval (flight problem in each mode) at a perturbed seed point."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
    from robur_opt.ocp.seed import default_seed

    model = default_flight_model()
    settings = FlightOCPSettings(10.0, wind_tunnel=mode == "wind_tunnel", sinusoidal_joints=mode == "sinusoid")
    transcription = Collocation(4, 2, "legendre") if mode == "wind_tunnel" else Collocation(4, 3, "radau")
    ocp = PeriodicFlightOCP(model, settings, transcription, default_seed(model, 10.0))
    values = interval_derivatives(ocp.build()[0])
    for name in ("hessian", "jacobian"):
        expected = values[f"direct_{name}"]
        np.testing.assert_allclose(values[name], expected, rtol=1e-10, atol=1e-10 * np.max(np.abs(expected)))


@pytest.mark.parametrize("wind_tunnel", [False, True])
def test_one_interval_function_serves_every_seed_and_speed(monkeypatch, wind_tunnel):
    """The scales (from the seed's frequency, the speed, the weight) and the wind tunnel's speed are inputs of
    the interval functions, not constants: two problems at other speeds and seeds derive the same Function
    (so one compiled library serves both), and their blocks carry different scales."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp import interval_derivatives
    from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
    from robur_opt.ocp.seed import default_seed

    model = default_flight_model()
    blocks = []
    for speed in (8.0, 14.0):
        monkeypatch.setattr(interval_derivatives, "_DERIVED", type(interval_derivatives._DERIVED)())  # derive anew
        ocp = PeriodicFlightOCP(model, FlightOCPSettings(speed, wind_tunnel=wind_tunnel), Collocation(4, 3, "radau"),
                                default_seed(model, speed))
        blocks.append(ocp.build()[0].local_blocks[0])
    assert blocks[0].function is not blocks[1].function
    assert blocks[0].function.serialize() == blocks[1].function.serialize()
    assert blocks[0].hessian.serialize() == blocks[1].hessian.serialize()
    if not wind_tunnel:   # (the wind tunnel's joint scales follow the seed's frequency, equal here)
        assert not np.allclose(blocks[0].scales, blocks[1].scales)


def test_interval_functions_on_two_threads_give_the_same_iterates(monkeypatch):
    """Mapped on two threads the interval functions give the one-thread solve bit for bit (each interval's
    values are the same; only who computes them changes), and the record says how many threads ran."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.periodic_flight import FlightOCPSettings
    from robur_opt.ocp.run import solve_wingbeat
    from robur_opt.ocp.seed import default_seed
    from robur_opt.ocp.solver import IpoptSettings

    model = default_flight_model()
    answers = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("ROBUR_OPT_THREADS", threads)
        solution, record = solve_wingbeat(model, FlightOCPSettings(10.0, wind_tunnel=True), Collocation(6, 3, "radau"),
                                          default_seed(model, 10.0), IpoptSettings(compile="never"),
                                          verify_solution=False)
        assert record["converged"] and record["solver"]["interval_threads"] == int(threads)
        answers[threads] = (solution.result.w, record["iterations"])
    np.testing.assert_array_equal(answers["1"][0], answers["2"][0])
    assert answers["1"][1] == answers["2"][1]
    monkeypatch.setenv("ROBUR_OPT_THREADS", "two")
    with pytest.raises(UserInputError, match="ROBUR_OPT_THREADS='two'"):
        solve_wingbeat(model, FlightOCPSettings(10.0, wind_tunnel=True), Collocation(6, 3, "radau"),
                       default_seed(model, 10.0), IpoptSettings(compile="never"), verify_solution=False)


def test_derived_interval_functions_are_cached_on_disk(tmp_path, monkeypatch, caplog):
    """A second process (here: an emptied in-memory cache) loads the Jacobian and Hessian the first derived,
    the same Functions; a damaged cache file is ignored, derived again and replaced."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp import interval_derivatives
    from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
    from robur_opt.ocp.seed import default_seed

    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    model = default_flight_model()

    def block():
        monkeypatch.setattr(interval_derivatives, "_DERIVED", type(interval_derivatives._DERIVED)())
        ocp = PeriodicFlightOCP(model, FlightOCPSettings(10.0, wind_tunnel=True), Collocation(4, 3, "radau"),
                                default_seed(model, 10.0))
        return ocp.build()[0].local_blocks[0]

    derived = block()
    assert not derived.derivatives.derived and not list(tmp_path.glob("derivatives_*.casadi"))
    expected = (derived.jacobian.serialize(), derived.hessian.serialize())
    [path] = tmp_path.glob("derivatives_*.casadi")
    calls = []
    loaded = block()
    monkeypatch.setattr(loaded.derivatives, "_derive", lambda: calls.append(1) or derived.derivatives._pair())
    assert (loaded.jacobian.serialize(), loaded.hessian.serialize()) == expected and not calls
    path.write_bytes(path.read_bytes()[:1000])
    again = block()
    assert (again.jacobian.serialize(), again.hessian.serialize()) == expected
    assert "ignoring the cached interval derivatives" in caplog.text
    assert path.stat().st_size > 1000


def test_the_derivatives_cache_keeps_the_most_recently_used_files(tmp_path):
    """Beyond ``keep``, the least recently used derivatives files go; other files in the cache stay."""
    import os

    from robur_opt.ocp.interval_derivatives import prune_derivatives

    for k in range(5):
        path = tmp_path / f"derivatives_{k}.casadi"
        path.write_bytes(b"x")
        os.utime(path, (1000.0 + k, 1000.0 + k))
    os.utime(tmp_path / "derivatives_0.casadi")   # used just now (a load touches it)
    (tmp_path / "collocation_interval_1.so").write_bytes(b"y")
    removed = prune_derivatives(tmp_path, keep=3)
    assert sorted(p.name for p in removed) == ["derivatives_1.casadi", "derivatives_2.casadi"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["collocation_interval_1.so", "derivatives_0.casadi",
                                                          "derivatives_3.casadi", "derivatives_4.casadi"]

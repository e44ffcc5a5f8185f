"""Shared test helpers."""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np
import pytest


def _assembled_and_direct_derivatives(problem, block_index: int = 1, seed: int = 3) -> dict[str, np.ndarray]:
    """An interval block's assembled Lagrangian Hessian and Jacobian, and CasADi's Hessian and Jacobian of the
    whole interval, all at a perturbed guess (random multipliers for the Hessian)."""
    block = problem.local_blocks[block_index]
    f = block.function
    z, timing, p, sc = f.sx_in(0), f.sx_in(1), f.sx_in(2), f.sx_in(3)
    c = f(z, timing, p, sc)
    lam = ca.SX.sym("lam", c.shape[0])
    direct = ca.Function("direct", [z, timing, p, lam, sc],
                         [ca.triu(ca.hessian(ca.dot(lam, c), ca.vertcat(z, p))[0])])
    direct_jacobian = ca.Function("direct_jacobian", [z, timing, p, sc], [ca.jacobian(c, ca.vertcat(z, p))])
    rng = np.random.default_rng(seed)
    w = np.concatenate(problem.w_guess) / np.concatenate(problem.w_scale)
    args = [w[block.z_indices] * (1 + 0.05 * rng.normal(size=len(block.z_indices))), list(block.timing),
            w[block.p_indices], rng.normal(size=c.shape[0]), block.scales]
    jacobian_args = args[:3] + args[4:]
    dense = lambda value: np.array(ca.densify(value))  # noqa: E731
    return {"hessian": dense(block.hessian(*args)), "direct_hessian": dense(direct(*args)),
            "jacobian": dense(block.jacobian(*jacobian_args)),
            "direct_jacobian": dense(direct_jacobian(*jacobian_args))}


@pytest.fixture
def one_log_line(caplog):
    """``(logger, call, phrase, level) -> call()``'s value, after checking that it logged exactly one line on
    ``logger``, at ``level``, holding ``phrase`` (a library's fallback: one line, never an error)."""
    def value(logger: str, call, phrase: str, level: int):
        with caplog.at_level(logging.INFO, logger=logger):
            result = call()
        lines = [r for r in caplog.records if r.name == logger]
        assert len(lines) == 1 and phrase in lines[0].getMessage() and lines[0].levelno == level
        return result
    return value


@pytest.fixture
def interval_derivatives():
    """``problem -> {hessian, direct_hessian, jacobian, direct_jacobian}`` of one interval (see
    :func:`_assembled_and_direct_derivatives`)."""
    return _assembled_and_direct_derivatives


@pytest.fixture
def mechanism_verification_fails(monkeypatch):
    """``fail(started_from)``: from then on, a mechanism answer whose start's source satisfies ``started_from``
    is re-simulated for real but recorded as failing its verification ("made to fail by the test")."""
    from robur_opt.ocp import mechanism_run

    real_verify = mechanism_run.verify_record

    def fail(started_from):
        def verify(solution):
            record = real_verify(solution)
            if started_from(solution.mode.seed.source):
                record["verification"] = {**record["verification"], "passed": False,
                                          "failed_checks": ["made to fail by the test"]}
            return record

        monkeypatch.setattr(mechanism_run, "verify_record", verify)

    return fail


SHARED_BY_FILES = ("demo_folder",)
"""Session fixtures that take long to make (the demo: about 30 s) and serve several test files."""


def pytest_collection_modifyitems(items):
    """One group per test file for ``--dist loadgroup`` (the README's test command), as ``loadfile`` would
    send them, so that each file's module fixtures are made on one worker; but the files that use one of
    :data:`SHARED_BY_FILES` share a group, so that the fixture is made once, not once per worker."""
    shared_by_file: dict[str, str] = {}
    for item in items:
        for name in SHARED_BY_FILES:
            if name in item.fixturenames:
                shared_by_file.setdefault(str(item.path), name)
    for item in items:
        item.add_marker(pytest.mark.xdist_group(shared_by_file.get(str(item.path), str(item.path))))


@pytest.fixture
def tiny_study() -> list[str]:
    """``robur-opt study`` arguments for the smallest study that runs every stage but the mechanism: one run,
    a GA of 8 x 2, one polished member, one OCP start, N = 8, in this process."""
    return ["--runs", "1", "--population", "8", "--generations", "2", "--polish-members", "1", "--ocp-starts", "1",
            "--intervals", "8", "--executor", "inprocess"]


@pytest.fixture(scope="session")
def solved_wind_tunnel(tmp_path_factory):
    """A converged, verified wind-tunnel solve at 10 m/s (N = 8): an input of the export, solve and fuzz
    tests (read only: copy it before changing anything)."""
    from robur_opt.cli.main import main

    folder = tmp_path_factory.mktemp("solved_wind_tunnel")
    assert main(["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="session")
def demo_folder(tmp_path_factory):
    """``robur-opt demo`` on the embedded defaults, run once: GA, the free-joint optimum (``ocp/``), the
    mechanism-in-the-loop answer (``mechanism/``) and its set-points (read only)."""
    from robur_opt.cli.main import main

    folder = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(folder)]) == 0
    return folder

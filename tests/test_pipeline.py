"""The pipeline as library calls: the six lines of the public API run end to end on small budgets, and
their answers are the command line's."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import robur_opt as ro
from robur_opt.cli.main import main


@pytest.fixture(scope="module")
def run():
    return ro.evolve(speed_m_s=10.0, population=8, generations=2, seed=1)


def test_the_public_api_runs_end_to_end(run, tmp_path):
    assert len(run.archive) >= 1 and {"horizontality_m", "specific_power_W_per_kg"} <= set(run.archive[0])
    seed = run.seed("min-power")
    assert seed.speed_m_s == 10.0 and seed.folding is True and seed.genes.shape == (12,)
    solution = ro.solve(seed, intervals=12)
    assert solution.verified and solution.record["verification"]["passed"]
    assert solution.specific_power_W_per_kg < seed.specific_power_W_per_kg
    series = solution.sample(200)
    assert series["t"].shape == (200,) and series["q"].shape == series["tau"].shape == (200, 4)
    assert series["t"][-1] < solution.period_s
    np.testing.assert_allclose(series["q"][0], solution.dense["q"][0], atol=1e-12)
    # set-points: the free-joint optimum needs more current than the assumed motor gives: refused, named
    with pytest.raises(ro.SetpointsRefused, match="infeasible"):
        solution.export(tmp_path / "motors.csv", rate_Hz=500)
    assert not (tmp_path / "motors.csv").exists()
    forced = solution.export(tmp_path / "forced.csv", rate_Hz=500, force=True)
    assert json.loads(forced.with_suffix(".json").read_text())["forced"] is True


def test_the_api_and_the_command_line_give_the_same_set_points(run, tmp_path):
    solution = ro.solve(run.seed("min-power"), intervals=12, out=tmp_path / "solve")
    api = solution.export(tmp_path / "api.csv", rate_Hz=400, force=True)
    assert main(["export", str(tmp_path / "solve"), "--rate", "400", "--force", "--out", str(tmp_path / "cli.csv")]) == 0
    rows = [list(csv.reader(path.open())) for path in (api, tmp_path / "cli.csv")]
    assert rows[0][0] == rows[1][0]
    np.testing.assert_allclose(np.array(rows[0][1:], float), np.array(rows[1][1:], float), rtol=1e-9, atol=1e-12)


def test_a_failed_solve_is_raised_not_returned(run):
    from robur_opt.ocp.solver import IpoptSettings

    with pytest.raises(ro.SolveFailed) as failure:
        ro.solve(run.seed("min-power"), intervals=8, ipopt=IpoptSettings(max_iter=2))
    assert not failure.value.solution.verified
    attempt = ro.solve(run.seed("min-power"), intervals=8, ipopt=IpoptSettings(max_iter=2), allow_failure=True)
    assert attempt.record["converged"] is False


@pytest.mark.slow
def test_the_mechanism_in_the_loop_api_exports_what_the_motors_can_do(run, tmp_path):
    drive = ro.solve(run.seed("min-power"), intervals=8, mechanism=True, crank_modes=("oscillating",))
    assert drive.verified and "mechanism_cost" in drive.record
    path = drive.export(tmp_path / "motors.csv", rate_Hz=400)
    assert json.loads(path.with_suffix(".json").read_text())["feasibility"]["feasible"] is True

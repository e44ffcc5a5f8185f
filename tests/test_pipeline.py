"""The pipeline as library calls: the public API's lines run end to end on small budgets, and their
answers are the command line's."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import robur_opt as ro
from robur_opt.cli.main import main
from robur_opt.ocp.solver import IpoptSettings


@pytest.fixture(scope="module")
def run():
    return ro.evolve(speed_m_s=10.0, population=8, generations=2, seed=1)


def test_the_public_api_runs_end_to_end_and_matches_the_command_line(run, tmp_path):
    assert len(run.archive) >= 1 and {"horizontality_m", "specific_power_W_per_kg"} <= set(run.archive[0])
    seed = run.seed("min-power")
    assert seed.speed_m_s == 10.0 and seed.folding is True and seed.genes.shape == (12,)
    solution = ro.solve(seed, intervals=10, out=tmp_path / "solve")
    assert solution.verified and solution.record["verification"]["passed"]
    assert solution.specific_power_W_per_kg < seed.specific_power_W_per_kg
    series = solution.sample(200)
    assert series["t"].shape == (200,) and series["q"].shape == series["tau"].shape == (200, 4)
    assert series["t"][-1] < solution.period_s
    np.testing.assert_allclose(series["q"][0], solution.dense["q"][0], atol=1e-12)
    # set-points: the free-joint optimum needs more current than the assumed motor gives: refused, named
    with pytest.raises(ro.SetpointsRefused, match="infeasible"):
        solution.export(tmp_path / "motors.csv", rate_Hz=400)
    assert not (tmp_path / "motors.csv").exists()
    api = solution.export(tmp_path / "api.csv", rate_Hz=400, force=True)
    assert json.loads(api.with_suffix(".json").read_text())["forced"] is True
    # the same set-points as robur-opt export of the files the same solve wrote
    assert main(["export", str(tmp_path / "solve"), "--rate", "400", "--force", "--out", str(tmp_path / "cli.csv")]) == 0
    rows = [list(csv.reader(path.open())) for path in (api, tmp_path / "cli.csv")]
    assert rows[0][0] == rows[1][0]
    np.testing.assert_allclose(np.array(rows[0][1:], float), np.array(rows[1][1:], float), rtol=1e-9, atol=1e-12)


def test_a_failed_solve_is_raised_not_returned(run):
    seed = run.seed("min-power")
    with pytest.raises(ro.SolveFailed) as failure:
        ro.solve(seed, intervals=6, ipopt=IpoptSettings(max_iter=2))
    assert not failure.value.solution.verified
    attempt = ro.solve(seed, intervals=6, ipopt=IpoptSettings(max_iter=2), allow_failure=True)
    assert attempt.record["converged"] is False


def test_the_mechanism_in_the_loop_api(run, tmp_path):
    """The public API's mechanism line (one crank mode, N = 12: about 25 s with the GA run)."""
    drive = ro.solve(run.seed("min-power"), intervals=12, mechanism=True, crank_modes=("oscillating",))
    assert drive.verified and "mechanism_cost" in drive.record
    path = drive.export(tmp_path / "motors.csv", rate_Hz=400, force=True)
    sidecar = json.loads(path.with_suffix(".json").read_text())
    assert sidecar["forced"] is (not sidecar["feasibility"]["feasible"])
    assert sidecar["source"]["crank_inputs"].startswith("the solution's own")

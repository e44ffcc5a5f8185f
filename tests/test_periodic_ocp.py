"""The periodic minimum-power OCP on the flight model: the verified default case (better than its seed,
above the drag power), no worse than the best sinusoid under the same constraints, warm starts, and
infeasible requests reported as failures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed


def test_default_case_solves_and_verifies(tmp_path):
    out = tmp_path / "solve"
    assert main(["solve", "--speed", "10", "--out", str(out)]) == 0
    record = json.loads((out / "solution.json").read_text())
    for key in ("status", "converged", "iterations", "build_time_s", "solve_time_s", "speed_m_s", "frequency_Hz",
                "mean_power_W", "specific_power_W_per_kg", "morphology", "seed", "verification"):
        assert key in record
    assert record["converged"] and record["verification"]["passed"]
    assert set(record["morphology"]) >= {"wing_area_m2", "aspect_ratio"}
    assert record["verification"]["periodicity_residual"] < 0.02
    assert record["verification"]["resimulated_specific_power_W_per_kg"] == pytest.approx(
        record["specific_power_W_per_kg"], rel=0.02)
    # the optimum beats its seed sinusoid and needs at least the drag power of level flight
    assert record["specific_power_W_per_kg"] < record["seed"]["specific_power_W_per_kg"]
    assert record["mean_power_W"] > 2.0
    trajectory = np.load(out / "trajectory.npz")
    n = trajectory["t"].size
    for key in ("q", "qdot", "tau"):
        assert trajectory[key].shape == (n, 4)
    assert trajectory["t"][-1] == pytest.approx(1.0 / record["frequency_Hz"])
    np.testing.assert_allclose(trajectory["q"][0], trajectory["q"][-1], atol=1e-6)  # one period, periodic
    assert main(["solve", "--speed", "10", "--warm-start", str(out), "--max-iter", "60",
                 "--out", str(tmp_path / "warm")]) == 0
    warm = json.loads((tmp_path / "warm" / "solution.json").read_text())
    assert warm["iterations"] < record["iterations"]
    assert warm["specific_power_W_per_kg"] == pytest.approx(record["specific_power_W_per_kg"], rel=1e-4)


def test_optimum_is_no_worse_than_the_best_sinusoid_under_the_same_constraints():
    """The sinusoids (joints = the GA's analytic family, genes free) are a subset of the wingbeats."""
    model = default_flight_model()
    seed = default_seed(model, 10.0)
    transcription = Collocation(20, 3, "radau")
    _, sinusoid = solve_wingbeat(model, FlightOCPSettings(10.0, sinusoidal_joints=True), transcription, seed)
    _, general = solve_wingbeat(model, FlightOCPSettings(10.0), transcription, seed)
    assert sinusoid["converged"] and general["converged"]
    assert sinusoid["verification"]["passed"] and general["verification"]["passed"]
    assert general["specific_power_W_per_kg"] <= sinusoid["specific_power_W_per_kg"] * (1 + 1e-3)
    # and the best sinusoid beats the seed sinusoid, which does not even fly a periodic path
    assert sinusoid["specific_power_W_per_kg"] < seed.specific_power_W_per_kg


def test_infeasible_request_is_reported_as_failed(tmp_path):
    out = tmp_path / "rigid"
    status = main(["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--max-iter", "150",
                   "--set", "ocp.dihedral_range_rad=[0,0]", "--set", "ocp.wrist_sweep_range_rad=[0,0]",
                   "--set", "ocp.shoulder_incidence_range_rad=[0,0]", "--set", "ocp.wrist_incidence_range_rad=[0,0]",
                   "--out", str(out)])
    assert status == 5
    record = json.loads((out / "solution.json").read_text())
    assert record["converged"] is False and record["status"] != "Solve_Succeeded"
    assert any("balance" in group for group in record["violated_groups"])
    assert record["verification"]["passed"] is False
    assert (out / "ocp_solution.npz").exists()    # the last iterate is kept


def test_bad_solve_arguments_named(tmp_path, capsys):
    assert main(["solve", "--speed", "100", "--out", str(tmp_path)]) == 2
    assert "--speed=100" in capsys.readouterr().err
    assert main(["solve", "--speed", "10", "--degree", "7", "--out", str(tmp_path)]) == 2
    assert "degree=7" in capsys.readouterr().err


def test_sweep_continuation_writes_its_table(tmp_path):
    status = main(["sweep", "--speeds", "9", "11", "--folding", "on", "--wind-tunnel", "--N", "8", "--out", str(tmp_path)])
    assert status == 0
    import csv

    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [r["source"] for r in rows] == ["ga", "ocp", "ga", "ocp"]
    for column in ("speed_m_s", "folding", "source", "specific_power_W_per_kg", "frequency_Hz", "wing_area_m2",
                   "aspect_ratio", "converged", "verified"):
        assert column in rows[0]
    assert all(r["converged"] == "true" for r in rows if r["source"] == "ocp")
    assert (tmp_path / "sweep_power.png").exists()
    assert rows[1]["start"] == "seed" and rows[3]["start"] in ("seed", "continuation")
    # the continuation's answer is never worse than a cold solve from the seed at the same speed
    assert main(["solve", "--speed", "11", "--wind-tunnel", "--N", "8", "--out", str(tmp_path / "cold")]) == 0
    cold = json.loads((tmp_path / "cold" / "solution.json").read_text())["specific_power_W_per_kg"]
    assert float(rows[3]["specific_power_W_per_kg"]) <= cold * (1 + 1e-6)
    swept = json.loads((tmp_path / "v11_folding" / "solution.json").read_text())
    assert swept["start"] == rows[3]["start"]


def test_speed_sweep_keeps_the_better_start_and_verifies_only_it(monkeypatch):
    """Both starts are solved at the second speed; the kept answer is the lower-power converged one, and
    only it is re-simulated (one verification per speed when it holds)."""
    from robur_opt.ocp import run
    from robur_opt.ocp.sweep import SWEEP_STARTS, SweepProblem, speed_sweep

    calls = []
    real_verify = run.verify
    monkeypatch.setattr(run, "verify", lambda solution: calls.append(solution) or real_verify(solution))
    model = default_flight_model()
    points = speed_sweep(model, [11.0, 9.0], lambda v: SweepProblem(FlightOCPSettings(v, wind_tunnel=True),
                                                                   Collocation(8, 3, "radau"), default_seed(model, v)))
    assert [p.speed_m_s for p in points] == [9.0, 11.0]
    assert len(calls) == 2 and [c.record for c in calls] == [p.record for p in points]
    first, second = (p.record["sweep_candidates"] for p in points)
    assert [c["start"] for c in first] == ["seed"] and sorted(c["start"] for c in second) == sorted(SWEEP_STARTS)
    assert all(c["converged"] for c in second)
    kept = points[1].record
    assert kept["verification"]["passed"]
    assert kept["specific_power_W_per_kg"] == min(c["specific_power_W_per_kg"] for c in second)
    assert kept["start"] == min(second, key=lambda c: c["specific_power_W_per_kg"])["start"]

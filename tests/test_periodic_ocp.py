"""The periodic minimum-power OCP on the flight model: the verified default case (better than its seed,
above the drag power), warm starts, and infeasible requests reported as failures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robur_opt.cli.main import main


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

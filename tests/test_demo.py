"""The README's first command: ``robur-opt demo`` on the embedded defaults."""

from __future__ import annotations

import csv
import json

from robur_opt.cli.main import main


def test_demo_runs_ga_ocp_and_motor_angles(tmp_path):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "demo.json").read_text())
    assert summary["ocp"]["converged"] and summary["ocp"]["verification"]["passed"]
    assert summary["ocp"]["specific_power_W_per_kg"] < summary["ga"]["seed"]["specific_power_W_per_kg"]
    rows = list(csv.DictReader((tmp_path / "motor_angles.csv").open()))
    assert {"t_s", "u1_rad", "u2_rad", "u3_rad", "u4_rad"} <= set(rows[0])
    for name in ("demo.png", "ga/archive.csv", "ocp/solution.json", "ocp/trajectory.npz"):
        assert (tmp_path / name).exists()

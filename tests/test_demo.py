"""The README's first command: ``robur-opt demo`` on the embedded defaults, ending in motor set-points the
motors can make (the mechanism-in-the-loop answer, exported)."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.models.vehicle import load_vehicle_config


def test_demo_runs_ga_sinusoid_ocp_mechanism_and_set_points(demo_folder):
    summary = json.loads((demo_folder / "demo.json").read_text())
    for stage in ("sinusoid", "ocp"):
        assert summary[stage]["converged"] and summary[stage]["verification"]["passed"]
    # each stage no worse than the one it started from: the polished sinusoid than the GA member's flight, the
    # OCP (free to leave the sinusoid family) than the sinusoid
    assert summary["sinusoid"]["specific_power_W_per_kg"] < summary["ga"]["seed_specific_power_W_per_kg"]
    assert summary["ocp"]["specific_power_W_per_kg"] <= summary["sinusoid"]["specific_power_W_per_kg"] * (1 + 1e-6)
    # the wing was free: the mechanism flies the OCP's
    assert summary["mechanism"]["verification"]["passed"]
    mechanism_record = json.loads((demo_folder / "mechanism" / "solution.json").read_text())
    assert mechanism_record["morphology"] == pytest.approx(summary["ocp"]["morphology"], rel=1e-6)
    # every bound sentence names a key whose --set loads and moves that bound outwards
    for sentence in summary["sinusoid"]["at_bounds"] + summary["ocp"]["at_bounds"]:
        key, value = re.search(r"--set (\S+)=(\[\S+\])", sentence).groups()
        section, name = key.split(".")
        assert load_vehicle_config(None, {key: value})[section][name] != load_vehicle_config()[section][name]
    mechanism = summary["mechanism"]
    assert mechanism["converged"] and mechanism["verification"]["passed"]
    assert mechanism["verification"]["motor_limits_met"]
    # the motors cost more than the free joints' mechanical power (losses, the linkage's constraints)
    assert mechanism["electrical_over_free_joint_mechanical"] > 1.0
    assert summary["motor_setpoints"]["written"] and summary["motor_setpoints"]["feasible"]
    rows = list(csv.DictReader((demo_folder / "motor_angles.csv").open()))
    assert {"t_s", "u1_rad", "u2_rad", "u3_rad", "u4_rad", "u1_current_A"} <= set(rows[0])
    for name in ("demo.png", "motor_angles.json", "ga/archive.csv", "sinusoid/solution.json", "ocp/solution.json",
                 "ocp/trajectory.npz",
                 "mechanism/solution.json", "mechanism/trajectory.npz"):
        assert (demo_folder / name).exists()


def test_demo_set_points_are_the_export_of_its_mechanism_answer(demo_folder, tmp_path):
    """``robur-opt export DEMO/mechanism`` succeeds (feasible) and writes the demo's motor_angles.csv."""
    exported = tmp_path / "m.csv"
    assert main(["export", str(demo_folder / "mechanism"), "--out", str(exported)]) == 0
    demo = np.genfromtxt(demo_folder / "motor_angles.csv", delimiter=",", names=True)
    export = np.genfromtxt(exported, delimiter=",", names=True)
    assert demo.dtype.names == export.dtype.names
    for name in demo.dtype.names:
        np.testing.assert_array_equal(demo[name], export[name])
    demo_sidecar = json.loads((demo_folder / "motor_angles.json").read_text())
    export_sidecar = json.loads(exported.with_suffix(".json").read_text())
    assert export_sidecar["feasibility"]["feasible"]
    assert demo_sidecar["feasibility"] == export_sidecar["feasibility"]
    assert demo_sidecar["drive"] == export_sidecar["drive"]

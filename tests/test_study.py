"""The study command and the flight problem's constraints."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.ga.objectives import FlightProblemSpec, mechanism_violation
from robur_opt.ga.study import STUDY_COLUMNS
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wing_drive import WingDrive
from robur_opt.models.wingbeat import GENE_NAMES, default_genes


def test_study_writes_its_table_and_the_folding_savings(tmp_path):
    status = main(["study", "--speeds", "8", "12", "--runs", "1", "--population", "8", "--generations", "1",
                   "--both-folding", "--horizontality-tolerance", "1000", "--executor", "inprocess",
                   "--set", "flight.duration_s=0.5", "--out", str(tmp_path)])
    assert status == 0
    rows = list(csv.DictReader((tmp_path / "study.csv").open()))
    assert len(rows) == 4
    assert list(rows[0]) == STUDY_COLUMNS
    for column in ("speed_m_s", "run", "folding", "horizontality_m", "specific_power_W_per_kg", "frequency_Hz", *GENE_NAMES):
        assert column in rows[0]
    assert {r["folding"] for r in rows} == {"true", "false"}
    assert all(float(r["wrist_sweep_amplitude_rad"]) == 0.0 for r in rows if r["folding"] == "false" and r["found"] == "true")
    savings = list(csv.DictReader((tmp_path / "folding_savings.csv").open()))
    assert [float(r["speed_m_s"]) for r in savings] == [8.0, 12.0]
    assert (tmp_path / "study_power.png").exists() and (tmp_path / "study_wingbeat.png").exists()
    # a second call finds every run finished and rebuilds the same table
    assert main(["study", "--speeds", "8", "12", "--runs", "1", "--population", "8", "--generations", "1",
                 "--both-folding", "--horizontality-tolerance", "1000", "--executor", "inprocess",
                 "--set", "flight.duration_s=0.5", "--out", str(tmp_path)]) == 0
    assert list(csv.DictReader((tmp_path / "study.csv").open())) == rows


def test_mechanism_violation_of_the_wingbeat():
    config = load_vehicle_config()
    drive = WingDrive.from_config()
    i = {name: k for k, name in enumerate(GENE_NAMES)}
    feasible = default_genes(config)
    too_wide = feasible.copy()
    too_wide[i["dihedral_amplitude_rad"]] = math.radians(60)
    too_wide[i["shoulder_incidence_amplitude_rad"]] = math.radians(40)
    too_wide[i["shoulder_incidence_phase_rad"]] = 0.0         # in phase: the rear mechanism must reach 100 deg
    offset_only = feasible.copy()
    offset_only[i["dihedral_amplitude_rad"]] = math.radians(5)
    offset_only[i["shoulder_incidence_amplitude_rad"]] = 0.0
    offset_only[i["shoulder_incidence_offset_rad"]] = math.radians(20)   # rear angle never crosses zero
    v = mechanism_violation(np.stack([feasible, too_wide, offset_only]), drive)
    assert v[0] == 0.0
    # rear angle = dihedral + shoulder incidence: 60 + 40 deg in phase on a 6 deg offset, reach 64.16 deg
    reach = math.degrees(drive.rear.max_amplitude())
    assert math.degrees(v[1]) == pytest.approx(106.0 - reach, abs=0.2)
    assert v[2] >= 1.0


def test_flight_problem_marks_divergence_infeasible():
    problem = FlightProblemSpec(speed_m_s=10.0, overrides=(("flight.duration_s", 2.0),
                                                           ("flight.divergence_max_altitude_loss_m", 0.5))).build()
    genes = default_genes(problem.config)
    gliding = genes.copy()
    gliding[3:7] = 0.0
    gliding[GENE_NAMES.index("shoulder_incidence_offset_rad")] = -0.26   # nose-down wing: a dive
    result = problem.evaluate(np.stack([genes, gliding]))
    assert result.violation[1] > 1.0 and np.all(np.isnan(result.F[1]))
    assert result.extra["diverged"][1] == 1.0

"""The study command and the flight problem's constraints."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.ga.objectives import FlightProblemSpec, mechanism_violation
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wing_drive import WingDrive
from robur_opt.models.wingbeat import GENE_NAMES, default_genes
from robur_opt.study.table import STUDY_COLUMNS


def test_study_writes_its_table_and_the_folding_savings(tmp_path):
    arguments = ["study", "--speeds", "8", "12", "--runs", "1", "--population", "8", "--generations", "1",
                 "--both-folding", "--horizontality-tolerance", "1000", "--executor", "inprocess", "--stages", "ga",
                 "--set", "flight.duration_s=0.5", "--out", str(tmp_path)]
    assert main(arguments) == 0
    rows = list(csv.DictReader((tmp_path / "study.csv").open()))
    assert len(rows) == 4
    assert list(rows[0]) == STUDY_COLUMNS
    for column in ("speed_m_s", "run", "folding", "horizontality_m", "specific_power_W_per_kg", "frequency_Hz",
                   "stage", "verified", "wing_area_m2", "aspect_ratio", "dihedral_amplitude_deg", *GENE_NAMES):
        assert column in rows[0]
    assert {r["folding"] for r in rows} == {"true", "false"} and {r["stage"] for r in rows} == {"ga"}
    assert all(float(r["wrist_sweep_amplitude_rad"]) == 0.0 for r in rows if r["folding"] == "false" and r["found"] == "true")
    for r in rows:   # the amplitudes in degrees are the genes'
        if r["found"] == "true":
            assert float(r["dihedral_amplitude_deg"]) == pytest.approx(math.degrees(float(r["dihedral_amplitude_rad"])))
    savings = list(csv.DictReader((tmp_path / "folding_savings.csv").open()))
    assert [float(r["speed_m_s"]) for r in savings] == [8.0, 12.0]
    assert (tmp_path / "study_power.png").exists() and (tmp_path / "study_wingbeat.png").exists()
    assert (tmp_path / "runs" / "v8_run0_folding" / "ga" / "archive.csv").exists()
    # a second call finds every run finished and rebuilds the same table
    assert main(arguments) == 0
    assert list(csv.DictReader((tmp_path / "study.csv").open())) == rows


def test_study_on_a_process_pool_and_on_dask_writes_the_in_process_table(tmp_path):
    common = ["study", "--speeds", "8", "12", "--runs", "2", "--population", "8", "--generations", "1", "--stages", "ga",
              "--set", "flight.duration_s=0.5", "--workers", "2"]
    tables = {}
    for executor in ("inprocess", "process", "dask"):
        assert main([*common, "--executor", executor, "--out", str(tmp_path / executor)]) == 0
        tables[executor] = (tmp_path / executor / "study.csv").read_text()
    assert tables["process"] == tables["inprocess"] and tables["dask"] == tables["inprocess"]


def test_study_refuses_a_folder_made_with_other_settings_and_bad_stages(tmp_path, capsys):
    arguments = ["study", "--speeds", "8", "--runs", "1", "--population", "8", "--generations", "1",
                 "--executor", "inprocess", "--stages", "ga", "--set", "flight.duration_s=0.5", "--out", str(tmp_path)]
    assert main(arguments) == 0
    assert main([*arguments[:-2], "--population", "10", "--out", str(tmp_path)]) == 2
    message = capsys.readouterr().err
    assert "ga.json" in message and "other settings" in message and "Traceback" not in message
    assert main([*arguments[:-4], "--stages", "ga,ocp", "--out", str(tmp_path / "b")]) == 2
    assert "prefix" in capsys.readouterr().err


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


def test_tiny_study_equals_separate_solves(tmp_path, tiny_study):
    """The sinusoid row is ``solve --sinusoidal`` from the GA run's archive, the OCP row ``robur_opt.solve`` from
    the polished sinusoid (its resume after a kill: tests/test_study_resume.py)."""
    import json

    import robur_opt as ro
    from robur_opt.ocp.periodic_flight import Seed

    reference = tmp_path / "reference"
    assert main(["study", "--speeds", "10", "12", *tiny_study, "--out", str(reference)]) == 0
    rows = list(csv.DictReader((reference / "study.csv").open()))
    assert [r["stage"] for r in rows] == ["ga", "sinusoid", "ocp"] * 2
    for speed in (10, 12):
        stage = {r["stage"]: r for r in rows if float(r["speed_m_s"]) == speed}
        assert stage["sinusoid"]["verified"] == "true" and stage["ocp"]["verified"] == "true"
        alone = tmp_path / f"solve{speed}"
        assert main(["solve", "--speed", str(speed), "--seed-from", str(reference / "runs" / f"v{speed}_run0_folding" / "ga"),
                     "--sinusoidal", "--free-morphology", "--N", "8", "--out", str(alone)]) == 0
        record = json.loads((alone / "solution.json").read_text())
        assert record["specific_power_W_per_kg"] == pytest.approx(float(stage["sinusoid"]["specific_power_W_per_kg"]), rel=1e-9)
        polished = json.loads((reference / "runs" / f"v{speed}_run0_folding" / "sinusoid.json").read_text())["answer"]
        genes = np.array([float(stage["sinusoid"][name]) for name in GENE_NAMES])
        solution = ro.solve(Seed(genes, polished["pitch_rad"], speed_m_s=float(speed), folding=True), intervals=8,
                            free_morphology=True)
        assert solution.specific_power_W_per_kg == pytest.approx(float(stage["ocp"]["specific_power_W_per_kg"]), rel=1e-9)
        # each polished member no worse than its GA member; the OCP, free to leave the sinusoid family, no
        # worse than the best sinusoid
        for attempt in polished["attempts"]:
            assert attempt["verified"] and attempt["specific_power_W_per_kg"] <= attempt["ga_specific_power_W_per_kg"]
        assert float(stage["ocp"]["specific_power_W_per_kg"]) <= float(stage["sinusoid"]["specific_power_W_per_kg"]) * (1 + 1e-6)
        # the OCP answer's records beside it: the ro.solve of the same start has the same stability and sensitivities
        assert float(stage["ocp"]["spectral_radius_open_loop"]) == pytest.approx(
            solution.record["stability"]["spectral_radius"], rel=1e-6)
        assert float(stage["ocp"]["spectral_radius_closed_loop"]) == pytest.approx(
            solution.record["stability"]["closed_loop"]["spectral_radius"], rel=1e-6)
        assert float(stage["ocp"]["spectral_radius_closed_loop"]) < 1.0   # the beat-to-beat feedback holds it
        top = solution.record["sensitivity"]["parameters"][0]
        assert stage["ocp"]["sensitivities"].startswith(f"{top['name']} {top['elasticity']:+.3f}")

"""The simulator: time-step convergence, compiled = interpreted, population = individual, divergence flags,
wind-tunnel balance, and the output contract of ``robur-opt simulate``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.vehicle import load_vehicle_config, total_mass
from robur_opt.models.wingbeat import GENE_NAMES, default_genes
from robur_opt.simulation.flight import FlightSimulator
from robur_opt.simulation.wind_tunnel import wind_tunnel

MODEL = default_flight_model()


def fast_wingbeat() -> np.ndarray:
    genes = default_genes(MODEL.config)
    genes[2] = 10.0                      # the fastest wingbeat the genome allows
    genes[3] = math.radians(30.0)
    return genes


def test_time_step_converges_at_10_hz():
    """RK4 at the default 2 ms step of a 10 Hz wingbeat is converged, and the error falls as dt^4."""
    genes = fast_wingbeat()[None, :]
    finals = {}
    for dt in (2e-3, 1e-3, 5e-4, 1e-4):
        simulator = FlightSimulator(MODEL, max_time_step_s=dt, steps_per_wingbeat=10, duration_s=1.0)
        finals[dt] = simulator.run(genes, 10.0)[0].final_state[:6, 0]
    error = {dt: np.max(np.abs(finals[dt] - finals[1e-4])) for dt in (2e-3, 1e-3, 5e-4)}
    assert error[2e-3] < 1e-3          # sub-millimetre and sub-mm/s after a second of 10 Hz flapping
    assert error[2e-3] / error[1e-3] > 10   # 16 for a fourth-order method
    assert error[1e-3] / error[5e-4] > 10
    default = FlightSimulator(MODEL, duration_s=1.0).time_steps(np.array([10.0]))[0][0]
    assert default <= 2e-3 + 1e-15


def test_default_step_choice_follows_the_frequency():
    simulator = FlightSimulator(MODEL, duration_s=10.0)
    dt, chunks = simulator.time_steps(np.array([1.0, 4.0, 10.0]))
    assert dt[0] <= MODEL.config["flight"]["max_time_step_s"]
    assert dt[2] <= 1.0 / (10.0 * MODEL.config["flight"]["steps_per_wingbeat"]) + 1e-15
    np.testing.assert_allclose(dt * chunks * simulator.chunk_steps, 10.0)


def test_compiled_equals_interpreted_and_population_equals_individual():
    genes = np.stack([fast_wingbeat(), default_genes(MODEL.config)])
    compiled_run = FlightSimulator(MODEL, duration_s=0.5).run(genes, 10.0)[0]
    interpreted = FlightSimulator(MODEL, duration_s=0.5, compile_to_c=False).run(genes[1:], 10.0)[0]
    np.testing.assert_allclose(compiled_run.final_state[:, 1], interpreted.final_state[:, 0], rtol=1e-11, atol=1e-11)
    alone = FlightSimulator(MODEL, duration_s=0.5).run(genes[:1], 10.0)[0]
    np.testing.assert_allclose(compiled_run.final_state[:, 0], alone.final_state[:, 0], rtol=1e-13, atol=1e-13)


def test_divergence_is_flagged_not_raised():
    config = load_vehicle_config(overrides={"flight.divergence_max_altitude_loss_m": 0.5})
    model = FlightModel(config)
    gliding = default_genes(config)
    gliding[3:7] = 0.0                    # no flapping: the vehicle sinks
    flapping = default_genes(config)
    result = FlightSimulator(model, duration_s=3.0).run(np.stack([gliding, flapping]), 10.0)[0]
    assert result.diverged[0] and "crashed" in result.divergence_reason[0]
    assert math.isnan(result.specific_power_W_per_kg[0]) and 0 < result.divergence_time_s[0] < 3.0
    assert result.final_state[1, 0] > -0.5 - 10.0  # frozen near the limit, not integrated on
    assert not result.diverged[1] and result.specific_power_W_per_kg[1] > 0


def test_bad_genes_and_speed_are_rejected_with_the_range():
    simulator = FlightSimulator(MODEL, duration_s=0.1)
    genes = default_genes(MODEL.config)
    genes[2] = 12.0
    with pytest.raises(ValueError, match=r"frequency_Hz=12 must lie in \[1, 10\]"):
        simulator.run(genes[None, :], 10.0)
    with pytest.raises(ValueError, match=r"speed=.* must lie in \[0.5, 40\]"):
        simulator.run(default_genes(MODEL.config)[None, :], 100.0)


def test_wind_tunnel_balance_and_rigid_wing_lift():
    genes = default_genes(MODEL.config)
    flapping = wind_tunnel(MODEL, genes, 10.0, pitch_rad=0.05)
    # sting + air + gravity balance on average: the wings' inertial forces cancel over a cycle
    assert flapping.sting_force_mean[1] + flapping.lift_N == pytest.approx(flapping.weight_N, rel=1e-9)
    assert flapping.sting_force_mean[0] + flapping.thrust_N == pytest.approx(0.0, abs=1e-9)
    assert flapping.mean_power_W > 0 and flapping.thrust_N > 0  # flapping makes thrust
    rigid = genes.copy()
    rigid[3:7] = 0.0
    held = wind_tunnel(MODEL, rigid, 10.0, pitch_rad=0.05)
    assert held.mean_power_W == pytest.approx(0.0, abs=1e-12)
    assert held.thrust_N < 0  # a rigid wing only drags
    weight = float(total_mass(MODEL.config, genes[0])) * MODEL.gravity
    assert held.weight_N == pytest.approx(weight)


def test_simulate_cli_writes_the_output_contract(tmp_path):
    out = tmp_path / "flight"
    status = main(["simulate", "--speed", "9", "--param", "frequency_Hz=5", "--set", "flight.duration_s=1.0",
                   "--out", str(out)])
    assert status == 0
    data = json.loads((out / "result.json").read_text())
    for key in ("speed_m_s", "params", "mean_power_W", "specific_power_W_per_kg", "aero_power_W",
                "horizontality_m", "diverged", "total_mass_kg"):
        assert key in data
    assert list(data["params"]) == list(GENE_NAMES) and data["params"]["frequency_Hz"] == 5.0
    assert data["specific_power_W_per_kg"] == pytest.approx(data["mean_power_W"] / data["total_mass_kg"])
    arrays = np.load(out / "trajectory.npz")
    n = arrays["t"].size
    for key in ("t", "x", "z", "pitch"):
        assert arrays[key].shape == (n,)
    for key in ("q", "qdot", "tau"):
        assert arrays[key].shape == (n, 4)
    assert arrays["t"][-1] == pytest.approx(1.0)
    # the mean of the recorded power equals the integrated figure (same model, two routes)
    assert np.trapezoid(arrays["power_abs_W"], arrays["t"]) / 1.0 == pytest.approx(data["mean_power_W"], rel=2e-3)
    assert (out / "flight.png").stat().st_size > 10000


def test_simulate_cli_rejects_unknown_gene(tmp_path, capsys):
    assert main(["simulate", "--param", "wingspan=1", "--out", str(tmp_path)]) == 2
    assert "unknown gene" in capsys.readouterr().err


def test_wind_tunnel_cli(tmp_path):
    assert main(["simulate", "--wind-tunnel", "--pitch", "3", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "wind_tunnel.json").read_text())
    assert data["lift_to_weight"] == pytest.approx(data["lift_N"] / data["weight_N"])
    assert data["pitch_rad"] == pytest.approx(math.radians(3))
    assert main(["simulate", "--wind-tunnel", "--pitch", "80", "--out", str(tmp_path)]) == 2


def test_energy_corrected_power_of_a_pure_glide_is_weight_times_sink_rate():
    """No flapping, started on the trimmed glide: the joints do no work, so the corrected power is the
    energy the vehicle loses per second, its weight times its sink rate (per kg: g times sink rate)."""
    from robur_opt.simulation.flight import initial_state
    from robur_opt.simulation.glide import trim_glide

    genes = default_genes(MODEL.config)
    genes[3:7] = 0.0                                         # every amplitude zero: rigid wings
    genes[GENE_NAMES.index("shoulder_incidence_offset_rad")] = math.radians(6.0)
    genes[GENE_NAMES.index("wrist_incidence_offset_rad")] = 0.0
    trim = trim_glide(MODEL, genes[0], genes[1], math.radians(6.0), 0.0)
    start = initial_state(MODEL.config, trim.speed_m_s)
    start[2] = trim.pitch_rad
    start[3] = trim.speed_m_s * math.cos(trim.flight_path_angle_rad)
    start[4] = trim.speed_m_s * math.sin(trim.flight_path_angle_rad)
    result, _ = FlightSimulator(MODEL).run(genes[None, :], trim.speed_m_s, initial=start)
    sink_rate = -trim.speed_m_s * math.sin(trim.flight_path_angle_rad)
    assert sink_rate > 0.3 and result.specific_power_W_per_kg[0] == 0.0
    assert result.energy_corrected_specific_power_W_per_kg[0] == pytest.approx(MODEL.gravity * sink_rate, rel=1e-6)
    # the correction is the energy's exact change: the height lost times the weight, the speed unchanged
    height_lost = -result.final_state[1, 0]
    assert result.energy_change_J[0] == pytest.approx(-MODEL.total_mass(genes[0]) * MODEL.gravity * height_lost, rel=1e-6)

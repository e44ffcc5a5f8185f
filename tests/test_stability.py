"""Open-loop Floquet stability of a periodic answer: the cyclic coordinates' multipliers are 1, the
monodromy predicts the period map of any small disturbance (not only the coordinate ones it was taken
from), and a disturbance along a mode's eigenvector grows or decays at its multiplier's rate over ten
re-simulated periods.  What cannot be computed is said, never called stable."""

from __future__ import annotations

import numpy as np
import pytest

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.resimulation import BodyResimulation, ResimulationFailed
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.ocp.stability import floquet_stability, monodromy

MODEL = default_flight_model()
SEED = default_seed(MODEL, 10.0)


@pytest.fixture(scope="module")
def answer():
    solution, record = solve_wingbeat(MODEL, FlightOCPSettings(10.0), Collocation(20), SEED,
                                      IpoptSettings(compile="cached"), stability=True)
    assert record["verification"]["passed"]
    return solution, record


def test_the_record_says_stable_with_two_cyclic_multipliers_of_one(answer):
    _, record = answer
    stability = record["stability"]
    assert stability["computed"] and stability["cyclic_column_error"] < 1e-6
    cyclic = [m for m in stability["multipliers"] if m["cyclic"]]
    assert [m["moves"] for m in cyclic] == [["x"], ["z"]]
    assert all(m["multiplier"][0] == pytest.approx(1.0, abs=1e-6) for m in cyclic)
    others = [m["modulus"] for m in stability["multipliers"] if not m["cyclic"]]
    assert stability["spectral_radius"] == pytest.approx(max(others), rel=1e-12)
    assert stability["stable"] == (max(others) < 1.0 - 1e-6)


def test_the_monodromy_predicts_the_period_map_of_any_small_disturbance(answer):
    solution, _ = answer
    matrix, y0 = monodromy(solution)
    body = BodyResimulation(solution)
    rng = np.random.default_rng(3)
    direction = rng.normal(size=len(y0))
    direction /= np.linalg.norm(direction)
    epsilon = 1e-4
    change = body.period_map(y0 + epsilon * direction) - body.period_map(y0)
    np.testing.assert_allclose(change, epsilon * matrix @ direction, atol=2e-3 * epsilon * np.linalg.norm(matrix))


def test_a_disturbance_along_a_mode_evolves_at_its_multiplier_over_ten_periods(answer):
    """The slowest mode (the phugoid-like pair): started along its eigenvector's real part, the disturbance
    after ten periods is the real part of mu^10 times the eigenvector (re-simulated, against the orbit)."""
    solution, record = answer
    matrix, y0 = monodromy(solution)
    multipliers, vectors = np.linalg.eig(matrix)
    k = max((i for i in range(len(multipliers)) if abs(multipliers[i] - 1.0) > 1e-3),
            key=lambda i: abs(multipliers[i]))
    mu, vector = multipliers[k], vectors[:, k] / np.max(np.abs(vectors[:, k]))
    epsilon, periods = 1e-4, 10
    body = BodyResimulation(solution)
    orbit = body.period_map(y0, periods)
    disturbed = body.period_map(y0 + epsilon * vector.real, periods)
    predicted = epsilon * (mu**periods * vector).real
    body_rows = slice(2, 6)   # pitch and the velocities: x and z are cyclic (they keep what they gained)
    np.testing.assert_allclose((disturbed - orbit)[body_rows], predicted[body_rows],
                               atol=0.03 * np.max(np.abs(predicted[body_rows])))
    assert abs(mu) == pytest.approx(max(m["modulus"] for m in record["stability"]["multipliers"] if not m["cyclic"]),
                                    rel=1e-6)


def test_a_held_body_or_a_failed_resimulation_is_never_called_stable(answer, monkeypatch):
    tunnel, _ = solve_wingbeat(MODEL, FlightOCPSettings(10.0, wind_tunnel=True), Collocation(12), SEED,
                               IpoptSettings(compile="cached"), verify_solution=False)
    held = floquet_stability(tunnel)
    assert held["computed"] is False and "stable" not in held and "wind tunnel" in held["reason"]

    def fails(self, y0, periods=1):
        raise ResimulationFailed("Required step size is less than spacing between numbers.")

    monkeypatch.setattr(BodyResimulation, "period_map", fails)
    failed = floquet_stability(answer[0])
    assert failed["computed"] is False and "stable" not in failed and "step size" in failed["reason"]


def test_a_solve_folder_gets_its_multipliers_figure(tmp_path):
    """``robur-opt solve`` records the stability and ``robur-opt sensitivity`` draws its multipliers."""
    import json

    from robur_opt.cli.main import main

    assert main(["solve", "--speed", "10", "--N", "12", "--out", str(tmp_path / "solve")]) == 0
    record = json.loads((tmp_path / "solve" / "solution.json").read_text())
    stability = record["stability"]
    assert stability["computed"] and stability["stable"] == (stability["spectral_radius"] < 1 - 1e-6)
    assert main(["sensitivity", str(tmp_path / "solve"), "--out", str(tmp_path / "hinges")]) == 0
    assert (tmp_path / "hinges" / "stability.png").stat().st_size > 10_000

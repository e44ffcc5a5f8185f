"""``solve --mechanism``'s coarse comparison: the crank-mode combinations compared on a coarse grid, the best
refined on the asked grid from its coarse answer; the answer is always one on the asked grid, the record
says which grid each combination was solved on, and when no refined answer verifies every combination is
solved on the asked grid."""

from __future__ import annotations

import pytest

from robur_opt.cli.main import main
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp import mechanism_run
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings

BOTH = {"front_modes": ("oscillating",), "rear_modes": ("oscillating",), "ipopt": IpoptSettings(compile="never")}


def test_the_refined_answer_is_the_one_solved_on_the_asked_grid_from_the_start():
    """Both cranks oscillating at 10 m/s: compared at N = 6, refined at N = 10 from that answer, the kept
    answer is on N = 10, verified, and no worse than 1 % above the same combination solved at N = 10 from
    the free-joint optimum (measured: 1.5 % below it, another local optimum; at N = 25 from N = 12, 0.14 %
    above).  The comparison on the coarse grid loses nothing that matters."""
    model, settings, lines = default_flight_model(), FlightOCPSettings(10.0), []
    seed = default_seed(model, 10.0)
    refined, record = mechanism_run.solve_mechanism_wingbeat(
        model, settings, Collocation(10, 3, "radau"), seed, progress=lines.append, records=False,
        coarse=Collocation(6, 3, "radau"), **BOTH)
    assert record["transcription"]["intervals"] == 10 and record["verification"]["passed"]
    cost = record["mechanism_cost"]
    assert cost["combinations_compared_on_intervals"] == 6
    assert [(c["intervals"], c["started_from"]) for c in cost["combinations"]] == \
        [(6, "free-joint optimum"), (10, "oscillating/oscillating mechanism answer")]
    assert record["seed"]["source"] == "oscillating/oscillating mechanism answer"
    assert "at N = 6 (1 of 2 done" in lines[1] and "at N = 10 (2 of 2 done" in lines[2]
    _, direct = mechanism_run.solve_mechanism_wingbeat(model, settings, Collocation(10, 3, "radau"), seed,
                                                       records=False, **BOTH)
    assert direct["verification"]["passed"]
    assert record["specific_power_W_per_kg"] <= 1.01 * direct["specific_power_W_per_kg"]


def test_when_no_refined_answer_verifies_every_combination_is_solved_on_the_asked_grid(mechanism_verification_fails):
    mechanism_verification_fails(lambda source: source.endswith("mechanism answer"))
    model, settings, lines = default_flight_model(), FlightOCPSettings(10.0), []
    _, record = mechanism_run.solve_mechanism_wingbeat(
        model, settings, Collocation(8, 3, "radau"), default_seed(model, 10.0), progress=lines.append,
        records=False, coarse=Collocation(5, 3, "radau"), **BOTH)
    assert any("no combination refined from N = 5 verified" in line for line in lines)
    assert record["transcription"]["intervals"] == 8 and record["verification"]["passed"]
    assert record["seed"]["source"] == "free-joint optimum"
    assert [c["intervals"] for c in record["mechanism_cost"]["combinations"]] == [5, 8, 8]


@pytest.mark.parametrize("arguments, message", [
    (["--coarse-intervals", "6"], "only with --mechanism"),
    (["--mechanism", "--N", "12", "--coarse-intervals", "12"], "--coarse-intervals 12 must be 0 (off) or an integer "
                                                               "from 4 to 11"),
    (["--mechanism", "--coarse-intervals", "3"], "--coarse-intervals 3 must be 0 (off) or an integer from 4"),
])
def test_a_bad_coarse_grid_is_refused_in_one_line(tmp_path, capsys, arguments, message):
    assert main(["solve", "--speed", "10", "--out", str(tmp_path / "out"), *arguments]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "out").exists()


def test_the_default_coarse_grid_is_half_the_grid_from_sixteen_intervals_up():
    from robur_opt.errors import UserInputError

    grid = mechanism_run.default_coarse_grid
    assert grid(Collocation(25, 3, "radau")) == Collocation(12, 3, "radau")
    assert grid(Collocation(16, 2, "legendre")) == Collocation(8, 2, "legendre")
    assert grid(Collocation(15, 3, "radau")) is None and grid(Collocation(25, 3, "radau"), 0) is None
    assert grid(Collocation(25, 3, "radau"), 10) == Collocation(10, 3, "radau")
    for bad in (3, 25, 7.5, True):
        with pytest.raises(UserInputError, match="coarse_intervals .* must be 0 .off. or an integer from 4 to 24"):
            grid(Collocation(25, 3, "radau"), bad)


def test_the_python_call_refuses_a_coarse_grid_without_the_mechanism():
    import robur_opt as ro
    from robur_opt.errors import UserInputError

    seed = default_seed(default_flight_model(), 10.0)
    with pytest.raises(UserInputError, match="coarse_intervals compares the crank-mode combinations"):
        ro.solve(seed, intervals=8, speed_m_s=10.0, coarse_intervals=4)

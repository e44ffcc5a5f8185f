"""The optimum's sensitivities by the envelope theorem (the multipliers at the optimum, no re-solve) against
central differences of re-solves at p +- delta: one compiled library serves every perturbed vehicle, and
each re-solve starts warm from the optimum."""

from __future__ import annotations

import pytest

from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.vehicle import load_vehicle_config, total_mass
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.sensitivity import parameter_sensitivities
from robur_opt.ocp.solver import IpoptSettings

MODEL = default_flight_model()
SEED = default_seed(MODEL, 10.0)
GRID = Collocation(12)


@pytest.fixture(scope="module")
def optimum():
    solution, record = solve_wingbeat(MODEL, FlightOCPSettings(10.0), GRID, SEED, IpoptSettings(compile="cached"),
                                      verify_solution=False)
    assert record["converged"]
    return solution, {row["name"]: row for row in parameter_sensitivities(solution)}


def _resolved(solution, section: str, key: str, value: float) -> tuple[float, float]:
    config = load_vehicle_config()
    config[section][key] = value
    warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x}
    other, record = solve_wingbeat(FlightModel(config), FlightOCPSettings(10.0), GRID, SEED,
                                   IpoptSettings(compile="cached", tol=1e-10), warm_start=warm, verify_solution=False)
    assert record["converged"]
    return record["objective_value"], other.specific_power_W_per_kg


@pytest.mark.parametrize("name", ["body.mass_kg", "environment.air_density_kg_m3", "body.drag_coefficient",
                                  "wing.oswald_efficiency", "tail.area_ratio"])
def test_the_envelope_derivative_is_the_re_solves_central_difference(optimum, name):
    solution, rows = optimum
    section, key = name.split(".")
    value = rows[name]["value"]
    delta = 1e-3 * value
    (j_plus, p_plus), (j_minus, p_minus) = (_resolved(solution, section, key, value + s * delta) for s in (1, -1))
    assert rows[name]["dJ_dp"] == pytest.approx((j_plus - j_minus) / (2 * delta), rel=1e-3)
    assert rows[name]["dP_dp_W_per_kg"] == pytest.approx((p_plus - p_minus) / (2 * delta), rel=2e-3)


def test_the_rows_are_every_named_parameter_sorted_by_elasticity(optimum):
    solution, rows = optimum
    ordered = parameter_sensitivities(solution)
    assert [row["name"] for row in ordered] == sorted(rows, key=lambda n: -abs(rows[n]["elasticity"]))
    assert set(rows) == set(MODEL.parameters.names)
    # a symmetric pair of wings moved sideways changes nothing in the plane of symmetry
    assert rows["wing.shoulder_position_m[1]"]["dJ_dp"] == pytest.approx(0.0, abs=1e-9)
    # heavier costs power, and the specific power's derivative counts the mass's own growth
    mass = rows["body.mass_kg"]
    assert mass["dJ_dp"] > 0
    expected = mass["dJ_dp"] / solution.total_mass_kg - solution.mean_power_W / solution.total_mass_kg**2
    assert mass["dP_dp_W_per_kg"] == pytest.approx(expected, rel=1e-9)
    assert solution.total_mass_kg == pytest.approx(total_mass(MODEL.config, solution.morphology[0]))


def test_what_one_more_unit_of_aspect_ratio_is_worth_is_its_bounds_multiplier():
    """With the wing free the optimum sits on the aspect ratio's upper bound (10): its multiplier is what the
    re-solves with the bound at 10 +- 0.01 say the bound costs."""
    from robur_opt.ocp.sensitivity import bound_sensitivities

    settings = FlightOCPSettings(10.0, free_morphology=True)
    solution, record = solve_wingbeat(MODEL, settings, GRID, SEED, IpoptSettings(compile="cached"),
                                      verify_solution=False)
    rows = {row["name"]: row for row in bound_sensitivities(solution)}
    assert list(rows) == ["morphology[1] upper bound"] and rows["morphology[1] upper bound"]["value"] == 10.0
    warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x}
    objectives = []
    for bound in (10.01, 9.99):
        config = load_vehicle_config()
        config["genome"]["aspect_ratio"] = [4.5, bound]
        _, other = solve_wingbeat(FlightModel(config), settings, GRID, SEED, IpoptSettings(compile="cached", tol=1e-10),
                                  warm_start=warm, verify_solution=False)
        assert other["morphology"]["aspect_ratio"] == pytest.approx(bound, rel=1e-6)
        objectives.append(other["objective_value"])
    slope = (objectives[0] - objectives[1]) / 0.02
    assert slope < 0   # a longer wing saves power
    assert rows["morphology[1] upper bound"]["dJ_dbound"] == pytest.approx(slope, rel=1e-3)


def test_a_mechanism_answers_motor_rating_is_worth_what_re_solves_say():
    """The mechanism at N = 12 (both cranks oscillating) is held by the motors' electrical power: what one
    more watt of the rating is worth, from the bounds it sets and their multipliers, against re-solves with
    the rating at +- 0.1 %; the ratings that bind nothing are worth nothing, and the record carries the
    motor's and the linkage's constants too."""
    import dataclasses

    from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
    from robur_opt.ocp.mechanism_settings import MechanismSettings
    from robur_opt.ocp.modes.mechanism import MechanismDrive
    from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
    from robur_opt.ocp.run import solve_ocp

    solution, record = solve_mechanism_wingbeat(MODEL, FlightOCPSettings(10.0), GRID, SEED, MechanismSettings(),
                                                IpoptSettings(compile="cached"), None, ("oscillating",),
                                                ("oscillating",))
    assert record["verification"]["passed"] and record["stability"]["computed"]
    closed = record["stability"]["closed_loop"]   # the mechanism's joints modulated too, re-simulated as predicted
    assert closed["computed"] and closed["stable"] and closed["check"]["relative_error"] < 0.01
    ratings = {row["name"]: row for row in record["sensitivity"]["motor_ratings"]}
    names = {row["name"] for row in record["sensitivity"]["parameters"]}
    assert {"motor.winding_resistance_ohm", "front.L_m", "bevel.ratio"} <= names
    mode, value = solution.mode, solution.mode.motor.max_electrical_power_W
    warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x}
    objectives = []
    for factor in (1.001, 0.999):
        motor = dataclasses.replace(mode.motor, max_electrical_power_W=value * factor)
        moved = MechanismDrive(MODEL, mode.settings, mode.seed, dataclasses.replace(mode.mechanism, motor=motor),
                               mode.reference, solution.beat.design["gear_ratios"])
        _, other = solve_ocp(PeriodicFlightOCP.of(moved, GRID), IpoptSettings(compile="cached", tol=1e-10), warm,
                             verify_solution=False)
        objectives.append(other["objective_value"])
    slope = (objectives[0] - objectives[1]) / (0.002 * value)
    assert slope < 0   # a stronger motor lets the wingbeat draw less
    assert ratings["motor.max_electrical_power_W"]["dJ_dp"] == pytest.approx(slope, rel=1e-3)
    assert abs(ratings["motor.max_current_A"]["dJ_dp"]) < 1e-6 * abs(slope)


def test_the_sensitivity_command_writes_the_solves_own_numbers(solved_wind_tunnel, tmp_path, capsys):
    """``robur-opt sensitivity`` writes the record's rows (every named constant; the wind tunnel's active
    bounds too) and the tornado chart together; a folder whose record lost it (edited: its digest no longer
    matches) is refused in one line."""
    import csv
    import json
    import shutil

    from robur_opt.cli.main import main
    from robur_opt.errors import EXIT_USAGE

    record = json.loads((solved_wind_tunnel / "solution.json").read_text())
    assert main(["sensitivity", str(solved_wind_tunnel), "--out", str(tmp_path / "out")]) == 0
    with open(tmp_path / "out" / "sensitivity.csv") as handle:
        rows = list(csv.DictReader(handle))
    constants = [row for row in rows if row["kind"] == "constant"]
    assert [row["name"] for row in constants] == [r["name"] for r in record["sensitivity"]["parameters"]]
    assert float(constants[0]["dJ_dp"]) == record["sensitivity"]["parameters"][0]["dJ_dp"]
    assert (tmp_path / "out" / "sensitivity.png").stat().st_size > 10_000
    assert not (tmp_path / "out" / "stability.png").exists()   # a held body's stability is not computed
    bare = tmp_path / "bare"
    shutil.copytree(solved_wind_tunnel, bare)
    record.pop("sensitivity")
    (bare / "solution.json").write_text(json.dumps(record))
    capsys.readouterr()
    assert main(["sensitivity", str(bare), "--out", str(tmp_path / "bare_out")]) == EXIT_USAGE
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_with_the_wing_free_the_largest_specific_power_slopes_are_re_solved_with_the_area_moving():
    """The envelope's dJ/dp and the re-solves' agree; the re-solved specific-power slope is the chain rule
    through the area's shift (dP = dJ/M - J/M^2 (dM/dp + dM/dS dS/dp)); the held-area slope lacks that term."""
    from robur_opt.ocp.run import add_answer_records
    from robur_opt.ocp.sensitivity import AREA_HELD, _area_mass_slope, _mass_slope
    from robur_opt.models.parameters import VEHICLE_PARAMETERS

    solution, record = solve_wingbeat(MODEL, FlightOCPSettings(10.0, free_morphology=True), GRID, SEED,
                                      IpoptSettings(compile="cached", tol=1e-10), verify_solution=False)
    add_answer_records(solution)
    rows = record["sensitivity"]["parameters"]
    top = [row for row in rows if "dP_dp_resolved_W_per_kg" in row]
    assert len(top) == 5 and all(row["dP_dp_basis"] == AREA_HELD for row in rows)
    J, M = solution.mean_power_W, solution.total_mass_kg
    area_slope = _area_mass_slope(solution)
    for row in top:
        assert row["dJ_dp_resolved"] == pytest.approx(row["dJ_dp"], rel=1e-4)
        parameter = next(p for p in VEHICLE_PARAMETERS if p.name == row["name"])
        mass_slope = _mass_slope(MODEL.config, parameter, float(solution.morphology[0]))
        chain = row["dJ_dp"] / M - J / M**2 * (mass_slope + area_slope * row["dS_dp_resolved_m2"])
        assert row["dP_dp_resolved_W_per_kg"] == pytest.approx(chain, rel=2e-3)
    mass = next(row for row in top if row["name"] == "body.mass_kg")
    assert mass["dS_dp_resolved_m2"] > 0   # a heavier body wants a larger wing ...
    assert mass["dP_dp_resolved_W_per_kg"] < mass["dP_dp_W_per_kg"]   # ... whose mass the held slope misses


def test_the_area_bounds_cost_counts_the_wings_mass():
    """At 16 m/s the wing sits on its smallest area: the specific power's slope in that bound, from its
    multiplier and the wing's mass, is what re-solves with the bound moved say."""
    from robur_opt.ocp.sensitivity import bound_sensitivities

    settings = FlightOCPSettings(16.0, free_morphology=True)
    seed = default_seed(MODEL, 16.0)
    solution, record = solve_wingbeat(MODEL, settings, GRID, seed, IpoptSettings(compile="cached", tol=1e-10),
                                      verify_solution=False)
    rows = {row["name"]: row for row in bound_sensitivities(solution)}
    row = rows["morphology[0] lower bound"]
    warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x}
    powers = []
    for bound in (row["value"] + 1e-4, row["value"] - 1e-4):
        config = load_vehicle_config()
        config["genome"]["wing_area_m2"] = [bound, config["genome"]["wing_area_m2"][1]]
        other, _ = solve_wingbeat(FlightModel(config), settings, GRID, seed, IpoptSettings(compile="cached", tol=1e-10),
                                  warm_start=warm, verify_solution=False)
        assert other.morphology[0] == pytest.approx(bound, rel=1e-6)
        powers.append(other.specific_power_W_per_kg)
    assert row["dP_dbound_W_per_kg"] == pytest.approx((powers[0] - powers[1]) / 2e-4, rel=2e-3)

"""Drive sizing: the motor catalogue, the vehicle each entry makes, and ``robur-opt size`` picking the lightest
entry that flies."""

from __future__ import annotations

import csv
import dataclasses

import pytest

from robur_opt.cli.main import main
from robur_opt.errors import ConfigError
from robur_opt.models.motor import BrushlessMotor, CatalogueEntry, motor_catalogue
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.sizing import SizingSettings, size_drive, vehicle_with_motor


def test_catalogue_entries_are_valid_motors_in_order_of_mass_with_the_default_among_them():
    catalogue = motor_catalogue()
    masses = [e.motor.mass_kg for e in catalogue]
    assert masses == sorted(masses) and len(catalogue) >= 3
    assert BrushlessMotor.from_config() in [e.motor for e in catalogue]
    # the motor constant km = Kt / sqrt(R) grows with mass (a bigger motor makes torque more cheaply)
    km = [e.motor.torque_constant_N_m_per_A / e.motor.winding_resistance_ohm**0.5 for e in catalogue]
    assert km == sorted(km)


def test_a_bad_catalogue_entry_is_one_line_naming_it(tmp_path):
    text = (tmp_path / "c.toml")
    entry = BrushlessMotor.from_config().as_dict()
    lines = ["[[motor]]", 'name = "a"', *(f"{k} = {v!r}" for k, v in entry.items() if k != "mass_kg")]
    text.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match="motor 'a': mass_kg is missing"):
        motor_catalogue(text)
    text.write_text("\n".join(["[[motor]]", 'name = "a"', *(f"{k} = {v!r}" for k, v in entry.items())] * 2) + "\n")
    with pytest.raises(ConfigError, match=r"motor\[1\].name must be a unique"):
        motor_catalogue(text)


def test_a_heavier_motor_adds_four_times_its_extra_mass_to_the_body():
    config = load_vehicle_config()
    default = BrushlessMotor.from_config()
    heavy = dataclasses.replace(default, mass_kg=default.mass_kg + 0.02)
    assert vehicle_with_motor(config, heavy, default)["body"]["mass_kg"] == pytest.approx(
        config["body"]["mass_kg"] + 0.08)
    assert vehicle_with_motor(config, default, default)["body"] == config["body"]


@pytest.mark.slow
def test_size_picks_a_heavier_motor_when_the_lightest_cannot_fly(tmp_path):
    """A catalogue of a lighter motor that cannot hold the wingbeat (0.5 W each) and the default motor:
    ``size`` tries the light one, reports it cannot fly, and picks the default one with its ratios."""
    default = BrushlessMotor.from_config()
    weak = CatalogueEntry("weak", dataclasses.replace(default, mass_kg=0.03, max_electrical_power_W=0.5))
    rows = size_drive([10.0], [CatalogueEntry("default", default), weak], SizingSettings(intervals=12))
    assert [r["motor"] for r in rows] == ["weak", "default"]
    assert not rows[0]["feasible"] and not rows[0]["picked"]
    assert rows[0]["vehicle_mass_kg"] < rows[1]["vehicle_mass_kg"]
    assert rows[1]["feasible"] and rows[1]["picked"]
    low, high = default.gear_ratio_range
    assert low * (1 - 1e-6) <= rows[1]["gear_ratio_front"] <= high * (1 + 1e-6)
    assert rows[1]["electrical_specific_power_W_per_kg"] > rows[1]["free_joint_specific_power_W_per_kg"]


def test_size_command_writes_its_table(tmp_path, monkeypatch):
    """The command's table has the contract's columns (the solves stubbed out: the sizing is tested above)."""
    import robur_opt.cli.size as size_cli

    def fake(speeds, catalogue, settings, progress):
        return [{"speed_m_s": s, "motor": catalogue[0].name, "gear_ratio_front": 20.0, "gear_ratio_rear": 8.0,
                 "electrical_specific_power_W_per_kg": 15.0, "feasible": True, "picked": True,
                 "motor_mass_kg": 0.04, "vehicle_mass_kg": 0.6, "free_joint_specific_power_W_per_kg": 11.0,
                 "status": "Solve_Succeeded", "binding_limits": ""} for s in speeds]
    monkeypatch.setattr(size_cli, "size_drive", fake)
    assert main(["size", "--speeds", "8", "12", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "size.csv").open()))
    assert [float(r["speed_m_s"]) for r in rows] == [8.0, 12.0]
    assert {"speed_m_s", "motor", "gear_ratio_front", "gear_ratio_rear", "electrical_specific_power_W_per_kg",
            "feasible"} <= set(rows[0])
    assert (tmp_path / "size.png").exists()
    assert main(["size", "--speeds", "8", "8", "--out", str(tmp_path / "b")]) == 2

"""``robur-opt simulate``: fly one sinusoidal wingbeat and write result.json, trajectory.npz, flight.png."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from robur_opt.cli.checks import finite_number, in_range
from robur_opt.config_schema import SIMULATION_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.io import FileSet, output_folder
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wingbeat import GENE_NAMES, default_genes, genes_as_dict, genes_from_mapping
from robur_opt.simulation.flight import FlightSimulator
from robur_opt.simulation.single_flight import simulate_flight, write_flight_result
from robur_opt.simulation.wind_tunnel import wind_tunnel


def parse_assignments(items: list[str] | None, what: str) -> dict[str, str]:
    """``NAME=VALUE`` strings into a dict; a malformed item raises ``ValueError`` naming it."""
    result = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name or not value:
            raise UserInputError(f"{what} {item!r} must be written NAME=VALUE")
        result[name.strip()] = value.strip()
    return result


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config`` and ``--set`` shared by the commands that build the flight model."""
    parser.add_argument("--config", type=Path, default=None, help="vehicle TOML (default: the embedded one)")
    parser.add_argument("--set", dest="overrides", action="append", metavar="SECTION.KEY=VALUE",
                        help="override one vehicle config entry (repeatable), e.g. --set wing.strips_per_panel=8")


def load_config_from_args(args: argparse.Namespace) -> dict:
    """The vehicle config with the command-line overrides applied."""
    return load_vehicle_config(args.config, parse_assignments(args.overrides, "--set"))


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand."""
    parser = subcommands.add_parser("simulate", help="simulate one sinusoidal wingbeat in free flight")
    add_config_arguments(parser)
    parser.add_argument("--speed", type=finite_number, default=None, help="target speed [m/s] (default: config flight.speed_m_s)")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE",
                        help=f"one gene in SI units and radians (repeatable); genes: {', '.join(GENE_NAMES)}")
    parser.add_argument("--wind-tunnel", action="store_true",
                        help="hold the body at the target speed and --pitch instead of flying it; writes "
                             "wind_tunnel.json and wind_tunnel.npz (cycle-averaged lift, thrust, moment, power)")
    parser.add_argument("--pitch", type=finite_number, default=0.0, help="wind-tunnel body pitch [deg] (default 0)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Simulate and write the output files; exit status 3 when the flight diverged."""
    config = load_config_from_args(args)
    speed = (config["flight"]["speed_m_s"] if args.speed is None
             else in_range(args.speed, *SIMULATION_SPEED_RANGE_M_S, "--speed", "m/s"))
    if args.wind_tunnel:
        in_range(args.pitch, -45.0, 45.0, "--pitch", "deg")
    output_folder(args.out)
    values = genes_as_dict(default_genes(config))
    for name, text in parse_assignments(args.param, "--param").items():
        if name not in values:
            raise UserInputError(f"--param {name}: unknown gene; genes are {', '.join(GENE_NAMES)}")
        try:
            values[name] = float(text)
        except ValueError as error:
            raise UserInputError(f"--param {name}={text!r} is not a number") from error
    genes = genes_from_mapping(values, config)
    model = FlightModel(config)
    if args.wind_tunnel:
        return run_wind_tunnel(model, genes, speed, args)
    result = simulate_flight(model, genes, speed, FlightSimulator(model))
    paths = write_flight_result(result, args.out)
    data = result.as_dict()
    print(f"speed {speed:g} m/s, f = {genes[2]:g} Hz: {data['specific_power_W_per_kg']:.2f} W/kg "
          f"({data['mean_power_W']:.2f} W, aerodynamic part {data['aero_power_W']:.2f} W), "
          f"horizontality {data['horizontality_m']:.3f} m, diverged: {data['diverged']}")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 3 if data["diverged"] else 0


def run_wind_tunnel(model: FlightModel, genes, speed: float, args: argparse.Namespace) -> int:
    """Cycle averages with the body held; writes ``wind_tunnel.json`` and ``wind_tunnel.npz``."""
    result = wind_tunnel(model, genes, speed, math.radians(args.pitch))
    data = {"params": genes_as_dict(genes), **result.as_dict()}
    with FileSet() as files:
        paths = [files.write_json(args.out / "wind_tunnel.json", data),
                 files.write_npz(args.out / "wind_tunnel.npz", **result.series)]
    print(f"wind tunnel at {speed:g} m/s, pitch {args.pitch:g} deg: lift {result.lift_N:.3f} N "
          f"({result.lift_N / result.weight_N:.2f} x weight), thrust {result.thrust_N:.3f} N, "
          f"pitching moment {result.pitching_moment_N_m:+.4f} N m, power {result.mean_power_W:.2f} W")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0

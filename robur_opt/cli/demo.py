"""``robur-opt demo``: an end-to-end run on the embedded defaults.

Current content (the flight model, GA and OCP will extend it): a non-sinusoidal wingbeat with unequal up-
and downstroke amplitudes is turned into crank inputs and motor angles of the front mechanism, tracked in
closed loop by the pseudo-periodic controller, and plotted.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from robur_opt.control.pseudo_periodic import PseudoPeriodicController, simulate_pseudo_periodic
from robur_opt.io import save_figure, write_csv, write_json
from robur_opt.models.linkage_feasibility import check_design
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.models.wing_drive import WingDrive
from robur_opt.periodic_signal import FourierSeries


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subcommands.add_parser("demo", help="end-to-end demonstration on the embedded defaults")
    parser.add_argument("--out", type=Path, default=Path("robur_demo"), help="output folder (default robur_demo)")
    parser.add_argument("--frequency", type=float, default=5.0, help="wingbeat frequency [Hz] (default 5)")
    parser.set_defaults(run=run)


def demo_target(frequency_hz: float) -> FourierSeries:
    """Non-sinusoidal dihedral target: 50 deg fundamental plus an 8 deg second harmonic (top 56, bottom -44 deg)."""
    return FourierSeries(
        period=1.0 / frequency_hz,
        mean=0.0,
        cosine=(math.radians(50.0), math.radians(8.0) * math.cos(0.3)),
        sine=(0.0, -math.radians(8.0) * math.sin(0.3)),
    )


def run(args: argparse.Namespace) -> int:
    """Run the demo and write ``demo.json``, ``motor_angles.csv`` and ``demo.png`` into ``--out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not (1.0 <= args.frequency <= 10.0):
        raise ValueError(f"--frequency={args.frequency} Hz must lie in [1, 10]")
    drive = WingDrive.from_config()
    link = drive.front
    target = demo_target(args.frequency)
    period = target.period
    t = np.linspace(0.0, period, 501)
    theta = target.value(t)
    crank = crank_trajectory(link, t, theta, period, mode="revolving")
    tracking = simulate_pseudo_periodic(link, target, PseudoPeriodicController(), periods=3, steps_per_period=1000,
                                        initial_phi_error_rad=math.radians(3.0))
    report = check_design(link, float(np.max(np.abs(theta))))
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "motor_angles.csv", ["t_s", "theta_rad", "alpha_rad", "phi_rad", "u1_rad", "u2_rad"],
              zip(t, theta, crank.alpha, crank.phi, crank.u1, crank.u2))
    write_json(args.out / "demo.json", {
        "frequency_Hz": args.frequency,
        "mechanism": link.as_dict(),
        "feasibility": report.as_dict(),
        "tracking": {"rms_error_deg": math.degrees(tracking.rms_error_rad),
                     "max_error_deg": math.degrees(tracking.max_error_rad)},
    })
    figure, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(tracking.t, np.degrees(tracking.theta_target), "k--", label="target theta_d")
    axes[0].plot(tracking.t, np.degrees(tracking.theta), label="closed loop theta")
    axes[0].set_ylabel("flapping angle [deg]")
    axes[0].legend()
    axes[1].plot(tracking.t, np.degrees(tracking.theta - tracking.theta_target))
    axes[1].set_ylabel("tracking error [deg]")
    axes[2].plot(tracking.t, np.degrees(tracking.u1), label="u1")
    axes[2].plot(tracking.t, np.degrees(tracking.u2), label="u2")
    axes[2].set_ylabel("motor angle [deg]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend()
    for axis in axes:
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"pseudo-periodic control of the front mechanism at {args.frequency:g} Hz")
    save_figure(args.out / "demo.png", figure, dpi=110, bbox_inches="tight")
    plt.close(figure)
    print(f"mechanism a={link.a:g} m b={link.b:g} m L={link.L:g} m; feasible: {report.feasible}")
    print(f"tracking error over the last beat: rms {math.degrees(tracking.rms_error_rad):.3f} deg, "
          f"max {math.degrees(tracking.max_error_rad):.3f} deg")
    print(f"wrote {args.out}/demo.json, motor_angles.csv, demo.png")
    return 0

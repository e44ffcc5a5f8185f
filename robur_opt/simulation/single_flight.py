"""One individual's flight with its full trajectory, joint torques and powers, and its output files.

Output contract (``robur-opt simulate --out DIR``):

* ``DIR/result.json``: ``speed_m_s``, ``params`` (the 12 genes by name, SI, radians), ``mean_power_W``,
  ``specific_power_W_per_kg``, ``aero_power_W``, ``positive_power_W``, ``horizontality_m``, ``diverged``,
  ``divergence_reason``, ``total_mass_kg``, and the simulation settings;
* ``DIR/trajectory.npz``: ``t, x, z, pitch, xdot, zdot, pitchdot``, ``q``, ``qdot``, ``qddot`` (n x 4, joint
  order dihedral, shoulder_incidence, wrist_sweep, wrist_incidence), ``tau`` and ``tau_aero`` (n x 4, one
  wing), ``power_abs_W``, ``power_aero_W``, ``power_positive_W`` (both wings);
* ``DIR/flight.png``: path, attitude, joint angles, forces and power over the last cycles.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.io import FileSet
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.power import power_series
from robur_opt.models.wing import JOINT_NAMES
from robur_opt.models.wingbeat import genes_as_dict, sample_joint_motion
from robur_opt.simulation.flight import N_STATE, FlightSimulator, PopulationResult


@dataclass(frozen=True)
class FlightResult:
    """Summary and trajectory of one flight."""

    speed_m_s: float
    genes: np.ndarray
    summary: PopulationResult
    trajectory: dict[str, np.ndarray]
    time_step_s: float
    duration_s: float

    def as_dict(self) -> dict[str, Any]:
        """The ``result.json`` content."""
        s = self.summary
        return {
            "speed_m_s": self.speed_m_s,
            "params": genes_as_dict(self.genes),
            "mean_power_W": float(s.mean_power_W[0]),
            "specific_power_W_per_kg": float(s.specific_power_W_per_kg[0]),
            "energy_corrected_specific_power_W_per_kg": float(s.energy_corrected_specific_power_W_per_kg[0]),
            "energy_change_J": float(s.energy_change_J[0]),
            "aero_power_W": float(s.aero_power_W[0]),
            "positive_power_W": float(s.positive_power_W[0]),
            "horizontality_m": float(s.horizontality_m[0]),
            "diverged": bool(s.diverged[0]),
            "divergence_reason": s.divergence_reason[0],
            "divergence_time_s": float(s.divergence_time_s[0]),
            "total_mass_kg": float(s.total_mass_kg[0]),
            "time_step_s": self.time_step_s,
            "duration_s": self.duration_s,
            "integrator": "fixed-step RK4",
            "definitions": {
                "horizontality_m": "sqrt(mean over the flight of (x - V t)^2 + z^2): RMS distance from the level path at the target speed",
                "mean_power_W": "mean over the flight of 2 sum_j |tau_j qdot_j| (both wings)",
                "aero_power_W": "mean of 2 sum_j |tau_aero_j qdot_j| (aerodynamic part of the torques)",
                "positive_power_W": "mean of 2 sum_j max(tau_j qdot_j, 0)",
                "energy_corrected_specific_power_W_per_kg": "(integral of 2 sum_j |tau_j qdot_j| - (E_end - E_start)) "
                    "/ duration / total mass, E the vehicle's kinetic + potential energy: the GA's power objective",
            },
        }


def simulate_flight(
    model: FlightModel, genes: np.ndarray, speed: float, simulator: FlightSimulator | None = None
) -> FlightResult:
    """Fly one wingbeat ``genes`` at ``speed`` [m/s] and reconstruct torques and powers along the way."""
    simulator = simulator or FlightSimulator(model)
    genes = np.asarray(genes, dtype=float)
    summary, history = simulator.run(genes[None, :], speed, record=True)
    states = history[0]
    states = states[np.all(np.isfinite(states), axis=1)]
    t = states[:, 10]
    q_joint, qd_joint, qdd_joint = sample_joint_motion(t, genes)
    q = np.vstack([states[:, 0:3].T, q_joint])
    qd = np.vstack([states[:, 3:6].T, qd_joint])
    out = model.dynamics.map(len(t))(Q=q, Qdot=qd, joint_acceleration=qdd_joint, morphology=genes[0:2],
                                     parameters=model.parameter_values, aero_state=states[:, N_STATE:].T)
    tau, tau_aero = np.asarray(out["joint_torque"]), np.asarray(out["aero_joint_torque"])
    powers = power_series(tau.T, tau_aero.T, qd_joint.T)
    trajectory = {
        "t": t, "x": states[:, 0], "z": states[:, 1], "pitch": states[:, 2],
        "xdot": states[:, 3], "zdot": states[:, 4], "pitchdot": states[:, 5],
        "q": q_joint.T, "qdot": qd_joint.T, "qddot": qdd_joint.T, "tau": tau.T, "tau_aero": tau_aero.T,
        "power_abs_W": powers["abs"], "power_aero_W": powers["aero"], "power_positive_W": powers["positive"],
        **({"aero_state": states[:, N_STATE:]} if model.n_aero_states else {}),
    }
    time_step = float(simulator.time_steps(genes[2:3])[0][0])
    return FlightResult(float(speed), genes, summary, trajectory, time_step, simulator.duration)


def plot_flight(result: FlightResult, cycles: int = 3) -> Any:
    """Figure: path, attitude, joint angles, torques and power over the last ``cycles`` wingbeats."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trajectory
    period = 1.0 / result.genes[2]
    last = tr["t"] >= tr["t"][-1] - cycles * period
    figure, axes = plt.subplots(3, 2, figsize=(12, 10))
    axes[0, 0].plot(tr["x"], tr["z"])
    axes[0, 0].set_xlabel("x [m]")
    axes[0, 0].set_ylabel("z [m]")
    axes[0, 0].set_title("flight path")
    axes[0, 1].plot(tr["t"], np.degrees(tr["pitch"]), label="pitch")
    axes[0, 1].plot(tr["t"], np.hypot(tr["xdot"], tr["zdot"]), label="speed [m/s]")
    axes[0, 1].set_xlabel("t [s]")
    axes[0, 1].set_ylabel("pitch [deg] / speed [m/s]")
    axes[0, 1].legend()
    for k, name in enumerate(JOINT_NAMES):
        axes[1, 0].plot(tr["t"][last], np.degrees(tr["q"][last, k]), label=name)
        axes[1, 1].plot(tr["t"][last], tr["tau"][last, k], label=name)
    axes[1, 0].set_ylabel("joint angle [deg]")
    axes[1, 1].set_ylabel("joint torque, one wing [N m]")
    axes[1, 0].legend(fontsize=8)
    axes[2, 0].plot(tr["t"][last], tr["zdot"][last], label="climb rate [m/s]")
    axes[2, 0].plot(tr["t"][last], tr["xdot"][last] - result.speed_m_s, label="speed error [m/s]")
    axes[2, 0].set_ylabel("[m/s]")
    axes[2, 0].legend(fontsize=8)
    axes[2, 1].plot(tr["t"][last], tr["power_abs_W"][last], label="sum |tau qdot|")
    axes[2, 1].plot(tr["t"][last], tr["power_aero_W"][last], label="aerodynamic part")
    axes[2, 1].set_ylabel("power, both wings [W]")
    axes[2, 1].legend(fontsize=8)
    for axis in axes[1:, :].ravel():
        axis.set_xlabel("t [s]")
    for axis in axes.ravel():
        axis.grid(True, alpha=0.3)
    s = result.summary
    figure.suptitle(
        f"V = {result.speed_m_s:g} m/s, f = {result.genes[2]:.2f} Hz: {s.specific_power_W_per_kg[0]:.1f} W/kg, "
        f"horizontality {s.horizontality_m[0]:.2f} m" + (" (DIVERGED)" if s.diverged[0] else "")
    )
    figure.tight_layout()
    return figure


def write_flight_result(result: FlightResult, folder: str | Path) -> list[Path]:
    """Write ``result.json``, ``trajectory.npz`` and ``flight.png`` into ``folder``, replaced together."""
    import matplotlib.pyplot as plt

    folder = Path(folder)
    figure = plot_flight(result)
    try:
        with FileSet() as files:
            paths = [files.write_json(folder / "result.json", result.as_dict()),
                     files.write_npz(folder / "trajectory.npz", **result.trajectory),
                     files.save_figure(folder / "flight.png", figure, dpi=100)]
    finally:
        plt.close(figure)
    return paths

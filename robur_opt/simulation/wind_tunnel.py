"""Wind-tunnel mode: the body held at constant speed and attitude while the wings beat.

Over one period (uniform samples, so the mean is spectrally accurate for the periodic motion) it returns the
cycle-averaged aerodynamic forces on the whole vehicle, as a balance under the model would measure them once
the inertial part (zero mean over a cycle) is averaged out::

    lift   = mean of the world-z aerodynamic force        [N]
    thrust = mean of the world-x aerodynamic force        [N]   (wings + tail + fuselage drag)
    pitching moment about the centre of mass = mean of the pitch generalised force [N m] (nose up)

and the joint torques and powers of the constrained motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.power import power_series
from robur_opt.models.vehicle import total_mass
from robur_opt.models.wingbeat import check_genes, sample_joint_motion
from robur_opt.simulation.aero_states import periodic_states


@dataclass(frozen=True)
class WindTunnelResult:
    """Cycle-averaged balance readings and powers (SI units)."""

    speed_m_s: float
    pitch_rad: float
    lift_N: float
    thrust_N: float
    pitching_moment_N_m: float
    weight_N: float
    mean_power_W: float
    aero_power_W: float
    positive_power_W: float
    sting_force_mean: np.ndarray
    series: dict[str, np.ndarray] = field(repr=False)

    def as_dict(self) -> dict:
        """Plain data for ``wind_tunnel.json``."""
        return {
            "speed_m_s": self.speed_m_s, "pitch_rad": self.pitch_rad, "lift_N": self.lift_N,
            "thrust_N": self.thrust_N, "pitching_moment_N_m": self.pitching_moment_N_m, "weight_N": self.weight_N,
            "lift_to_weight": self.lift_N / self.weight_N, "mean_power_W": self.mean_power_W,
            "aero_power_W": self.aero_power_W, "positive_power_W": self.positive_power_W,
            "sting_force_mean": {"x_N": float(self.sting_force_mean[0]), "z_N": float(self.sting_force_mean[1]),
                                 "pitch_N_m": float(self.sting_force_mean[2])},
        }


def wind_tunnel(
    model: FlightModel, genes: np.ndarray, speed: float, pitch_rad: float = 0.0, samples: int = 400
) -> WindTunnelResult:
    """Cycle averages of one wingbeat ``genes`` in a tunnel at ``speed`` [m/s] and body pitch [rad]."""
    genes = np.asarray(genes, dtype=float)
    check_genes(genes, model.config)
    if not (0.0 <= speed <= 40.0):
        raise UserInputError(f"speed={speed!r} m/s must lie in [0, 40]")
    if samples < 16:
        raise UserInputError(f"samples={samples} must be >= 16")
    period = 1.0 / genes[2]
    t = np.arange(samples) * period / samples
    q_joint, qd_joint, qdd_joint = sample_joint_motion(t, genes)
    n = len(t)
    q = np.vstack([speed * t[None, :], np.zeros((1, n)), np.full((1, n), pitch_rad), q_joint])
    qd = np.vstack([np.full((1, n), speed), np.zeros((2, n)), qd_joint])
    qdd = np.vstack([np.zeros((3, n)), qdd_joint])
    aero_state = periodic_states(model, genes, speed, pitch_rad, t)   # none for the quasi-steady strips
    out = {name: np.asarray(value) for name, value in
           model.inverse_dynamics.map(n)(Q=q, Qdot=qd, Qddot=qdd, morphology=genes[0:2],
                                         parameters=model.parameter_values, aero_state=aero_state).items()}
    reaction, tau, tau_aero, aero = (out[name] for name in ("body_reaction", "joint_torque", "aero_joint_torque",
                                                            "aero_generalised_force"))
    powers = power_series(tau.T, tau_aero.T, qd_joint.T)
    mass = float(total_mass(model.config, genes[0]))
    return WindTunnelResult(
        speed_m_s=float(speed), pitch_rad=float(pitch_rad),
        lift_N=float(np.mean(aero[1])), thrust_N=float(np.mean(aero[0])),
        pitching_moment_N_m=float(np.mean(aero[2])), weight_N=mass * model.gravity,
        mean_power_W=float(np.mean(powers["abs"])), aero_power_W=float(np.mean(powers["aero"])),
        positive_power_W=float(np.mean(powers["positive"])), sting_force_mean=np.mean(reaction, axis=1),
        series={"t": t, "q": q_joint.T, "qdot": qd_joint.T, "tau": tau.T, "tau_aero": tau_aero.T,
                "aero_force_x_N": aero[0], "aero_force_z_N": aero[1], "aero_moment_N_m": aero[2],
                "power_abs_W": powers["abs"]},
    )

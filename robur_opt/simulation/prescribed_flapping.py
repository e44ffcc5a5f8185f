"""Mean loads of the wings alone in a prescribed sinusoidal flapping (dihedral only, the body held at a
speed and pitch): what an independent solver (Ptera's lattices: benchmarks/ptera_steady.py,
benchmarks/ptera_unsteady.py) is compared with.  Quasi-steady, so one period's samples are the answer."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import FlightModel


@dataclass(frozen=True)
class WingLoads:
    """Both wings' period means: thrust (world +x) and lift (+z) [N], and the power the joints supply
    against the air to move them [W]."""

    thrust_N: float
    lift_N: float
    motion_power_W: float


def mean_wing_loads(model: FlightModel, wing_area_m2: float, aspect_ratio: float, frequency_Hz: float,
                    dihedral_amplitude_rad: float, speed_m_s: float = 10.0, pitch_rad: float = 0.0,
                    samples: int = 400) -> WingLoads:
    """The loads of dihedral ``= amplitude sin(2 pi f t)`` (the other joints at zero) at ``speed_m_s``."""
    q, qd, morphology = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("morphology", 2)
    terms = model.aero_terms(q, qd, morphology)
    function = ca.Function("wing_loads", [q, qd, morphology], [terms.wing_force_world, terms.wing[3]])
    omega = 2.0 * math.pi * frequency_Hz
    t = np.arange(samples) / (samples * frequency_Hz)
    Q, Qd = np.zeros((7, samples)), np.zeros((7, samples))
    Q[2], Q[3] = pitch_rad, dihedral_amplitude_rad * np.sin(omega * t)
    Qd[0], Qd[3] = speed_m_s, dihedral_amplitude_rad * omega * np.cos(omega * t)
    force, moment = function.map(samples)(Q, Qd, ca.repmat(ca.DM([wing_area_m2, aspect_ratio]), 1, samples))
    force = 2.0 * np.array(force)   # both wings (the -y one mirrors the +y one)
    return WingLoads(float(np.mean(force[0])), float(np.mean(force[2])),
                     float(np.mean(-2.0 * np.array(moment).ravel() * Qd[3])))

"""The loads of the wings alone in a prescribed joint motion, the body held at a speed and pitch: what an
independent solver (Ptera's lattices: :mod:`robur_opt.simulation.ptera_check`, benchmarks/ptera_steady.py,
benchmarks/ptera_unsteady.py) is compared with.  The strips and the lifting line are quasi-steady, so one
period's samples are the answer; a model with states (Wagner's lag, the dynamic stall) takes them from
their periodic response along the motion (:func:`mean_wing_loads`: integrated from their equilibrium).

The body is held (world velocity ``(V, 0)``, pitch fixed, no pitch rate), so the power is the wing motion's
alone: the joints' power against the air, ``-sum_j Q_aero_j qdot_j`` over both wings, ``Q_aero`` the air's
generalised force on each joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, FlightModel
from robur_opt.models.wingbeat import N_GENES, sample_joint_motion
from robur_opt.simulation.aero_states import periodic_states


@dataclass(frozen=True)
class WingLoads:
    """Both wings' period means: thrust (world +x) and lift (+z) [N], and the power the joints supply
    against the air to move them [W]."""

    thrust_N: float
    lift_N: float
    motion_power_W: float


@dataclass(frozen=True)
class WingLoadSeries:
    """Both wings' loads at each sample of a prescribed motion: horizontal force (world +x, thrust
    positive) and lift (+z) [N], and the joints' power against the air [W]."""

    horizontal_N: np.ndarray
    lift_N: np.ndarray
    motion_power_W: np.ndarray

    def means(self) -> WingLoads:
        """The means over the samples (a period sampled evenly, its end left out)."""
        return WingLoads(float(np.mean(self.horizontal_N)), float(np.mean(self.lift_N)),
                         float(np.mean(self.motion_power_W)))


def wing_load_series(model: FlightModel, wing_area_m2: float, aspect_ratio: float, joints: np.ndarray,
                     joint_rates: np.ndarray, speed_m_s: float = 10.0, pitch_rad: float = 0.0,
                     aero_states: np.ndarray | None = None) -> WingLoadSeries:
    """The loads of the joint angles ``joints`` and rates ``joint_rates`` [rad, rad/s] (samples x 4: dihedral,
    shoulder incidence, wrist sweep, wrist incidence) with the body held at ``speed_m_s`` and ``pitch_rad``
    (``aero_states``: samples x the model's states, required when it has any)."""
    joints, joint_rates = np.atleast_2d(joints), np.atleast_2d(joint_rates)
    samples, n_q = joints.shape[0], N_BODY + joints.shape[1]
    if model.n_aero_states and (aero_states is None or np.shape(aero_states) != (samples, model.n_aero_states)):
        raise ValueError(f"wing_load_series: the model {model.aerodynamics.name} has {model.n_aero_states} states: "
                         f"aero_states must be {samples} x {model.n_aero_states}")
    q, qd, morphology = ca.SX.sym("q", n_q), ca.SX.sym("qd", n_q), ca.SX.sym("morphology", 2)
    state = ca.SX.sym("aero_state", model.n_aero_states)
    terms = model.aero_terms(q, qd, morphology, aero_state=state)
    function = ca.Function("wing_loads", [q, qd, morphology, state], [terms.wing_force_world, terms.wing[N_BODY:]])
    Q, Qd = np.zeros((n_q, samples)), np.zeros((n_q, samples))
    Q[2], Q[N_BODY:] = pitch_rad, joints.T
    Qd[0], Qd[N_BODY:] = speed_m_s, joint_rates.T
    states = np.zeros((model.n_aero_states, samples)) if aero_states is None else np.asarray(aero_states, float).T
    force, joint_force = function.map(samples)(Q, Qd, ca.repmat(ca.DM([wing_area_m2, aspect_ratio]), 1, samples),
                                               states)
    force = 2.0 * np.array(force)   # both wings (the -y one mirrors the +y one)
    power = -2.0 * np.sum(np.array(joint_force) * joint_rates.T, axis=0)
    return WingLoadSeries(force[0], force[2], power)


def mean_wing_loads(model: FlightModel, wing_area_m2: float, aspect_ratio: float, frequency_Hz: float,
                    dihedral_amplitude_rad: float, speed_m_s: float = 10.0, pitch_rad: float = 0.0,
                    samples: int = 400) -> WingLoads:
    """The loads of dihedral ``= amplitude sin(2 pi f t)`` (the other joints at zero) at ``speed_m_s``: the
    sinusoidal wingbeat of that one gene, sampled (and, for a model with states, their periodic response)
    through :func:`robur_opt.models.wingbeat.joint_motion`."""
    t = np.arange(samples) / (samples * frequency_Hz)
    genes = np.zeros(N_GENES)
    genes[0:4] = wing_area_m2, aspect_ratio, frequency_Hz, dihedral_amplitude_rad
    joints, rates, _ = sample_joint_motion(t, genes)
    states = periodic_states(model, genes, speed_m_s, pitch_rad, t).T if model.n_aero_states else None
    return wing_load_series(model, wing_area_m2, aspect_ratio, joints.T, rates.T, speed_m_s, pitch_rad, states).means()

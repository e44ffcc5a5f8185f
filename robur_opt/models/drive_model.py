"""The wing drive as CasADi expressions of the mechanisms' crank inputs: joint motion, motor motion and loads.

Drive coordinates ``c = (alpha_front, phi_front, alpha_rear, phi_rear)`` [rad] (mean input angle and
half-phase of each elementary mechanism, see :mod:`robur_opt.models.linkage`).  From ``c, cdot, cddot``::

    dihedral = theta_front(c),  shoulder_incidence = k_g (theta_rear - theta_front)       (wing_drive.py)
    u1, u2 = motor angles of the front mechanism, u3, u4 of the rear one                    (linkage.py)
    rates and accelerations by automatic differentiation along the motion (d/dt = cdot d/dc + cddot d/dcdot)

Loads (both wings, by virtual work, as in :mod:`robur_opt.models.motor_drive`)::

    T_front = 2 tau_dihedral - 2 k_g tau_incidence,  T_rear = 2 k_g tau_incidence        (lever torques)
    tau_u = T dtheta/du                                                   (output torque of each motor [N m])

Motor (gear ratio n of the mechanism's gearheads, efficiency eta, rotor inertia J_r, torque constant Kt, resistance R), with the output
power split ``o_plus - o_minus = tau_u udot`` (``o_plus, o_minus >= 0``)::

    current  i     = (tau_u / (n eta) + J_r n uddot) / Kt
    P_elec         = R i^2 + o_plus / eta - eta o_minus + J_r n^2 uddot udot

The rotor power is exact in both directions of power flow once the split is complementary (the optimum
makes it so: a non-complementary split costs ``(1/eta - eta)`` per watt).  The *current* uses the driving
reflection ``1/eta`` in both directions: when the load back-drives the motor it over-estimates the current
by ``1/eta`` (an upper bound, so limits met here are met by :meth:`BrushlessMotor.operating_point`, which
switches exactly) and the copper loss by ``1/eta^2``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from robur_opt.models.drive_parameters import DriveConstants
from robur_opt.models.linkage import LINKAGE_OUTPUTS, linkage_function
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wing_drive import WingDrive

DRIVE_COORDINATES = ("alpha_front_rad", "phi_front_rad", "alpha_rear_rad", "phi_rear_rad")
MOTOR_LABELS = ("u1", "u2", "u3", "u4")


def _along(expression: Any, c: Any, cd: Any, cdd: Any | None = None) -> Any:
    """Time derivative of ``expression(c)`` (or of ``expression(c, cd)`` when ``cdd`` is given)."""
    if cdd is None:
        return ca.jtimes(expression, c, cd)
    return ca.jtimes(expression, ca.vertcat(c, cd), ca.vertcat(cd, cdd))


LINKAGE_LENGTHS = ("front_a_m", "front_b_m", "front_L_m", "rear_a_m", "rear_b_m", "rear_L_m")
"""The order of the linkage lengths when they are variables (:func:`drive_kinematics`'s ``lengths``)."""


def drive_kinematics(drive: WingDrive, c: Any, cd: Any, cdd: Any, lengths: Any = None,
                     bevel_ratio: Any = None) -> dict[str, Any]:
    """Joint and motor motion for SX drive coordinates ``c, cd, cdd`` (4 each).

    ``lengths``: the two mechanisms' ``(a, b, L)`` as expressions (6, in :data:`LINKAGE_LENGTHS` order) when
    they are design variables or named parameters; None uses ``drive``'s numbers; ``bevel_ratio`` likewise.
    Returns ``q, qd, qdd`` (dihedral and shoulder
    incidence), ``u, ud, udd`` (the 4 motor angles), ``theta`` (front, rear), ``dtheta_du`` (4: the front
    pair, then the rear pair) and per mechanism ``motor_jacobian`` (``1 + J_phi``), ``lever``
    (``(L - lambda) / (2 a)``, the sine of the flapping angle) and ``closure`` (``sqrt_arg / L^2``, the rod
    closure's square-root argument, positive where the mechanism assembles).
    """
    outputs, dimensions = {}, {}
    for k, (name, link, (ia, ip)) in enumerate((("front", drive.front, (0, 1)), ("rear", drive.rear, (2, 3)))):
        if lengths is None:
            outputs[name], dimensions[name] = link.symbolic(c[ia], c[ip]), (link.a, link.b, link.L)
        else:
            a, b, L = lengths[3 * k], lengths[3 * k + 1], lengths[3 * k + 2]
            outputs[name] = dict(zip(LINKAGE_OUTPUTS, linkage_function()(c[ia], c[ip], a, b, L)))
            dimensions[name] = (a, b, L)
    theta = ca.vertcat(outputs["front"]["theta"], outputs["rear"]["theta"])
    bevel = drive.bevel_ratio if bevel_ratio is None else bevel_ratio
    q = ca.vertcat(theta[0], bevel * (theta[1] - theta[0]))
    u = ca.vertcat(outputs["front"]["u1"], outputs["front"]["u2"], outputs["rear"]["u1"], outputs["rear"]["u2"])
    qd, ud = _along(q, c, cd), _along(u, c, cd)
    lever = ca.vertcat(*[(dimensions[n][2] - outputs[n]["lam"]) / (2.0 * dimensions[n][0]) for n in ("front", "rear")])
    return {
        "q": q, "qd": qd, "qdd": _along(qd, c, cd, cdd), "u": u, "ud": ud, "udd": _along(ud, c, cd, cdd),
        "theta": theta,
        "dtheta_du": ca.vertcat(outputs["front"]["dtheta_du1"], outputs["front"]["dtheta_du2"],
                                outputs["rear"]["dtheta_du1"], outputs["rear"]["dtheta_du2"]),
        "motor_jacobian": ca.vertcat(1.0 + outputs["front"]["J_phi"], 1.0 + outputs["rear"]["J_phi"]),
        "lever": lever,
        "closure": ca.vertcat(*[outputs[n]["sqrt_arg"] / dimensions[n][2] ** 2 for n in ("front", "rear")]),
    }


def lever_torques(bevel_ratio: float, tau_dihedral: Any, tau_incidence: Any) -> tuple[Any, Any]:
    """The (front, rear) mechanisms' lever torques [N m] from one wing's dihedral and shoulder-incidence
    torques: both wings load each lever, the rear one through the bevel gear.  numpy or CasADi."""
    return 2.0 * tau_dihedral - 2.0 * bevel_ratio * tau_incidence, 2.0 * bevel_ratio * tau_incidence


def motor_loads(drive: WingDrive, motor: BrushlessMotor, kinematics: dict[str, Any], tau_dihedral: Any,
                tau_incidence: Any, o_plus: Any, o_minus: Any, gear_ratios: Any = None,
                constants: DriveConstants | None = None) -> dict[str, Any]:
    """Output torques, output power, current, electrical power and rotor speed of the 4 motors (see the
    module docstring) from the one-wing torques of dihedral and shoulder incidence and the output-power split
    ``o_plus, o_minus`` (4 each).  ``gear_ratios``: (front, rear), expressions or numbers (the motor's own
    ``gear_ratio`` for both when None).  ``constants``: the motor's constants and the bevel ratio as named
    parameters (None: ``motor``'s and ``drive``'s numbers)."""
    k = constants if constants is not None else DriveConstants(
        motor.torque_constant_N_m_per_A, motor.winding_resistance_ohm, motor.gear_efficiency,
        motor.rotor_inertia_kg_m2, None, drive.bevel_ratio)
    lever_front, lever_rear = lever_torques(k.bevel_ratio, tau_dihedral, tau_incidence)
    tau_u = kinematics["dtheta_du"] * ca.vertcat(lever_front, lever_front, lever_rear, lever_rear)
    front, rear = (motor.gear_ratio, motor.gear_ratio) if gear_ratios is None else (gear_ratios[0], gear_ratios[1])
    n, eta = ca.vertcat(front, front, rear, rear), k.gear_efficiency
    ud, udd = kinematics["ud"], kinematics["udd"]
    current = (tau_u / (n * eta) + k.rotor_inertia_kg_m2 * n * udd) / k.torque_constant_N_m_per_A
    electrical = (k.winding_resistance_ohm * current**2 + o_plus / eta - eta * o_minus
                  + k.rotor_inertia_kg_m2 * n**2 * udd * ud)
    return {"tau_u": tau_u, "output_power": tau_u * ud, "current": current, "electrical_power": electrical,
            "rotor_speed": n * ud, "lever_torques": ca.vertcat(lever_front, lever_rear)}

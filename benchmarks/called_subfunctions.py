"""Issue 35's small generated code, measured before it is built: the free-flight inverse dynamics' Lagrangian
Hessian (what each collocation point's Hessian holds) written three ways, with the C, gcc and the call
times of each.

* ``inlined``: today's, every strip and panel written out in one SX expression;
* ``strips called``: each wing strip a call of one never-inlined CasADi Function per panel
  (``wing_aero.wing_strip``: its kinematics, flow and force), the strip's station and width its inputs;
* ``strips and bodies called``: and each panel's share of Kane's mass matrix times the accelerations and
  bias (``dynamics.panel_inertial_terms``) a call too.

The three Hessians are checked equal at a random point.  gcc at -Og, as the interval libraries.

    python benchmarks/called_subfunctions.py [--calls 2000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, N_COORDINATES, default_flight_model, panel_inertial_terms
from robur_opt.models.vehicle import WingGeometry
from robur_opt.models.wing import body_rotation, strip_stations, wing_panels
from robur_opt.models.wing_aero import PanelFrame, wing_strip


def strip_function(model, panel_index: int) -> ca.Function:
    """``(q, qd, morphology, K, eta, width) ->`` the generalised force of one quasi-steady strip of panel
    ``panel_index`` (0 inner, 1 outer) of the +y wing."""
    physics, constants = model._symbolic, model.parameters.symbols
    q, qd, morphology = ca.SX.sym("q", N_COORDINATES), ca.SX.sym("qd", N_COORDINATES), ca.SX.sym("morphology", 2)
    eta, width = ca.SX.sym("eta"), ca.SX.sym("width")
    wing = physics.config["wing"]
    geometry = WingGeometry(morphology[0], morphology[1])
    panel = wing_panels(q[N_BODY:], geometry, wing["shoulder_position_m"], wing["twist_axis_chord_fraction"], 1)[panel_index]
    aspect_ratio = ((geometry.semispan * (1.0 + ca.cos(q[N_BODY + 2]))) ** 2 / geometry.wing_area
                    if wing["effective_aspect_ratio_with_folding"] else geometry.aspect_ratio)
    frame = PanelFrame.of(panel, body_rotation(q[2]), q)
    strip, (jac_cp, _) = wing_strip(model, q, qd, panel, frame, eta, width, wing["twist_axis_chord_fraction"],
                                    aspect_ratio, physics.air)
    force, _ = model.aerodynamics.strip(strip.flow, ca.SX(0, 1), physics.air, physics.config)
    return ca.Function(f"wing_strip_{panel_index}", [q, qd, morphology, constants, eta, width],
                       [ca.mtimes(jac_cp.T, force)], {"never_inline": True})


def body_function(model, panel_index: int) -> ca.Function:
    """``(q, qd, qdd, morphology, K) ->`` panel ``panel_index``'s share of ``M qdd + h + dV/dq``."""
    physics, constants = model._symbolic, model.parameters.symbols
    q, qd, qdd = (ca.SX.sym(name, N_COORDINATES) for name in ("q", "qd", "qdd"))
    morphology = ca.SX.sym("morphology", 2)
    body = model._rigid_bodies(q, WingGeometry(morphology[0], morphology[1]), morphology[0], physics)[panel_index]
    mass_matrix, velocity_terms, gravity_terms = panel_inertial_terms(*body, q, qd, physics.gravity)
    return ca.Function(f"panel_body_{panel_index}", [q, qd, qdd, morphology, constants],
                       [ca.mtimes(mass_matrix, qdd) + velocity_terms + gravity_terms], {"never_inline": True})


def lagrangian_hessian(model, variant: str) -> ca.Function:
    """``(w, K, lambda) ->`` the upper triangle of ``d2 (lambda . inverse dynamics) / dw2``, ``w = (q, qd, qdd,
    morphology)``."""
    physics, constants = model._symbolic, model.parameters.symbols
    q, qd, qdd = (ca.SX.sym(name, N_COORDINATES) for name in ("q", "qd", "qdd"))
    morphology = ca.SX.sym("morphology", 2)
    if variant == "inlined":
        out = model.inverse_dynamics(Q=q, Qdot=qd, Qddot=qdd, morphology=morphology, parameters=constants,
                                     aero_state=ca.SX(0, 1))
        equations = ca.vertcat(out["body_reaction"], out["joint_torque"])
    else:
        aero = model.aero_terms(q, qd, morphology, physics=physics)
        wing = ca.SX.zeros(N_COORDINATES)
        geometry = WingGeometry(morphology[0], morphology[1])
        panels = wing_panels(q[N_BODY:], geometry, physics.config["wing"]["shoulder_position_m"],
                             physics.config["wing"]["twist_axis_chord_fraction"], 1)
        for index, panel in enumerate(panels):
            strip = strip_function(model, index)
            for eta, width in strip_stations(panel.span, physics.config["wing"]["strips_per_panel"]):
                wing += strip(q, qd, morphology, constants, eta, width)
        generalised = 2.0 * wing + aero.tail + aero.fuselage
        if variant == "strips called":
            mass_matrix, bias = model.inertial_terms(q, qd, morphology, physics)
            required = ca.mtimes(mass_matrix, qdd) + bias - generalised
        else:
            mass, inertia = model._rigid_body_constants(morphology[0], physics)
            required = ca.vertcat(mass * qdd[0], mass * qdd[1] + mass * physics.gravity, inertia * qdd[2],
                                  ca.SX.zeros(N_COORDINATES - N_BODY))
            for index in range(2):
                required += body_function(model, index)(q, qd, qdd, morphology, constants)
            required -= generalised
        equations = ca.vertcat(required[:N_BODY], required[N_BODY:] / 2.0)
    w, lam = ca.vertcat(q, qd, qdd, morphology), ca.SX.sym("lambda", N_COORDINATES)
    return ca.Function("point_hessian", [w, constants, lam], [ca.triu(ca.hessian(ca.dot(lam, equations), w)[0])])


def timed_calls(function, arguments, calls: int) -> float:
    """Best of three runs of ``calls`` calls, microseconds a call (Python's call overhead included)."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(calls):
            function(*arguments)
        best = min(best, (time.perf_counter() - start) / calls * 1e6)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    model = default_flight_model()
    rng = np.random.default_rng(0)
    point = np.concatenate([0.1 * rng.normal(size=3), rng.uniform(-0.5, 0.5, 4), [10.0, 0.3, 0.1], rng.normal(size=4),
                            rng.normal(size=N_COORDINATES), [0.15, 8.0]])
    arguments = (point, model.parameter_values, rng.normal(size=N_COORDINATES))
    print("| variant | instructions: point, callees | C [MB] | gcc -Og [s] | gcc peak [MB] | compiled call [us] | "
          "virtual machine call [us] | largest difference from inlined |")
    print("|" + " --- |" * 8)
    reference = None
    with tempfile.TemporaryDirectory() as folder:
        for variant in ("inlined", "strips called", "strips and bodies called"):
            hessian = lagrangian_hessian(model, variant)
            callees = sum(hessian.find_function(name).n_instructions() for name in hessian.get_function())
            name = variant.replace(" ", "_")
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(hessian)
            generator.generate(folder + os.sep)
            source, library = os.path.join(folder, f"{name}.c"), os.path.join(folder, f"{name}.so")
            start = time.perf_counter()
            gcc = subprocess.run(["/usr/bin/time", "-f", "%M", "gcc", "-Og", "-fPIC", "-shared", source, "-o", library,
                                  "-lm"], capture_output=True, text=True, check=True)
            build = time.perf_counter() - start
            peak_mb = int(gcc.stderr.strip().splitlines()[-1]) / 1024
            compiled = ca.external("point_hessian", library)
            values = np.array(hessian(*arguments))
            assert np.array_equal(np.array(compiled(*arguments)), values)
            reference = values if reference is None else reference
            difference = np.max(np.abs(values - reference)) / np.max(np.abs(reference))
            print(f"| {variant} | {hessian.n_instructions():,}, {callees:,} | {os.path.getsize(source) / 1e6:.2f} | "
                  f"{build:.1f} | {peak_mb:.0f} | {timed_calls(compiled, arguments, args.calls):.0f} | "
                  f"{timed_calls(hessian, arguments, max(args.calls // 10, 1)):.0f} | {difference:.1e} |", flush=True)


if __name__ == "__main__":
    main()

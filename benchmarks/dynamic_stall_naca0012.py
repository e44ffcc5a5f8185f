"""The dynamic stall model against a published pitching-aerofoil case: NACA 0012 at alpha = 15 + 10 sin(omega t)
deg, k = 0.077 (McAlister et al. 1982, frame 14051; benchmarks/data/naca0012_frame14051.toml).

The toolkit's section model is fitted to the same airfoil's static polar (lift slope, maximum lift, stall
angle and width; least squares on the static points from -14 to 30 deg), then the pitching section
(``robur_opt.simulation.pitching_section``) is flown through the quasi-steady strips and through
``DynamicStallStrips`` at several separation lags ``k_1``.  Printed against the measured loop: the maximum
lift, the lift pitching up and down at 20 deg, the loop's area (the hysteresis, the closed integral of Cl
dalpha, positive clockwise as measured) and the RMS difference from the measured points on each
branch.

    python benchmarks/dynamic_stall_naca0012.py [--lags 0.75 1.5 3 6]
"""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from robur_opt.models.aero_models import DynamicStallStrips, QuasiSteadyStrips
from robur_opt.models.airfoil import AirfoilModel
from robur_opt.simulation.pitching_section import pitching_section

DATA = Path(__file__).parent / "data" / "naca0012_frame14051.toml"
SECTION = 1e12   # aspect ratio: a 2-D section
MEAN_DEG, AMPLITUDE_DEG, REDUCED_FREQUENCY = 15.0, 10.0, 0.077


def fitted_airfoil(alpha_deg: np.ndarray, lift: np.ndarray) -> AirfoilModel:
    """The toolkit's section model (symmetric: zero-lift angle 0) fitted to the static lift points."""
    alpha = ca.SX.sym("alpha")
    parameters = ca.SX.sym("p", 4)
    model = AirfoilModel("NACA 0012, fitted", 0.0, parameters[0], parameters[1], parameters[2], parameters[3],
                         (0.006,), 0.006)
    cl = ca.Function("cl", [alpha, parameters], [model.coefficients(alpha, 1.5e6, SECTION)[0]]).map(len(alpha_deg))
    angles = np.radians(alpha_deg)
    fit = least_squares(lambda p: np.asarray(cl(angles, p)).ravel() - lift, x0=[6.0, 1.3, math.radians(14), 0.03],
                        bounds=([3.0, 0.5, 0.1, 0.005], [8.0, 2.5, 0.4, 0.2]))
    a0, cl_max, stall, width = (float(v) for v in fit.x)
    return AirfoilModel("NACA 0012, fitted", 0.0, a0, cl_max, stall, width, (0.006,), 0.006)


def branches(alpha: np.ndarray, lift: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """A loop's pitching-up branch (from its least angle to its largest, cyclically) and its pitching-down
    branch (back), each sorted by angle."""
    start = int(np.argmin(alpha))
    alpha, lift = np.roll(alpha, -start), np.roll(lift, -start)
    top = int(np.argmax(alpha))
    up = (alpha[:top + 1], lift[:top + 1])
    down = (np.append(alpha[top:], alpha[0]), np.append(lift[top:], lift[0]))
    result = []
    for a, c in (up, down):
        index = np.argsort(a)
        result.append((a[index], c[index]))
    return result[0], result[1]


def loop_area(alpha_deg: np.ndarray, lift: np.ndarray) -> float:
    """``closed integral of Cl dalpha`` [rad] over the loop in its order (positive clockwise in the (alpha, Cl)
    plane: more lift pitching up than down)."""
    a = np.radians(np.append(alpha_deg, alpha_deg[0]))
    c = np.append(lift, lift[0])
    return float(np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(a)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lags", type=float, nargs="+", default=[0.75, 1.5, 3.0, 6.0])
    args = parser.parse_args()
    data = tomllib.loads(DATA.read_text())
    airfoil = fitted_airfoil(np.asarray(data["static"]["alpha_deg"], float),
                             np.asarray(data["static"]["lift_coefficient"], float))
    print(f"static fit: lift slope {airfoil.lift_slope:.2f} /rad, Cl_max {airfoil.max_lift:.3f}, stall "
          f"{math.degrees(airfoil.stall_angle):.1f} deg, width {math.degrees(airfoil.stall_width):.1f} deg\n")
    measured_alpha = np.asarray(data["loop"]["alpha_deg"], float)
    measured = np.asarray(data["loop"]["lift_coefficient"], float)
    (up_a, up_cl), (down_a, down_cl) = branches(measured_alpha, measured)
    print("| model | max Cl | Cl at 20 deg up, down | loop area | RMS difference up, down |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| measured | {measured.max():.2f} | {np.interp(20, up_a, up_cl):.2f}, {np.interp(20, down_a, down_cl):.2f} | "
          f"{loop_area(measured_alpha, measured):+.3f} | - |")
    models = [("quasi-steady strips", QuasiSteadyStrips())] + [
        (f"dynamic stall, k1 = {lag:g} chords", DynamicStallStrips(lag)) for lag in args.lags]
    for name, model in models:
        response = pitching_section(model, math.radians(MEAN_DEG), math.radians(AMPLITUDE_DEG), REDUCED_FREQUENCY,
                                    chord_m=0.1, speed_m_s=10.0, aspect_ratio=SECTION, airfoil=airfoil, samples=720)
        alpha_deg, lift = np.degrees(response.alpha[:-1]), response.lift_coefficient[:-1]
        (m_up_a, m_up_cl), (m_down_a, m_down_cl) = branches(alpha_deg, lift)
        rms_up = math.sqrt(np.mean((np.interp(up_a, m_up_a, m_up_cl) - up_cl) ** 2))
        rms_down = math.sqrt(np.mean((np.interp(down_a, m_down_a, m_down_cl) - down_cl) ** 2))
        print(f"| {name} | {lift.max():.2f} | {np.interp(20, m_up_a, m_up_cl):.2f}, {np.interp(20, m_down_a, m_down_cl):.2f} "
              f"| {loop_area(alpha_deg, lift):+.3f} | {rms_up:.2f}, {rms_down:.2f} |", flush=True)


if __name__ == "__main__":
    main()

"""An answer's own wingbeat flown through Ptera Software's unsteady ring vortex lattice (an optional
dependency: ``pip install -e ".[ptera]"``), beside the toolkit's aerodynamic models flying the same motion.

Both sides hold the body at the answer's speed and mean pitch and move only the wings, by the answer's four
joint angles over its period (folding included); both report the period means of the lift, the horizontal
force (thrust positive) and the wing motion's power against the air, ``-sum F . v`` over Ptera's panels
(``v`` each panel's bound-vortex midpoint velocity, central differences between steps) and ``-sum_j Q_j
qdot_j`` over the toolkit's joints (:mod:`robur_opt.simulation.prescribed_flapping`).  Ptera's last cycle is
averaged.

The wing in Ptera (geometry axes: x aft, y right, z up; the toolkit's body axes x forward, y left, z up, so
its +y wing is the toolkit's +y wing with x reversed, ``F = diag(-1, 1, 1)``, and every rotation ``R`` becomes
``F R F``): each panel a Wing of its own (mirrored by Ptera's symmetry), whose leading-edge root moves and
which turns about it, every waveform Ptera's custom spacing of the answer's samples.  The report gives the
largest distance between Ptera's panel corners and the toolkit's panel edges over the run: the check of this
mapping (0.02-0.1 mm with folding).  Two ways that fail, measured on the demo's answer (10 m/s, folding to 57
deg): one Wing with the outer panel's root section moving (Ptera needs each section strictly outboard of
the last, so a thin panel bridges the wrist) put +7.7 and -5.4 N on the columns beside that panel; and
Ptera's rotation point (``rotationPointOffset_Gs_Ler``) moved the mirror half another way than the half.

Ptera cannot hinge the panels cleanly even so: folded, the inner panel's tip and the outer panel's root are
two vortex edges a few millimetres to centimetres apart, overlapping near the leading edge, and the columns
beside them carry a drag the others do not (the demo's answer: -1.0 and -0.44 N a side, the other columns
+0.03 to +0.13 N), in spikes of up to -400 N where the outer root's edge crosses the inner tip's.  The
toolkit's panels have no such edge.  So the check flies a folding answer twice
(:mod:`robur_opt.simulation.ptera_comparison`): as flown, with that wrist force reported
(``wrist_horizontal_N``), and with the folding held at zero (everything else the answer's), where the edges
coincide and cancel: the like-for-like comparison.

Ptera is inviscid: its sections are camber lines (S4083's, as flown), the toolkit's polar has viscous drag,
a lift slope below 2 pi and stall; ``--inviscid`` flies both sides with a thin symmetric section as well
(NACA 0012's camber line against a 2 pi flat plate), the like-for-like comparison.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from robur_opt.errors import UserInputError

F = np.diag([-1.0, 1.0, 1.0])
"""The toolkit's +y wing in Ptera's geometry axes (x reversed)."""


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def intrinsic_xyz(rotation: np.ndarray) -> np.ndarray:
    """Angles ``(a, b, c)`` [rad] with ``rotation = Rx(a) Ry(b) Rz(c)`` (intrinsic x, y, z: Ptera's ``ixyz``)."""
    b = math.asin(float(np.clip(rotation[0, 2], -1.0, 1.0)))
    return np.array([math.atan2(-rotation[1, 2], rotation[2, 2]), b, math.atan2(-rotation[0, 1], rotation[0, 0])])


@dataclass(frozen=True)
class PteraPose:
    """One instant of the wing in Ptera's terms: each panel's angles (intrinsic x, y, z from the geometry
    axes) [rad] and its leading-edge root point [m] (Ptera's axes)."""

    inner_angles: np.ndarray
    outer_angles: np.ndarray
    inner_leading_root: np.ndarray
    outer_leading_root: np.ndarray


def ptera_pose(joints: np.ndarray, chord: float, panel_span: float, twist_axis_fraction: float,
               shoulder: np.ndarray) -> PteraPose:
    """The :class:`PteraPose` of the joint angles ``(dihedral, shoulder incidence, wrist sweep, wrist
    incidence)`` [rad] (the toolkit's chain, :mod:`robur_opt.models.wing`, conjugated by :data:`F`)."""
    dihedral, shoulder_incidence, sweep, wrist_incidence = (float(v) for v in joints)
    inner = _rx(dihedral) @ _ry(-shoulder_incidence)
    outer = inner @ _rz(sweep) @ _ry(-wrist_incidence)
    wrist = np.asarray(shoulder, float) + panel_span * inner[:, 1]
    reach = twist_axis_fraction * chord   # each root's leading edge: h c ahead of its twist axis
    return PteraPose(intrinsic_xyz(F @ inner @ F), intrinsic_xyz(F @ outer @ F),
                     F @ (np.asarray(shoulder, float) + reach * inner[:, 0]), F @ (wrist + reach * outer[:, 0]))


@dataclass(frozen=True)
class AnswerWingbeat:
    """What the check flies: an answer's joint angles and rates over one period (``samples`` even times,
    the end left out), its speed, mean pitch and wing, and where it came from."""

    t: np.ndarray
    joints: np.ndarray
    joint_rates: np.ndarray
    period_s: float
    speed_m_s: float
    pitch_rad: float
    wing_area_m2: float
    aspect_ratio: float
    source: str

    @classmethod
    def of(cls, record: dict[str, Any], dense: dict[str, np.ndarray], source: str,
           samples: int = 200) -> "AnswerWingbeat":
        """From an answer's record (``solution.json``) and dense series (``trajectory.npz``), refused in one
        line unless it converged and verified."""
        from robur_opt.periodic_signal import resample_periodic

        if not (record.get("converged") and record.get("verification", {}).get("passed")):
            raise UserInputError(f"{source}: not a converged, verified answer: nothing to check")
        period = float(record["period_s"])
        grid = np.arange(samples) * period / samples
        t = np.asarray(dense["t"], float)
        joints = resample_periodic(t, np.asarray(dense["q"], float), grid)
        rates = resample_periodic(t, np.asarray(dense["qdot"], float), grid)
        return cls(grid, joints, rates, period, float(record["speed_m_s"]), float(np.mean(dense["pitch"])),
                   float(record["morphology"]["wing_area_m2"]), float(record["morphology"]["aspect_ratio"]), source)


@dataclass
class PteraRun:
    """Ptera's result: its loads at each step of the averaged (last) cycle with their phase, the mean
    horizontal force on the panels beside the wrists (where the two panels' vortex edges meet: see the module
    docstring), the largest geometric mismatch with the toolkit's panels [m], its steps and run time."""

    phase: np.ndarray
    horizontal_N: np.ndarray
    lift_N: np.ndarray
    motion_power_W: np.ndarray
    wrist_horizontal_N: float
    mismatch_m: float
    steps: int
    run_time_s: float
    settings: dict[str, Any] = field(default_factory=dict)

    def means(self) -> dict[str, float]:
        """The averaged cycle's means: horizontal force and lift [N], motion power [W]."""
        return {"horizontal_N": float(np.mean(self.horizontal_N)), "lift_N": float(np.mean(self.lift_N)),
                "motion_power_W": float(np.mean(self.motion_power_W))}


def _waveform(values: np.ndarray) -> tuple[float, float, Callable[[float], float] | str]:
    """``(base, amp, spacing)`` of Ptera's custom oscillation that reproduces ``values`` (one period's even
    samples): ``base + amp g(theta)``, ``g`` their periodic interpolation shifted to start at 0 and scaled to
    an amplitude of 1 (Ptera's requirements); a constant is Ptera's zero oscillation."""
    base = float(values[0])
    amp = float(np.max(values) - np.min(values)) / 2.0
    if amp < 1e-9:
        return base, 0.0, "sine"
    theta = np.linspace(0.0, 2.0 * math.pi, values.size + 1)
    g = np.append(values - base, 0.0) / amp
    return base, amp, lambda x: float(np.interp(x % (2.0 * math.pi), theta, g))


def _oscillation(series: np.ndarray, period: float, degrees: bool) -> dict[str, Any]:
    """Ptera's base, amp, period and spacing triples of the columns of ``series`` (samples x 3; no phase:
    every waveform starts at the answer's first sample)."""
    scale = 180.0 / math.pi if degrees else 1.0
    parts = [_waveform(series[:, k] * scale) for k in range(3)]
    return {"base": tuple(p[0] for p in parts), "amp": tuple(p[1] for p in parts),
            "period": tuple(period if p[1] else 0.0 for p in parts), "spacing": tuple(p[2] for p in parts)}


def toolkit_edges(joints: np.ndarray, chord: float, panel_span: float, twist_axis_fraction: float,
                  shoulder: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The +y wing's leading and trailing edges of both panels (segments ``(start, end)`` in body axes
    [m]) at the joint angles ``joints``: what Ptera's panel corners are measured against."""
    from robur_opt.models.vehicle import WingGeometry
    from robur_opt.models.wing import wing_panels

    area = 2.0 * chord * 2.0 * panel_span   # both wings: chord times twice the semispan
    geometry = WingGeometry(area, (4.0 * panel_span) ** 2 / area)
    edges = []
    for panel in wing_panels(joints, geometry, shoulder, twist_axis_fraction):
        for xi in (0.0, 1.0):
            edges.append((np.array(panel.point(0.0, xi), float).ravel(),
                          np.array(panel.point(panel.span, xi), float).ravel()))
    return edges


def _distance_to_segments(point: np.ndarray, segments: list[tuple[np.ndarray, np.ndarray]]) -> float:
    best = math.inf
    for start, end in segments:
        direction = end - start
        s = float(np.clip(np.dot(point - start, direction) / np.dot(direction, direction), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(point - start - s * direction)))
    return best


def run_ptera(wingbeat: AnswerWingbeat, config: dict[str, Any], airfoil: str = "s4083", chordwise: int = 3,
              spanwise: int = 4, cycles: int = 2) -> PteraRun:
    """Fly ``wingbeat`` through Ptera's unsteady ring vortex lattice (prescribed wake), ``chordwise`` x
    ``spanwise`` panels on each of a wing's two panels, for ``cycles`` periods; see the module docstring."""
    try:
        import pterasoftware as ps
    except ImportError as error:   # the optional extra
        raise UserInputError(f"the Ptera check needs Ptera Software: pip install -e \".[ptera]\" ({error})")
    from robur_opt.models.vehicle import WingGeometry

    geometry = WingGeometry(wingbeat.wing_area_m2, wingbeat.aspect_ratio)
    chord, span = float(geometry.chord), float(geometry.panel_span)
    h = float(config["wing"]["twist_axis_chord_fraction"])
    shoulder = np.asarray(config["wing"]["shoulder_position_m"], float)
    poses = [ptera_pose(j, chord, span, h, shoulder) for j in wingbeat.joints]
    motion = {name: (_oscillation(np.array([getattr(p, f"{name}_leading_root") for p in poses]), wingbeat.period_s,
                                  degrees=False),
                     _oscillation(np.array([getattr(p, f"{name}_angles") for p in poses]), wingbeat.period_s,
                                  degrees=True))
              for name in ("inner", "outer")}

    def panel(name: str) -> Any:
        sections = [ps.geometry.wing_cross_section.WingCrossSection(
            airfoil=ps.geometry.airfoil.Airfoil(name=airfoil), num_spanwise_panels=panels, chord=chord,
            Lp_Wcsp_Lpp=(0.0, y, 0.0), control_surface_symmetry_type="symmetric",
            **({"spanwise_spacing": "uniform"} if panels else {})) for y, panels in ((0.0, spanwise), (span, None))]
        root, angles = motion[name]
        return ps.geometry.wing.Wing(wing_cross_sections=sections, name=name, Ler_Gs_Cgs=root["base"],
                                     angles_Gs_to_Wn_ixyz=angles["base"], symmetric=True, symmetryNormal_G=(0, 1, 0),
                                     symmetryPoint_G_Cg=(0, 0, 0), num_chordwise_panels=chordwise)

    airplane = ps.geometry.airplane.Airplane(wings=[panel("inner"), panel("outer")])

    def movement_of(half: Any) -> Any:
        """Each panel's leading-edge root moves and the panel turns about it (a rotation point elsewhere,
        Ptera's ``rotationPointOffset_Gs_Ler``, moved the mirror half otherwise: measured)."""
        root, angles = motion["inner" if half.name.endswith("inner") else "outer"]
        return ps.movements.wing_movement.WingMovement(
            base_wing=half, wing_cross_section_movements=[
                ps.movements.wing_cross_section_movement.WingCrossSectionMovement(base_wing_cross_section=x)
                for x in half.wing_cross_sections],
            ampLer_Gs_Cgs=root["amp"], periodLer_Gs_Cgs=root["period"], spacingLer_Gs_Cgs=root["spacing"],
            ampAngles_Gs_to_Wn_ixyz=angles["amp"], periodAngles_Gs_to_Wn_ixyz=angles["period"],
            spacingAngles_Gs_to_Wn_ixyz=angles["spacing"])

    movements = [movement_of(half) for half in airplane.wings]
    operating_point = ps.operating_point.OperatingPoint(rho=float(config["environment"]["air_density_kg_m3"]),
                                                        vCg__E=wingbeat.speed_m_s, alpha=math.degrees(wingbeat.pitch_rad))
    movement = ps.movements.movement.Movement(
        airplane_movements=[ps.movements.airplane_movement.AirplaneMovement(base_airplane=airplane,
                                                                            wing_movements=movements)],
        operating_point_movement=ps.movements.operating_point_movement.OperatingPointMovement(
            base_operating_point=operating_point), num_cycles=cycles)
    problem = ps.problems.UnsteadyProblem(movement=movement)
    solver = ps.unsteady_ring_vortex_lattice_method.UnsteadyRingVortexLatticeMethodSolver(unsteady_problem=problem)
    start = time.perf_counter()
    solver.run(prescribed_wake=True, calculate_streamlines=False, show_progress=False)
    elapsed = time.perf_counter() - start
    return _loads(solver, wingbeat, chord, span, h, shoulder, elapsed, {
        "airfoil": airfoil, "chordwise_panels": chordwise, "spanwise_panels_per_panel": spanwise, "cycles": cycles,
        "delta_time_s": float(solver.delta_time)})


def _loads(solver: Any, wingbeat: AnswerWingbeat, chord: float, span: float, h: float, shoulder: np.ndarray,
           elapsed: float, settings: dict[str, Any]) -> PteraRun:
    """The averaged cycle's loads of a finished Ptera run, and its geometry against the toolkit's."""
    theta = wingbeat.pitch_rad
    forward = np.array([-math.cos(theta), 0.0, -math.sin(theta)])   # the flight direction, Ptera's axes
    up = np.array([-math.sin(theta), 0.0, math.cos(theta)])

    def panels(step: int) -> tuple[np.ndarray, np.ndarray, list[Any], float]:
        points, forces, first, wrist = [], [], [], 0.0
        for half in solver._get_steady_problem_at(step).airplanes[0].wings:
            column = half.panels[:, -1] if half.name.endswith("inner") else half.panels[:, 0]
            wrist += sum(float(np.asarray(panel.forces_GP1) @ forward) for panel in column)
            right = np.mean([np.asarray(panel.Cpp_GP1_CgP1)[1] for panel in np.ravel(half.panels)]) > 0.0
            for panel in np.ravel(half.panels):
                points.append(0.5 * (np.asarray(panel.Frbvp_GP1_CgP1) + np.asarray(panel.Flbvp_GP1_CgP1)))
                forces.append(np.asarray(panel.forces_GP1))
                if right:   # the +y halves: the toolkit's +y wing with x reversed
                    first.append(panel)
        return np.array(points), np.array(forces), first, wrist

    from robur_opt.periodic_signal import resample_periodic

    steps = range(max(solver._first_averaging_step, 1), solver.num_steps - 1)
    step_panels = {step: panels(step) for step in range(steps.start - 1, steps.stop + 1)}   # each read once
    closed_t = np.append(wingbeat.t, wingbeat.period_s)
    closed_joints = np.vstack([wingbeat.joints, wingbeat.joints[:1]])
    phase, horizontal, lift, power, wrists, mismatch = [], [], [], [], [], 0.0
    for step in steps:
        points, forces, first, wrist = step_panels[step]
        velocity = (step_panels[step + 1][0] - step_panels[step - 1][0]) / (2.0 * solver.delta_time)
        total = forces.sum(axis=0)
        t = step * solver.delta_time
        phase.append((t % wingbeat.period_s) / wingbeat.period_s)
        horizontal.append(float(total @ forward))
        lift.append(float(total @ up))
        power.append(-float(np.sum(forces * velocity)))
        wrists.append(wrist)
        joints = resample_periodic(closed_t, closed_joints, np.array([t % wingbeat.period_s]))[0]
        edges = toolkit_edges(joints, chord, span, h, shoulder)
        corners = [F @ np.asarray(getattr(p, name)) for p in first for name in ("Flpp_GP1_CgP1", "Blpp_GP1_CgP1")
                   if (p.is_leading_edge and name[0] == "F") or (p.is_trailing_edge and name[0] == "B")]
        mismatch = max(mismatch, max(_distance_to_segments(c, edges) for c in corners))
    return PteraRun(np.array(phase), np.array(horizontal), np.array(lift), np.array(power), float(np.mean(wrists)),
                    mismatch, int(solver.num_steps), elapsed, settings)

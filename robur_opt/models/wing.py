"""Articulated two-panel wing: joint chain, panel frames, strip points and mass properties (CasADi).

Joint chain of the wing on the body's +y side, in body axes (x forward, y left, z up)::

    R_inner = Rx(dihedral) Ry(-shoulder_incidence)         dihedral raises the tip, incidence raises the LE
    R_sweep = R_inner Rz(wrist_sweep)                      sweep swings the outer panel back in the wing plane
    R_outer = R_sweep Ry(-wrist_incidence)                 outer incidence relative to the inner panel

The inner panel's twist axis (at ``h`` of the chord from the leading edge) runs from the shoulder along
``R_inner y``; the wrist sits on it at mid-semispan; the outer twist axis runs from the wrist along
``R_sweep y``.  A point at chord fraction ``xi`` (from the leading edge) on the twist axis at distance
``eta`` is ``origin + eta R y + (h - xi) c R x``.  The wing on -y is the mirror image through the body's
x-z plane (positions and frame vectors multiplied by ``diag(1, -1, 1)``, rotations conjugated by it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from robur_opt.errors import UserInputError
from robur_opt.models.vehicle import WingGeometry

JOINT_NAMES = ("dihedral", "shoulder_incidence", "wrist_sweep", "wrist_incidence")


def rot_x(angle: Any) -> ca.SX:
    """Rotation about x by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(angle: Any) -> ca.SX:
    """Rotation about y by ``angle`` [rad] (positive turns z towards x: nose down)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(angle: Any) -> ca.SX:
    """Rotation about z by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def mirror(side: int) -> ca.DM:
    """``diag(1, side, 1)``: identity for the +y wing, the x-z mirror for the -y wing."""
    if side not in (1, -1):
        raise UserInputError(f"side={side!r} must be +1 (wing on +y) or -1 (wing on -y)")
    return ca.DM(ca.diag(ca.DM([1.0, float(side), 1.0])))


@dataclass(frozen=True)
class Panel:
    """One rigid panel in body axes.

    Attributes
    ----------
    name: ``"inner"`` or ``"outer"``.
    origin: body-axes position of the twist axis' root point [m] (3x1).
    chord_axis, span_axis, normal_axis: unit vectors in body axes: trailing to leading edge, outboard along
        the span, upper-surface normal (for the -y wing, the mirror images of the +y wing's).
    rotation: proper rotation from panel to body axes (``P R P`` on the -y side), for the angular velocity.
    span, chord: [m].
    twist_axis_fraction: ``h``, chord fraction of the twist axis from the leading edge.
    """

    name: str
    origin: Any
    chord_axis: Any
    span_axis: Any
    normal_axis: Any
    rotation: Any
    span: Any
    chord: Any
    twist_axis_fraction: float

    def point(self, eta: Any, xi: Any) -> Any:
        """Body-axes position of the point at span ``eta`` [m] along the twist axis and chord fraction ``xi``."""
        return self.origin + eta * self.span_axis + (self.twist_axis_fraction - xi) * self.chord * self.chord_axis


def body_rotation(pitch: Any) -> Any:
    """Body-to-world rotation for pitch ``pitch`` [rad] (nose up positive)."""
    return rot_y(-pitch)


def to_world(coordinates: Any, body_point: Any) -> Any:
    """World position of a body-axes point (``coordinates``: x, z, pitch first)."""
    origin = ca.vertcat(coordinates[0], 0.0, coordinates[1])
    return origin + ca.mtimes(body_rotation(coordinates[2]), body_point)


def wing_panels(
    joints: Any, geometry: WingGeometry, shoulder_position: Any, twist_axis_fraction: float, side: int = 1
) -> tuple[Panel, Panel]:
    """The inner and outer panels for joint angles ``joints = (dihedral, shoulder_incidence, wrist_sweep,
    wrist_incidence)`` [rad] on the given side (+1: +y wing, -1: its mirror image)."""
    dihedral, shoulder_incidence, wrist_sweep, wrist_incidence = (joints[i] for i in range(4))
    shoulder = ca.vertcat(*[shoulder_position[i] for i in range(3)])
    r_inner = ca.mtimes(rot_x(dihedral), rot_y(-shoulder_incidence))
    r_sweep = ca.mtimes(r_inner, rot_z(wrist_sweep))
    r_outer = ca.mtimes(r_sweep, rot_y(-wrist_incidence))
    wrist = shoulder + geometry.panel_span * r_inner[:, 1]
    p = mirror(side)
    panels = []
    for name, origin, rotation in (("inner", shoulder, r_inner), ("outer", wrist, r_outer)):
        panels.append(Panel(
            name=name,
            origin=ca.mtimes(p, origin),
            chord_axis=ca.mtimes(p, rotation[:, 0]),
            span_axis=ca.mtimes(p, rotation[:, 1]),
            normal_axis=ca.mtimes(p, rotation[:, 2]),
            rotation=ca.mtimes(p, ca.mtimes(rotation, p)),
            span=geometry.panel_span,
            chord=geometry.chord,
            twist_axis_fraction=twist_axis_fraction,
        ))
    return panels[0], panels[1]


def panel_inertia(mass: Any, span: Any, chord: Any) -> Any:
    """Inertia tensor [kg m^2] of a uniform rectangular plate about its centroid, in panel axes."""
    return ca.diag(ca.vertcat(mass * span**2 / 12.0, mass * chord**2 / 12.0, mass * (span**2 + chord**2) / 12.0))


def strip_stations(span: Any, count: int) -> list[tuple[Any, Any]]:
    """Midpoints ``eta_k`` and widths of ``count`` equal strips over a panel of span ``span``."""
    width = span / count
    return [((k + 0.5) * width, width) for k in range(count)]

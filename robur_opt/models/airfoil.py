"""Section aerodynamics over the full +-180 degrees: S4083 attached polar blended into a flat-plate model.

Model (every piece is a smooth function, so the blend is C-infinity, and it is written in CasADi operations
so that one expression serves the simulator and the OCP)::

    d        = alpha - alpha_L0                                    (angle from zero lift)
    a        = a0 f(Re)                                            (2-D lift slope at this Reynolds number)
    k        = 1 / (1 + a / (pi e AR))                             (finite-span lift-slope factor)
    d_3D     = k d                                                 (effective angle of the finite wing)
    Cl_att   = a d_3D / (1 + (a d_3D / Cl_max)^4)^(1/4)            (attached lift: slope a, rounding to Cl_max)
    Cd_att   = sum_i p_i Cl_att^i  +  Cl_att^2 / (pi e AR)          (2-D drag polar + induced drag)
    w(alpha) = s((d_3D + alpha_s - alpha_L0) / W) s((alpha_s - alpha_L0 - d_3D) / W),  s(x) = (1 + tanh x)/2
    Cl_fp    = Cd90 sin(alpha) cos(alpha),   Cd_fp = Cd0 + Cd90 sin^2(alpha)    (flat plate, Viterna-Corrigan
                                                                                 Cd90 = 1.11 + 0.018 min(AR, 50))
    Cl = w Cl_att + (1 - w) Cl_fp,    Cd = w Cd_att + (1 - w) Cd_fp
    x_cp / c = 0.5 - 0.25 cos(alpha)       (centre of pressure from the leading edge: c/4 attached,
                                             c/2 broadside, 3c/4 in reversed flow)

Cl_att is bounded, so the drag polar in powers of Cl_att stays bounded at every angle.

``f(Re)`` scales the lift slope with the Reynolds number through the two slopes the UIUC campaign reports
(4.8 /rad at Re 60k, 6.1 /rad at about 2e5): ``g(Re) = f_min + (1 - f_min) Re^4 / (Re^4 + Re_c^4)``,
``f = g(Re)/g(Re_ref)``: a logistic step in ``log10 Re`` of width ``1/(2 ln 10) = 0.22`` decade, written
as a rational function of Re (no logarithm to evaluate).  The floor ``f_min = 0.7`` is assumed and ``Re_c``
is solved from the two slopes.  Below Re 60k the law is an extrapolation.

The strip model passes ``cos(alpha)`` and ``sin(alpha)`` it already has in algebraic form, so that the
flat-plate terms cost no trigonometric call.

The S4083 parameters ``alpha_L0, a0, Cl_max, alpha_s, W`` are fitted by least squares to the digitised lift
points and, jointly, ``p_0..p_4`` to the digitised drag polar (each polar point placed at the angle where
the model's pre-stall lift equals its Cl), at load time from ``robur_opt/data/s4083.toml``.  Assumptions: the negative stall mirrors the positive one about the
zero-lift angle (no data below -3 deg); Oswald factor ``e`` from the vehicle config; the flat-plate ``Cd0``
is the polar's minimum drag; profile drag does not change with Re (no data given).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.runtime import bracketed_root


def _smooth_step(x: Any) -> Any:
    return 0.5 * (1.0 + ca.tanh(x))


@dataclass(frozen=True)
class AirfoilModel:
    """Section model parameters (angles in radians).

    Attributes
    ----------
    name: label.
    zero_lift_angle: ``alpha_L0`` [rad].
    lift_slope: ``a0`` [1/rad], 2-D slope at the reference Reynolds number.
    max_lift: ``Cl_max`` of the attached curve's rounding (the negative side mirrors it about zero lift).
    stall_angle: ``alpha_s`` [rad]; the negative stall is ``2 alpha_L0 - alpha_s``.
    stall_width: ``W`` [rad], width of the attached/flat-plate blend.
    drag_polynomial: ``p_0..p_n``, 2-D profile drag in powers of ``Cl_att``.
    flat_plate_cd0: ``Cd0`` of the post-stall model.
    reference_reynolds: ``Re_ref``; ``f(Re_ref) = 1``.
    reynolds_floor, reynolds_centre: ``f_min, Re_c`` of ``f(Re)``; ``reynolds_floor = 1`` disables the
        Reynolds dependence.
    """

    name: str
    zero_lift_angle: float
    lift_slope: float
    max_lift: float
    stall_angle: float
    stall_width: float
    drag_polynomial: tuple[float, ...]
    flat_plate_cd0: float
    reference_reynolds: float = 2.0e5
    reynolds_floor: float = 1.0
    reynolds_centre: float = 1.0e5

    def reynolds_factor(self, reynolds: Any) -> Any:
        """Lift-slope factor ``f(Re)`` (1 at the reference Reynolds number)."""
        if self.reynolds_floor >= 1.0:
            return 1.0 + 0.0 * reynolds
        return _reynolds_g(reynolds, self.reynolds_floor, self.reynolds_centre) / _reynolds_g(
            self.reference_reynolds, self.reynolds_floor, self.reynolds_centre
        )

    def coefficients(
        self, alpha: Any, reynolds: Any, aspect_ratio: Any, oswald: float = 0.9,
        cos_alpha: Any = None, sin_alpha: Any = None, flat_plate_aspect_ratio: Any = None,
        weight: Any = None,
    ) -> tuple[Any, Any, Any]:
        """``(Cl, Cd, x_cp/c)`` at angle of attack ``alpha`` [rad, any value in (-pi, pi]], Reynolds number
        ``reynolds`` (> 0) and wing aspect ratio ``aspect_ratio`` (finite-span corrections); ``cos_alpha`` and
        ``sin_alpha`` may be given when the caller has them; ``flat_plate_aspect_ratio`` (default
        ``aspect_ratio``) sets the broadside drag alone, for a caller that resolves the induced flow itself
        (section coefficients, ``aspect_ratio`` infinite) but keeps the finite wing's empirical Cd90;
        ``weight`` (default :meth:`blend_weight`, the static one) the attached-flow weight of the blend, for a
        caller that lags it (dynamic stall)."""
        cos_alpha = ca.cos(alpha) if cos_alpha is None else cos_alpha
        sin_alpha = ca.sin(alpha) if sin_alpha is None else sin_alpha
        slope = self.lift_slope * self.reynolds_factor(reynolds)
        d3 = self._finite_span_angle(alpha, slope, aspect_ratio, oswald)
        linear = slope * d3
        cl_att = linear / ca.sqrt(ca.sqrt(1.0 + (linear / self.max_lift) ** 4))
        cd_att = 0.0
        for power, coefficient in enumerate(self.drag_polynomial):
            cd_att = cd_att + coefficient * cl_att**power
        cd_att = cd_att + cl_att**2 / (math.pi * oswald * aspect_ratio)
        if weight is None:
            weight = self._weight_at(d3)
        cd90 = 1.11 + 0.018 * ca.fmin(aspect_ratio if flat_plate_aspect_ratio is None else flat_plate_aspect_ratio,
                                      50.0)
        cl_fp = cd90 * sin_alpha * cos_alpha
        cd_fp = self.flat_plate_cd0 + cd90 * sin_alpha**2
        cl = weight * cl_att + (1.0 - weight) * cl_fp
        cd = weight * cd_att + (1.0 - weight) * cd_fp
        return cl, cd, self.centre_of_pressure(cos_alpha)

    def _finite_span_angle(self, alpha: Any, slope: Any, aspect_ratio: Any, oswald: float) -> Any:
        """``d_3D = k (alpha - alpha_L0)``: the finite wing's effective angle from zero lift."""
        span_factor = 1.0 / (1.0 + slope / (math.pi * oswald * aspect_ratio))
        return span_factor * (alpha - self.zero_lift_angle)

    def _weight_at(self, d3: Any) -> Any:
        stall_excess = self.stall_angle - self.zero_lift_angle
        return _smooth_step((d3 + stall_excess) / self.stall_width) * _smooth_step(
            (stall_excess - d3) / self.stall_width
        )

    def blend_weight(self, alpha: Any, reynolds: Any, aspect_ratio: Any, oswald: float = 0.9) -> Any:
        """The static attached-flow weight ``w`` of the blend that :meth:`coefficients` uses at these
        arguments (1 attached, 0 stalled)."""
        slope = self.lift_slope * self.reynolds_factor(reynolds)
        return self._weight_at(self._finite_span_angle(alpha, slope, aspect_ratio, oswald))

    def attached_weight(self, alpha: Any) -> Any:
        """The 2-D section's attached-flow weight ``w(alpha)`` of the blend (1 attached, 0 stalled)."""
        stall_excess = self.stall_angle - self.zero_lift_angle
        d = alpha - self.zero_lift_angle
        return _smooth_step((d + stall_excess) / self.stall_width) * _smooth_step((stall_excess - d) / self.stall_width)

    @staticmethod
    def centre_of_pressure(cos_alpha: Any) -> Any:
        """``x_cp / c = 0.5 - 0.25 cos(alpha)`` from the leading edge."""
        return 0.5 - 0.25 * cos_alpha

    def section_coefficients(self, alpha: Any, reynolds: Any) -> tuple[Any, Any, Any]:
        """2-D coefficients (infinite aspect ratio, 2-D flat-plate Cd90 of about 2)."""
        return self.coefficients(alpha, reynolds, aspect_ratio=1e12)


def _numeric(model: AirfoilModel, alpha: np.ndarray, reynolds: float, aspect_ratio: float) -> tuple[np.ndarray, ...]:
    """``(Cl, Cd, x_cp/c)`` of ``model`` at the angles ``alpha``, through one map of the scalar Function (a
    row of angles handed to the Function itself cost five times as much, for the same values)."""
    a = ca.SX.sym("a")
    cl, cd, x_cp = model.coefficients(a, reynolds, aspect_ratio)
    alpha = np.asarray(alpha, float).ravel()
    out = ca.Function("f", [a], [cl, cd, x_cp]).map(alpha.size)(alpha.reshape(1, -1))
    return tuple(np.asarray(o).ravel() for o in out)


def load_s4083_data() -> dict[str, Any]:
    """The digitised S4083 points and Reynolds data (``robur_opt/data/s4083.toml``)."""
    return tomllib.loads(resources.files("robur_opt.data").joinpath("s4083.toml").read_text())


def _reynolds_g(reynolds: Any, floor: float, centre: float) -> Any:
    """``f_min + (1 - f_min) Re^4 / (Re^4 + Re_c^4)``, the unnormalised Reynolds law."""
    ratio = (reynolds / centre) ** 4
    return floor + (1.0 - floor) * ratio / (1.0 + ratio)


def _reynolds_centre(data: dict[str, Any], floor: float) -> float:
    (re_low, re_ref), (slope_low, slope_ref) = data["reynolds"]["reynolds"], data["reynolds"]["lift_slope_per_rad"]
    target = slope_low / slope_ref
    # Of the two centres that fit, take the one below the geometric mean: the reference Re then sits on
    # the plateau.
    midpoint = math.sqrt(re_low * re_ref)
    return bracketed_root(lambda c: _reynolds_g(re_low, floor, c) / _reynolds_g(re_ref, floor, c) - target,
                          midpoint / 1000.0, midpoint)


@functools.lru_cache(maxsize=1)
def s4083() -> AirfoilModel:
    """The S4083 model fitted to the digitised UIUC data (at the reference Re, 2-D)."""
    data = load_s4083_data()
    alpha_pts = np.radians(np.asarray(data["lift"]["alpha_deg"], float))
    cl_pts = np.asarray(data["lift"]["cl"], float)
    cl_drag = np.asarray(data["drag"]["cl"], float)
    cd_pts = np.asarray(data["drag"]["cd"], float)
    re_ref = float(data["reference_reynolds"])
    cd_min = float(cd_pts.min())

    def model_from(x: np.ndarray, drag: tuple[float, ...] = (cd_min,)) -> AirfoilModel:
        return AirfoilModel(
            name="S4083", zero_lift_angle=float(x[0]), lift_slope=float(x[1]), max_lift=float(x[2]),
            stall_angle=float(x[3]), stall_width=float(x[4]), drag_polynomial=drag, flat_plate_cd0=cd_min,
            reference_reynolds=re_ref,
        )

    grid = np.radians(np.linspace(-6.0, 20.0, 521))

    def residual(x: np.ndarray) -> np.ndarray:
        cl_all, cd_all, _ = _numeric(model_from(x[:5], tuple(x[5:])), np.concatenate([alpha_pts, grid]), re_ref, 1e12)
        cl, cl_grid, cd_grid = cl_all[:alpha_pts.size], cl_all[alpha_pts.size:], cd_all[alpha_pts.size:]
        # each drag-polar point sits at the angle where the pre-stall branch of the model gives its Cl
        peak = int(np.argmax(cl_grid))
        alpha_drag = np.interp(np.minimum(cl_drag, cl_grid[peak]), cl_grid[: peak + 1], grid[: peak + 1])
        cd = np.interp(alpha_drag, grid, cd_grid)
        return np.concatenate([(cl - cl_pts) / 0.01, (cd - cd_pts) / 0.001])

    def fit() -> np.ndarray:
        from scipy.optimize import least_squares  # here: the fit runs once (then cached); the import takes a second

        drag0 = np.polynomial.polynomial.polyfit(cl_drag, cd_pts, 4)
        x0 = np.concatenate([[math.radians(-2.9), 6.2, 1.5, math.radians(15.0), math.radians(2.0)], drag0])
        lower = [math.radians(-6), 3.0, 1.0, math.radians(12), math.radians(1.0)] + [-np.inf] * 5
        upper = [0.0, 8.0, 2.0, math.radians(22), math.radians(6)] + [np.inf] * 5
        return least_squares(residual, x0, bounds=(lower, upper), x_scale="jac").x

    x = _cached_fit(fit, 10)
    floor = 0.7
    return replace(
        model_from(x[:5], tuple(float(v) for v in x[5:])),
        reynolds_floor=floor, reynolds_centre=_reynolds_centre(data, floor),
    )


S4083_FIT_VERSION = 1
"""The version of :func:`s4083`'s fit (its residual, start and bounds), part of the cached fit's key with the
polar's data and scipy's and numpy's versions: raise it whenever the fit changes."""


def _cached_fit(fit: Callable[[], np.ndarray], size: int) -> np.ndarray:
    """The S4083 fit's parameters: from the cache folder when a fit of the same data, code and scipy was
    saved there (JSON, exact floats), else fitted (seconds) and saved atomically."""
    import scipy

    from robur_opt.runtime import cache_folder
    from robur_opt.io import write_json

    key = hashlib.sha256((resources.files("robur_opt.data").joinpath("s4083.toml").read_text()
                          + f"fit v{S4083_FIT_VERSION}" + scipy.__version__ + np.__version__).encode()).hexdigest()[:20]
    path = cache_folder() / f"s4083_fit_{key}.json"
    try:
        values = np.array(json.loads(path.read_text())["x"], float)
        if values.shape == (size,) and np.all(np.isfinite(values)):
            return values
    except (OSError, ValueError, KeyError, TypeError):
        pass
    values = np.asarray(fit(), float)
    try:
        write_json(path, {"x": [float(v) for v in values], "what": "S4083 least-squares fit parameters"})
    except OSError:
        pass   # a read-only cache only costs the fit next time
    return values


def flat_plate(
    lift_slope: float, max_lift: float, stall_angle: float, stall_width: float, cd0: float, cd2: float,
    name: str = "flat plate",
) -> AirfoilModel:
    """A symmetric thin section (tail): zero-lift angle 0, ``Cd = cd0 + cd2 Cl_att^2``, no Re dependence."""
    return AirfoilModel(
        name=name, zero_lift_angle=0.0, lift_slope=lift_slope, max_lift=max_lift, stall_angle=stall_angle,
        stall_width=stall_width, drag_polynomial=(cd0, 0.0, cd2), flat_plate_cd0=cd0,
    )

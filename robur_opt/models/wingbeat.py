"""The sinusoidal wingbeat: the GA's 12-parameter genome and the joint motion it prescribes.

Genes (SI units, radians), in this order::

    wing_area_m2, aspect_ratio, frequency_Hz,
    dihedral_amplitude_rad, shoulder_incidence_amplitude_rad, wrist_sweep_amplitude_rad,
    wrist_incidence_amplitude_rad, shoulder_incidence_offset_rad, wrist_incidence_offset_rad,
    shoulder_incidence_phase_rad, wrist_sweep_phase_rad, wrist_incidence_phase_rad

Joint motion with ``w = 2 pi f``::

    dihedral(t)           = A_d sin(w t)
    shoulder_incidence(t) = O_s + A_s sin(w t + P_s)
    wrist_sweep(t)        = A_w (1 - cos(w t + P_w)) / 2        (folds backwards only: 0 <= sweep <= A_w)
    wrist_incidence(t)    = O_i + A_i sin(w t + P_i)

Bounds come from the ``[genome]`` table of the vehicle config.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError

GENE_NAMES = (
    "wing_area_m2",
    "aspect_ratio",
    "frequency_Hz",
    "dihedral_amplitude_rad",
    "shoulder_incidence_amplitude_rad",
    "wrist_sweep_amplitude_rad",
    "wrist_incidence_amplitude_rad",
    "shoulder_incidence_offset_rad",
    "wrist_incidence_offset_rad",
    "shoulder_incidence_phase_rad",
    "wrist_sweep_phase_rad",
    "wrist_incidence_phase_rad",
)
N_GENES = len(GENE_NAMES)


class GenomeError(UserInputError):
    """A gene is missing, unknown or outside its bounds."""


def gene_bounds(config: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the genes, in :data:`GENE_NAMES` order."""
    table = config["genome"]
    missing = [name for name in GENE_NAMES if name not in table]
    if missing:
        raise GenomeError(f"vehicle config [genome] lacks bounds for {', '.join(missing)}")
    lower = np.array([float(table[name][0]) for name in GENE_NAMES])
    upper = np.array([float(table[name][1]) for name in GENE_NAMES])
    return lower, upper


def genes_from_mapping(values: Mapping[str, float], config: Mapping[str, Any], check_bounds: bool = True) -> np.ndarray:
    """Gene vector from a ``{name: value}`` mapping, checked against the config bounds."""
    unknown = sorted(set(values) - set(GENE_NAMES))
    if unknown:
        raise GenomeError(f"unknown gene(s) {', '.join(unknown)}; genes are {', '.join(GENE_NAMES)}")
    missing = [name for name in GENE_NAMES if name not in values]
    if missing:
        raise GenomeError(f"missing gene(s) {', '.join(missing)}")
    genes = np.array([float(values[name]) for name in GENE_NAMES])
    if check_bounds:
        check_genes(genes, config)
    return genes


def check_genes(genes: np.ndarray, config: Mapping[str, Any]) -> None:
    """Raise :class:`GenomeError` naming the first gene outside its bounds."""
    lower, upper = gene_bounds(config)
    genes = np.asarray(genes, dtype=float)
    if genes.shape != (N_GENES,):
        raise GenomeError(f"a genome has {N_GENES} genes, got shape {genes.shape}")
    for name, value, low, high in zip(GENE_NAMES, genes, lower, upper):
        if not (math.isfinite(value) and low - 1e-12 <= value <= high + 1e-12):
            raise GenomeError(f"gene {name}={value:g} must lie in [{low:g}, {high:g}]")


def genes_as_dict(genes: np.ndarray) -> dict[str, float]:
    """``{name: value}`` of a gene vector."""
    return {name: float(value) for name, value in zip(GENE_NAMES, np.asarray(genes, float))}


def default_genes(config: Mapping[str, Any]) -> np.ndarray:
    """A reasonable starting wingbeat for the defaults: 0.2 m^2, AR 7, 4 Hz, 40 deg flapping, small twist."""
    values = {
        "wing_area_m2": 0.2, "aspect_ratio": 7.0, "frequency_Hz": 4.0,
        "dihedral_amplitude_rad": math.radians(40.0), "shoulder_incidence_amplitude_rad": math.radians(5.0),
        "wrist_sweep_amplitude_rad": math.radians(20.0), "wrist_incidence_amplitude_rad": math.radians(10.0),
        "shoulder_incidence_offset_rad": math.radians(6.0), "wrist_incidence_offset_rad": math.radians(0.0),
        "shoulder_incidence_phase_rad": math.pi / 2, "wrist_sweep_phase_rad": 0.0,
        "wrist_incidence_phase_rad": math.pi / 2,
    }
    return genes_from_mapping(values, config, check_bounds=False)


HARMONIC_NAMES = ("dihedral_amplitude_rad", "shoulder_incidence_sin_rad", "shoulder_incidence_cos_rad",
                  "wrist_sweep_amplitude_rad", "wrist_sweep_phase_rad", "wrist_incidence_sin_rad",
                  "wrist_incidence_cos_rad", "shoulder_incidence_offset_rad", "wrist_incidence_offset_rad")
"""The nine motion genes in harmonic form (what the best-sinusoid NLP varies): each incidence's
``A sin(w t + P)`` as ``c sin(w t) + s cos(w t)`` with ``c = A cos P`` (``*_sin_rad``, the sine's coefficient)
and ``s = A sin P`` (``*_cos_rad``).  Zero amplitude is then an ordinary point, not a corner where the phase
has no gradient and an optimiser stays trapped."""
SHOULDER_INCIDENCE_HARMONIC = slice(1, 3)   # (c, s) of the shoulder incidence in HARMONIC_NAMES
WRIST_INCIDENCE_HARMONIC = slice(5, 7)      # (c, s) of the wrist incidence


def stroke_top_time(period_s: Any) -> Any:
    """Where the OCP's time origin lies on a gene sinusoid [s]: a quarter period in, at the top of the stroke
    (the dihedral ``A sin(w t)`` peaks there, its rate vanishes: the OCP's phase condition).  ``t_OCP + this``
    is the sinusoid's time; numpy or CasADi."""
    return period_s / 4.0


def harmonic_motion(t: Any, frequency_Hz: Any, harmonic: Any) -> tuple[Any, Any, Any]:
    """Joint angles, rates and accelerations (each 4x1, CasADi) at time ``t`` [s] of the wingbeat given by its
    frequency and its :data:`HARMONIC_NAMES` values."""
    w = 2.0 * math.pi * frequency_Hz
    a_d, c_s, s_s, a_w, p_w, c_i, s_i, o_s, o_i = (harmonic[k] for k in range(9))
    sin_t, cos_t, phase_w = ca.sin(w * t), ca.cos(w * t), w * t + p_w
    angles = ca.vertcat(a_d * sin_t, o_s + c_s * sin_t + s_s * cos_t, a_w * (1 - ca.cos(phase_w)) / 2,
                        o_i + c_i * sin_t + s_i * cos_t)
    rates = w * ca.vertcat(a_d * cos_t, c_s * cos_t - s_s * sin_t, a_w * ca.sin(phase_w) / 2, c_i * cos_t - s_i * sin_t)
    accelerations = w**2 * ca.vertcat(-a_d * sin_t, -(c_s * sin_t + s_s * cos_t), a_w * ca.cos(phase_w) / 2,
                                      -(c_i * sin_t + s_i * cos_t))
    return angles, rates, accelerations


def harmonic_from_genes(genes: np.ndarray) -> np.ndarray:
    """The :data:`HARMONIC_NAMES` values of a gene vector."""
    a_s, a_i, p_s, p_i = genes[4], genes[6], genes[9], genes[11]
    return np.array([genes[3], a_s * np.cos(p_s), a_s * np.sin(p_s), genes[5], genes[10], a_i * np.cos(p_i),
                     a_i * np.sin(p_i), genes[7], genes[8]], float)


def genes_from_harmonic(morphology: np.ndarray, frequency_Hz: float, harmonic: np.ndarray) -> np.ndarray:
    """The 12 genes of a wingbeat given in harmonic form (amplitude = hypot, phase = atan2 in [-pi, pi])."""
    a_d, c_s, s_s, a_w, p_w, c_i, s_i, o_s, o_i = (float(v) for v in harmonic)
    return np.array([*morphology, frequency_Hz, a_d, math.hypot(c_s, s_s), a_w, math.hypot(c_i, s_i), o_s, o_i,
                     math.atan2(s_s, c_s), p_w, math.atan2(s_i, c_i)], float)


def harmonic_bounds(gene_lower: np.ndarray, gene_upper: np.ndarray, folding: bool = True
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Box bounds of the :data:`HARMONIC_NAMES` values from the genes' bounds, and the largest amplitude of
    each incidence (shoulder, wrist): ``hypot(c, s)`` must stay within it (a constraint beside the box, which
    alone would allow sqrt(2) times the amplitude).  ``folding=False`` pins the wrist sweep at zero.  The
    phase genes must span the whole circle (they do: [-pi, pi])."""
    radius = np.array([gene_upper[4], gene_upper[6]], float)
    lower = np.array([gene_lower[3], -radius[0], -radius[0], gene_lower[5], gene_lower[10], -radius[1], -radius[1],
                      gene_lower[7], gene_lower[8]], float)
    upper = np.array([gene_upper[3], radius[0], radius[0], gene_upper[5], gene_upper[10], radius[1], radius[1],
                      gene_upper[7], gene_upper[8]], float)
    if not folding:
        lower[[3, 4]] = upper[[3, 4]] = 0.0
    return lower, upper, radius


def joint_motion(t: Any, genes: Any) -> tuple[Any, Any, Any]:
    """Joint angles, rates and accelerations (each 4x1, CasADi) at time ``t`` [s] for a gene vector: the
    motion of the module docstring in amplitude-and-phase form, as the simulator and the GA have always
    evaluated it (the harmonic form gives the same motion to rounding, tested, but a GA run is chaotic in
    its rounding: this form keeps the GA's and the demo's answers as they were)."""
    w = 2.0 * math.pi * genes[2]
    a_d, a_s, a_w, a_i = genes[3], genes[4], genes[5], genes[6]
    o_s, o_i = genes[7], genes[8]
    p_s, p_w, p_i = genes[9], genes[10], genes[11]
    phase_d, phase_s, phase_w, phase_i = w * t, w * t + p_s, w * t + p_w, w * t + p_i
    angles = ca.vertcat(a_d * ca.sin(phase_d), o_s + a_s * ca.sin(phase_s),
                        a_w * (1 - ca.cos(phase_w)) / 2, o_i + a_i * ca.sin(phase_i))
    rates = w * ca.vertcat(a_d * ca.cos(phase_d), a_s * ca.cos(phase_s), a_w * ca.sin(phase_w) / 2,
                           a_i * ca.cos(phase_i))
    accelerations = w**2 * ca.vertcat(-a_d * ca.sin(phase_d), -a_s * ca.sin(phase_s), a_w * ca.cos(phase_w) / 2,
                                      -a_i * ca.sin(phase_i))
    return angles, rates, accelerations


@functools.lru_cache(maxsize=1)
def joint_motion_function() -> ca.Function:
    """CasADi Function ``(t, genes) -> (q, qdot, qddot)`` of :func:`joint_motion`."""
    t, genes = ca.SX.sym("t"), ca.SX.sym("genes", N_GENES)
    return ca.Function("joint_motion", [t, genes], list(joint_motion(t, genes)), ["t", "genes"], ["q", "qdot", "qddot"])


def sample_joint_motion(t: np.ndarray, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles, rates and accelerations at times ``t`` (arrays 4 x n)."""
    t = np.asarray(t, dtype=float).reshape(1, -1)
    return tuple(np.asarray(v) for v in joint_motion_function()(t, np.asarray(genes, float)))

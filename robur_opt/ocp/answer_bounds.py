"""Which of its bounds a periodic answer sits on, and which setting widens each: the sentences a user reads
beside an answer (the demo prints them; ``solution.json`` keeps them as ``at_bounds``).

An answer on a bound is the bound's answer, not the physics': the wing at its smallest area, the flapping at
its lowest frequency, a joint at its range.  Each bound here comes from the vehicle file
(``robur_opt/data/vehicle.toml``), so each sentence names its section and key, and the ``--set`` that
widens it on ``robur-opt solve`` and ``robur-opt demo``.  The mechanism's own limits (gear ratios, motor,
linkage) are :func:`robur_opt.ocp.mechanism_report.binding_limits`' and :func:`what_widens`'.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from robur_opt.config_schema import VEHICLE_SCHEMA
from robur_opt.models.wingbeat import GENE_NAMES
from robur_opt.ocp.modes.base import JOINT_RANGE_KEYS

if TYPE_CHECKING:
    from robur_opt.ocp.solution import OCPSolution

RELATIVE_GAP = 1e-3
"""A value within this fraction of its range's width (or of the bound itself, for the wing and the
frequency) of a bound is on it (IPOPT ends within its tolerance of an active bound, never on it)."""
JOINT_LABELS = ("dihedral", "shoulder incidence", "wrist sweep", "wrist incidence")


def _sentence(label: str, side: str, bound: float, unit: str, key: str, low: float, high: float) -> str:
    """``"<label> at its <side> bound <bound> <unit>: vehicle.toml [section] key bounds it; --set ... widens
    it"``; the suggested range is the bound moved outwards by half the range's width (a place to start),
    within what the file's schema allows (:data:`robur_opt.config_schema.VEHICLE_SCHEMA`), rounded inwards to
    four decimals.  A bound already at the schema's limit is said to be that limit."""
    section, name = key.split(".")
    allowed = VEHICLE_SCHEMA[section][name]
    width = high - low
    if side == "lower":
        new_low, new_high = math.ceil(max(low - width / 2, allowed.low) * 1e4) / 1e4, high
        room = new_low < low
    else:
        new_low, new_high = low, math.floor(min(high + width / 2, allowed.high) * 1e4) / 1e4
        room = new_high > high
    where = f"{label} at its {side} bound {bound:.4g}{' ' + unit if unit else ''}: vehicle.toml [{section}] {name}"
    if not room:
        return f"{where} bounds it, at the limit the vehicle file allows ({allowed.describe()})"
    return f"{where} bounds it; --set {key}=[{new_low:.4f},{new_high:.4f}] widens it"


def _on(value: float, bound: float, width: float) -> bool:
    return abs(value - bound) <= RELATIVE_GAP * max(width, abs(bound))


def answer_bounds(solution: OCPSolution) -> list[str]:
    """The bounds ``solution`` sits on, one sentence each: the wing's area and aspect ratio (when they were
    free), the frequency, each joint's range (at its extreme over the beat) and, for a sinusoid, its
    amplitudes.  Angles in degrees (the sentences are for a user); the ``--set`` values in the file's own
    units (radians)."""
    config, settings = solution.mode.config, solution.mode.settings
    sentences: list[str] = []

    def check(label: str, key: str, lowest: float, highest: float, unit: str = "", degrees: bool = False,
              sides: tuple[str, ...] = ("lower", "upper")) -> None:
        """A sentence for each of ``sides`` of the range at ``key`` that ``lowest``/``highest`` reach."""
        section, name = key.split(".")
        low, high = (float(b) for b in config[section][name])
        for side, value, bound in (("lower", lowest, low), ("upper", highest, high)):
            if high > low and side in sides and _on(value, bound, high - low):
                sentences.append(_sentence(label, side, math.degrees(bound) if degrees else bound,
                                           "deg" if degrees else unit, key, low, high))

    if settings.free_morphology:
        area, aspect_ratio = (float(v) for v in solution.morphology)
        check("wing area", "genome.wing_area_m2", area, area, "m^2")
        check("aspect ratio", "genome.aspect_ratio", aspect_ratio, aspect_ratio)
    check("flapping frequency", "ocp.frequency_range_Hz", solution.frequency_hz, solution.frequency_hz, "Hz")
    q = np.asarray(solution.dense["q"])
    for k, (label, key) in enumerate(zip(JOINT_LABELS, JOINT_RANGE_KEYS)):
        # the wrist unfolded (sweep 0, its lower bound) is where it rests, not a bound that holds it
        check(f"{label} range", f"ocp.{key}", float(q[:, k].min()), float(q[:, k].max()), degrees=True,
              sides=("upper",) if label == "wrist sweep" else ("lower", "upper"))
    genes = solution.sinusoid_genes
    if genes is not None:
        for name in ("dihedral_amplitude_rad", "shoulder_incidence_amplitude_rad", "wrist_sweep_amplitude_rad",
                     "wrist_incidence_amplitude_rad"):
            value = float(genes[GENE_NAMES.index(name)])
            check(name.removesuffix("_rad").replace("_", " "), f"genome.{name}", value, value, degrees=True,
                  sides=("upper",))
    return sentences

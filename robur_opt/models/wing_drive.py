"""The wing drive: two elementary parallel mechanisms and the bevel gears at the wing root.

The front mechanism's flapping angle is the dihedral of both wings (the belt makes the mechanism
symmetric); the rear mechanism, through bevel gears, gives the shoulder incidence::

    dihedral           = theta_front
    shoulder_incidence = k_g (theta_rear - theta_front)       (k_g: bevel ratio, assumed 1 by default)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.config_schema import MECHANISM_SCHEMA, check, parse_toml, read_text
from robur_opt.errors import UserInputError
from robur_opt.models.linkage import ParallelLinkage

DEFAULT_MECHANISM_CONFIG = "mechanism.toml"


def load_mechanism_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read the mechanism TOML (the embedded default when ``path`` is None), checked against
    :data:`robur_opt.config_schema.MECHANISM_SCHEMA`."""
    if path is None:
        text = resources.files("robur_opt.data").joinpath(DEFAULT_MECHANISM_CONFIG).read_text()
        source = f"embedded {DEFAULT_MECHANISM_CONFIG}"
    else:
        text, source = read_text(path, "mechanism file"), str(path)
    return check(parse_toml(text, source), MECHANISM_SCHEMA, source)


@dataclass(frozen=True)
class WingDrive:
    """Front (dihedral) and rear (shoulder incidence) mechanisms with the bevel ratio ``k_g``."""

    front: ParallelLinkage
    rear: ParallelLinkage
    bevel_ratio: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bevel_ratio) and self.bevel_ratio != 0):
            raise UserInputError(f"bevel_ratio={self.bevel_ratio!r} must be finite and non-zero")

    @classmethod
    def from_config(cls, config: dict[str, Any] | None = None) -> "WingDrive":
        """Build from a mechanism config dictionary (the embedded default if None)."""
        config = load_mechanism_config() if config is None else config
        front = ParallelLinkage(a=config["front"]["a_m"], b=config["front"]["b_m"], L=config["front"]["L_m"])
        rear = ParallelLinkage(a=config["rear"]["a_m"], b=config["rear"]["b_m"], L=config["rear"]["L_m"])
        return cls(front=front, rear=rear, bevel_ratio=float(config["bevel"]["ratio"]))

    @property
    def lengths(self) -> np.ndarray:
        """The linkage lengths ``(a, b, L)`` of the front then the rear mechanism [m] (6)."""
        return np.array([getattr(link, k) for link in (self.front, self.rear) for k in ("a", "b", "L")], float)

    def with_lengths(self, lengths: Any) -> "WingDrive":
        """The same drive (bevel ratio) with the linkage lengths ``lengths`` (6, as :attr:`lengths`) [m]."""
        values = np.asarray(lengths, float)
        return WingDrive(ParallelLinkage(*values[:3]), ParallelLinkage(*values[3:]), self.bevel_ratio)

    def mechanism_angles(self, dihedral: Any, shoulder_incidence: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(theta_front, theta_rear)`` [rad] producing the given dihedral and shoulder incidence [rad]."""
        dihedral = np.asarray(dihedral, dtype=float)
        return dihedral, dihedral + np.asarray(shoulder_incidence, dtype=float) / self.bevel_ratio

    def wing_angles(self, theta_front: Any, theta_rear: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(dihedral, shoulder_incidence)`` [rad] from the two mechanisms' flapping angles [rad]."""
        theta_front = np.asarray(theta_front, dtype=float)
        return theta_front, self.bevel_ratio * (np.asarray(theta_rear, dtype=float) - theta_front)

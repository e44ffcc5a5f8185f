"""What a study runs: its speeds, runs and folding settings, the stages, and each stage's budget.

Stages, in order (each starts from the one before):

* ``ga``: the epsilon-MOGA over the sinusoidal wingbeat (energy-corrected power, see
  :mod:`robur_opt.ga.objectives`); its answer is the lowest-power archive member within
  ``horizontality_tolerance_m`` of level flight.  It hands on up to ``polish_members`` candidates: the
  lowest-power members within the tolerance or, when none is within it, the most level members.
* ``sinusoid`` (``--stages ... polish``): every candidate polished by the best-sinusoid NLP (the periodic OCP's
  sinusoidal-joints mode: periodic, level, exact, same constraints), the best verified kept.
* ``ocp``: the free-joint periodic OCP from each of the ``ocp_starts`` best distinct verified polished
  sinusoids, the best verified kept.
* ``mechanism``: the mechanism and motors in the loop (every crank-mode combination) from the OCP answer,
  at ``mechanism_intervals``; its power is electrical.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from robur_opt.arguments import ga_budget, real_number, whole_number
from robur_opt.runtime import COMPILE_POLICIES
from robur_opt.config_schema import OCP_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.io import speed_label
from robur_opt.models.vehicle import config_fingerprint

STAGES = ("ga", "sinusoid", "ocp", "mechanism")
STAGE_ALIASES = {"ga": "ga", "polish": "sinusoid", "sinusoid": "sinusoid", "ocp": "ocp", "mechanism": "mechanism"}


def parse_stages(text: str) -> tuple[str, ...]:
    """``"ga,polish,ocp"`` -> ``("ga", "sinusoid", "ocp")``: a prefix of the stage order, named one by one."""
    names = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [name for name in names if name not in STAGE_ALIASES]
    if unknown or not names:
        raise UserInputError(f"--stages {text!r}: each stage must be one of ga, polish, ocp, mechanism")
    stages = tuple(STAGE_ALIASES[name] for name in names)
    if stages != STAGES[:len(stages)]:
        raise UserInputError(f"--stages {text!r}: stages build on each other; give a prefix of ga,polish,ocp,mechanism")
    return stages


@dataclass(frozen=True)
class StudyTask:
    """One run of the study: a speed, a run index (the GA's random seed) and a folding setting."""

    speed_m_s: float
    run: int
    folding: bool

    @property
    def name(self) -> str:
        return f"v{speed_label(self.speed_m_s)}_run{self.run}_{'folding' if self.folding else 'nofolding'}"


@dataclass(frozen=True)
class StudySettings:
    """A study's grid, stages and budgets (SI units).

    Attributes
    ----------
    speeds_m_s, runs, folding_settings: the grid (runs use the GA seeds 0 .. runs - 1).
    stages: a prefix of :data:`STAGES`.
    population, generations, epsilon: the GA's budget and archive boxes (horizontality m, power W/kg).
    horizontality_tolerance_m: how far from level a GA member may be to count as the GA's answer.
    polish_members: GA members polished per run (K).  ocp_starts: polished sinusoids the OCP starts from.
    intervals: collocation intervals of the sinusoid and OCP stages; mechanism_intervals: of the mechanism.
    free_morphology: the sinusoid and OCP stages optimise the wing area and aspect ratio too (within the
        genome's bounds); False keeps the GA member's.
    config_path, overrides: the vehicle config and its ``section.key`` overrides.
    mechanism_check: the GA's linkage-reach constraint.  compile: the OCP's compile policy.
    """

    speeds_m_s: tuple[float, ...]
    runs: int = 4
    folding_settings: tuple[bool, ...] = (True,)
    stages: tuple[str, ...] = ("ga", "sinusoid", "ocp")
    population: int = 40
    generations: int = 25
    epsilon: tuple[float, float] = (0.05, 0.5)
    horizontality_tolerance_m: float = 1.0
    polish_members: int = 3
    ocp_starts: int = 2
    intervals: int = 25
    mechanism_intervals: int = 12
    free_morphology: bool = True
    config_path: str | None = None
    overrides: tuple[tuple[str, Any], ...] = field(default=())
    mechanism_check: bool = False
    compile: str = "auto"

    def __post_init__(self) -> None:
        """Every field checked against what the stages accept (the API as strict as ``robur-opt study``)."""
        if not isinstance(self.speeds_m_s, (tuple, list)) or not self.speeds_m_s:
            raise UserInputError(f"speeds_m_s={self.speeds_m_s!r} must be a non-empty tuple of speeds [m/s]")
        for speed in self.speeds_m_s:
            real_number(speed, *OCP_SPEED_RANGE_M_S, "speeds_m_s", "m/s")
        if len(set(map(float, self.speeds_m_s))) != len(self.speeds_m_s):
            raise UserInputError(f"speeds_m_s={self.speeds_m_s!r} lists a speed more than once")
        whole_number(self.runs, 1, 1000, "runs")
        if not self.folding_settings or not all(isinstance(f, bool) for f in self.folding_settings) \
                or len(set(self.folding_settings)) != len(self.folding_settings):
            raise UserInputError(f"folding_settings={self.folding_settings!r} must be (True,), (False,) or "
                                 "(True, False)")
        if tuple(self.stages) != STAGES[:len(self.stages)] or not self.stages:
            raise UserInputError(f"stages={self.stages!r} must be a prefix of {STAGES}")
        ga_budget(self.population, self.generations, self.epsilon)
        real_number(self.horizontality_tolerance_m, 1e-6, 1e3, "horizontality_tolerance_m", "m")
        whole_number(self.polish_members, 1, 50, "polish_members")
        whole_number(self.ocp_starts, 1, 20, "ocp_starts")
        whole_number(self.intervals, 4, 400, "intervals")
        whole_number(self.mechanism_intervals, 4, 400, "mechanism_intervals")
        if self.compile not in COMPILE_POLICIES:
            raise UserInputError(f"compile={self.compile!r} must be one of {', '.join(COMPILE_POLICIES)}")

    def tasks(self) -> list[StudyTask]:
        return [StudyTask(float(speed), run, folding) for folding in self.folding_settings
                for speed in self.speeds_m_s for run in range(self.runs)]

    def identity(self, stage: str) -> dict[str, Any]:
        """What a finished stage's file must share with this study to be reused on resume: the settings
        of that stage and of every stage before it."""
        ident: dict[str, Any] = {"config_sha256": config_fingerprint(self.config_path), "overrides": [list(o) for o in self.overrides],
                                 "ga": {"population": self.population, "generations": self.generations,
                                        "epsilon": list(self.epsilon), "mechanism_check": self.mechanism_check}}
        if stage in ("sinusoid", "ocp", "mechanism"):
            ident["sinusoid"] = {"tolerance_m": self.horizontality_tolerance_m, "members": self.polish_members,
                                 "intervals": self.intervals, "free_morphology": self.free_morphology}
        if stage in ("ocp", "mechanism"):
            ident["ocp"] = {"starts": self.ocp_starts}
        if stage == "mechanism":
            ident["mechanism"] = {"intervals": self.mechanism_intervals}
        return ident

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


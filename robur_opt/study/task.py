"""One run of a study, stage by stage, resumable: each finished stage is a file ``<stage>.json`` in the run's
folder (written atomically), reused on a later call when it was made with the same settings; a killed run
loses at most the stage it was in (the GA's own checkpoint keeps even that)."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from robur_opt.errors import UserInputError
from robur_opt.io import first_difference, read_json, to_jsonable, write_json
from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.study.settings import StudySettings, StudyTask
from robur_opt.study.stages import ga_stage, mechanism_stage, ocp_stage, polish_stage

LOG = logging.getLogger(__name__)


def study_model(settings: StudySettings) -> FlightModel:
    """The flight model of the study's config (the embedded default built once per process)."""
    if settings.config_path is None and not settings.overrides:
        return default_flight_model()
    return FlightModel(load_vehicle_config(settings.config_path, dict(settings.overrides)))


def _load_stage(path: Path, identity: dict[str, Any]) -> dict[str, Any] | None:
    if not path.exists():
        return None
    data = read_json(path, "study resume")
    if not isinstance(data, dict) or "identity" not in data or "answer" not in data:
        raise UserInputError(f"{path}: not a study stage file (remove it to recompute the stage)")
    difference = first_difference(to_jsonable(identity), data["identity"])
    if difference:
        raise UserInputError(f"{path}: made by a study with other settings ({difference}); use another --out")
    return data["answer"]


def run_task(task: StudyTask, settings: StudySettings, folder: str | Path, threads: int = 1,
             quiet: bool = True) -> list[dict[str, Any]]:
    """Run (or resume) the stages of ``task`` in ``folder``; returns the stages' answers in order, each with
    its ``wall_time_s`` (of the call that computed it)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model = study_model(settings)
    ipopt = IpoptSettings(compile=settings.compile)
    log = (lambda line: None) if quiet else (lambda line: print(f"[{task.name}] {line}"))
    answers: list[dict[str, Any]] = []
    free_joint = None
    for stage in settings.stages:
        identity = {"task": {"speed_m_s": task.speed_m_s, "run": task.run, "folding": task.folding},
                    **settings.identity(stage)}
        path = folder / f"{stage}.json"
        answer = _load_stage(path, identity)
        if answer is None:
            started = time.perf_counter()
            if stage == "ga":
                answer = ga_stage(task, settings, folder / "ga", threads, log)
            elif stage == "sinusoid":
                answer = polish_stage(task, settings, model, answers[-1], ipopt)
            elif stage == "ocp":
                answer, free_joint = ocp_stage(task, settings, model, answers[-1], ipopt)
            else:
                answer = mechanism_stage(task, settings, model, answers[-1], free_joint, ipopt)
            answer["wall_time_s"] = time.perf_counter() - started
            write_json(path, {"identity": identity, "answer": to_jsonable(answer)})
            answer = read_json(path, "study stage")["answer"]   # what a resumed run reads, exactly
        answers.append(answer)
    return answers


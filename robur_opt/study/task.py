"""One run of a study, stage by stage, resumable: each finished stage is a file ``<stage>.json`` in the run's
folder (written atomically), reused on a later call when it was made with the same settings; a killed run
loses at most the stage it was in (the GA's own checkpoint keeps even that)."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from robur_opt.errors import UserInputError
from robur_opt.io import first_difference, json_digest, read_json, to_jsonable, write_json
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


def _load_stage(path: Path, identity: dict[str, Any], stage: str) -> dict[str, Any] | None:
    if not path.exists():
        return None
    data = read_json(path, "study resume")
    if not isinstance(data, dict) or "identity" not in data or "answer" not in data:
        raise UserInputError(f"{path}: not a study stage file (remove it to recompute the stage)")
    difference = first_difference(to_jsonable(identity), data["identity"])
    if difference:
        raise UserInputError(f"{path}: made by a study with other settings ({difference}); use another --out")
    answer = data["answer"]
    recorded = data.get(ANSWER_DIGEST_KEY)
    if recorded is not None and recorded != json_digest(answer):
        raise UserInputError(f"{path}: its answer does not match the digest written with it (edited or damaged); "
                             "remove the file to compute the stage again")
    _check_answer(path, answer, stage)
    return answer


ANSWER_DIGEST_KEY = "answer_sha256"
"""A stage file's key holding the digest of its answer (:func:`robur_opt.io.json_digest`), checked on resume."""


def _check_answer(path: Path, answer: Any, stage: str) -> None:
    """What every later stage and the tables read from an answer (a file written before the digests were,
    or one whose digest was recomputed by hand, still gets these checks): one line naming the key."""
    def refuse(key: str, allowed: str) -> None:
        raise UserInputError(f"{path}: key {'.'.join(('answer', key) if key else ('answer',))} must be {allowed} "
                             "(remove the file to compute the stage again)")
    if not isinstance(answer, dict):
        refuse("", "a JSON object")
    if answer.get("stage") != stage:
        refuse("stage", repr(stage))
    for key in ("found", "verified"):
        if not isinstance(answer.get(key), bool):
            refuse(key, "true or false")
    power = answer.get("specific_power_W_per_kg", "missing")
    if power is not None and (isinstance(power, bool) or not isinstance(power, (int, float))):
        refuse("specific_power_W_per_kg", "a number, or null when nothing was found")


def run_task(task: StudyTask, settings: StudySettings, folder: str | Path, threads: int = 1,
             quiet: bool = True) -> list[dict[str, Any]]:
    """Run (or resume) the stages of ``task`` in ``folder``; returns the stages' answers in order, each with
    its ``wall_time_s`` (of the call that computed it)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    models: list[FlightModel] = []   # built once a stage needs it (a resume of finished stages does not)

    def model() -> FlightModel:
        if not models:
            models.append(study_model(settings))
        return models[0]
    ipopt = IpoptSettings(compile=settings.compile)
    log = (lambda line: None) if quiet else (lambda line: print(f"[{task.name}] {line}"))
    answers: list[dict[str, Any]] = []
    free_joint = None
    for stage in settings.stages:
        identity = {"task": {"speed_m_s": task.speed_m_s, "run": task.run, "folding": task.folding},
                    **settings.identity(stage)}
        path = folder / f"{stage}.json"
        answer = _load_stage(path, identity, stage)
        if answer is None:
            started = time.perf_counter()
            if stage == "ga":
                answer = ga_stage(task, settings, folder / "ga", threads, log)
            elif stage == "sinusoid":
                answer = polish_stage(task, settings, model(), answers[-1], ipopt)
            elif stage == "ocp":
                answer, free_joint = ocp_stage(task, settings, model(), answers[-1], ipopt)
            else:
                answer = mechanism_stage(task, settings, model(), answers[-1], free_joint, ipopt)
            answer["wall_time_s"] = time.perf_counter() - started
            answer = to_jsonable(answer)
            write_json(path, {"identity": identity, "answer": answer, ANSWER_DIGEST_KEY: json_digest(answer)})
            answer = read_json(path, "study stage")["answer"]   # what a resumed run reads, exactly
        answers.append(answer)
    return answers


"""robur-opt: wingbeat design for a bird-sized flapping-wing UAV.

The chain as library calls (:mod:`robur_opt.pipeline`)::

    import robur_opt as ro
    run = ro.evolve(speed_m_s=10.0, population=16, generations=4, seed=1)
    seed = run.seed("min-power")
    solution = ro.solve(seed, intervals=25)
    solution.sample(200)
    study = ro.run_study(ro.StudySettings(speeds_m_s=(8, 12), runs=2), "out/study")   # GA -> sinusoid -> OCP

The names are loaded on first use, so importing one submodule (a pool worker does) does not import them all.
"""

from __future__ import annotations

from typing import Any

_PUBLIC = {"evolve": "robur_opt.pipeline", "solve": "robur_opt.pipeline", "GARun": "robur_opt.pipeline",
           "SolveFailed": "robur_opt.pipeline", "SetpointsRefused": "robur_opt.setpoints",
           "run_study": "robur_opt.study.runner", "StudySettings": "robur_opt.study.settings",
           "read_solve_set": "robur_opt.ocp.solve_files", "UserInputError": "robur_opt.errors",
           "floquet_stability": "robur_opt.ocp.stability",
           "parameter_sensitivities": "robur_opt.ocp.sensitivity",
           "beat_to_beat_stability": "robur_opt.control.beat_to_beat",
           "BeatToBeatSettings": "robur_opt.control.beat_to_beat",
           "ptera_check": "robur_opt.simulation.ptera_comparison"}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'robur_opt' has no attribute {name!r}")

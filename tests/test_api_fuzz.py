"""Fuzzing the Python API and the environment as ``test_cli_fuzz`` fuzzes the command line: whatever the
values, a call returns or raises one of the documented exceptions (:class:`~robur_opt.errors.UserInputError`
naming the argument, :class:`~robur_opt.setpoints.SetpointsRefused`, :class:`~robur_opt.pipeline.SolveFailed`),
never another exception, and writes nothing when it refuses.

Hypothesis is derandomised (the same examples on every run); the examples are few where a valid draw runs a
solve or a GA.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import robur_opt as ro
from robur_opt.runtime import settings as runtime_settings
from robur_opt.errors import EXIT_CODES, EXIT_INTERNAL, UserInputError
from robur_opt.pipeline import SolveFailed
from robur_opt.setpoints import SetpointsRefused

DOCUMENTED = (UserInputError, SetpointsRefused, SolveFailed)
VALUES = [math.nan, math.inf, -math.inf, -1, 0, 1, 2, 2.5, 4, 10, 10.0, 200.0, 10**9, 1e-9, True, None, "", "abc",
          "10", [1, 2], (0.05, 0.5), np.int64(3), np.float64(8.0)]
value = st.sampled_from(VALUES)
FAST = settings(max_examples=25, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
COSTLY = settings(FAST, max_examples=6)


def call(function, *args, **kwargs):
    """``function(...)``, or None when it refused as documented."""
    try:
        return function(*args, **kwargs)
    except DOCUMENTED:
        return None


@pytest.fixture(scope="module")
def answer():
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.seed import default_seed

    seed = default_seed(default_flight_model(), 10.0)
    return ro.solve(seed, intervals=8, speed_m_s=10.0, wind_tunnel=True), seed


@FAST
@given(points=value)
def test_sample_takes_any_value(answer, points):
    sampled = call(answer[0].sample, points)
    if sampled is not None:
        assert len(sampled["t"]) == points and np.all(np.isfinite(sampled["q"]))


@FAST
@given(rate=value, periods=value, path=st.sampled_from(["m.csv", ".", "m.json", "", "sub/m.csv", 3]),
       motor=st.sampled_from([None, "missing.toml", 42]))
def test_export_takes_any_values(answer, tmp_path_factory, rate, periods, path, motor):
    folder = tmp_path_factory.mktemp("export")
    target = folder / path if isinstance(path, str) else path
    motor = str(folder / motor) if isinstance(motor, str) else motor
    written = call(answer[0].export, target, rate_Hz=rate, periods=periods, motor=motor, force=True)
    if written is None:
        assert not any(p.is_file() for p in folder.rglob("*"))
    else:
        assert written.exists() and written.with_suffix(".json").exists()


@COSTLY
@given(intervals=value, degree=value, speed=value)
@example(intervals=4, degree=3, speed=10.0)   # and one valid draw, solved
def test_solve_takes_any_values(answer, intervals, degree, speed):
    solution = call(ro.solve, answer[1], intervals=intervals, degree=degree, speed_m_s=speed, wind_tunnel=True,
                    ipopt=ro_ipopt())
    if solution is not None:
        assert solution.verified and solution.record["transcription"]["intervals"] == intervals


def ro_ipopt():
    from robur_opt.ocp.solver import IpoptSettings

    return IpoptSettings(max_iter=60)


@COSTLY
@given(speed=value, population=value, generations=value, seed=value, epsilon=value, executor=st.sampled_from(
    ["inprocess", "threads", 3]))
@example(speed=10.0, population=4, generations=0, seed=1, epsilon=(0.05, 0.5), executor="inprocess")
def test_evolve_and_seed_take_any_values(speed, population, generations, seed, epsilon, executor):
    population, generations = _at_most(population, 4), _at_most(generations, 1)   # a valid budget stays small
    run = call(ro.evolve, speed, population=population, generations=generations, seed=seed, epsilon=epsilon,
               executor=executor)
    if run is not None:
        for pick in ("min-power", "knee", 0, 2.5, -1, "abc", None):
            picked = call(run.seed, pick)
            assert picked is None or len(picked.genes) == 12


def _at_most(value, cap):
    """A whole number above ``cap`` as ``cap``; anything else as it is."""
    whole = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    return cap if whole and value > cap else value


@FAST
@given(speeds=st.sampled_from([(10,), (10, 10), (), (math.nan,), "10", (10, 10.000001)]), runs=value,
       stages=st.sampled_from([("ga",), ("ocp",), ("ga", "sinusoid"), ()]), intervals=value)
def test_study_settings_take_any_values(speeds, runs, stages, intervals):
    made = call(ro.StudySettings, speeds_m_s=speeds, runs=runs, stages=stages, intervals=intervals)
    if made is not None:
        assert len({task.name for task in made.tasks()}) == len(made.tasks())


ENVIRONMENT = ["ROBUR_OPT_CACHE", "ROBUR_OPT_NO_COMPILE", "ROBUR_OPT_THREADS", "ROBUR_OPT_WORKERS", "ROBUR_OPT_MAP",
               "ROBUR_OPT_POINT_LANES", "ROBUR_OPT_LANE_PROGRAMS", "ROBUR_OPT_CFLAGS", "ROBUR_OPT_OCP_CFLAGS"]
ENVIRONMENT_VALUES = ["", " ", "0", "1", "2", "999", "-1", "abc", "true", "OFF", "thread", "serial", "gpu", "1.5"]


@settings(FAST, max_examples=60)
@given(name=st.sampled_from(ENVIRONMENT), text=st.sampled_from(ENVIRONMENT_VALUES))
def test_every_environment_variable_is_parsed_strictly(name, text):
    with pytest.MonkeyPatch.context() as patch:   # one variable at a time: each example starts clean
        patch.setenv(name, text)
        try:
            runtime_settings.check_all()
        except UserInputError as error:
            assert name in str(error) and "\n" not in str(error)
        else:
            assert runtime_settings.cache_folder() != Path("")


@settings(COSTLY, max_examples=3)
@given(name=st.sampled_from(ENVIRONMENT), text=st.sampled_from(ENVIRONMENT_VALUES))
def test_a_command_under_any_environment_ends_documented(tmp_path_factory, name, text):
    folder = tmp_path_factory.mktemp("environment")
    if name == "ROBUR_OPT_CACHE" and text.strip():
        text = str(folder / text.strip())   # a cache of its own, not the working folder
    result = subprocess.run([sys.executable, "-m", "robur_opt.cli.main", "solve", "--speed", "10", "--wind-tunnel",
                             "--N", "4", "--max-iter", "3", "--compile", "never", "--out", str(folder / "out")],
                            capture_output=True, text=True, timeout=120, env={**os.environ, name: text},
                            cwd=folder)
    assert result.returncode in EXIT_CODES and result.returncode != EXIT_INTERNAL, result.stderr
    assert "Traceback" not in result.stderr
    assert not (folder / "collocation_interval").exists() and not list(folder.glob("*.so"))   # no cache in cwd


"""Independent solves side by side in forked processes give the answers they give one after the other.

Only a single-threaded process is forked (:mod:`robur_opt.runtime.forked_tasks`), and a test session may have
started threads (Dask's, in the study tests), so the side-by-side runs are checked in a fresh interpreter.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from robur_opt.errors import UserInputError
from robur_opt.runtime.forked_tasks import WORKERS_VARIABLE, forked_workers


def _in_a_fresh_interpreter(script: str) -> None:
    environment = {**os.environ, WORKERS_VARIABLE: "2"}   # two workers, on any number of cores
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          timeout=300, env=environment)
    assert done.returncode == 0, done.stderr[-3000:]


def test_solves_side_by_side_are_the_solves_one_after_the_other_bit_for_bit():
    _in_a_fresh_interpreter("""
        import numpy as np
        from robur_opt.runtime.forked_tasks import forked_workers
        from robur_opt.models.dynamics import default_flight_model
        from robur_opt.ocp.collocation import Collocation
        from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
        from robur_opt.ocp.run import NOT_YET_VERIFIED, verify_record
        from robur_opt.ocp.seed import default_seed
        from robur_opt.ocp.side_by_side import solve_side_by_side
        from robur_opt.ocp.solver import IpoptSettings

        model = default_flight_model()
        def problems():
            return [PeriodicFlightOCP(model, FlightOCPSettings(v), Collocation(6, 3, "radau"), default_seed(model, v))
                    for v in (10.0, 12.0)]
        assert forked_workers(2) == 2, "a fresh, single-threaded interpreter is forked"
        ipopt, ended = IpoptSettings(compile="never"), []
        apart = solve_side_by_side(problems(), ipopt, workers=1)
        together = solve_side_by_side(problems(), ipopt, on_done=lambda index, solution: ended.append(index))
        assert sorted(ended) == [0, 1]
        for one, other in zip(apart, together):
            assert one.record["converged"] and other.record["converged"]
            assert np.array_equal(one.result.w, other.result.w)            # the same iterates, not just close
            assert np.array_equal(one.result.lam_g, other.result.lam_g)
            assert one.record["iterations"] == other.record["iterations"]
            assert one.record["speed_m_s"] == other.record["speed_m_s"]
            for key in ("t", "q", "tau", "power_abs_W"):
                assert np.array_equal(one.dense[key], other.dense[key])
            # solved, not yet re-simulated; the caller verifies the one it keeps, with the same outcome
            assert other.record["verification"]["message"] == NOT_YET_VERIFIED
            assert verify_record(other)["verification"] == verify_record(one)["verification"]
    """)


def test_a_worker_that_dies_is_one_error_naming_the_way_out_not_a_result():
    _in_a_fresh_interpreter("""
        import os
        import pytest
        from robur_opt.runtime.forked_tasks import WORKERS_VARIABLE, WorkerDied, run_forked

        def task(index):
            if index == 1:
                os._exit(9)   # as a kill -9 or the out-of-memory killer would end it
            return index * index
        with pytest.raises(WorkerDied, match=WORKERS_VARIABLE):
            run_forked(task, 3)
        assert run_forked(lambda index: index * index, 3) == [0, 1, 4]   # a later fan-out works
    """)


def test_the_workers_setting_is_checked(monkeypatch):
    monkeypatch.setenv(WORKERS_VARIABLE, "two")
    with pytest.raises(UserInputError, match=WORKERS_VARIABLE):
        forked_workers(4)
    monkeypatch.setenv(WORKERS_VARIABLE, "1")
    assert forked_workers(4) == 1
    monkeypatch.setenv(WORKERS_VARIABLE, "8")
    assert forked_workers(3) <= 3     # never more processes than tasks

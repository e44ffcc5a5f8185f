"""A library compiled beside the caller (:func:`robur_opt.runtime.codegen.compile_beside`): compiled once, on a
thread, into the same cache entry the later request finds; a compiler failure there is not retried, and an
unwritable cache is one warning, not a traceback; a process about to fork waits for the thread; a solve
starts the verification's right-hand side this way.
Each case has its own empty cache."""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime import codegen, compiled_call, compiler, forked_tasks

pytestmark = pytest.mark.skipif(not codegen.compilation_enabled(), reason="no C compiler")


def _probe(name: str) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.sqrt(x[2] ** 2 + 1), x[0] * x[2])])


@pytest.fixture
def builds(monkeypatch, tmp_path):
    """An empty cache, and the list of the libraries ``build_library`` was asked for, with the thread that
    asked."""
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path / "cache"))
    calls: list[tuple[str, str]] = []
    real = compiler.build_library

    def counted(sources, library, flags, label, libraries=()):
        calls.append((library.name, threading.current_thread().name))
        return real(sources, library, flags, label, libraries)

    monkeypatch.setattr(compiler, "build_library", counted)
    return calls


def test_compiled_once_on_a_thread_and_found_by_the_later_call(builds):
    function = _probe("beside_probe")
    assert codegen.compile_beside(function)
    assert not codegen.compile_beside(function), "a second thread started for the library being compiled"
    call = compiled_call.direct_call(function)   # waits for the thread, then loads what it built
    assert isinstance(call, compiled_call.DirectCall)
    assert len(builds) == 1 and builds[0][1] == "robur-opt-compile-beside_probe"
    x = np.array([0.3, -1.7, 2.5])
    np.testing.assert_allclose(call(x)[0], np.array(function(x)).ravel(), rtol=1e-15, atol=0)
    assert not codegen.compile_beside(function), "started again for a cached library"
    assert len(builds) == 1


def test_a_failed_compile_is_not_tried_again(monkeypatch, builds):
    monkeypatch.setattr(codegen, "OPTIMISATION_FLAGS", ("-O2", "-robur-opt-no-such-flag"))
    function = _probe("beside_failing_probe")
    assert codegen.compile_beside(function)
    assert codegen.compiled_library(function) is None
    assert len(builds) == 1, "the foreground compiled again what the thread failed to compile"
    call = compiled_call.direct_call(function)   # the Function itself behind the same interface
    assert not isinstance(call, compiled_call.DirectCall)
    assert len(builds) == 1


def test_an_unwritable_cache_is_one_warning_and_the_function_itself(monkeypatch, builds, caplog):
    def refused(sources, library, flags, label, libraries=()):
        builds.append((library.name, threading.current_thread().name))
        raise PermissionError(13, "Permission denied", str(library))

    monkeypatch.setattr(compiler, "build_library", refused)
    function = _probe("beside_unwritable_probe")
    assert codegen.compile_beside(function)
    call = compiled_call.direct_call(function)
    assert not isinstance(call, compiled_call.DirectCall) and len(builds) == 1
    warnings = [r for r in caplog.records if "could not compile beside_unwritable_probe" in r.getMessage()]
    assert len(warnings) == 1 and "Permission denied" in warnings[0].getMessage()
    np.testing.assert_array_equal(call(np.array([0.5, 2.0, 0.0]))[0], np.array(function([0.5, 2.0, 0.0])).ravel())


def test_a_fork_waits_for_the_thread(builds):
    assert codegen.compile_beside(_probe("beside_fork_probe"))
    # threads other than the compile thread (another test's pool) refuse the fork for their own reason
    alone = all(t is threading.main_thread() or t.name.startswith("robur-opt-compile-") for t in threading.enumerate())
    assert forked_tasks.may_fork() == alone
    assert not codegen._BESIDE, "may_fork did not wait for the compile thread"
    assert all(not t.name.startswith("robur-opt-compile-") for t in threading.enumerate())


def test_a_solve_compiles_the_verifications_right_hand_side_beside(builds):
    from robur_opt.models.dynamics import FlightModel

    model = FlightModel()   # its own: the shared default model may have made its right-hand side already
    assert model.compile_body_acceleration_beside()
    assert isinstance(model.body_acceleration, compiled_call.DirectCall)
    assert [name for name, _ in builds if name.startswith("flight_body_acceleration")] == \
        [builds[0][0]] and builds[0][1] == "robur-opt-compile-flight_body_acceleration"

"""The background compile policy: a cache miss runs the virtual machine now and starts one detached builder once
the solve ends (holding the lock meanwhile); the library appears, digest-checked, for the next run; a live builder's lock stops a second one; a dead
builder's lock is taken over; a failed build is not retried in the background."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime import background_build, codegen, compiler

needs_compiler = pytest.mark.skipif(not codegen.compilation_enabled(), reason="no C compiler")

PROBE = """
import sys
import casadi as ca
from robur_opt.runtime import codegen
x = ca.SX.sym("x", 2)
f = ca.Function("robur_background_probe", [x], [ca.vertcat(x[0] * x[1], ca.exp(x[1]))])
out = codegen.compiled_group("robur_background_probe", [f], "background-probe", sys.argv[1])[0]
print("vm" if out is f else "compiled", repr(float(out([0.3, 2.0])[0])), repr(float(out([0.3, 2.0])[1])))
"""


def _probe(cache, policy: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "ROBUR_OPT_CACHE": str(cache)}
    environment.pop("ROBUR_OPT_NO_COMPILE", None)
    result = subprocess.run([sys.executable, "-c", PROBE, policy], capture_output=True, text=True, env=environment,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    return result


def _library(cache):
    return cache / codegen.group_library("robur_background_probe", "background-probe", codegen.COMPILE_FLAGS).name


@needs_compiler
def test_a_miss_runs_the_virtual_machine_and_leaves_the_library_for_the_next_run(tmp_path):
    cache = tmp_path / "cache"
    first = _probe(cache, "background")
    expected = f"{0.3 * 2.0!r} {float(np.exp(2.0))!r}"
    assert first.stdout.split() == ["vm", *expected.split()]
    assert "in the background" in first.stderr
    library = _library(cache)
    assert background_build.wait_for(library, timeout_s=120)
    assert compiler.library_intact(library)
    assert not background_build.lock_path(library).exists()
    assert not list(cache.glob(".build-*")), "the builder removes its scratch folder"
    second = _probe(cache, "background")
    assert second.stdout.split() == ["compiled", *expected.split()]
    assert "in the background" not in second.stderr


@needs_compiler
def test_a_live_builder_stops_a_second_one_and_a_dead_ones_lock_is_taken_over(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    library = _library(cache)
    lock = background_build.lock_path(library)
    lock.write_text(json.dumps({"pid": os.getpid(), "scratch": str(cache / ".build-x")}))   # this process: alive
    result = _probe(cache, "background")
    assert result.stdout.startswith("vm") and "in the background" not in result.stderr
    assert not library.exists() and lock.exists()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    scratch = cache / ".build-dead"
    scratch.mkdir()
    lock.write_text(json.dumps({"pid": dead.pid, "scratch": str(scratch)}))
    result = _probe(cache, "background")
    assert "in the background" in result.stderr
    assert not scratch.exists(), "the dead builder's scratch folder is removed"
    assert background_build.wait_for(library, timeout_s=120) and compiler.library_intact(library)


@needs_compiler
def test_a_failed_build_is_recorded_and_not_retried_in_the_background(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(cache))
    x = ca.SX.sym("x")
    f = ca.Function("robur_background_broken", [x], [x * 2])
    library = codegen.group_library("robur_background_broken", "broken", codegen.COMPILE_FLAGS)

    broken_flags = (*codegen.COMPILE_FLAGS, "-fno-such-flag-for-robur")   # gcc refuses it
    assert background_build.start(library, [f], broken_flags, "robur_background_broken")
    assert background_build.wait_for(library, timeout_s=120)
    assert not library.exists() and background_build.failure_path(library).exists()
    assert "no-such-flag" in background_build.failure_path(library).read_text()
    assert not background_build.start(library, [f], broken_flags, "robur_background_broken")
    assert codegen.compiled_group("robur_background_broken", [f], "broken", "background")[0] is f
    compiled = codegen.compiled_group("robur_background_broken", [f], "broken", "always")[0]   # the foreground
    assert compiled is not f and float(compiled(3.0)) == 6.0                                  # retries, and clears
    assert not background_build.failure_path(library).exists()                                 # the failure


@needs_compiler
def test_a_build_deferred_to_the_end_of_the_solve_holds_the_lock_until_then(tmp_path, monkeypatch):
    """Deferred, the build holds the lock under this process's id with no builder yet (so a second command
    starts none), a forked worker leaves it alone, and :func:`start_pending` starts the builder whose library
    then appears, digest-checked, its lock and scratch folder gone."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(cache))
    monkeypatch.setattr(background_build, "_PENDING", [])
    x = ca.SX.sym("x")
    f = ca.Function("robur_background_deferred", [x], [ca.sin(x) * x])
    library = codegen.group_library("robur_background_deferred", "deferred", codegen.COMPILE_FLAGS)
    assert background_build.start_after_this_solve(library, [f], codegen.COMPILE_FLAGS, "robur_background_deferred")
    lock = background_build.lock_path(library)
    assert json.loads(lock.read_text()) == {"pid": os.getpid(), "scratch": None}
    assert background_build.building(library) and not list(cache.glob(".build-*"))
    assert not background_build.start(library, [f], codegen.COMPILE_FLAGS, "robur_background_deferred")
    child = os.fork()
    if child == 0:   # a forked worker inherits the pending build and starts nothing
        os._exit(background_build.start_pending())
    assert os.waitpid(child, 0)[1] == 0 and json.loads(lock.read_text())["pid"] == os.getpid()
    assert background_build.start_pending() == 1 and background_build.start_pending() == 0
    assert background_build.wait_for(library, timeout_s=120) and compiler.library_intact(library)
    assert not lock.exists() and not list(cache.glob(".build-*"))
    loaded = codegen.compiled_group("robur_background_deferred", [f], "deferred", "cached")[0]
    assert loaded is not f and float(loaded(0.5)) == pytest.approx(float(np.sin(0.5) * 0.5), rel=1e-15)


@needs_compiler
def test_builds_held_start_only_when_their_block_ends(tmp_path, monkeypatch):
    """Inside :func:`builds_held` a solve's end starts no builder (the demo's later solves run beside no
    gcc); the block's end starts it, and the library appears."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(cache))
    monkeypatch.setattr(background_build, "_PENDING", [])
    x = ca.SX.sym("x")
    f = ca.Function("robur_background_held", [x], [ca.cos(x) * x])
    library = codegen.group_library("robur_background_held", "held", codegen.COMPILE_FLAGS)
    with background_build.builds_held():
        assert background_build.start_after_this_solve(library, [f], codegen.COMPILE_FLAGS, "robur_background_held")
        with background_build.builds_held():
            pass   # an inner block's end starts nothing while the outer one holds
        assert background_build.start_pending() == 0 and len(background_build._PENDING) == 1
        assert json.loads(background_build.lock_path(library).read_text())["scratch"] is None
    assert not background_build._PENDING
    assert background_build.wait_for(library, timeout_s=120) and compiler.library_intact(library)


@needs_compiler
def test_builders_of_one_cache_take_turns(tmp_path, monkeypatch):
    """A builder waits while another holds the cache's turn (here this test holds it), then builds: a cold
    demo's three builders run one after another, not six gcc at once."""
    import fcntl
    import time

    cache = tmp_path / "cache"
    cache.mkdir()
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(cache))
    x = ca.SX.sym("x")
    f = ca.Function("robur_background_queued", [x], [ca.exp(x) * x])
    library = codegen.group_library("robur_background_queued", "queued", codegen.COMPILE_FLAGS)
    with open(cache / background_build.QUEUE_FILE, "a") as turn:
        fcntl.flock(turn, fcntl.LOCK_EX)
        assert background_build.start(library, [f], codegen.COMPILE_FLAGS, "robur_background_queued")
        time.sleep(4.0)   # the same build alone takes about a second
        assert background_build.building(library) and not library.exists()
    assert background_build.wait_for(library, timeout_s=120) and compiler.library_intact(library)


@needs_compiler
def test_the_builder_saves_its_functions_itself_and_is_no_child_of_the_command(tmp_path, monkeypatch):
    """The builder is forked twice: the lock names it as soon as :func:`start` returns, it is not this
    process's child (no zombie in a long session: waiting for it is refused), and the Functions it saved
    itself build the library."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(cache))
    x = ca.SX.sym("x", 3)
    f = ca.Function("robur_background_forked", [x], [ca.dot(x, x) * ca.cos(x[0])])
    library = codegen.group_library("robur_background_forked", "forked", codegen.COMPILE_FLAGS)
    assert background_build.start(library, [f], codegen.COMPILE_FLAGS, "robur_background_forked")
    builder = json.loads(background_build.lock_path(library).read_text())["pid"]
    assert builder != os.getpid()
    with pytest.raises(ChildProcessError):
        os.waitpid(builder, os.WNOHANG)
    assert background_build.wait_for(library, timeout_s=120) and compiler.library_intact(library)
    loaded = codegen.compiled_group("robur_background_forked", [f], "forked", "cached")[0]
    assert loaded is not f and float(loaded([0.5, 1.0, 2.0])) == pytest.approx(float(f([0.5, 1.0, 2.0])), rel=1e-15)


RACE = """
import sys
import casadi as ca
from robur_opt.runtime import codegen
x = ca.SX.sym("x", 30)
e = x
for k in range(150):   # about a second of gcc: the two processes overlap
    e = ca.sin(e * (1 + k % 5) + ca.cos(e[::-1]))
f = ca.Function("robur_race_probe", [x], [e])
out = codegen.compiled_group("robur_race_probe", [f], "race-probe", "always")[0]
print("vm" if out is f else "compiled", repr(float(out([0.1] * 30)[0])))
"""


@needs_compiler
def test_two_processes_missing_one_library_at_once_compile_it_once(tmp_path):
    """A study's workers (or the suite's) that miss the same library together: one runs gcc, the other
    waits for it and loads its library."""
    environment = {**os.environ, "ROBUR_OPT_CACHE": str(tmp_path / "cache")}
    environment.pop("ROBUR_OPT_NO_COMPILE", None)
    processes = [subprocess.Popen([sys.executable, "-c", RACE], env=environment, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [process.communicate(timeout=300) for process in processes]
    assert all(process.returncode == 0 for process in processes), [err for _, err in results]
    assert [out.split()[0] for out, _ in results] == ["compiled", "compiled"]
    assert results[0][0].split()[1] == results[1][0].split()[1]
    assert sum(err.count("compiling robur_race_probe once") for _, err in results) == 1

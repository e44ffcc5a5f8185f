"""MUMPS's BLAS (robur_opt.runtime.mumps_blas): the jump library computes what OpenBLAS computes, IPOPT binds to it
instead of the casadi wheel's own library, a periodic solve ends at the same optimum as on casadi's BLAS, and
every reason to keep casadi's BLAS is one line, never an error."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import pytest

from robur_opt.runtime import mumps_blas

CASADI_FOLDER = Path(ca.__file__).parent
FAST = mumps_blas.has_avx2_fma() and sys.platform == "linux"


def _run(code: str, **environment: str) -> dict:
    """Run ``code`` in a fresh interpreter (the BLAS is chosen once per process) and return the JSON it prints
    last."""
    env = {**os.environ, **environment}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


BOUND = """
import ctypes, json
import numpy as np
from robur_opt.ocp.solver import linear_solver_available
from robur_opt.runtime import mumps_blas
linear_solver_available("ma27")   # makes an IPOPT solver: the plugin and its BLAS are loaded now
maps = open("/proc/self/maps").read()
jumps = next(line.split()[-1] for line in maps.splitlines() if "mumps_blas_" in line)
blas = ctypes.CDLL(jumps)
rng = np.random.default_rng(3)
a, b = rng.standard_normal((5, 3)), rng.standard_normal((3, 4))
c = np.zeros((5, 4), order="F")
m, n, k, one, zero = (ctypes.c_int(v) for v in (5, 4, 3, 1, 0))
alpha, beta = ctypes.c_double(1.0), ctypes.c_double(0.0)
A, B = np.asfortranarray(a), np.asfortranarray(b)
p = lambda x: x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
blas.dgemm_(b"N", b"N", ctypes.byref(m), ctypes.byref(n), ctypes.byref(k), ctypes.byref(alpha), p(A),
            ctypes.byref(m), p(B), ctypes.byref(k), ctypes.byref(beta), p(c), ctypes.byref(m),
            ctypes.c_size_t(1), ctypes.c_size_t(1))
print(json.dumps({"description": mumps_blas.ensure_mumps_blas(), "casadi_blas_mapped": "libcasadi-tp-openblas" in maps,
                  "scipy_mapped": "libscipy_openblas.so" in maps, "dgemm_error": float(abs(c - a @ b).max())}))
"""


@pytest.mark.skipif(not FAST, reason="the AVX2 OpenBLAS is used on Linux with AVX2 and FMA only")
def test_ipopt_binds_to_the_jump_library_and_its_dgemm_is_a_product():
    out = _run(BOUND)
    assert out["description"].startswith("scipy-openblas32") and "Haswell" in out["description"]
    assert out["scipy_mapped"] and not out["casadi_blas_mapped"]
    assert out["dgemm_error"] < 1e-14


SOLVE = """
import json
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings
model = default_flight_model()
_, record = solve_wingbeat(model, FlightOCPSettings(10.0), Collocation(12, 3, "radau"), default_seed(model, 10.0),
                           IpoptSettings(compile="never"), verify_solution=False)
print(json.dumps({"blas": record["solver"]["blas"], "power": record["mean_power_W"],
                  "iterations": record["iterations"], "converged": record["converged"]}))
"""


@pytest.mark.skipif(not FAST, reason="the AVX2 OpenBLAS is used on Linux with AVX2 and FMA only")
def test_a_periodic_solve_ends_at_the_same_optimum_on_either_blas():
    fast = _run(SOLVE)
    casadi = _run(SOLVE, ROBUR_OPT_MUMPS_BLAS="casadi")
    assert fast["blas"].startswith("scipy-openblas32")
    assert casadi["blas"] == "casadi's OpenBLAS (ROBUR_OPT_MUMPS_BLAS=casadi)"
    assert fast["converged"] and casadi["converged"]
    # the same iterates up to rounding: the factorisations differ in the last digits only
    assert fast["iterations"] == casadi["iterations"]
    assert fast["power"] == pytest.approx(casadi["power"], rel=1e-9)


@pytest.fixture
def fresh_choice(monkeypatch):
    """A process that has not chosen its BLAS yet (the choice of this one is restored afterwards)."""
    monkeypatch.setattr(mumps_blas, "_state", {})
    monkeypatch.setattr(mumps_blas, "casadi_blas_loaded", lambda: False)
    monkeypatch.setattr(mumps_blas, "has_avx2_fma", lambda: True)
    monkeypatch.setattr(mumps_blas.platform, "system", lambda: "Linux")
    monkeypatch.setattr(mumps_blas.platform, "machine", lambda: "x86_64")
    monkeypatch.delenv(mumps_blas.CHOICE_VARIABLE, raising=False)
    return monkeypatch


@pytest.fixture
def fallback(one_log_line):
    """``level -> the description``, after checking that the choice was one log line at ``level``."""
    def description(level: int = logging.INFO) -> str:
        return one_log_line("robur_opt.runtime.mumps_blas", mumps_blas.ensure_mumps_blas, "casadi's own OpenBLAS", level)
    return description


def test_casadi_blas_on_request(fresh_choice, fallback):
    fresh_choice.setenv(mumps_blas.CHOICE_VARIABLE, "casadi")
    assert fallback() == "casadi's OpenBLAS (ROBUR_OPT_MUMPS_BLAS=casadi)"


def test_an_unknown_choice_names_the_variable_and_the_choices(fresh_choice, fallback):
    fresh_choice.setenv(mumps_blas.CHOICE_VARIABLE, "mkl")
    description = fallback(logging.WARNING)
    assert "ROBUR_OPT_MUMPS_BLAS='mkl'" in description and "openblas-haswell, casadi" in description


def test_a_shim_that_breaks_falls_back_and_never_fails_the_solve(fresh_choice, fallback):
    """A casadi release that renames a plugin library made ``open()`` raise outside the fallback: every solve
    failed.  Any exception inside the shim is now the fallback, one warning line."""
    def renamed(library, prefix=""):
        raise FileNotFoundError(2, "No such file or directory", str(library))
    fresh_choice.setattr(mumps_blas, "scipy_openblas_library", lambda: (Path("/nonexistent/libscipy_openblas.so"), "0"))
    fresh_choice.setattr(mumps_blas, "exported_functions", renamed)
    assert "the shim failed: FileNotFoundError" in fallback(logging.WARNING)


def test_casadi_blas_without_avx2(fresh_choice, fallback):
    fresh_choice.setattr(mumps_blas, "has_avx2_fma", lambda: False)
    assert fallback() == "casadi's OpenBLAS (the processor lacks AVX2 or FMA)"


def test_casadi_blas_once_its_library_is_loaded(fresh_choice, fallback):
    fresh_choice.setattr(mumps_blas, "casadi_blas_loaded", lambda: True)
    assert "loaded before" in fallback()


def test_casadi_blas_without_the_package(fresh_choice, fallback):
    real = mumps_blas.importlib.util.find_spec
    fresh_choice.setattr(mumps_blas.importlib.util, "find_spec",
                         lambda name, *a: None if name == "scipy_openblas32" else real(name, *a))
    assert fallback() == "casadi's OpenBLAS (the scipy-openblas32 package is not installed)"


@pytest.mark.skipif(not FAST, reason="needs the scipy-openblas32 package")
def test_casadi_blas_when_a_function_mumps_imports_is_missing(fresh_choice, fallback):
    real = mumps_blas.exported_functions
    fresh_choice.setattr(mumps_blas, "exported_functions",
                         lambda library, prefix="": [n for n in real(library, prefix) if n != "dtrsm_" or not prefix])
    assert "lacks dtrsm_" in fallback()


@pytest.mark.skipif(not FAST, reason="needs the scipy-openblas32 package")
def test_casadi_blas_without_a_compiler(fresh_choice, fallback, tmp_path):
    fresh_choice.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    fresh_choice.setenv("ROBUR_OPT_NO_COMPILE", "1")
    assert fallback() == "casadi's OpenBLAS (no C compiler built the jump library)"
    assert not list(tmp_path.iterdir())


RESOLVED = """
import ctypes, json, sys
from robur_opt.runtime import mumps_blas
blas = sys.argv[1]
exported = mumps_blas.exported_functions(blas)
handle = ctypes.CDLL(blas, mode=ctypes.RTLD_LOCAL)
unresolved = [name for name in exported if not hasattr(handle, name)]
print(json.dumps({"exported": exported, "unresolved": unresolved, "bogus": hasattr(handle, "no_such_function_")}))
"""


def test_the_elf_reader_finds_what_the_dynamic_loader_finds():
    # in another process: casadi's own BLAS loaded here would keep it for this process's solves
    blas = CASADI_FOLDER / mumps_blas.CASADI_BLAS
    result = subprocess.run([sys.executable, "-c", RESOLVED, str(blas)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"dgemm_", "dtrsm_", "dsytrf_", "idamax_"} <= set(out["exported"]) and len(out["exported"]) > 1000
    assert out["unresolved"] == [] and not out["bogus"]   # every name the reader lists, dlsym finds
    imported = mumps_blas.imported_symbols(CASADI_FOLDER / "libcoinmumps.so")
    assert {"dgemm_", "dtrsm_"} <= imported
    assert not imported & {"dmumps_c", "mumps_abort_"}   # MUMPS's own functions are defined, not imported
    assert not set(mumps_blas.exported_functions(CASADI_FOLDER / "libcoinmumps.so")) & imported


def test_the_jumps_are_tail_calls_to_the_prefixed_functions():
    source = mumps_blas.jump_source(["dgemm_", "dtrsm_"])
    assert "dgemm_:\n    jmp scipy_dgemm_@PLT" in source and "dtrsm_:\n    jmp scipy_dtrsm_@PLT" in source
    assert source.count(".globl") == 2

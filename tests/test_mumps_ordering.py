"""MUMPS's ordering (robur_opt.runtime.mumps_ordering): by default IPOPT's MUMPS analyses its KKT systems with the
compressed ordering (MUMPS says so itself), a periodic solve ends at the same optimum as with IPOPT's own
controls, a solve told to order by METIS is left alone bit for bit, and every reason to keep IPOPT's controls
(``ipopt`` asked for among them) is one line, never an error."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys

import pytest

from robur_opt.runtime import mumps_ordering

LINUX = sys.platform == "linux"

SOLVE = """
import json, os
from robur_opt.runtime import mumps_ordering
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings
model = default_flight_model()
_, record = solve_wingbeat(model, FlightOCPSettings(10.0), Collocation(12, 3, "radau"), default_seed(model, 10.0),
                           IpoptSettings(compile="never", extra={"mumps_print_level": 2,
                                                                  **json.loads(os.environ.get("EXTRA", "{}"))}),
                           verify_solution=False)
maps = open("/proc/self/maps").read()
print(json.dumps({"ordering": record["solver"]["mumps_ordering"], "power": record["mean_power_W"],
                  "iterations": record["iterations"], "converged": record["converged"],
                  "analyses": mumps_ordering.analyses_ordered(),
                  "recorded_analyses": record["solver"]["mumps_analyses_ordered"],
                  "library_mapped": "mumps_ordering_" in maps, "wheel_mapped": "libcoinmumps.so" in maps}))
"""


def _solve(**environment: str) -> tuple[dict, str]:
    """The solve above in a fresh interpreter (the ordering is chosen once per process; the choice's variable
    unset unless given): its JSON line and what MUMPS printed."""
    variables = {k: v for k, v in os.environ.items() if k != mumps_ordering.CHOICE_VARIABLE}
    result = subprocess.run([sys.executable, "-c", SOLVE], capture_output=True, text=True,
                            env={**variables, **environment}, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1]), result.stdout


def _mumps_says(printed: str, control: str) -> set[str]:
    """The values MUMPS printed for a control line (``"ICNTL(12) Ordering symmetric"``) or an ordering's name."""
    return {line.split("=")[-1].strip() for line in printed.splitlines() if control in line}


@pytest.mark.skipif(not LINUX, reason="the ordering library is built on Linux only")
def test_mumps_orders_the_compressed_graph_by_default_and_the_solve_ends_at_the_same_optimum():
    compressed, printed = _solve()
    assert compressed["ordering"].startswith("AMF on the compressed graph")
    assert compressed["library_mapped"] and compressed["wheel_mapped"]   # one calls the other
    assert compressed["analyses"] >= 1 and compressed["recorded_analyses"] == compressed["analyses"]
    assert _mumps_says(printed, "Ordering compressed/constrained (ICNTL(12))") == {"2"}
    assert " Ordering based on AMF" in printed and " Ordering based on METIS" not in printed
    own, printed = _solve(ROBUR_OPT_MUMPS_ORDERING="ipopt")
    assert own["ordering"] == "METIS, IPOPT's MUMPS controls (ROBUR_OPT_MUMPS_ORDERING=ipopt)"
    assert not own["library_mapped"] and own["analyses"] == 0
    assert _mumps_says(printed, "Effective value of ICNTL(12)") == {"1"} and " Ordering based on METIS" in printed
    # other pivots, the same problem: the same optimum (the paths differ in rounding only here)
    assert compressed["converged"] and own["converged"]
    assert compressed["power"] == pytest.approx(own["power"], rel=1e-6)
    # with the library loaded, a solve told to order by METIS (the mechanism's choice) is left alone
    metis, printed = _solve(ROBUR_OPT_MUMPS_ORDERING="compressed-amf",
                            EXTRA=json.dumps({"mumps_pivot_order": mumps_ordering.METIS}))
    assert metis["library_mapped"] and metis["analyses"] == 0
    assert metis["ordering"] == "IPOPT's MUMPS controls, mumps_pivot_order 5 (the problem's choice)"
    assert _mumps_says(printed, "Effective value of ICNTL(12)") == {"1"} and " Ordering based on METIS" in printed
    assert metis["iterations"] == own["iterations"] and metis["power"] == own["power"]   # bit for bit


def test_the_mechanism_keeps_metis_and_free_flight_orders_the_compressed_graph():
    from robur_opt.ocp.modes.free_joints import FreeJoints
    from robur_opt.ocp.modes.mechanism import MechanismDrive

    assert not MechanismDrive.mumps_compressed_ordering and FreeJoints.mumps_compressed_ordering
    assert mumps_ordering.mumps_pivot_order(False) == mumps_ordering.METIS


@pytest.fixture
def fresh_choice(monkeypatch):
    """A process that has not chosen its ordering yet (this one's choice is restored afterwards)."""
    monkeypatch.setattr(mumps_ordering, "_state", {})
    monkeypatch.setattr(mumps_ordering, "ensure_mumps_blas", lambda: "")
    monkeypatch.setattr(mumps_ordering, "casadi_mumps_loaded", lambda: False)
    monkeypatch.setattr(mumps_ordering.platform, "system", lambda: "Linux")
    monkeypatch.setenv(mumps_ordering.CHOICE_VARIABLE, "compressed-amf")
    return monkeypatch


@pytest.fixture
def fallback(one_log_line):
    """``level -> the description``, after checking that the choice was one log line at ``level``."""
    def description(level: int = logging.INFO) -> str:
        value = one_log_line("robur_opt.runtime.mumps_ordering", mumps_ordering.ensure_mumps_ordering,
                             "IPOPT's own controls", level)
        assert mumps_ordering.mumps_pivot_order() == mumps_ordering.METIS
        return value
    return description


def test_the_record_says_what_the_library_did_not_only_what_was_asked(monkeypatch):
    """Loaded, the library recorded "compressed graph" even for a solve whose analyses it never ordered: the
    record now follows the library's own count of the solve's analyses."""
    monkeypatch.setattr(mumps_ordering, "ensure_mumps_blas", lambda: "a BLAS")
    monkeypatch.setattr(mumps_ordering, "_state", {"library": object(), "description": "AMF on the compressed graph"})
    assert mumps_ordering.ordering_description(mumps_ordering.AMF, 4) == "AMF on the compressed graph"
    assert "ordered none of this solve's analyses" in mumps_ordering.ordering_description(mumps_ordering.AMF, 0)
    assert "the problem's choice" in mumps_ordering.ordering_description(mumps_ordering.METIS, 0)


def test_a_shim_that_breaks_falls_back_and_never_fails_the_solve(fresh_choice, one_log_line):
    def broken():
        raise FileNotFoundError(2, "No such file or directory", "libcoinmumps.so")
    fresh_choice.setattr(mumps_ordering, "_load_ordering_library", broken)
    description = one_log_line("robur_opt.runtime.mumps_ordering", mumps_ordering.ensure_mumps_ordering, "the shim failed",
                               logging.WARNING)
    assert description.startswith("METIS") and "FileNotFoundError" in description
    assert mumps_ordering.mumps_pivot_order() == mumps_ordering.METIS


def test_ipopts_ordering_on_request(fresh_choice, fallback):
    fresh_choice.setenv(mumps_ordering.CHOICE_VARIABLE, "ipopt")
    assert fallback() == "METIS, IPOPT's MUMPS controls (ROBUR_OPT_MUMPS_ORDERING=ipopt)"


def test_the_variable_unset_asks_for_the_compressed_ordering(fresh_choice, fallback):
    """Unset, the choice passes on to the platform's checks (the compressed ordering's first condition)."""
    fresh_choice.delenv(mumps_ordering.CHOICE_VARIABLE)
    fresh_choice.setattr(mumps_ordering.platform, "system", lambda: "Darwin")
    assert fallback() == "METIS, IPOPT's MUMPS controls (not Linux (Darwin))"


def test_an_unknown_choice_names_the_variable_and_the_choices(fresh_choice, fallback):
    fresh_choice.setenv(mumps_ordering.CHOICE_VARIABLE, "scotch")
    description = fallback(logging.WARNING)
    assert "ROBUR_OPT_MUMPS_ORDERING='scotch'" in description and "compressed-amf, ipopt" in description


def test_ipopts_ordering_once_the_wheels_mumps_is_loaded(fresh_choice, fallback):
    fresh_choice.setattr(mumps_ordering, "casadi_mumps_loaded", lambda: True)
    assert "loaded before" in fallback()


def test_ipopts_ordering_off_linux(fresh_choice, fallback):
    fresh_choice.setattr(mumps_ordering.platform, "system", lambda: "Darwin")
    assert fallback() == "METIS, IPOPT's MUMPS controls (not Linux (Darwin))"


def test_ipopts_ordering_without_a_compiler(fresh_choice, fallback, tmp_path):
    fresh_choice.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    fresh_choice.setenv("ROBUR_OPT_NO_COMPILE", "1")
    assert fallback() == "METIS, IPOPT's MUMPS controls (no C compiler built the ordering library)"
    assert not list(tmp_path.iterdir())


def test_ipopts_ordering_without_the_wheels_header(fresh_choice, fallback, tmp_path):
    fake_casadi = tmp_path / "casadi"
    fake_casadi.mkdir()
    (fake_casadi / mumps_ordering.CASADI_MUMPS).write_bytes(b"")
    fresh_choice.setattr(mumps_ordering.ca, "__file__", str(fake_casadi / "__init__.py"))
    assert "no dmumps_c.h in" in fallback()

"""Regression tests of issue 10: each defect observed on the command line, reproduced with its command.

Nothing a user types or does may lose a file, give a silent wrong answer, or show a traceback."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime import codegen, compiler
from robur_opt.cli.main import main
from robur_opt.errors import EXIT_INTERRUPTED, EXIT_REFUSED, EXIT_USAGE
from robur_opt.ga.checkpoint import save_checkpoint
from robur_opt.io import FileSet, RunFolderLock, write_json
from robur_opt.ocp.solution import FAILED_ATTEMPT_FOLDER
from robur_opt.ocp.solve_files import DIGEST_KEY, record_digest

EVOLVE = ["evolve", "--speed", "10", "--population", "4", "--generations", "0", "--executor", "inprocess",
          "--set", "flight.duration_s=0.3"]
PYTHON = sys.executable


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([PYTHON, "-m", "robur_opt.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture
def solved(solved_wind_tunnel) -> Path:
    return solved_wind_tunnel


# -- data loss -------------------------------------------------------------------------------------------

def test_a_checkpoint_naming_a_file_outside_its_folder_deletes_nothing(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.json").write_text(json.dumps({"arrays": "../victim.txt", "generation": 0}))
    assert main(EVOLVE + ["--out", str(run)]) == EXIT_USAGE            # a used folder: refused
    assert main(EVOLVE + ["--resume", "--out", str(run)]) == EXIT_USAGE
    assert "arrays" in capsys.readouterr().err
    with pytest.raises(ValueError, match="arrays"):
        save_checkpoint(run, {"generation": 1}, {"X": np.zeros(2)})
    assert victim.read_text() == "precious"
    assert main(EVOLVE + ["--overwrite", "--out", str(run)]) in (0, 4)  # replaces only what a run makes
    assert victim.read_text() == "precious"
    assert json.loads((run / "checkpoint.json").read_text())["arrays"] == "checkpoint_gen0.npz"


def test_a_fresh_evolve_into_a_used_folder_is_refused_and_a_locked_one_too(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(EVOLVE + ["--out", str(run)]) in (0, 4)
    before = snapshot(run)
    assert main(EVOLVE + ["--seed", "3", "--out", str(run)]) == EXIT_USAGE
    assert "--resume" in capsys.readouterr().err and snapshot(run) == before
    with RunFolderLock(run):   # another run writing there
        assert main(EVOLVE + ["--overwrite", "--out", str(run)]) == EXIT_USAGE
        assert "in use" in capsys.readouterr().err
    assert snapshot(run) == before


def test_export_refuses_names_that_collide_with_its_sidecar_or_inputs(solved, tmp_path, capsys):
    before = snapshot(solved)
    assert main(["export", str(solved), "--force", "--out", str(tmp_path / "motors.json")]) == EXIT_USAGE
    assert main(["export", str(solved), "--force", "--out", str(solved / "solution.csv")]) == EXIT_USAGE
    assert "solution.json" in capsys.readouterr().err
    assert snapshot(solved) == before
    assert main(["export", str(solved), "--force", "--out", str(tmp_path / "ok.csv")]) == 0


def test_a_set_of_files_is_replaced_together_or_not_at_all(solved, tmp_path):
    out = tmp_path / "motors.csv"
    assert main(["export", str(solved), "--force", "--out", str(out)]) == 0
    before = snapshot(tmp_path)
    os.unlink(out.with_suffix(".json"))
    out.with_suffix(".json").mkdir()   # the sidecar cannot be written: the CSV must stay the old one
    before = {k: v for k, v in before.items() if k != "motors.json"}
    assert main(["export", str(solved), "--force", "--rate", "500", "--out", str(out)]) == EXIT_USAGE
    assert snapshot(tmp_path) == before
    # the commit itself: a rename failing half-way restores what it had replaced
    a, b = tmp_path / "a.txt", tmp_path / "b"
    a.write_text("old a")
    files = FileSet()
    files.write_json(a, {"new": 1})
    files.write_json(b, {"new": 2})
    b.mkdir()   # the second rename will fail
    with pytest.raises(OSError):
        files.commit()
    assert a.read_text() == "old a" and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_output_files_respect_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        path = write_json(tmp_path / "x.json", {"a": 1})
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def _solve_until_iterating(arguments: list[str]) -> subprocess.Popen:
    """A solve in a child process, returned once IPOPT prints its first iteration."""
    process = subprocess.Popen([PYTHON, "-u", "-m", "robur_opt.cli.main", *arguments], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    for line in process.stdout:
        if line.lstrip().startswith("iter") or time.monotonic() > deadline:
            break
    return process


@pytest.mark.parametrize("signal_name", ["SIGINT", pytest.param("SIGTERM", marks=pytest.mark.slow)])
def test_an_interrupted_solve_exits_130_and_leaves_the_earlier_result(solved, tmp_path, signal_name):
    out = tmp_path / "solve"
    shutil.copytree(solved, out)
    before = snapshot(out)
    process = _solve_until_iterating(["solve", "--speed", "10", "--N", "30", "--compile", "never", "--verbose",
                                      "--out", str(out)])
    time.sleep(0.5)
    process.send_signal(getattr(__import__("signal"), signal_name))
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == EXIT_INTERRUPTED
    assert "Traceback" not in stderr and len([line for line in stderr.splitlines() if "robur-opt" in line]) == 1
    assert snapshot(out) == before


def test_a_failed_solve_never_replaces_a_verified_one(solved, tmp_path):
    out = tmp_path / "solve"
    shutil.copytree(solved, out)
    before = snapshot(out)
    status = main(["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--max-iter", "2", "--out", str(out)])
    assert status == 5
    assert {k: v for k, v in snapshot(out).items() if not k.startswith(FAILED_ATTEMPT_FOLDER)} == before
    failed = json.loads((out / FAILED_ATTEMPT_FOLDER / "solution.json").read_text())
    assert failed["converged"] is False


# -- silent wrong answers ------------------------------------------------------------------------------

def test_export_of_an_unconverged_or_unverified_solve_is_refused(solved, tmp_path, capsys):
    for field, value in (("converged", False), ("verification", {"passed": False, "message": "drift"})):
        folder = tmp_path / field
        shutil.copytree(solved, folder)
        record = json.loads((folder / "solution.json").read_text())
        record[field] = value   # as a solve that failed would have written it, its digest with it
        record[DIGEST_KEY]["solution.json"] = record_digest(record)
        (folder / "solution.json").write_text(json.dumps(record))
        out = tmp_path / f"{field}.csv"
        assert main(["export", str(folder), "--out", str(out)]) == EXIT_REFUSED
        error = capsys.readouterr().err
        assert "refused" in error and ("unconverged" in error or "verification" in error)
        assert not out.exists()
        assert main(["export", str(folder), "--force", "--out", str(out)]) == 0
        assert "warning" in capsys.readouterr().err
        assert json.loads(out.with_suffix(".json").read_text())["forced"] is True


CACHE_PROBE = """
import logging, sys
import casadi as ca, numpy as np
from robur_opt.runtime import codegen
logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
x = ca.SX.sym("x", 2)
f = ca.Function("robur_cache_probe", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))])
if sys.argv[1] == "group":
    out = codegen.compiled_group("robur_group_probe", [f], "probe-group", sys.argv[2])[0]
    print("vm" if out is f else "compiled")
else:
    out = codegen.compiled(f)
print(repr(float(out([0.3, 2.0])[0])), repr(float(out([0.3, 2.0])[1])))
"""


def test_the_compile_cache_loads_only_what_it_built(tmp_path):
    """Each run in its own process, as a user's next run would be: a damaged library (truncated, garbage, or
    another valid library under its name) is detected by its digest, removed and rebuilt; where the policy
    does not compile, the virtual machine runs instead."""
    if not codegen.compilation_enabled():
        pytest.skip("no C compiler")
    environment = {**os.environ, "ROBUR_OPT_CACHE": str(tmp_path / "cache")}
    environment.pop("ROBUR_OPT_NO_COMPILE", None)

    def probe(*arguments: str) -> subprocess.CompletedProcess:
        result = subprocess.run([PYTHON, "-c", CACHE_PROBE, *arguments], capture_output=True, text=True,
                                env=environment, timeout=120)
        assert result.returncode == 0, result.stderr
        return result

    expected = f"{0.3 * 2.0!r} {float(np.sin(0.3))!r}"
    assert probe("single").stdout.split("\n")[0] == expected
    (library,) = (tmp_path / "cache").glob("robur_cache_probe_*.so")
    assert compiler.library_intact(library)
    x = ca.SX.sym("x", 2)
    generator = ca.CodeGenerator("other.c", {"with_header": False})
    generator.add(ca.Function("robur_cache_probe", [x], [ca.vertcat(x[0] + x[1], ca.cos(x[0]))]))
    other = tmp_path / "other.so"
    subprocess.run(["gcc", "-fPIC", "-shared", generator.generate(str(tmp_path) + os.sep), "-o", str(other), "-lm"],
                   check=True)
    for damage in ("truncate", "garbage", "swap"):
        data = library.read_bytes()
        replacement = {"truncate": data[: len(data) // 3], "garbage": b"\x7fELF" + os.urandom(2000),
                       "swap": other.read_bytes()}[damage]
        library.write_bytes(replacement)
        result = probe("single")
        assert "digest" in result.stderr and result.stdout.split("\n")[0] == expected, (damage, result)
        assert compiler.library_intact(library)
    assert probe("group", "always").stdout.startswith("compiled")
    group = codegen.group_library("robur_group_probe", "probe-group", codegen.COMPILE_FLAGS)
    group = tmp_path / "cache" / group.name
    group.write_bytes(group.read_bytes()[:100])
    result = probe("group", "cached")
    assert result.stdout.startswith("vm") and "digest" in result.stderr
    assert result.stdout.split("\n")[1] == expected


def test_resume_fingerprints_the_config_contents(tmp_path, capsys):
    config = tmp_path / "vehicle.toml"
    shutil.copy(Path(__file__).parents[1] / "robur_opt" / "data" / "vehicle.toml", config)
    run = tmp_path / "run"
    arguments = EVOLVE + ["--config", str(config), "--out", str(run)]
    assert main(arguments) in (0, 4)
    config.write_text(config.read_text().replace("mass_kg = 0.5 ", "mass_kg = 0.6 "))
    before = snapshot(run)
    assert main(arguments + ["--resume"]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert "config_sha256" in error and error.count("\n") == 1   # the differing field, on one line
    assert snapshot(run) == before


def test_a_warm_start_from_another_transcription_is_refused(solved, tmp_path, capsys):
    status = main(["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--scheme", "legendre",
                   "--warm-start", str(solved), "--out", str(tmp_path / "warm")])
    assert status == EXIT_USAGE
    assert "transcription.scheme" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, named", [
    (["simulate", "--set", "tail.max_lift=-5"], "tail.max_lift"),
    (["study", "--horizontality-tolerance", "nan", "--speeds", "10"], "--horizontality-tolerance"),
    (["study", "--speeds", "10", "10"], "--speeds"),
    (["sweep", "--speeds", "10", "50"], "--speeds"),
    (["solve", "--speed", "10", "--linear-solver", "ma2x"], "linear_solver"),
    (["solve", "--speed", "10", "--set", "ocp.frequency_range_Hz=[10, 1]"], "ocp.frequency_range_Hz"),
    (["evolve", "--speed", "10", "--set", "genome.frequency_Hz=[8, 2]"], "genome.frequency_Hz"),
])
def test_values_that_slipped_past_the_checks_are_refused_before_any_work(arguments, named, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(arguments + ["--out", str(out)]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert named in error and "Traceback" not in error and error.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


# -- errors a person can act on ------------------------------------------------------------------------

def _vehicle_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (Path(__file__).parents[1] / "robur_opt" / "data" / "vehicle.toml").read_text()
    assert old in text
    path = tmp_path / "vehicle.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, named", [
    ("[tail]", "[tail_renamed]", "[tail]"),                                  # a missing section
    ("mass_kg = 0.5 ", 'mass_kg = "heavy" ', "body.mass_kg"),               # a wrong TOML type
    ("strips = 5", "strips = 5.5", "tail.strips"),
    ("max_lift = 0.8", "max_lift = nan", "tail.max_lift"),
    ("speed_m_s = 10.0 ", "speed_m_s = 10.0 = ", "vehicle.toml"),           # not TOML
    ("oswald_efficiency = 0.9", "oswald_efficency = 0.9", "oswald_efficency"),  # a misspelt key
])
def test_config_file_errors_name_the_file_and_key(old, new, named, tmp_path, capsys):
    config = _vehicle_variant(tmp_path, old, new)
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "out")]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert named in error and str(config) in error and error.count("\n") == 1


def test_motor_file_errors_name_the_file_and_key(solved, tmp_path, capsys):
    motor = tmp_path / "motor.toml"
    text = (Path(__file__).parents[1] / "robur_opt" / "data" / "motor.toml").read_text()
    motor.write_text(text.replace("gear_efficiency = 0.85", "gear_efficiency = 1.5"))
    assert main(["export", str(solved), "--motor", str(motor), "--out", str(tmp_path / "m.csv")]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert "gear_efficiency" in error and str(motor) in error


def test_damaged_inputs_and_unusable_outputs_are_one_line(solved, tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = []
    truncated = tmp_path / "truncated"
    shutil.copytree(solved, truncated)
    data = (truncated / "trajectory.npz").read_bytes()
    (truncated / "trajectory.npz").write_bytes(data[: len(data) // 2])
    cases.append((["export", str(truncated), "--out", str(tmp_path / "t.csv")], "trajectory.npz"))
    broken = tmp_path / "broken"
    shutil.copytree(solved, broken)
    (broken / "solution.json").write_text("{not json")
    cases.append((["export", str(broken), "--out", str(tmp_path / "b.csv")], "solution.json"))
    archive = tmp_path / "ga"
    archive.mkdir()
    (archive / "archive.csv").write_text("wing_area_m2,aspect_ratio\n0.2,6\n")
    cases.append((["solve", "--speed", "10", "--seed-from", str(archive), "--out", str(tmp_path / "s")],
                  "horizontality_m"))
    cases.append((["simulate", "--out", str(a_file)], "is a file"))
    cases.append((["simulate", "--out", str(a_file / "below")], "cannot create"))
    cases.append((["evolve", "--speed", "10", "--resume", "--out", str(tmp_path / "nothing")], "nothing to resume"))
    for arguments, named in cases:
        assert main(arguments) == EXIT_USAGE, arguments
        error = capsys.readouterr().err
        assert named in error and "Traceback" not in error and error.count("\n") == 1, (arguments, error)


def test_pool_workers_exit_when_their_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, time\n"
        "from robur_opt.ga.executor import ProcessPoolExecutor\n"
        "if __name__ == '__main__':\n"
        "    ex = ProcessPoolExecutor(factory=None, workers=2)\n"
        "    pids = {ex.pool.submit(os.getpid).result() for _ in range(8)}\n"
        "    print(' '.join(map(str, pids)), flush=True)\n"
        "    time.sleep(600)\n")
    parent = subprocess.Popen([PYTHON, str(script)], stdout=subprocess.PIPE, text=True)
    workers = [int(p) for p in parent.stdout.readline().split()]
    assert workers
    parent.kill()   # SIGKILL: no clean-up runs in the parent
    parent.wait()
    deadline = time.monotonic() + 15
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in workers if _alive(pid)]
    assert not alive, f"orphaned workers {alive}"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False

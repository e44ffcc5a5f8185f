"""Regression tests of issue 32, each defect reproduced with the real command or call that showed it.

No command may hang or leave a child behind; no set-points from a damaged or mixed solve; the Python API
refuses what the command line refuses, by name, before any work."""

from __future__ import annotations

import dataclasses
import errno
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import robur_opt as ro
from robur_opt.runtime import codegen, settings
from robur_opt.cli.main import main
from robur_opt.errors import EXIT_INTERRUPTED, EXIT_USAGE, UserInputError
from robur_opt.io import FileSet, speed_label
from robur_opt.ocp.interval_derivatives import IntervalFunctions
from robur_opt.ocp.solve_files import DIGEST_KEY, read_solve_set
from robur_opt.study.settings import StudyTask

PYTHON = sys.executable
SMALL = ["--set", "flight.duration_s=0.3"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
            and p.name != ".robur-opt.lock"}


def group_members(group: int) -> list[int]:
    """The live processes of process group ``group`` (zombies left out: they hold nothing)."""
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == group and fields[0] != "Z":
                members.append(int(entry.name))
    return members


def start_alone(arguments: list[str], env: dict | None = None) -> subprocess.Popen:
    """The command in a process group of its own."""
    return subprocess.Popen([PYTHON, "-m", "robur_opt.cli.main", *arguments], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, **(env or {})})


def finish(process: subprocess.Popen, timeout: float) -> tuple[int, str, list[int]]:
    """A command's status and stderr once it exited (within ``timeout`` s, else it hung: killed, failed),
    and what of its process group is still alive a moment later (killed too)."""
    try:
        _, error = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise AssertionError(f"{process.args[3:]} did not exit within {timeout} s")
    time.sleep(0.2)
    left = group_members(process.pid)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return process.returncode, error, left


def run_alone(arguments: list[str], timeout: float = 60, env: dict | None = None) -> tuple[int, str, list[int]]:
    """:func:`start_alone`, then :func:`finish`."""
    return finish(start_alone(arguments, env), timeout)


# -- no hang, no child left -------------------------------------------------------------------------------

REFUSED = [
    ["solve", "--speed", "10", "--degree", "9"],
    ["solve", "--speed", "10", "--N", "1"],
    ["solve", "--speed", "10", "--tol", "-1"],
    ["solve", "--speed", "10", "--warm-start", "MISSING"],
    ["solve", "--speed", "10", "--mechanism", "--wind-tunnel"],
]
OTHERS = [
    ["sweep", "--speeds", "10", "--N", "1"],
    ["export", "MISSING", "--out", "OUT/m.csv"],
    ["sensitivity", "MISSING", "--out", "OUT/s"],
    ["demo", "--N", "1"],
    ["study", "--speeds", "10", "--runs", "0"],
    ["evolve", "--speed", "10", "--population", "3"],
    ["simulate", "--speed", "-3"],
    ["size", "--speeds", "-3"],
    ["linkage", "check", "--a", "-1"],
]


def test_every_refused_command_exits_at_once_with_no_child_left(tmp_path):
    """The figure renderer was forked before the input checks, and a SIGTERM that reached it before its own
    handler was set was lost: 3 to 5 refused solves in 10 then waited for it for ever."""
    started = []
    for k, arguments in enumerate(REFUSED * 2 + OTHERS):   # side by side: each takes a second of imports
        arguments = [a.replace("MISSING", str(tmp_path / "missing")).replace("OUT", str(tmp_path)) for a in arguments]
        arguments = arguments + ([] if "--out" in arguments or arguments[0] == "linkage" else
                                 ["--out", str(tmp_path / f"out{k}")])
        started.append((arguments, start_alone(arguments)))
    for arguments, process in started:
        status, error, left = finish(process, timeout=60)
        assert status == EXIT_USAGE, (arguments, error)
        assert "Traceback" not in error and error.strip().count("\n") == 0, (arguments, error)
        assert not left, (arguments, f"processes left behind: {left}")


def test_sigterm_stops_a_study_on_the_process_pool_at_once(tmp_path):
    """The pool's runs went on for 37 s after SIGTERM and wrote two more stages."""
    out = tmp_path / "study"
    process = subprocess.Popen([PYTHON, "-m", "robur_opt.cli.main", "study", "--speeds", "8", "12", "--runs", "1",
                                "--population", "8", "--generations", "2", "--stages", "ga,polish,ocp",
                                "--executor", "process", "--out", str(out)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/ga/*")) and time.monotonic() < deadline:   # the runs are under way
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()[1]
    sent = time.perf_counter()
    process.send_signal(signal.SIGTERM)
    _, error = process.communicate(timeout=30)
    stopped = time.perf_counter() - sent
    assert process.returncode == EXIT_INTERRUPTED, error
    assert stopped < 5, stopped
    time.sleep(0.3)
    assert not group_members(process.pid)
    stages = sorted(p.name for p in out.glob("runs/*/*.json"))
    time.sleep(3)
    assert sorted(p.name for p in out.glob("runs/*/*.json")) == stages   # nothing goes on computing


def test_a_killed_background_builder_takes_its_compilers_with_it(tmp_path, monkeypatch):
    """``kill -9`` of the detached builder left its gcc children running (1.37 GB, 85 s more)."""
    from robur_opt.runtime import background_build

    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 40)
    expression = x
    for k in range(300):   # enough C for gcc to run a few seconds
        expression = ca.sin(expression * (1 + k % 7) + ca.cos(expression[::-1]))
    library = tmp_path / "robur_kill_probe.so"
    assert background_build.start(library, [ca.Function("robur_kill_probe", [x], [expression])], ["-O2", "-fPIC",
                                  "-shared"], "robur_kill_probe")
    builder = int(json.loads(background_build.lock_path(library).read_text())["pid"])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(group_members(builder)) < 3:   # the builder, its watchdog, gcc
        time.sleep(0.05)
    assert len(group_members(builder)) >= 3, "the builder started no compiler"
    os.kill(builder, signal.SIGKILL)
    deadline = time.monotonic() + 5
    while group_members(builder) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not group_members(builder)
    assert not library.exists()


# -- data loss ----------------------------------------------------------------------------------------------

def test_the_demo_refuses_a_folder_holding_a_users_files(tmp_path, capsys):
    out = tmp_path / "mine"
    (out / "ga").mkdir(parents=True)
    (out / "ga" / "archive.csv").write_text("my own GA run\n")
    (out / "ocp").mkdir()
    (out / "ocp" / "solution.json").write_text("{}\n")
    before = snapshot(out)
    assert main(["demo", "--out", str(out)]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert "--overwrite" in error and "ga" in error
    assert snapshot(out) == before


def test_speeds_that_round_alike_get_folders_of_their_own(tmp_path):
    """10 and 10.000001 m/s shared one run folder: a sweep kept one solve of the two, and the same study run
    again was refused as "other settings"."""
    assert speed_label(10.0) == "10" and speed_label(12.5) == "12.5"
    names = {StudyTask(speed, 0, True).name for speed in (10.0, 10.000001, 10.0000001)}
    assert len(names) == 3
    assert float(speed_label(10.000001)) == 10.000001
    out = tmp_path / "study"
    arguments = ["study", "--speeds", "10", "10.000001", "--runs", "1", "--population", "4", "--generations", "0",
                 "--stages", "ga", "--executor", "inprocess", *SMALL, "--out", str(out)]
    assert main(arguments) == 0
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["v10.000001_run0_folding", "v10_run0_folding"]
    before = (out / "study.csv").read_text()
    assert main(arguments) == 0 and (out / "study.csv").read_text() == before   # resumed, not refused


# -- silent wrong answers: a solve set is cross-checked ----------------------------------------------------

def _copy(solved: Path, folder: Path) -> Path:
    shutil.copytree(solved, folder)
    return folder


def _rewrite_npz(path: Path, change) -> None:
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    np.savez(path, **change(arrays))


def test_a_solve_set_whose_members_disagree_is_refused_by_name(solved_wind_tunnel, tmp_path, capsys):
    assert read_solve_set(solved_wind_tunnel).record[DIGEST_KEY]   # the solve wrote its digests
    halved = _copy(solved_wind_tunnel, tmp_path / "halved")
    n = len(np.load(halved / "trajectory.npz")["t"])
    _rewrite_npz(halved / "trajectory.npz",
                 lambda a: {k: v[: n // 2] if v.ndim and v.shape[0] == n else v for k, v in a.items()})
    doubled = _copy(solved_wind_tunnel, tmp_path / "doubled")
    record = json.loads((doubled / "solution.json").read_text())
    record["period_s"] *= 2
    (doubled / "solution.json").write_text(json.dumps(record))
    undigested = _copy(solved_wind_tunnel, tmp_path / "undigested")   # as a folder written before the digests
    del record[DIGEST_KEY]
    (undigested / "solution.json").write_text(json.dumps(record))
    short = _copy(solved_wind_tunnel, tmp_path / "short")
    _rewrite_npz(short / "ocp_solution.npz", lambda a: {**a, "lam_g": a["lam_g"][:-3]})
    strings = _copy(solved_wind_tunnel, tmp_path / "strings")
    _rewrite_npz(strings / "ocp_solution.npz", lambda a: {**a, "w": a["w"].astype(str)})
    cases = [(halved, "trajectory.npz"), (doubled, "solution.json"), (undigested, "period_s"),
             (short, "ocp_solution.npz"), (strings, "ocp_solution.npz")]
    for folder, named in cases:
        out = tmp_path / f"{folder.name}.csv"
        assert main(["export", str(folder), "--force", "--out", str(out)]) == EXIT_USAGE, folder
        error = capsys.readouterr().err
        assert named in error and error.count("\n") == 1, (folder, error)
        assert not out.exists()
        assert main(["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--warm-start", str(folder),
                     "--out", str(tmp_path / f"warm_{folder.name}")]) == EXIT_USAGE, folder
        assert named in capsys.readouterr().err


def test_a_warm_start_of_the_wrong_length_is_refused_by_the_solver(solved_wind_tunnel, tmp_path, capsys):
    """The multipliers are checked against the problem itself, whatever file or dict they came from."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.collocation import Collocation
    from robur_opt.ocp.periodic_flight import FlightOCPSettings
    from robur_opt.ocp.run import solve_wingbeat, warm_start_from
    from robur_opt.ocp.seed import default_seed

    warm = warm_start_from(solved_wind_tunnel)
    warm["lam_g"] = warm["lam_g"][:-3]
    model = default_flight_model()
    with pytest.raises(UserInputError, match="lam_g"):
        solve_wingbeat(model, FlightOCPSettings(10.0, wind_tunnel=True), Collocation(8, 3, "radau"),
                       default_seed(model, 10.0), warm_start=warm)


def test_export_bounds_its_size_before_any_work(solved_wind_tunnel, tmp_path, capsys):
    started = time.perf_counter()
    assert main(["export", str(solved_wind_tunnel), "--rate", "100000", "--periods", "1000", "--force",
                 "--out", str(tmp_path / "big.csv")]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert "--rate" in error and "--periods" in error and "rows" in error
    assert time.perf_counter() - started < 10 and not (tmp_path / "big.csv").exists()


def test_a_motor_file_the_solve_does_not_use_is_refused(tmp_path, capsys):
    assert main(["solve", "--speed", "10", "--motor", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "s")]) \
        == EXIT_USAGE
    assert "--motor" in capsys.readouterr().err


def test_a_damaged_study_stage_is_refused_by_name(tmp_path, capsys):
    out = tmp_path / "study"
    arguments = ["study", "--speeds", "10", "--runs", "1", "--population", "4", "--generations", "0", "--stages",
                 "ga", "--executor", "inprocess", *SMALL, "--out", str(out)]
    assert main(arguments) == 0
    stage = next(out.glob("runs/*/ga.json"))
    good = json.loads(stage.read_text())
    for answer in ({}, {**good["answer"], "specific_power_W_per_kg": "fast"}):
        stage.write_text(json.dumps({**good, "answer": answer}))
        assert main(arguments) == EXIT_USAGE
        error = capsys.readouterr().err
        assert str(stage) in error and error.count("\n") == 1
    undigested = {key: value for key, value in good.items() if key != "answer_sha256"}
    stage.write_text(json.dumps({**undigested, "answer": {**good["answer"], "found": "yes"}}))
    assert main(arguments) == EXIT_USAGE
    assert "answer.found" in capsys.readouterr().err
    stage.write_text(json.dumps(good))
    assert main(arguments) == 0


# -- the Python API as strict as the command line ------------------------------------------------------------

@pytest.fixture(scope="module")
def api_solution():
    """A verified wind-tunnel answer in memory (N = 8)."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.seed import default_seed

    seed = default_seed(default_flight_model(), 10.0)
    return ro.solve(seed, intervals=8, speed_m_s=10.0, wind_tunnel=True), seed


BAD_SAMPLES = [math.nan, 2.5, 10**9, -1, 1, True, "200", None]
BAD_EXPORTS = [dict(rate_Hz=0), dict(rate_Hz=-5), dict(rate_Hz=1e-9), dict(rate_Hz=math.nan), dict(rate_Hz=math.inf),
               dict(rate_Hz="1000"), dict(periods=0), dict(periods=-1), dict(periods=2.5), dict(periods=True),
               dict(rate_Hz=100000, periods=1000), dict(path="."), dict(path="motors.json"), dict(path=3),
               dict(motor="MISSING"), dict(motor=42)]


def test_the_solutions_calls_refuse_bad_arguments_by_name(api_solution, tmp_path):
    solution, _ = api_solution
    for points in BAD_SAMPLES:
        with pytest.raises(UserInputError, match="points"):
            solution.sample(points)
    assert len(solution.sample(3)["t"]) == 3
    for change in BAD_EXPORTS:
        arguments = {"path": tmp_path / "m.csv", "rate_Hz": 200.0, "periods": 1, "force": True, **change}
        if arguments.get("motor") == "MISSING":
            arguments["motor"] = str(tmp_path / "missing_motor.toml")
        named = next(iter(change))
        with pytest.raises(UserInputError, match=named if named != "path" else "path|folder"):
            solution.export(**arguments)
        assert not (tmp_path / "m.csv").exists()
    written = solution.export(tmp_path / "m.csv", rate_Hz=200.0, periods=2, force=True)
    rows = len(np.loadtxt(written, delimiter=",", skiprows=1))
    assert rows == 2 * round(solution.period_s * 200.0)


def test_solve_evolve_seed_and_study_refuse_bad_arguments_before_any_work(api_solution, tmp_path, monkeypatch):
    _, seed = api_solution
    seed = dataclasses.replace(seed, speed_m_s=10.0)
    import robur_opt.pipeline as pipeline

    def no_work(*args, **kwargs):
        raise AssertionError("the solve started")
    monkeypatch.setattr(pipeline, "solve_wingbeat", no_work)
    monkeypatch.setattr(pipeline, "run_ga", no_work)
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for arguments, named in ((dict(intervals=2.5), "intervals"), (dict(intervals="25"), "intervals"),
                             (dict(degree=7), "degree"), (dict(speed_m_s=math.nan), "speed_m_s"),
                             (dict(out=a_file), "out"), (dict(out=3), "out"), (dict(motor="motor.toml"), "motor")):
        with pytest.raises(UserInputError, match=named):
            ro.solve(seed, **arguments)
    with pytest.raises(UserInputError, match="seed"):
        ro.solve("not a seed")
    for arguments, named in ((dict(speed_m_s=math.nan), "speed_m_s"), (dict(speed_m_s=10, population=5), "population"),
                             (dict(speed_m_s=10, generations=-1), "generations"), (dict(speed_m_s=10, seed=1.5), "seed"),
                             (dict(speed_m_s=10, executor="threads"), "executor"),
                             (dict(speed_m_s=10, epsilon=(0.1,)), "epsilon"),
                             (dict(speed_m_s=10, folding="yes"), "folding")):
        with pytest.raises(UserInputError, match=named):
            ro.evolve(**arguments)
    for arguments, named in ((dict(runs=0), "runs"), (dict(runs=2.5), "runs"), (dict(speeds_m_s=(10, 10)), "speeds"),
                             (dict(speeds_m_s=(math.inf,)), "speeds"), (dict(stages=("ocp",)), "stages"),
                             (dict(population=7), "population"), (dict(intervals=1), "intervals")):
        with pytest.raises(UserInputError, match=named):
            ro.run_study(ro.StudySettings(**{"speeds_m_s": (10,), **arguments}), tmp_path / "study")
    run = ro.GARun.__new__(ro.GARun)
    for pick, tolerance, named in ((2.5, 1.0, "pick"), ("min-power", math.nan, "tolerance_m"), (None, 1.0, "pick")):
        with pytest.raises(UserInputError, match=named):
            run.seed(pick, tolerance)


# -- the environment, and the compile cache ------------------------------------------------------------------

@pytest.mark.parametrize("name, bad", [("ROBUR_OPT_THREADS", "999"), ("ROBUR_OPT_THREADS", "two"),
                                       ("ROBUR_OPT_WORKERS", "0"), ("ROBUR_OPT_NO_COMPILE", "maybe"),
                                       ("ROBUR_OPT_POINT_LANES", "2"), ("ROBUR_OPT_MAP", "gpu")])
def test_a_bad_environment_variable_is_one_line_before_any_work(name, bad, monkeypatch, capsys, tmp_path):
    monkeypatch.setenv(name, bad)
    with pytest.raises(UserInputError, match=f"{name}='{bad}'"):
        settings.check_all()
    assert main(["solve", "--speed", "10", "--wind-tunnel", "--N", "4", "--out", str(tmp_path / "s")]) == EXIT_USAGE
    error = capsys.readouterr().err
    assert name in error and error.count("\n") == 1 and not (tmp_path / "s" / "solution.json").exists()


def test_an_empty_environment_variable_means_unset(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    for name in ("ROBUR_OPT_CACHE", "ROBUR_OPT_THREADS", "ROBUR_OPT_WORKERS", "ROBUR_OPT_NO_COMPILE",
                 "ROBUR_OPT_POINT_LANES", "ROBUR_OPT_LANE_PROGRAMS", "ROBUR_OPT_MAP", "ROBUR_OPT_CFLAGS"):
        monkeypatch.setenv(name, "")
    settings.check_all()
    assert codegen.cache_folder() == Path.home() / ".cache" / "robur-opt"   # not the working folder
    assert settings.interval_threads() is None and settings.workers() is None
    assert not settings.no_compile() and settings.point_lanes() and settings.lane_programs()
    assert settings.population_map() == "thread"
    assert settings.flags("ROBUR_OPT_CFLAGS", "-O2") == ("-O2",)


def test_an_unwritable_cache_falls_back_for_real(tmp_path):
    """A cache folder that takes no file (here: below a file, as a read-only mount would be): the run says so
    once and solves in the virtual machine, where it exited 2 on a temporary file in that folder."""
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    status, error, left = run_alone(["solve", "--speed", "10", "--wind-tunnel", "--N", "4", "--max-iter", "5",
                                        "--out", str(tmp_path / "solve")], timeout=300,
                                       env={"ROBUR_OPT_CACHE": str(blocker / "cache"), "ROBUR_OPT_NO_COMPILE": ""})
    assert status in (0, 5, 6), error   # solved (converged or not), not refused
    assert error.count("is not writable") == 1 and "Traceback" not in error and not left
    assert json.loads((tmp_path / "solve" / "solution.json").read_text())["solver"]["interval_functions"] \
        == "virtual machine"


def _pair(name: str) -> tuple[ca.Function, ca.Function]:
    x = ca.SX.sym("x", 2)
    return (ca.Function(f"{name}_jac", [x], [ca.sin(x)]), ca.Function(f"{name}_hess", [x], [ca.cos(x)]))


def test_a_derivatives_file_of_another_problem_is_derived_again(monkeypatch, tmp_path):
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    z = ca.SX.sym("z")
    interval = ca.Function("interval", [z], [2 * z])
    derived = []

    def derive():
        derived.append(1)
        return _pair("interval")
    first = IntervalFunctions(interval, derive, key="problem-a")
    assert first.jacobian.name() == "interval_jac" and len(derived) == 1
    assert IntervalFunctions(interval, derive, key="problem-a").jacobian is not None and len(derived) == 1  # loaded
    other = IntervalFunctions(interval, derive, key="problem-b")
    shutil.copy(first._cache_path(), other._cache_path())   # problem a's file under problem b's name
    assert other.hessian.name() == "interval_hess" and len(derived) == 2


@pytest.fixture
def full_disk(tmp_path):
    """A 64 kB file system (tmpfs; needs root, as this machine and CI have: else skipped)."""
    folder = tmp_path / "small"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (not root)")
    yield folder
    subprocess.run(["umount", "-l", str(folder)], capture_output=True)   # lazily: a failed test may hold a file


def test_a_full_disk_leaves_no_truncated_cache_file_and_names_the_path(monkeypatch, full_disk):
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(full_disk))
    z = ca.SX.sym("z", 30)
    big = z
    for k in range(60):   # a serialisation far larger than the disk
        big = ca.sin(big * (k + 1)) + ca.cos(big[::-1])
    interval = ca.Function("interval", [z], [big])
    pair = (ca.Function("interval_jac", [z], [ca.jacobian(big, z)]), ca.Function("interval_hess", [z], [big * 2]))
    functions = IntervalFunctions(interval, lambda: pair, key="full-disk")
    assert functions.jacobian.name() == "interval_jac"   # the solve goes on
    assert not list(full_disk.iterdir())   # no file under its final name, no temporary left
    with pytest.raises(OSError) as raised:
        with FileSet() as files:
            files.write_bytes(full_disk / "answer.json", b"x" * 200_000)
    assert raised.value.filename == str(full_disk / "answer.json") and raised.value.errno == errno.ENOSPC
    assert not list(full_disk.iterdir())

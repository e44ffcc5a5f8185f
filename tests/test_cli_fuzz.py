"""Fuzzing the command line: mutated arguments and mutated input files (TOML, JSON, CSV, NPZ) against every
subcommand on small budgets.  Whatever the mutation, the command must

* return 0 or a documented exit status (never the internal-error status),
* print no traceback,
* change no file outside its ``--out`` (its inputs included),
* and, when it fails, change no file that was in ``--out`` before it ran.

Hypothesis is derandomised (the same examples on every run, so CI is reproducible); the default run takes a
few examples per subcommand, the ``slow`` test many more (``pytest -m slow tests/test_cli_fuzz.py``).
"""

from __future__ import annotations

import contextlib
import io
import re
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robur_opt.cli.main import main
from robur_opt.errors import EXIT_CODES, EXIT_INTERNAL

DATA = Path(__file__).resolve().parents[1] / "robur_opt" / "data"
SMALL = ["--set", "flight.duration_s=0.3"]
GA_SMALL = ["--population", "4", "--generations", "0", "--executor", "inprocess"]

# Each subcommand on a small budget; IN stands for the inputs folder, OUT for the output folder.
TEMPLATES: dict[str, list[str]] = {
    "linkage check": ["linkage", "check", "--a", "0.02", "--b", "0.018", "--L", "0.045", "--theta-max", "60"],
    "linkage plot": ["linkage", "plot", "--phi", "30", "50", "--out", "OUT/theta.png"],
    "simulate": ["simulate", "--config", "IN/vehicle.toml", *SMALL, "--speed", "10", "--param", "frequency_Hz=5",
                 "--out", "OUT"],
    "simulate wind tunnel": ["simulate", "--wind-tunnel", "--pitch", "3", "--config", "IN/vehicle.toml", "--out", "OUT"],
    "evolve": ["evolve", "--speed", "10", *GA_SMALL, "--config", "IN/vehicle.toml", *SMALL, "--out", "OUT"],
    "evolve resume": ["evolve", "--speed", "10", *GA_SMALL, *SMALL, "--resume", "--out", "OUT/run"],
    "study": ["study", "--speeds", "10", "--runs", "1", *GA_SMALL, "--config", "IN/vehicle.toml", *SMALL,
              "--out", "OUT"],
    "solve": ["solve", "--speed", "10", "--wind-tunnel", "--N", "4", "--max-iter", "3", "--config",
              "IN/vehicle.toml", *SMALL, "--out", "OUT"],
    "solve seeded": ["solve", "--speed", "10", "--wind-tunnel", "--N", "4", "--max-iter", "3", "--seed-from", "IN/ga",
                     "--pick", "min-power", *SMALL, "--out", "OUT"],
    "solve warm": ["solve", "--speed", "10", "--wind-tunnel", "--N", "8", "--max-iter", "3", "--warm-start",
                   "IN/solved", *SMALL, "--out", "OUT"],
    "sweep": ["sweep", "--speeds", "10", "--folding", "on", "--wind-tunnel", "--N", "4", "--max-iter", "2", *SMALL,
              "--out", "OUT"],
    "export": ["export", "IN/solved", "--rate", "200", "--periods", "2", "--motor", "IN/motor.toml", "--force",
               "--out", "OUT/motors.csv"],
    "sensitivity": ["sensitivity", "IN/solved", "--out", "OUT"],
}
# the input files each template reads (what the file mutations act on)
READS = {
    "simulate": ["vehicle.toml"], "simulate wind tunnel": ["vehicle.toml"], "evolve": ["vehicle.toml"],
    "study": ["vehicle.toml"], "solve": ["vehicle.toml"], "solve seeded": ["ga/archive.csv"],
    "solve warm": ["solved/solution.json", "solved/ocp_solution.npz"],
    "export": ["solved/solution.json", "solved/trajectory.npz", "motor.toml"],
    "sensitivity": ["solved/solution.json"],
    "evolve resume": ["run/checkpoint.json", "run/checkpoint_gen0.npz"],
}
TOKENS = ["nan", "inf", "-inf", "-1", "0", "1e9", "1e-12", "", "abc", "3.5", "[1, 2]", "10", "x=y", "=",
          "IN/vehicle.toml", "IN/missing", "IN/solved/solution.json", "/dev/null", "OUT", "--force"]
FLAGS = ["--no-folding", "--free-morphology", "--sinusoidal", "--mechanism", "--resume", "--overwrite", "--json",
         "--both-folding", "--wind-tunnel", "--mechanism-check"]
NUMBER = re.compile(rb"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?")


@pytest.fixture(scope="module")
def world(tmp_path_factory, solved_wind_tunnel) -> Path:
    """The valid inputs every example starts from: configs, a solve, a GA archive and a resumable run."""
    root = tmp_path_factory.mktemp("fuzz_inputs")
    shutil.copy(DATA / "vehicle.toml", root / "vehicle.toml")
    shutil.copy(DATA / "motor.toml", root / "motor.toml")
    shutil.copytree(solved_wind_tunnel, root / "solved")
    assert main(["evolve", "--speed", "10", *GA_SMALL, *SMALL, "--out", str(root / "ga")]) in (0, 4)
    assert main(["evolve", "--speed", "10", *GA_SMALL, *SMALL, "--out", str(root / "run")]) in (0, 4)
    shutil.copytree(root / "run", root / "out_run")   # a resumable run inside OUT (the resume template)
    return root


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
            and p.name != ".robur-opt.lock"}


def mutate_bytes(data: bytes, kind: str, position: float, token: str) -> bytes:
    """One mutation of a file's bytes: truncate, flip a byte, replace a number by a token, drop a line."""
    at = int(position * max(len(data) - 1, 0))
    if kind == "truncate":
        return data[:at]
    if kind == "flip":
        return data[:at] + bytes([data[at] ^ 0x5A]) + data[at + 1:] if data else data
    if kind == "number":
        numbers = list(NUMBER.finditer(data))
        if not numbers:
            return data
        match = numbers[int(position * (len(numbers) - 1))]
        return data[:match.start()] + token.encode() + data[match.end():]
    lines = data.split(b"\n")
    del lines[int(position * (len(lines) - 1))]
    return b"\n".join(lines)


mutation = st.fixed_dictionaries({
    "argument": st.one_of(st.none(), st.tuples(st.sampled_from(["replace", "delete", "duplicate", "flag"]),
                                               st.floats(0, 1), st.sampled_from(TOKENS), st.sampled_from(FLAGS))),
    "file": st.one_of(st.none(), st.tuples(st.floats(0, 1), st.sampled_from(["truncate", "flip", "number", "line"]),
                                           st.floats(0, 1), st.sampled_from(TOKENS))),
})


def mutate_arguments(arguments: list[str], change) -> list[str]:
    if change is None:
        return arguments
    kind, position, token, flag = change
    arguments = list(arguments)
    values = [i for i, a in enumerate(arguments) if i > 0 and not a.startswith("--")] or [0]
    i = values[int(position * (len(values) - 1))]
    if kind == "replace":
        arguments[i] = token
    elif kind == "delete":
        del arguments[i]
    elif kind == "duplicate":
        arguments.insert(i, arguments[i])
    else:
        arguments.insert(int(position * len(arguments)), flag)
    return arguments


def run_example(name: str, example: dict, world: Path, scratch: Path) -> int:
    """Lay out the inputs, apply the mutations, run the command, check the four promises."""
    if scratch.exists():
        shutil.rmtree(scratch)
    inputs, out = scratch / "in", scratch / "out"
    shutil.copytree(world, inputs, ignore=shutil.ignore_patterns("out_run"))
    out.mkdir(parents=True)
    (out / "keep.txt").write_text("a file the user had here")
    (out / "motors.csv").write_text("an earlier export\n")
    (out / "motors.json").write_text("{}\n")
    shutil.copytree(world / "out_run", out / "run")
    if example["file"] is not None and READS.get(name):
        which, kind, position, token = example["file"]
        reads = READS[name]
        target = inputs / reads[int(which * (len(reads) - 1))]
        if name == "evolve resume":
            target = out / "run" / target.name
        target.write_bytes(mutate_bytes(target.read_bytes(), kind, position, token))
    arguments = mutate_arguments(TEMPLATES[name], example["argument"])
    arguments = [a.replace("IN", str(inputs), 1) if a.startswith("IN") else
                 a.replace("OUT", str(out), 1) if a.startswith("OUT") else a for a in arguments]
    inputs_before, out_before = snapshot(inputs), snapshot(out)
    stderr, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        status = main(arguments)
    text = stderr.getvalue()
    assert status in EXIT_CODES and status != EXIT_INTERNAL, (arguments, status, text[-3000:])
    assert "Traceback" not in text, (arguments, text[-3000:])
    assert snapshot(inputs) == inputs_before, (arguments, "an input changed")
    if status != 0:
        after = snapshot(out)
        changed = [k for k, v in out_before.items() if after.get(k) != v]
        assert not changed, (arguments, status, f"pre-existing files in --out changed: {changed}", text[-2000:])
    return status


EXPENSIVE = {"solve", "solve seeded", "solve warm", "sweep", "study"}   # a solve or a study when valid


@pytest.mark.parametrize("name", list(TEMPLATES))
def test_every_subcommand_survives_mutated_input(name, world, tmp_path):
    @settings(max_examples=2 if name in EXPENSIVE else 4, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(example=mutation)
    def check(example):
        run_example(name, example, world, tmp_path / "example")
    check()


@pytest.mark.slow
@pytest.mark.parametrize("name", list(TEMPLATES))
def test_every_subcommand_survives_mutated_input_long(name, world, tmp_path):
    @settings(max_examples=80, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(example=mutation)
    def check(example):
        run_example(name, example, world, tmp_path / "example")
    check()


def test_the_unmutated_templates_succeed(world, tmp_path):
    """The fuzz starts from valid commands: unmutated, the cheap ones succeed (a test that could not fail
    would be one whose every example is refused at the first argument)."""
    for name in ("linkage check", "simulate", "export", "evolve", "evolve resume"):
        assert run_example(name, {"argument": None, "file": None}, world, tmp_path / name.replace(" ", "_")) == 0

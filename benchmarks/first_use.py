"""What a new user waits for, from an empty cache and again from the cache it filled: ``robur-opt demo``,
``robur-opt solve --speed 10`` and ``robur-opt solve --speed 10 --mechanism --N 25`` (and, with
``--install``, ``pip install -e .`` into a new virtual environment), each a separate process as a user's
command is, with its wall time, the peak memory of it and the compilers it waited for, and what its records
say it spent building and in IPOPT.

    python benchmarks/first_use.py [--only demo solve mechanism] [--install]

Every empty cache is a temporary folder (``ROBUR_OPT_CACHE``), so the user's own cache is neither used nor
touched.  Between a cold run and its warm one the benchmark waits for the background builds the cold run left
(their time is printed): the warm run is what a user gets once they ended.  The issue's aims (#35): the demo
at most 40 s cold and 15 s warm, the mechanism's first solve at most 90 s cold and 30 s warm.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from robur_opt.runtime import background_build

AIMS_S = {"demo": (40.0, 15.0), "mechanism": (90.0, 30.0), "solve": (None, 5.0)}
"""(cold, warm) wall-time aims [s] per command (None: none stated)."""


def command(kind: str, out: Path) -> list[str]:
    """The user's command line of ``kind``, writing into ``out``."""
    cli = [sys.executable, "-m", "robur_opt.cli.main"]
    if kind == "demo":
        return [*cli, "demo", "--out", str(out)]
    if kind == "solve":
        return [*cli, "solve", "--speed", "10", "--out", str(out)]
    return [*cli, "solve", "--speed", "10", "--mechanism", "--N", "25", "--out", str(out)]


MEASURED = ("import resource, subprocess, sys; code = subprocess.run(sys.argv[1:]).returncode; "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(code)")
"""A wrapper process that runs the command and prints, last on its standard error, the peak resident memory
[kB] of the largest process among the command and the children it waited for (gcc in the foreground)."""


def timed(arguments: list[str], environment: dict[str, str]) -> tuple[float, float]:
    """Run ``arguments``; its wall time [s] and peak memory [MB] (see :data:`MEASURED`).  A failure ends the
    benchmark with its message."""
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", MEASURED, *arguments], env=environment, capture_output=True,
                            text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(arguments[2:5])} failed ({result.returncode}): {result.stderr[-800:]}")
    return wall, int(result.stderr.strip().splitlines()[-1]) / 1024.0


def wait_for_builds(cache: Path) -> float:
    """Wait for every background build in ``cache``; the seconds waited."""
    start = time.perf_counter()
    for lock in cache.glob(f"*{background_build.LOCK_SUFFIX}"):
        background_build.wait_for(lock.with_name(lock.name[: -len(background_build.LOCK_SUFFIX)]), timeout_s=1800)
    return time.perf_counter() - start


def records(kind: str, out: Path) -> str:
    """What the command's own records say of its time: build and IPOPT time, or the demo's stages."""
    if kind == "demo":
        summary = json.loads((out / "demo.json").read_text())
        stages = [f"{k} {summary[k]['wall_time_s']:.1f}" for k in ("ga", "sinusoid", "ocp", "mechanism")]
        return "stages [s]: " + ", ".join(stages)
    record = json.loads((out / "solution.json").read_text())
    text = f"build {record['build_time_s']:.1f} s, IPOPT {record['solve_time_s']:.1f} s"
    if kind == "mechanism":
        solves = [c["solve_time_s"] for c in record["mechanism_cost"]["combinations"]]
        text += f"; combinations {', '.join(f'{s:.1f}' for s in solves)} s"
    return f"{text}; {record['solver']['interval_functions']}"


def install_time(scratch: Path) -> float:
    """``pip install -e .`` of this checkout into a new virtual environment [s]."""
    venv = scratch / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    start = time.perf_counter()
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-e",
                    str(Path(__file__).resolve().parents[1])], check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=("demo", "solve", "mechanism"),
                        default=["demo", "solve", "mechanism"])
    parser.add_argument("--install", action="store_true", help="also time pip install -e . into a new venv")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        if args.install:
            print(f"pip install -e . into a new virtual environment: {install_time(scratch):.1f} s", flush=True)
        for kind in args.only:
            cache = scratch / f"cache-{kind}"
            environment = {**os.environ, "ROBUR_OPT_CACHE": str(cache)}
            for run in ("cold", "warm"):
                out = scratch / f"{kind}-{run}"
                wall, peak = timed(command(kind, out), environment)
                rows.append((kind, run, wall, peak, records(kind, out)))
                print(f"{kind} {run}: {wall:.1f} s", flush=True)
                if run == "cold":
                    print(f"  waited {wait_for_builds(cache):.1f} s for the background builds it left", flush=True)
    print(f"\n{'command':>10s} {'cache':>5s} {'wall [s]':>9s} {'aim [s]':>8s} {'peak [MB]':>10s}  its records")
    for kind, run, wall, peak, text in rows:
        aim = AIMS_S[kind][0 if run == "cold" else 1]
        print(f"{kind:>10s} {run:>5s} {wall:9.1f} {'-' if aim is None else f'{aim:.0f}':>8s} {peak:10.0f}  {text}")


if __name__ == "__main__":
    main()

"""What a new user waits for: ``robur-opt solve --speed 10`` end to end, with an empty cache (first use:
the airfoil fit and the interval derivatives made, this run in CasADi's virtual machine, the compiled
library started in the background once its solve has ended) and again with the cache it filled (after the
background build ended: its time is printed), beside the solve's own IPOPT time; the issue's aims are at
most 2x the IPOPT time cold and at most 5 s in all when cached.  A last row, ``--compile never`` with
another empty cache, is the same first run with no library asked for: its IPOPT time is the virtual
machine's with nothing beside it.

    python benchmarks/first_use.py [--speed 10] [--N 25] [--runs 1]

Each run is a separate process (imports included), as a user's command is.  The empty cache is a
temporary folder (``ROBUR_OPT_CACHE``), so the user's own cache is neither used nor touched.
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


def run_solve(cache: Path, out: Path, speed: float, intervals: int, compile_policy: str = "auto"
              ) -> dict[str, float]:
    """One ``robur-opt solve`` in its own process: wall time, and the record's build and IPOPT times."""
    environment = {**os.environ, "ROBUR_OPT_CACHE": str(cache)}
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "robur_opt.cli.main", "solve", "--speed", str(speed),
                             "--N", str(intervals), "--compile", compile_policy, "--out", str(out)],
                            env=environment, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"robur-opt solve failed ({result.returncode}): {result.stderr[-500:]}")
    record = json.loads((out / "solution.json").read_text())
    return {"wall_s": wall, "build_s": record["build_time_s"], "ipopt_s": record["solve_time_s"],
            "library": record["solver"]["interval_functions"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--N", type=int, default=25)
    parser.add_argument("--runs", type=int, default=1, help="cached runs after the cold one")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        cache, rows = Path(scratch) / "cache", []
        rows.append(("cold (empty cache)", run_solve(cache, Path(scratch) / "cold", args.speed, args.N)))
        start = time.perf_counter()
        for library in cache.glob("*.so.building"):
            background_build.wait_for(library.with_name(library.name[: -len(background_build.LOCK_SUFFIX)]))
        print(f"the background build ended {time.perf_counter() - start:.1f} s after the cold run")
        for k in range(args.runs):
            rows.append((f"cached, run {k + 1}", run_solve(cache, Path(scratch) / f"warm{k}", args.speed, args.N)))
        rows.append(("cold, no library", run_solve(Path(scratch) / "cache-never", Path(scratch) / "never",
                                                   args.speed, args.N, "never")))
    print(f"{'':>20s} {'wall [s]':>9s} {'build [s]':>10s} {'IPOPT [s]':>10s} {'wall/IPOPT':>11s}  interval functions")
    for label, row in rows:
        print(f"{label:>20s} {row['wall_s']:9.1f} {row['build_s']:10.1f} {row['ipopt_s']:10.2f} "
              f"{row['wall_s'] / row['ipopt_s']:11.1f}  {row['library']}")
    print("aims: cold wall <= 2x its IPOPT time; cached wall <= 5 s")


if __name__ == "__main__":
    main()

"""The multi-speed, multi-run study: for each speed and seed, the lowest-power archive member whose
horizontality is within the study's tolerance, and, with both folding settings, the power folding saves.

Output contract: ``study.csv``, a row per (speed, run, folding setting) with ``speed_m_s``, ``run``,
``folding`` (true/false), every gene, ``horizontality_m``, ``specific_power_W_per_kg``, ``frequency_Hz`` and
``found`` (false when no archive member met the tolerance; the figures are then empty).  Beside it
``folding_savings.csv`` (when both settings ran), ``study.json`` and the figures ``study_power.png``,
``study_wingbeat.png``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.io import FileSet
from robur_opt.models.wingbeat import GENE_NAMES

STUDY_COLUMNS = ["speed_m_s", "run", "folding", *GENE_NAMES, "horizontality_m", "specific_power_W_per_kg", "found"]


def best_member(archive_X: np.ndarray, archive_F: np.ndarray, tolerance_m: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The lowest-power member with horizontality <= tolerance (None if there is none)."""
    ok = archive_F[:, 0] <= tolerance_m
    if not ok.any():
        return None
    i = np.flatnonzero(ok)[np.argmin(archive_F[ok, 1])]
    return archive_X[i], archive_F[i]


def study_row(speed: float, run: int, folding: bool, best: tuple[np.ndarray, np.ndarray] | None) -> list[Any]:
    """One row of ``study.csv`` (``frequency_Hz`` is one of the genes)."""
    if best is None:
        return [speed, run, folding, *([float("nan")] * (len(GENE_NAMES) + 2)), False]
    x, f = best
    return [speed, run, folding, *map(float, x), float(f[0]), float(f[1]), True]


def folding_savings(rows: list[list[Any]]) -> list[list[Any]]:
    """Per speed: the best power over runs with and without folding, and what folding saves."""
    power = STUDY_COLUMNS.index("specific_power_W_per_kg")
    out = []
    for speed in sorted({r[0] for r in rows}):
        best = {}
        for folding in (True, False):
            values = [r[power] for r in rows if r[0] == speed and r[2] is folding and r[-1]]
            best[folding] = min(values) if values else float("nan")
        saved = best[False] - best[True]
        out.append([speed, best[True], best[False], saved, saved / best[False] if best[False] else float("nan")])
    return out


def write_study(folder: Path, rows: list[list[Any]], metadata: dict[str, Any]) -> list[Path]:
    """Write the study table, the folding savings (if both settings ran), the metadata and the figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with FileSet() as files:   # the tables and figures replace the old ones together
        paths = [files.write_csv(folder / "study.csv", STUDY_COLUMNS, rows)]
        savings = None
        if len({r[2] for r in rows}) == 2:
            savings = folding_savings(rows)
            paths.append(files.write_csv(folder / "folding_savings.csv",
                                   ["speed_m_s", "best_power_folding_W_per_kg", "best_power_no_folding_W_per_kg",
                                    "saved_W_per_kg", "saved_fraction"], savings))
        paths.append(files.write_json(folder / "study.json", {**metadata, "rows": [dict(zip(STUDY_COLUMNS, r)) for r in rows],
                                                        "folding_savings": savings}))
        column = {name: i for i, name in enumerate(STUDY_COLUMNS)}
        found = [r for r in rows if r[-1]]
        panels = [("specific_power_W_per_kg", "best power [W/kg]", 1.0), ("frequency_Hz", "frequency [Hz]", 1.0),
                  ("wing_area_m2", "wing area [m^2]", 1.0), ("aspect_ratio", "aspect ratio [-]", 1.0)]
        amplitude_panels = [(name, name.replace("_amplitude_rad", "").replace("_", " ") + " amplitude [deg]",
                             180.0 / math.pi) for name in GENE_NAMES if name.endswith("amplitude_rad")]
        for filename, group in (("study_power.png", panels), ("study_wingbeat.png", amplitude_panels)):
            figure, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
            for axis, (name, label, scale) in zip(axes.ravel(), group):
                for folding, marker in ((True, "o"), (False, "s")):
                    pts = [(r[0], r[column[name]] * scale) for r in found if r[2] is folding]
                    if pts:
                        xs, ys = zip(*pts)
                        axis.scatter(xs, ys, marker=marker, label="folding" if folding else "no folding", alpha=0.7)
                        speeds = sorted(set(xs))
                        best = [min((r for r in found if r[0] == s and r[2] is folding),
                                    key=lambda r: r[column["specific_power_W_per_kg"]])[column[name]] * scale for s in speeds]
                        axis.plot(speeds, best, "-", alpha=0.6)
                axis.set_ylabel(label)
                axis.grid(True, alpha=0.3)
            for axis in axes[-1]:
                axis.set_xlabel("speed [m/s]")
            axes[0, 0].legend()
            figure.suptitle("best individuals of each run (lines: the lowest-power run at each speed)")
            try:
                paths.append(files.save_figure(folder / filename, figure, dpi=100, bbox_inches="tight"))
            finally:
                plt.close(figure)
    return paths

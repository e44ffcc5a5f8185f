"""Files of a GA run.

Output contract: ``archive.csv`` (a row per archive member: a column per gene, the objective columns and the
derived figures: every ``*_rad`` gene again in degrees as ``*_deg``, and the recorded extras such as
``mean_power_W`` and ``total_mass_kg``), ``archive.json`` (the same rows with the run metadata: seed,
budget, speed, folding, epsilons, evaluations, wall time), ``evaluations.csv`` (every evaluated individual,
feasible or not, with its violation) and ``pareto.png``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.ga.checkpoint import CHECKPOINT_ARRAYS, CHECKPOINT_JSON
from robur_opt.ga.run import RunResult
from robur_opt.io import FileSet

RUN_OUTPUTS = ("archive.csv", "archive.json", "evaluations.csv", "pareto.png")


def run_files(folder: Path) -> list[Path]:
    """The files a GA run made in ``folder`` (its outputs and checkpoints): what ``--overwrite`` removes."""
    if not folder.is_dir():
        return []
    return [path for path in sorted(folder.iterdir()) if path.is_file() and
            (path.name in RUN_OUTPUTS or path.name == CHECKPOINT_JSON or CHECKPOINT_ARRAYS.fullmatch(path.name))]


def _extras_of(result: RunResult, X: np.ndarray) -> dict[str, np.ndarray]:
    """The recorded extra columns of the rows ``X`` (matched exactly against the evaluation records)."""
    names = [k[len("rec_extra_"):] for k in result.records if k.startswith("rec_extra_")]
    index = {row.tobytes(): i for i, row in enumerate(result.records["rec_X"])}
    rows = [index[row.tobytes()] for row in X]
    return {name: result.records[f"rec_extra_{name}"][rows] for name in names}


def archive_rows(result: RunResult, variable_names: tuple[str, ...], objective_names: tuple[str, ...]
                 ) -> tuple[list[str], list[list[Any]]]:
    """Column names and rows of the archive table."""
    extras = _extras_of(result, result.archive_X)
    extras = {k: v for k, v in extras.items() if not k.startswith("raw_") and k != "diverged"}
    degree_columns = [(i, name[:-4] + "_deg") for i, name in enumerate(variable_names) if name.endswith("_rad")]
    columns = list(variable_names) + list(objective_names) + [c for _, c in degree_columns] + list(extras)
    rows = []
    for k, (x, f) in enumerate(zip(result.archive_X, result.archive_F)):
        rows.append(list(x) + list(f) + [math.degrees(x[i]) for i, _ in degree_columns]
                    + [float(extras[name][k]) for name in extras])
    return columns, rows


def write_run_outputs(result: RunResult, folder: Path, variable_names: tuple[str, ...],
                      objective_names: tuple[str, ...], metadata: dict[str, Any]) -> list[Path]:
    """Write the archive (CSV, JSON), every evaluation (CSV) and the Pareto figure; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns, rows = archive_rows(result, variable_names, objective_names)
    with FileSet() as files:   # the four files replace the old ones together, or not at all
        paths = [files.write_csv(folder / "archive.csv", columns, rows)]
        info = {**metadata, "evaluations": result.evaluations, "generations": result.generations,
                "wall_time_s": result.wall_time_s, "archive_size": len(rows), "history": result.history,
                "members": [dict(zip(columns, row)) for row in rows]}
        paths.append(files.write_json(folder / "archive.json", info))
        rec = result.records
        extra_names = [k for k in rec if k.startswith("rec_extra_")]
        eval_columns = (["generation"] + list(variable_names) + list(objective_names) + ["violation", "feasible"]
                        + [k[len("rec_extra_"):] for k in extra_names])
        eval_rows = [[int(g)] + list(x) + list(f) + [float(v), bool(v <= 0)] + [float(rec[k][i]) for k in extra_names]
                     for i, (g, x, f, v) in enumerate(zip(rec["rec_generation"], rec["rec_X"], rec["rec_F"], rec["rec_violation"]))]
        paths.append(files.write_csv(folder / "evaluations.csv", eval_columns, eval_rows))
        figure, axis = plt.subplots(figsize=(7, 5))
        feasible = rec["rec_violation"] <= 0
        axis.scatter(rec["rec_F"][feasible, 0], rec["rec_F"][feasible, 1], s=6, c="0.75", label="evaluated (feasible)")
        axis.plot(result.archive_F[:, 0], result.archive_F[:, 1], "o-", color="C3", ms=4, label="epsilon archive")
        axis.set_xlabel(objective_names[0])
        axis.set_ylabel(objective_names[1])
        if len(result.archive_F):  # frame the archive, not the far-off evaluated points
            low, high = result.archive_F.min(axis=0), result.archive_F.max(axis=0)
            pad = 0.25 * np.maximum(high - low, 1e-9)
            axis.set_xlim(min(0.0, low[0] - pad[0]), high[0] + 2 * pad[0])
            axis.set_ylim(min(0.0, low[1] - pad[1]), high[1] + 2 * pad[1])
        axis.grid(True, alpha=0.3)
        axis.legend()
        axis.set_title(metadata.get("title", "Pareto front"))
        try:
            paths.append(files.save_figure(folder / "pareto.png", figure, dpi=110, bbox_inches="tight"))
        finally:
            plt.close(figure)
    return paths

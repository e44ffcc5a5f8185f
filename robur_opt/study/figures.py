"""The study's figures: power against speed by stage (with and without folding), and the wingbeat of the
last stage (frequency, wing area, aspect ratio, the four joint amplitudes) against speed; every run's answer
drawn, the line through the best run of each speed, the bar the run-to-run range."""

from __future__ import annotations

from typing import Any

import numpy as np

from robur_opt.study.settings import STAGES
from robur_opt.study.stages import AMPLITUDE_COLUMNS
from robur_opt.study.table import is_answer

STAGE_LABELS = {"ga": "GA (ten-second flight, energy-corrected)", "sinusoid": "polished sinusoid (periodic)",
                "ocp": "free-joint OCP", "mechanism": "mechanism in the loop (electrical)"}
WINGBEAT_PANELS = [("frequency_Hz", "frequency [Hz]"), ("wing_area_m2", "wing area [m^2]"),
                   ("aspect_ratio", "aspect ratio [-]"), ("specific_power_W_per_kg", "power [W/kg]")] + \
                  [(name, name.replace("_amplitude_deg", "").replace("_", " ") + " amplitude [deg]")
                   for name in AMPLITUDE_COLUMNS]


def _answered(rows: list[dict[str, Any]], stage: str, folding: bool) -> list[dict[str, Any]]:
    return [r for r in rows if r["stage"] == stage and r["folding"] is folding and is_answer(r)]


def _draw(axis: Any, rows: list[dict[str, Any]], column: str, label: str, colour: str, marker: str) -> None:
    """Every run (points), the range over runs (bars), the lowest-power run of each speed (line)."""
    if not rows:
        return
    speeds = sorted({r["speed_m_s"] for r in rows})
    axis.scatter([r["speed_m_s"] for r in rows], [r[column] for r in rows], color=colour, marker=marker, alpha=0.45,
                 s=18)
    best, low, high = [], [], []
    for speed in speeds:
        at = [r for r in rows if r["speed_m_s"] == speed]
        values = np.array([r[column] for r in at], float)
        best.append(min(at, key=lambda r: r["specific_power_W_per_kg"])[column])
        low.append(np.nanmin(values))
        high.append(np.nanmax(values))
    best_arr = np.array(best, float)
    axis.errorbar(speeds, best_arr, yerr=[best_arr - np.array(low), np.array(high) - best_arr], color=colour,
                  marker=marker, capsize=3, label=label)


def power_figure(rows: list[dict[str, Any]]) -> Any:
    """Power against speed, a colour per stage, a panel per folding setting."""
    import matplotlib.pyplot as plt

    settings = sorted({r["folding"] for r in rows}, reverse=True)
    figure, axes = plt.subplots(1, len(settings), figsize=(6.5 * len(settings), 5), sharey=True, squeeze=False)
    for axis, folding in zip(axes[0], settings):
        for k, stage in enumerate(STAGES):
            _draw(axis, _answered(rows, stage, folding), "specific_power_W_per_kg", STAGE_LABELS[stage], f"C{k}", "o")
        axis.set_title("with folding" if folding else "without folding (wrist sweep pinned)")
        axis.set_xlabel("speed [m/s]")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    axes[0, 0].set_ylabel("specific power [W/kg]")
    figure.suptitle("power against speed by stage (points: runs; bars: run-to-run range; line: best run)")
    return figure


def wingbeat_figure(rows: list[dict[str, Any]]) -> Any:
    """The last stage's wingbeat against speed, with and without folding."""
    import matplotlib.pyplot as plt

    stage = next((s for s in reversed(STAGES) if any(r["stage"] == s and r["found"] for r in rows)), "ga")
    figure, axes = plt.subplots(2, 4, figsize=(18, 8), sharex=True)
    for axis, (column, label) in zip(axes.ravel(), WINGBEAT_PANELS):
        for folding, marker, colour in ((True, "o", "C0"), (False, "s", "C1")):
            _draw(axis, _answered(rows, stage, folding), column, "folding" if folding else "no folding", colour, marker)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
        axis.ticklabel_format(axis="y", useOffset=False)   # a value pinned at its bound reads as itself
    for axis in axes[-1]:
        axis.set_xlabel("speed [m/s]")
    axes[0, 0].legend(fontsize=8)
    figure.suptitle(f"wingbeat of the {STAGE_LABELS[stage]} stage against speed")
    return figure

"""The study's tables: a row per (speed, run, folding, stage), the folding saving per speed and stage with
the run-to-run spread beside it, and the spread table.

Output contract: ``study.csv`` with ``speed_m_s``, ``run``, ``folding`` (true/false), every gene,
``horizontality_m``, ``specific_power_W_per_kg``, ``found`` (as before the stages), then ``stage`` (``ga``,
``sinusoid``, ``ocp``, ``mechanism``), ``verified``, the four joint amplitudes in degrees
(``*_amplitude_deg``), ``source`` and ``note``.  Per stage:

* ``ga``: the lowest-power archive member within the tolerance of level flight (its energy-corrected ten-second
  power; ``verified`` false: a ten-second flight is not a periodic answer);
* ``sinusoid``: the best verified polished sinusoid (every gene; ``horizontality_m`` empty: level by
  construction);
* ``ocp``, ``mechanism``: the best verified answer (``wing_area_m2``, ``aspect_ratio``, ``frequency_Hz`` set, the
  other genes empty: the wingbeat is not a sinusoid; amplitudes are half the peak-to-peak joint range); the
  mechanism's power is electrical.

A stage with no answer has ``found`` false, empty figures and the reason in ``note``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robur_opt.models.wingbeat import GENE_NAMES
from robur_opt.study.settings import STAGES, StudyTask
from robur_opt.study.stages import AMPLITUDE_COLUMNS

STUDY_COLUMNS = ["speed_m_s", "run", "folding", *GENE_NAMES, "horizontality_m", "specific_power_W_per_kg", "found",
                 "stage", "verified", *AMPLITUDE_COLUMNS, "source", "note", "spectral_radius_open_loop",
                 "spectral_radius_closed_loop", "sensitivities",
                 "bound_costs_W_per_kg"]
SAVINGS_COLUMNS = ["speed_m_s", "best_power_folding_W_per_kg", "best_power_no_folding_W_per_kg", "saved_W_per_kg",
                   "saved_fraction", "stage", "spread_folding_W_per_kg", "spread_no_folding_W_per_kg",
                   "saving_exceeds_spread"]
SPREAD_COLUMNS = ["speed_m_s", "folding", "stage", "answers", "runs", "min_W_per_kg", "max_W_per_kg", "spread_fraction"]
NAN = float("nan")


def _number(value: Any) -> float:
    """A JSON number back as a float (``null``, JSON's stand-in for NaN, as NaN)."""
    return NAN if value is None else float(value)


def study_row(task: StudyTask, answer: dict[str, Any]) -> dict[str, Any]:
    """One row of ``study.csv`` from a stage's answer."""
    row: dict[str, Any] = {"speed_m_s": task.speed_m_s, "run": task.run, "folding": task.folding}
    genes = answer.get("genes")
    values = dict(zip(GENE_NAMES, genes)) if genes is not None else {}
    if genes is None and answer.get("morphology") is not None:
        values = {"wing_area_m2": answer["morphology"][0], "aspect_ratio": answer["morphology"][1],
                  "frequency_Hz": answer["frequency_Hz"]}
    row.update({name: _number(values.get(name)) for name in GENE_NAMES})
    row["horizontality_m"] = _number(answer.get("horizontality_m"))
    row["specific_power_W_per_kg"] = _number(answer["specific_power_W_per_kg"])
    row["found"] = bool(answer["found"])
    row["stage"] = answer["stage"]
    row["verified"] = bool(answer["verified"])
    amplitudes = answer.get("amplitudes_deg") or {}
    row.update({name: _number(amplitudes.get(name)) for name in AMPLITUDE_COLUMNS})
    row["source"] = answer.get("source", "")
    row["note"] = answer.get("note", "")
    row["spectral_radius_open_loop"] = _number(answer.get("spectral_radius_open_loop"))
    row["spectral_radius_closed_loop"] = _number(answer.get("spectral_radius_closed_loop"))
    row["sensitivities"] = "; ".join(f"{s['name']} {s['elasticity']:+.3f}" for s in answer.get("sensitivities", []))
    row["bound_costs_W_per_kg"] = "; ".join(f"{b['name']} {b['dP_dbound_W_per_kg']:+.4g}"
                                            for b in answer.get("bound_costs", []))
    return row


def sort_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Folding first, then speed, run and stage order: the same table whatever order the runs finished in."""
    return sorted(rows, key=lambda r: (not r["folding"], r["speed_m_s"], r["run"], STAGES.index(r["stage"])))


def is_answer(row: dict[str, Any]) -> bool:
    """The row holds its stage's answer: found and, past the GA (whose flights are not periodic answers),
    verified."""
    return bool(row["found"] and (row["verified"] or row["stage"] == "ga"))


def _answers(rows: list[dict[str, Any]], speed: float, folding: bool, stage: str) -> list[float]:
    return [r["specific_power_W_per_kg"] for r in rows if r["speed_m_s"] == speed and r["folding"] is folding
            and r["stage"] == stage and is_answer(r)]


def spread_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (speed, folding, stage): the answers' min, max and spread (max/min - 1) over the runs."""
    out = []
    for folding in sorted({r["folding"] for r in rows}, reverse=True):
        for speed in sorted({r["speed_m_s"] for r in rows}):
            for stage in [s for s in STAGES if any(r["stage"] == s for r in rows)]:
                runs = sum(1 for r in rows if r["speed_m_s"] == speed and r["folding"] is folding and r["stage"] == stage)
                values = _answers(rows, speed, folding, stage)
                low, high = (min(values), max(values)) if values else (NAN, NAN)
                out.append({"speed_m_s": speed, "folding": folding, "stage": stage, "answers": len(values),
                            "runs": runs, "min_W_per_kg": low, "max_W_per_kg": high,
                            "spread_fraction": high / low - 1.0 if values and low > 0 else NAN})
    return out


def folding_savings(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per speed and stage: the best power over runs with and without folding, what folding saves, and the
    run-to-run spread (max - min) of each setting; the saving is significant when it exceeds both spreads,
    each over at least two answers (one answer has no spread to compare with)."""
    out = []
    for speed in sorted({r["speed_m_s"] for r in rows}):
        for stage in [s for s in STAGES if any(r["stage"] == s for r in rows)]:
            with_folding, without = _answers(rows, speed, True, stage), _answers(rows, speed, False, stage)
            best_with = min(with_folding) if with_folding else NAN
            best_without = min(without) if without else NAN
            saved = best_without - best_with
            spread_with = max(with_folding) - best_with if with_folding else NAN
            spread_without = max(without) - best_without if without else NAN
            out.append({"speed_m_s": speed, "best_power_folding_W_per_kg": best_with,
                        "best_power_no_folding_W_per_kg": best_without, "saved_W_per_kg": saved,
                        "saved_fraction": saved / best_without if best_without and math.isfinite(best_without) else NAN,
                        "stage": stage, "spread_folding_W_per_kg": spread_with,
                        "spread_no_folding_W_per_kg": spread_without,
                        "saving_exceeds_spread": bool(len(with_folding) >= 2 and len(without) >= 2 and np.isfinite(saved)
                                                      and abs(saved) > max(spread_with, spread_without))})
    return out

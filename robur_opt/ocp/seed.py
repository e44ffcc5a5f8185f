"""Initial guesses for the periodic OCP: a member of a GA archive, or the default sinusoid.

``pick``: ``min-power`` (the lowest-power member whose horizontality is within ``tolerance_m``; if none, the
most level member), ``knee`` (the member farthest from the straight line joining the two ends of the front,
in objectives normalised by their ranges) or an integer row index of ``archive.csv``.  The body pitch of the
guess is the wind-tunnel trim (cycle-mean lift = weight) of the seed wingbeat.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.wingbeat import GENE_NAMES, check_genes, default_genes
from robur_opt.ocp.flight_settings import Seed
from robur_opt.runtime import NoRootBracketed, bracketed_root
from robur_opt.simulation.flight import FlightSimulator
from robur_opt.simulation.wind_tunnel import wind_tunnel


def pick_member(rows: list[dict[str, Any]], pick: str, tolerance_m: float = 1.0) -> int:
    """Row index of the member chosen by ``pick``."""
    if not rows:
        raise UserInputError("--seed-from: the archive is empty: no member to seed from")
    h = np.array([float(r["horizontality_m"]) for r in rows])
    p = np.array([float(r["specific_power_W_per_kg"]) for r in rows])
    if pick == "min-power":
        ok = np.flatnonzero(h <= tolerance_m)
        return int(ok[np.argmin(p[ok])]) if ok.size else int(np.argmin(h))
    if pick == "knee":
        if len(rows) < 3:
            return int(np.argmin(h))
        hn = (h - h.min()) / max(np.ptp(h), 1e-12)
        pn = (p - p.min()) / max(np.ptp(p), 1e-12)
        a, b = np.array([hn[np.argmin(h)], pn[np.argmin(h)]]), np.array([hn[np.argmin(p)], pn[np.argmin(p)]])
        direction = (b - a) / max(np.linalg.norm(b - a), 1e-12)
        offsets = np.column_stack([hn, pn]) - a
        return int(np.argmax(np.abs(offsets[:, 0] * direction[1] - offsets[:, 1] * direction[0])))
    try:
        index = int(pick)
    except ValueError as error:
        raise UserInputError(f"--pick={pick!r} must be min-power, knee or a row index") from error
    if not 0 <= index < len(rows):
        raise UserInputError(f"--pick={index} must lie in [0, {len(rows) - 1}] (the archive has {len(rows)} members)")
    return index


def trim_pitch(model: FlightModel, genes: np.ndarray, speed: float) -> float:
    """Body pitch at which the wingbeat's cycle-mean lift equals the weight in a tunnel (0.05 rad if none)."""
    def excess(pitch: float) -> float:
        r = wind_tunnel(model, genes, speed, pitch, samples=96)
        return r.lift_N - r.weight_N
    try:
        return float(bracketed_root(excess, -0.3, 0.5, xtol=1e-4))
    except NoRootBracketed:
        return 0.05


def read_archive(path: Path) -> list[dict[str, float]]:
    """The rows of an ``archive.csv`` as numbers; a missing file or column, or a cell that is not a finite
    number, is reported as one line naming the file (and row and column)."""
    needed = (*GENE_NAMES, "horizontality_m", "specific_power_W_per_kg")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            missing = [name for name in needed if name not in (reader.fieldnames or ())]
            if missing:
                raise UserInputError(f"{path}: lacks the column(s) {', '.join(missing)} (an archive.csv of robur-opt "
                                     "evolve)")
            rows = []
            for number, row in enumerate(reader):
                values = {}
                for name in needed:
                    try:
                        values[name] = float(row[name])
                    except (TypeError, ValueError):
                        raise UserInputError(f"{path}: row {number}, column {name}={row[name]!r} is not a number") \
                            from None
                    if not np.isfinite(values[name]):
                        raise UserInputError(f"{path}: row {number}, column {name}={row[name]!r} is not finite")
                rows.append(values)
    except FileNotFoundError:
        raise UserInputError(f"{path} not found: --seed-from must name the output folder of robur-opt evolve") \
            from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise UserInputError(f"{path}: not a readable CSV file ({error})") from None
    return rows


def seed_from_archive(model: FlightModel, folder: Path, pick: str, speed: float, tolerance_m: float = 1.0) -> Seed:
    """The seed picked from ``folder/archive.csv`` (a ``robur-opt evolve`` output)."""
    path = Path(folder) / "archive.csv"
    rows = read_archive(path)
    index = pick_member(rows, pick, tolerance_m)
    genes = np.array([rows[index][name] for name in GENE_NAMES])
    check_genes(genes, model.config)
    return Seed(genes, trim_pitch(model, genes, speed), f"{path} row {index} ({pick})",
                rows[index]["specific_power_W_per_kg"])


def default_seed(model: FlightModel, speed: float) -> Seed:
    """The default sinusoid of the vehicle config, with its simulated specific power (one flight, in CasADi's
    virtual machine: 0.3 s, where the compiled population kernel takes 0.08 s but 2.2 s of gcc on first use;
    the same power to 1e-13)."""
    genes = default_genes(model.config)
    result, _ = FlightSimulator(model, duration_s=model.config["flight"]["duration_s"], vectorised=False,
                                compile_to_c=False).run(genes[None, :], speed)
    return Seed(genes, trim_pitch(model, genes, speed), "default sinusoid", float(result.specific_power_W_per_kg[0]))

"""A solve folder's files (``solution.json``, ``trajectory.npz``, ``ocp_solution.npz``) read back as one set,
each cross-checked against the others before anything uses it.

At solve time :func:`set_digests` records in ``solution.json`` (key ``files_sha256``) a SHA-256 digest of
each member's content: of the record itself (every key but that one, as canonical JSON) and of each
``.npz`` archive's arrays (names, types, shapes and bytes, not the zip container).  :func:`read_solve_set`
(used by ``export``, ``--warm-start`` and the Python API) refuses, in one line naming the file, a set whose
members do not match those digests (an array cut short, an edited period, a file from another solve), and
checks what must hold for any set, digest or not (a folder written before the digests were): the period
and the dense series agree (``t`` from 0 to ``period_s``, every series as long as ``t``, ``N k + 1``
points for the recorded N), the arrays are finite numbers of the right shapes, and the multipliers are as
long as the variables they belong to.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.io import json_digest, read_json, read_npz

DIGEST_KEY = "files_sha256"
"""``solution.json``'s key holding the digests of the set's members, by file name."""
PERIOD_MATCH = 1e-9
"""How closely the dense series' last time must equal ``period_s`` (relative)."""


def record_digest(record: Mapping[str, Any]) -> str:
    """The digest of a ``solution.json`` record, its own digests left out (canonical JSON: sorted keys, the
    values as :func:`robur_opt.io.to_jsonable` writes them, so the record read back has the same digest)."""
    return json_digest({key: value for key, value in record.items() if key != DIGEST_KEY})


def arrays_digest(arrays: Mapping[str, Any]) -> str:
    """The digest of a set of named arrays: each one's name, type, shape and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(np.asarray(arrays[name]))
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def set_digests(record: Mapping[str, Any], trajectory: Mapping[str, Any], ocp_arrays: Mapping[str, Any]
                ) -> dict[str, str]:
    """What :func:`robur_opt.ocp.solution.write_solution` records under :data:`DIGEST_KEY`."""
    return {"solution.json": record_digest(record), "trajectory.npz": arrays_digest(trajectory),
            "ocp_solution.npz": arrays_digest(ocp_arrays)}


@dataclass
class SolveSet:
    """A solve folder's record and arrays, cross-checked."""

    folder: Path
    record: dict[str, Any]
    trajectory: dict[str, np.ndarray]
    ocp: dict[str, np.ndarray]

    @property
    def period_s(self) -> float:
        return float(self.record["period_s"])


def read_solve_set(folder: str | Path, what: str = "solve output") -> SolveSet:
    """The files of the solve in ``folder``, every member checked against the others (see the module
    docstring); a damaged or mixed set raises :class:`UserInputError` naming the file (``what`` names the
    argument it came from)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UserInputError(f"{what} {folder}: no such folder; it must name a robur-opt solve output folder")
    record = read_json(folder / "solution.json", what)
    trajectory = read_npz(folder / "trajectory.npz", what, ("t", "q", "tau"))
    ocp = read_npz(folder / "ocp_solution.npz", what, ("w", "lam_g", "lam_x"))
    if not isinstance(record, dict):
        raise UserInputError(f"{what} {folder}/solution.json: must be a JSON object")
    _check_digests(folder, what, record, trajectory, ocp)
    _check_record(folder, what, record)
    _check_trajectory(folder, what, record, trajectory)
    _check_multipliers(folder, what, ocp)
    return SolveSet(folder, record, trajectory, ocp)


def _check_digests(folder: Path, what: str, record: dict[str, Any], trajectory: dict[str, np.ndarray],
                   ocp: dict[str, np.ndarray]) -> None:
    recorded = record.get(DIGEST_KEY)
    if recorded is None:   # written before the digests were: the structural checks alone
        return
    if not isinstance(recorded, dict):
        raise UserInputError(f"{what} {folder}/solution.json: key {DIGEST_KEY} must map file names to digests")
    found = set_digests(record, trajectory, ocp)
    for name in ("solution.json", "trajectory.npz", "ocp_solution.npz"):
        if recorded.get(name) != found[name]:
            raise UserInputError(f"{what} {folder}/{name}: its content does not match the digest solution.json "
                                 "recorded at solve time (edited, damaged, or from another solve); solve again")


def _check_record(folder: Path, what: str, record: dict[str, Any]) -> None:
    period = record.get("period_s")
    if isinstance(period, bool) or not isinstance(period, (int, float)) or not 0 < period < 100:
        raise UserInputError(f"{what} {folder}/solution.json: key period_s must be a period in (0, 100) s")
    transcription = record.get("transcription")
    intervals = transcription.get("intervals") if isinstance(transcription, dict) else None
    degree = transcription.get("degree") if isinstance(transcription, dict) else None
    if not (_whole(intervals) and intervals >= 1 and _whole(degree) and 1 <= degree <= 5):
        raise UserInputError(f"{what} {folder}/solution.json: key transcription must hold whole numbers "
                             "intervals >= 1 and degree in [1, 5]")


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_trajectory(folder: Path, what: str, record: dict[str, Any], trajectory: dict[str, np.ndarray]) -> None:
    where = f"{what} {folder}/trajectory.npz"
    for name, array in trajectory.items():
        if not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
            raise UserInputError(f"{where}: array {name} must hold numbers, not {array.dtype}")
    t, q, tau = trajectory["t"], trajectory["q"], trajectory["tau"]
    n = len(t) if t.ndim == 1 else 0
    if n < 4 or q.shape != (n, 4) or tau.shape != (n, 4) or not all(np.all(np.isfinite(a)) for a in (t, q, tau)) \
            or not np.all(np.diff(t) > 0):
        raise UserInputError(f"{where}: t, q, tau must be finite, t increasing, q and tau n x 4")
    short = [name for name, array in trajectory.items() if array.ndim >= 1 and array.shape[0] != n]
    if short:
        raise UserInputError(f"{where}: {', '.join(sorted(short))} must have one row per time in t ({n})")
    period = float(record["period_s"])
    if abs(t[0]) > PERIOD_MATCH * period or not math.isclose(t[-1], period, rel_tol=PERIOD_MATCH):
        raise UserInputError(f"{where}: t runs from {t[0]:g} to {t[-1]:g} s, but solution.json's period_s is "
                             f"{period:g} s: the files are not of one solve")
    intervals = record["transcription"]["intervals"]
    if (n - 1) % intervals:
        raise UserInputError(f"{where}: {n} points are not a whole number of points per interval for the "
                             f"{intervals} intervals solution.json records: the files are not of one solve")


def _check_multipliers(folder: Path, what: str, ocp: dict[str, np.ndarray]) -> None:
    where = f"{what} {folder}/ocp_solution.npz"
    for name in ("w", "lam_g", "lam_x"):
        array = ocp[name]
        if array.ndim != 1 or not np.issubdtype(array.dtype, np.number) or not np.all(np.isfinite(array)):
            raise UserInputError(f"{where}: {name} must be a vector of finite numbers")
    if len(ocp["lam_x"]) != len(ocp["w"]):
        raise UserInputError(f"{where}: lam_x has {len(ocp['lam_x'])} entries for {len(ocp['w'])} variables w")

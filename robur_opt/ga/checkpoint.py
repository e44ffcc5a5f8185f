"""Checkpoints as plain data: ``checkpoint.json`` (metadata, generator state, run settings) naming one
``checkpoint_genN.npz`` (population, archive, records).  The NPZ is written first, then the JSON replaces the
old one atomically, then the older NPZ is removed: a run killed at any instant leaves a consistent pair.

The JSON's ``arrays`` entry must be a bare ``checkpoint_genN.npz`` name: a checkpoint never names (and the
tool never deletes) a file outside its own run folder or of another kind."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.io import read_json, read_npz, write_json, write_npz

CHECKPOINT_JSON = "checkpoint.json"
CHECKPOINT_ARRAYS = re.compile(r"checkpoint_gen\d{1,9}\.npz")
"""The only names a checkpoint's arrays file may have (so the only files a checkpoint may delete)."""


def _arrays_name(meta: dict[str, Any], folder: Path) -> str:
    name = meta.get("arrays") if isinstance(meta, dict) else None
    if not isinstance(name, str) or not CHECKPOINT_ARRAYS.fullmatch(name):
        raise UserInputError(f"{folder / CHECKPOINT_JSON}: key 'arrays'={name!r} must be a file name "
                             "checkpoint_genN.npz in the run folder")
    return name


def save_checkpoint(folder: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write one checkpoint; returns the JSON path."""
    folder.mkdir(parents=True, exist_ok=True)
    previous = load_checkpoint_meta(folder)
    npz_name = f"checkpoint_gen{meta['generation']}.npz"
    write_npz(folder / npz_name, **arrays)
    path = write_json(folder / CHECKPOINT_JSON, {**meta, "arrays": npz_name})
    if previous and _arrays_name(previous, folder) != npz_name:
        (folder / _arrays_name(previous, folder)).unlink(missing_ok=True)
    return path


def load_checkpoint_meta(folder: Path) -> dict[str, Any] | None:
    """The checkpoint metadata, or None when there is none."""
    path = folder / CHECKPOINT_JSON
    if not path.exists():
        return None
    meta = read_json(path, "checkpoint")
    _arrays_name(meta, folder)
    return meta


def load_checkpoint(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Metadata and arrays of the last checkpoint; ``FileNotFoundError`` if there is none."""
    meta = load_checkpoint_meta(folder)
    if meta is None:
        raise UserInputError(f"no {CHECKPOINT_JSON} in {folder}: nothing to resume")
    arrays = read_npz(folder / _arrays_name(meta, folder), "checkpoint arrays",
                      ("X", "F", "violation", "archive_X", "archive_F"))
    return meta, arrays

"""Checkpoints as plain data: ``checkpoint.json`` (metadata, generator state, run settings) naming one
``checkpoint_genN.npz`` (population, archive, records).  The NPZ is written first, then the JSON replaces the
old one atomically, then the older NPZ is removed: a run killed at any instant leaves a consistent pair."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.io import write_json, write_npz

CHECKPOINT_JSON = "checkpoint.json"


def save_checkpoint(folder: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write one checkpoint; returns the JSON path."""
    folder.mkdir(parents=True, exist_ok=True)
    previous = load_checkpoint_meta(folder)
    npz_name = f"checkpoint_gen{meta['generation']}.npz"
    write_npz(folder / npz_name, **arrays)
    path = write_json(folder / CHECKPOINT_JSON, {**meta, "arrays": npz_name})
    if previous and previous.get("arrays") != npz_name:
        (folder / previous["arrays"]).unlink(missing_ok=True)
    return path


def load_checkpoint_meta(folder: Path) -> dict[str, Any] | None:
    """The checkpoint metadata, or None when there is none."""
    path = folder / CHECKPOINT_JSON
    if not path.exists():
        return None
    return json.loads(path.read_text())


def load_checkpoint(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Metadata and arrays of the last checkpoint; ``FileNotFoundError`` if there is none."""
    meta = load_checkpoint_meta(folder)
    if meta is None:
        raise FileNotFoundError(f"no {CHECKPOINT_JSON} in {folder}: nothing to resume")
    with np.load(folder / meta["arrays"]) as data:
        arrays = {k: data[k] for k in data.files}
    return meta, arrays

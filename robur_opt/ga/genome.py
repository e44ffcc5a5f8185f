"""The flight genome as the GA sees it: the 12 genes of the sinusoidal wingbeat and their bounds.

With folding off the wrist-sweep amplitude and phase are pinned to zero (lower = upper = 0): the outer panel
cannot sweep, a one-panel wing in effect, so a run with and without folding measures what folding saves.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from robur_opt.models.wingbeat import GENE_NAMES, gene_bounds

PINNED_WITHOUT_FOLDING = ("wrist_sweep_amplitude_rad", "wrist_sweep_phase_rad")


def flight_genome_bounds(config: Mapping[str, Any], folding: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper gene bounds, with the sweep pinned when ``folding`` is False."""
    lower, upper = gene_bounds(config)
    if not folding:
        for name in PINNED_WITHOUT_FOLDING:
            i = GENE_NAMES.index(name)
            lower[i] = upper[i] = 0.0
    return lower, upper

"""Epsilon-dominance archive (Laumanns, Thiele, Deb, Zitzler 2002; Deb, Mohan, Mishra 2005), minimisation.

Each objective vector ``f`` has the box ``B(f) = floor((f - origin) / eps)``.  A candidate ``c``:

1. is rejected if the box of some member dominates ``B(c)`` (box dominance: <= everywhere, != somewhere);
2. otherwise removes every member whose box ``B(c)`` dominates, and enters;
3. if a member ``a`` shares its box: ``c`` replaces ``a`` when ``c`` Pareto-dominates ``a``; is rejected when
   ``a`` dominates ``c``; else the one nearer the box's lower corner (distance in units of eps) stays, the
   member winning a tie;
4. otherwise enters (a box of its own that no member's box dominates).

So at most one member per box, and the members' boxes are mutually non-dominated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from robur_opt.errors import UserInputError


class Outcome(str, Enum):
    """What :meth:`EpsilonArchive.add` did with a candidate."""

    REJECTED_BOX_DOMINATED = "rejected: box dominated"
    REJECTED_SAME_BOX = "rejected: same box, member kept"
    REPLACED_SAME_BOX = "replaced the member of its box"
    ADDED_DOMINATING_BOXES = "added, removing members with dominated boxes"
    ADDED = "added"


@dataclass
class EpsilonArchive:
    """The archive: ``epsilon`` per objective (> 0), optional ``origin`` of the box grid (default 0)."""

    epsilon: np.ndarray
    origin: np.ndarray | None = None
    X: list[np.ndarray] = field(default_factory=list)
    F: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.epsilon = np.asarray(self.epsilon, dtype=float)
        if np.any(~np.isfinite(self.epsilon)) or np.any(self.epsilon <= 0):
            raise UserInputError(f"epsilon={self.epsilon.tolist()} must be finite and > 0 for every objective")
        self.origin = np.zeros_like(self.epsilon) if self.origin is None else np.asarray(self.origin, float)

    def box(self, f: np.ndarray) -> np.ndarray:
        """Box index of objective vector ``f``."""
        return np.floor((np.asarray(f, float) - self.origin) / self.epsilon).astype(np.int64)

    def __len__(self) -> int:
        return len(self.F)

    def add(self, x: np.ndarray, f: np.ndarray) -> Outcome:
        """Offer one feasible candidate; returns what happened."""
        f = np.asarray(f, dtype=float)
        if f.shape != self.epsilon.shape or not np.all(np.isfinite(f)):
            raise UserInputError(f"objective vector {f.tolist()} must be finite with {self.epsilon.size} entries")
        box_c = self.box(f)
        if self.F:
            boxes = self._boxes()
            same = np.all(boxes == box_c, axis=1)
            member_dominates = np.all(boxes <= box_c, axis=1) & ~same
            if member_dominates.any():
                return Outcome.REJECTED_BOX_DOMINATED
            candidate_dominates = np.all(box_c <= boxes, axis=1) & ~same
            if candidate_dominates.any():
                keep = ~candidate_dominates
                self.X = [x_ for x_, k in zip(self.X, keep) if k]
                self.F = [f_ for f_, k in zip(self.F, keep) if k]
                self._box_rows = boxes[keep]
                self._append(x, f)
                return Outcome.ADDED_DOMINATING_BOXES
            if same.any():
                i = int(np.flatnonzero(same)[0])
                member = self.F[i]
                if np.all(f <= member) and np.any(f < member):
                    self.X[i], self.F[i] = np.array(x, float), f.copy()
                    return Outcome.REPLACED_SAME_BOX
                if np.all(member <= f) and np.any(member < f):
                    return Outcome.REJECTED_SAME_BOX
                corner = self.origin + box_c * self.epsilon
                d_c = np.linalg.norm((f - corner) / self.epsilon)
                d_m = np.linalg.norm((member - corner) / self.epsilon)
                if d_c < d_m:
                    self.X[i], self.F[i] = np.array(x, float), f.copy()
                    return Outcome.REPLACED_SAME_BOX
                return Outcome.REJECTED_SAME_BOX
        self._append(x, f)
        return Outcome.ADDED

    def _boxes(self) -> np.ndarray:
        """Box indices of the members, kept in step with them (k x m)."""
        boxes = getattr(self, "_box_rows", None)
        if boxes is None or len(boxes) != len(self.F):
            boxes = self.box(np.array(self.F)) if self.F else np.zeros((0, self.epsilon.size), dtype=np.int64)
            self._box_rows = boxes
        return boxes

    def _append(self, x: np.ndarray, f: np.ndarray) -> None:
        boxes = self._boxes()
        self.X.append(np.array(x, dtype=float))
        self.F.append(f.copy())
        self._box_rows = np.vstack([boxes, self.box(f)[None, :]])

    def arrays(self, n_var: int) -> tuple[np.ndarray, np.ndarray]:
        """Members as arrays (k x n_var, k x m), sorted by the first objective."""
        if not self.F:
            return np.zeros((0, n_var)), np.zeros((0, self.epsilon.size))
        X, F = np.array(self.X), np.array(self.F)
        order = np.lexsort(F.T[::-1])
        return X[order], F[order]

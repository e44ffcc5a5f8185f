"""Named layouts: consecutive named blocks of a vector (name -> slice), written once and read everywhere.

A periodic OCP's states, point variables, parameter vector and path-constraint rows are each a
:class:`Layout`; code addresses them by name (``states["joint_rates"]``), never by bare index."""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np


class Layout:
    """Blocks ``(name, size)`` laid end to end: ``layout[name]`` is the block's slice."""

    def __init__(self, blocks: Iterable[tuple[str, int]]) -> None:
        self._slices: dict[str, slice] = {}
        offset = 0
        for name, size in blocks:
            if name in self._slices:
                raise ValueError(f"layout block {name!r} is named twice")
            self._slices[name] = slice(offset, offset + int(size))
            offset += int(size)
        self.size = offset

    def __getitem__(self, name: str) -> slice:
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no block {name!r} in the layout ({', '.join(self._slices)})") from None

    def __contains__(self, name: str) -> bool:
        return name in self._slices

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._slices)

    def index(self, name: str, element: int = 0) -> int:
        """The position of element ``element`` of block ``name``."""
        block = self[name]
        if not 0 <= element < block.stop - block.start:
            raise IndexError(f"block {name!r} has {block.stop - block.start} elements, not {element + 1}")
        return block.start + element

    def indices(self, *names: str) -> np.ndarray:
        """The positions of the named blocks, in the order given."""
        return np.concatenate([np.arange(self[n].start, self[n].stop) for n in names]) if names else np.zeros(0, int)

    def split(self, vector: Any) -> dict[str, Any]:
        """``vector`` (a numpy array along its last axis, or a CasADi column) cut into its named blocks."""
        if isinstance(vector, np.ndarray):
            return {name: vector[..., block] for name, block in self._slices.items()}
        return {name: vector[block] for name, block in self._slices.items()}

    def assemble(self, **blocks: Any) -> np.ndarray:
        """One vector (1-D blocks; scalars fill their block) or one row per sample (2-D blocks, n x size) with
        every block in layout order; each block named once."""
        if set(blocks) != set(self._slices):
            raise ValueError(f"assemble needs the blocks {', '.join(self._slices)}, got {', '.join(blocks)}")
        parts = [np.asarray(blocks[name], float) for name in self._slices]
        if all(p.ndim <= 1 for p in parts):
            parts = [np.full(s.stop - s.start, p) if p.ndim == 0 else p for p, s in zip(parts, self._slices.values())]
            vector = np.concatenate(parts)
        else:
            vector = np.hstack(parts)
        if vector.shape[-1] != self.size:
            raise ValueError(f"blocks of sizes {[p.shape[-1] for p in parts]} do not fill {self!r}")
        return vector

    def __repr__(self) -> str:
        return "Layout(" + ", ".join(f"{n}={s.stop - s.start}" for n, s in self._slices.items()) + ")"


class IntervalLayout:
    """One collocation interval's local variables ``z`` and equation rows, by name (degree ``d``):

    * ``z``: ``x0`` (nx, the start state), ``xc`` (d nx, the collocation states point by point), ``uc``
      (d nu, the point variables point by point), ``I`` (the lifted integrals);
    * ``rows``: ``collocation`` (d nx residuals, point by point), ``path`` (d n_path), ``interval
      integrals``, ``piecewise-constant controls`` (the held point variables equal at every point) and
      ``path between collocation points`` (d + 1 check points of n_check rows each).

    Written once: the interval's equations, their bounds and scales, and the assembled Jacobian and
    Hessian all read it."""

    def __init__(self, nx: int, nu: int, n_path: int, n_integrands: int, degree: int, n_held: int = 0,
                 n_check: int = 0) -> None:
        self.nx, self.nu, self.n_path, self.n_integrands, self.degree = nx, nu, n_path, n_integrands, degree
        self.n_check = n_check
        d = degree
        self.z = Layout([("x0", nx), ("xc", d * nx), ("uc", d * nu), ("I", n_integrands)])
        self.rows = Layout([("collocation", d * nx), ("path", d * n_path), ("interval integrals", n_integrands),
                            ("piecewise-constant controls", n_held * (d - 1)),
                            ("path between collocation points", (d + 1) * n_check)])

    def point_state(self, r: int) -> np.ndarray:
        """Positions in ``z`` of collocation point ``r``'s state."""
        return self.z["xc"].start + r * self.nx + np.arange(self.nx)

    def point_variables(self, r: int) -> np.ndarray:
        """Positions in ``z`` of collocation point ``r``'s point variables."""
        return self.z["uc"].start + r * self.nu + np.arange(self.nu)

    def point_rows(self, r: int) -> dict[str, slice]:
        """Rows of collocation point ``r``'s model terms: its ``collocation`` residuals, its ``path`` rows,
        and the ``interval integrals`` (every point adds to them)."""
        residuals, path = self.rows["collocation"].start + r * self.nx, self.rows["path"].start + r * self.n_path
        return {"collocation": slice(residuals, residuals + self.nx), "path": slice(path, path + self.n_path),
                "interval integrals": self.rows["interval integrals"]}

    def check_rows(self, e: int) -> slice:
        """Rows of check point ``e``."""
        first = self.rows["path between collocation points"].start + e * self.n_check
        return slice(first, first + self.n_check)

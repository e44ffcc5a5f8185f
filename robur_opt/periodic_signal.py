"""Periodic signals as truncated Fourier series: wing-angle targets, joint trajectories, seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robur_opt.errors import UserInputError


@dataclass(frozen=True)
class FourierSeries:
    """``x(t) = mean + sum_k [cos_k cos(k w t) + sin_k sin(k w t)]`` with ``w = 2 pi / period``.

    Parameters
    ----------
    period:
        Period [s], > 0.
    mean:
        Constant term (signal units).
    cosine, sine:
        Coefficients of harmonics 1..K (signal units).
    """

    period: float
    mean: float
    cosine: tuple[float, ...]
    sine: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise UserInputError(f"period={self.period!r} s must be finite and > 0")
        if len(self.cosine) != len(self.sine):
            raise UserInputError(
                f"cosine ({len(self.cosine)}) and sine ({len(self.sine)}) must have one coefficient per harmonic"
            )

    @property
    def angular_frequency(self) -> float:
        """``2 pi / period`` [rad/s]."""
        return 2.0 * math.pi / self.period

    def _harmonics(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.arange(1, len(self.cosine) + 1)
        phase = np.multiply.outer(np.asarray(t, dtype=float), k * self.angular_frequency)
        return k, np.cos(phase), np.sin(phase)

    def value(self, t: np.ndarray | float) -> np.ndarray:
        """Signal at times ``t`` [s]."""
        _, cos_phase, sin_phase = self._harmonics(np.asarray(t, float))
        return self.mean + cos_phase @ np.asarray(self.cosine) + sin_phase @ np.asarray(self.sine)

    def derivative(self, t: np.ndarray | float, order: int = 1) -> np.ndarray:
        """Time derivative of order ``order`` >= 1 at times ``t`` [signal units / s^order]."""
        if order < 1:
            raise UserInputError(f"order={order} must be >= 1")
        k, cos_phase, sin_phase = self._harmonics(np.asarray(t, float))
        wk = (k * self.angular_frequency) ** order
        c, s = np.asarray(self.cosine) * wk, np.asarray(self.sine) * wk
        # d^n/dt^n of cos is cos(. + n pi/2); rotate the coefficient pair n quarter turns.
        for _ in range(order % 4):
            c, s = s, -c
        return cos_phase @ c + sin_phase @ s

    @classmethod
    def from_samples(cls, period: float, samples: np.ndarray, harmonics: int | None = None) -> "FourierSeries":
        """Fit to ``n`` samples taken uniformly over one period at ``t_i = i period / n`` (exact DFT)."""
        values = np.asarray(samples, dtype=float)
        n = values.size
        max_harmonics = (n - 1) // 2
        count = max_harmonics if harmonics is None else int(harmonics)
        if not 0 <= count <= max_harmonics:
            raise UserInputError(f"harmonics={harmonics} must lie in [0, {max_harmonics}] for {n} samples")
        spectrum = np.fft.rfft(values) / n
        return cls(
            period=float(period),
            mean=float(spectrum[0].real),
            cosine=tuple(float(2.0 * spectrum[k].real) for k in range(1, count + 1)),
            sine=tuple(float(-2.0 * spectrum[k].imag) for k in range(1, count + 1)),
        )


def resample_periodic(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Columns of ``values`` (n x k, over one period ``t`` with both ends) linearly interpolated at ``grid``."""
    return np.column_stack([np.interp(grid, t, values[:, k]) for k in range(values.shape[1])])

"""The mechanism-in-the-loop OCP's starting crank inputs: a reference wingbeat through the closed-form
inverse kinematics in the chosen crank modes, smoothed as Fourier series (so that the guess's rates and
accelerations are smooth)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import N_BODY
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.models.motor_drive import turns_per_period
from robur_opt.models.wing_drive import WingDrive
from robur_opt.periodic_signal import FourierSeries

GUESS_HARMONICS = 6   # the guess's crank inputs keep what a coarse collocation grid can follow
FIT_SAMPLES = 256


@dataclass(frozen=True)
class CrankGuess:
    """Drive coordinates ``(alpha_f, phi_f, alpha_r, phi_r)`` over one beat of ``period_s``: the periodic part
    of each as a Fourier series, plus the turns gained per beat (``turns``, rad: 2 pi on a revolving crank's
    alpha)."""

    series: tuple[FourierSeries, ...]
    turns: np.ndarray
    period_s: float

    def motion(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drive coordinates and their time derivatives at normalised times ``s`` (n x 4 each)."""
        c = np.column_stack([f.value(s) for f in self.series]) + self.turns * s[:, None]
        cd = (np.column_stack([f.derivative(s) for f in self.series]) + self.turns) / self.period_s
        cdd = np.column_stack([f.derivative(s, 2) for f in self.series]) / self.period_s**2
        return c, cd, cdd


def fit_crank_guess(drive: WingDrive, modes: tuple[str, str], reference: Callable[[np.ndarray], tuple],
                    period_s: float) -> CrankGuess:
    """The crank inputs that make the ``reference`` motion (``s -> (Q, Qdot, Qddot)``) in the crank ``modes``
    (front, rear); a revolving crank whose target reverses several times per half-stroke starts from the
    target's fundamental harmonic."""
    s = np.arange(FIT_SAMPLES) / FIT_SAMPLES
    Q = reference(s)[0]
    theta_front, theta_rear = drive.mechanism_angles(Q[:, N_BODY], Q[:, N_BODY + 1])
    series, turns = [], []
    for link, theta, mode in ((drive.front, theta_front, modes[0]), (drive.rear, theta_rear, modes[1])):
        try:
            crank = crank_trajectory(link, s * period_s, theta, period_s, mode=mode)
        except LinkageConfigurationError:
            fundamental = FourierSeries.from_samples(1.0, theta, harmonics=1).value(s)
            try:
                crank = crank_trajectory(link, s * period_s, fundamental, period_s, mode=mode)
            except LinkageConfigurationError as error:
                raise UserInputError(f"the reference wingbeat cannot start a {mode} crank: {error}") from error
        alpha = np.unwrap(crank.alpha)
        gained = turns_per_period(alpha)
        turns.append(gained)
        series.append(FourierSeries.from_samples(1.0, alpha - gained * s, harmonics=GUESS_HARMONICS))
        series.append(FourierSeries.from_samples(1.0, crank.phi, harmonics=GUESS_HARMONICS))
    return CrankGuess(tuple(series), np.array([turns[0], 0.0, turns[1], 0.0]), period_s)

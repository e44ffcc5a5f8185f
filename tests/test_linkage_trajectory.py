"""Wing trajectory -> crank inputs -> motor angles, and the closed-loop pseudo-periodic controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robur_opt.control.pseudo_periodic import PseudoPeriodicController, simulate_pseudo_periodic
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.models.wing_drive import WingDrive
from robur_opt.periodic_signal import FourierSeries

LINK = WingDrive.from_config().front
PERIOD = 0.2


def asymmetric_target() -> FourierSeries:
    """Top 56 deg, bottom -44 deg: up- and downstroke amplitudes differ."""
    return FourierSeries(PERIOD, 0.0, (math.radians(50), math.radians(8) * math.cos(0.3)),
                         (0.0, -math.radians(8) * math.sin(0.3)))


@pytest.mark.parametrize("mode", ["revolving", "oscillating"])
def test_trajectory_forward_kinematics_round_trip(mode):
    target = asymmetric_target()
    t = np.linspace(0.0, 2 * PERIOD, 1201)
    crank = crank_trajectory(LINK, t, target.value(t), PERIOD, mode=mode)
    np.testing.assert_allclose(LINK.theta(crank.alpha, crank.phi), target.value(t), atol=1e-12)
    alpha, phi, theta = LINK.from_motor_angles(crank.u1, crank.u2, phi_guess=crank.phi)
    np.testing.assert_allclose(theta, target.value(t), atol=1e-10)
    np.testing.assert_allclose(alpha, crank.alpha, atol=1e-12)


def test_revolving_crank_turns_once_per_beat_and_phi_varies_with_amplitudes():
    target = asymmetric_target()
    t = np.linspace(0.0, 2 * PERIOD, 1201)
    crank = crank_trajectory(LINK, t, target.value(t), PERIOD)
    assert np.all(np.diff(crank.alpha) > 0)
    assert crank.alpha[-1] - crank.alpha[0] == pytest.approx(4 * math.pi, abs=1e-2)
    theta = target.value(t)
    top, bottom = theta.max(), -theta.min()
    assert crank.phi.max() == pytest.approx(float(LINK.half_phase_for_amplitude(top)), abs=1e-6)
    assert crank.phi.min() == pytest.approx(float(LINK.half_phase_for_amplitude(bottom)), abs=1e-6)


def test_constant_phi_for_sinusoid():
    t = np.linspace(0.0, PERIOD, 401)
    theta = math.radians(40) * np.cos(2 * math.pi * t / PERIOD)
    crank = crank_trajectory(LINK, t, theta, PERIOD)
    np.testing.assert_allclose(crank.phi, float(LINK.half_phase_for_amplitude(math.radians(40))), atol=1e-12)


def test_out_of_reach_trajectory_refused():
    t = np.linspace(0.0, PERIOD, 101)
    with pytest.raises(LinkageConfigurationError, match="out of reach"):
        crank_trajectory(LINK, t, math.radians(70) * np.cos(2 * math.pi * t / PERIOD), PERIOD)


def test_controller_tracks_non_sinusoid_from_a_wrong_start():
    result = simulate_pseudo_periodic(LINK, asymmetric_target(), PseudoPeriodicController(), periods=3,
                                      steps_per_period=800, initial_phi_error_rad=math.radians(5))
    initial_error = abs(result.theta[0] - result.theta_target[0])
    assert initial_error > math.radians(1)
    assert result.max_error_rad < math.radians(0.5)
    assert result.rms_error_rad < math.radians(0.1)


def test_controller_with_lagged_position_servos_still_tracks():
    result = simulate_pseudo_periodic(LINK, asymmetric_target(), periods=3, steps_per_period=800,
                                      actuator_time_constant_s=0.001)
    assert result.max_error_rad < math.radians(3)


def test_fourier_series_derivative_against_central_difference():
    series = FourierSeries(0.3, 0.1, (0.5, -0.2, 0.05), (0.1, 0.3, -0.02))
    t = np.linspace(0, 0.6, 37)
    h = 1e-6
    for order in (1, 2, 3):
        lower = series.value if order == 1 else (lambda x, o=order: series.derivative(x, o - 1))
        fd = (lower(t + h) - lower(t - h)) / (2 * h)
        np.testing.assert_allclose(series.derivative(t, order), fd, rtol=1e-5, atol=1e-4)
    samples = series.value(np.arange(16) * 0.3 / 16)
    fitted = FourierSeries.from_samples(0.3, samples, harmonics=3)
    np.testing.assert_allclose(fitted.value(t), series.value(t), atol=1e-12)

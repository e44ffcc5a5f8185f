"""The Ptera check's side that needs no Ptera: the wing's pose in Ptera's terms rebuilds the toolkit's panels,
Ptera's custom waveforms reproduce the answer's joint angles within Ptera's own rules, and the command refuses
what it cannot check in one line (Ptera itself is an optional extra; its runs: docs/flight_model.md)."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.errors import EXIT_USAGE
from robur_opt.simulation.ptera_check import (F, _rx, _ry, _rz, _waveform, intrinsic_xyz, ptera_pose,
                                              toolkit_edges)


def _rotation(angles: np.ndarray) -> np.ndarray:
    return _rx(angles[0]) @ _ry(angles[1]) @ _rz(angles[2])


def test_intrinsic_angles_rebuild_their_rotation():
    rng = np.random.default_rng(5)
    for _ in range(50):
        rotation = _rotation(rng.uniform(-1.4, 1.4, 3))
        np.testing.assert_allclose(_rotation(intrinsic_xyz(rotation)), rotation, atol=1e-12)


def test_the_pose_in_ptera_axes_is_the_toolkits_wing_mirrored_in_x():
    """Each panel placed as Ptera places a Wing (its leading-edge root, its axes turned by the intrinsic
    angles, the span along their y, the chord aft along their x) lands on the toolkit's panel edges (through
    F), folded or not."""
    chord, span, h, shoulder = 0.06, 0.17, 0.25, np.array([0.0, 0.03, 0.0])
    rng = np.random.default_rng(7)
    for joints in [np.zeros(4), np.array([0.4, 0.2, 1.0, -0.3]), *rng.uniform([-1, -0.7, 0, -0.7], [1, 0.7, 1, 0.7],
                                                                            (20, 4))]:
        pose = ptera_pose(joints, chord, span, h, shoulder)
        edges = toolkit_edges(joints, chord, span, h, shoulder)   # inner LE, inner TE, outer LE, outer TE
        for k, (root, angles) in enumerate(((pose.inner_leading_root, pose.inner_angles),
                                            (pose.outer_leading_root, pose.outer_angles))):
            axes = _rotation(angles)
            leading, trailing = edges[2 * k], edges[2 * k + 1]
            np.testing.assert_allclose(root, F @ leading[0], atol=1e-12)
            np.testing.assert_allclose(root + span * axes[:, 1], F @ leading[1], atol=1e-12)
            np.testing.assert_allclose(root + chord * axes[:, 0], F @ trailing[0], atol=1e-12)


def test_waveforms_reproduce_the_samples_within_pteras_rules():
    """``base + amp g(2 pi t / T)`` is the sampled series at its samples; ``g`` starts at 0, returns to 0 at
    2 pi, has Ptera's amplitude ((max - min) / 2) of 1 and repeats; a constant is no oscillation."""
    t = np.arange(64) / 64
    series = 0.3 + 0.5 * np.sin(2 * math.pi * t) + 0.2 * np.cos(6 * math.pi * t) ** 2
    base, amp, g = _waveform(series)
    np.testing.assert_allclose([base + amp * g(2 * math.pi * s) for s in t], series, atol=1e-12)
    theta = np.linspace(0.0, 4 * math.pi, 201)
    values = np.array([g(x) for x in theta])
    assert abs(values[0]) < 1e-12 and abs(values[100]) < 1e-12
    at_samples = np.array([g(2 * math.pi * s) for s in t])
    assert (at_samples.max() - at_samples.min()) / 2 == pytest.approx(1.0, abs=1e-12)
    assert (values[:100].max() - values[:100].min()) / 2 == pytest.approx(1.0, abs=0.05)   # Ptera's own check
    np.testing.assert_allclose(values[:100], values[100:200], atol=1e-12)
    assert _waveform(np.full(10, 0.7))[1:] == (0.0, "sine")


def test_the_check_refuses_in_one_line_what_it_cannot_check(solved_wind_tunnel, tmp_path, capsys):
    """Another vehicle's answer (the record's constants differ) and a missing Ptera are refused before any
    run, one line each, naming what to do."""
    out = tmp_path / "check"
    code = main(["ptera-check", str(solved_wind_tunnel), "--out", str(out), "--set", "body.mass_kg=0.6"])
    assert code == EXIT_USAGE and "body.mass_kg" in capsys.readouterr().err
    code = main(["ptera-check", str(solved_wind_tunnel), "--out", str(out), "--cycles", "1"])
    assert code == EXIT_USAGE and "cycles" in capsys.readouterr().err
    if importlib.util.find_spec("pterasoftware") is None:
        assert main(["ptera-check", str(solved_wind_tunnel), "--out", str(out)]) == EXIT_USAGE
        error = capsys.readouterr().err
        assert "pip install" in error and len(error.strip().splitlines()) == 1
    assert not list(out.glob("ptera_check.*"))

"""The OCP's modes and named layouts: each mode's guess, decoded by its own layouts, satisfies the power-split
equations of its own point model (a swapped or shifted block would not), and the interval's row layout is
the one the transcribed problem carries."""

from __future__ import annotations

import numpy as np
import pytest

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.layout import IntervalLayout, Layout
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes import FreeJoints, MechanismDrive, SinusoidalJoints, WindTunnel, mode_for
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.seed import default_seed

MODEL = default_flight_model()
SEED = default_seed(MODEL, 10.0)
OSCILLATING = MechanismSettings(front_crank="oscillating", rear_crank="oscillating")


def test_layout_names_slices_and_assembles_in_order():
    layout = Layout([("a", 2), ("b", 0), ("c", 3)])
    assert layout.size == 5 and layout.names == ("a", "b", "c")
    assert layout["c"] == slice(2, 5) and layout.index("c", 1) == 3
    np.testing.assert_array_equal(layout.indices("c", "a"), [2, 3, 4, 0, 1])
    vector = layout.assemble(a=[1.0, 2.0], b=7.0, c=3.0)
    np.testing.assert_array_equal(vector, [1, 2, 3, 3, 3])
    rows = layout.assemble(a=np.ones((4, 2)), b=np.zeros((4, 0)), c=np.zeros((4, 3)))
    assert rows.shape == (4, 5)
    np.testing.assert_array_equal(layout.split(vector)["a"], [1, 2])
    with pytest.raises(ValueError, match="needs the blocks"):
        layout.assemble(a=[1.0, 2.0], c=3.0)
    with pytest.raises(ValueError, match="named twice"):
        Layout([("a", 1), ("a", 2)])
    with pytest.raises(IndexError):
        layout.index("a", 2)


def _mode(name: str):
    if name == "mechanism":
        return MechanismDrive(MODEL, FlightOCPSettings(10.0), SEED, OSCILLATING)
    settings = {"free joints": FlightOCPSettings(10.0), "wind tunnel": FlightOCPSettings(10.0, wind_tunnel=True),
                "sinusoidal joints": FlightOCPSettings(10.0, sinusoidal_joints=True),
                "no folding": FlightOCPSettings(10.0, folding=False)}[name]
    return mode_for(MODEL, settings, SEED)


SPLITS = {"free joints": ("power split",), "wind tunnel": ("power split",), "sinusoidal joints": ("power split",),
          "no folding": ("power split",),
          "mechanism": ("wrist power split", "output power split", "electrical power split")}


@pytest.mark.parametrize("name", list(SPLITS))
def test_each_modes_guess_satisfies_its_own_power_splits(name):
    mode = _mode(name)
    ocp = PeriodicFlightOCP.of(mode, Collocation(4, 3, "radau"))
    parameters = ocp.parameters()
    pitch = float(np.clip(SEED.pitch_rad, *mode.pitch_bounds()))
    P = parameters.assemble(T=1.0 / SEED.genes[2], morphology=SEED.genes[:2], pitch=pitch,
                            **{n: v[2] for n, v in mode.parameters().items()})
    model = mode.point_model(parameters)
    assert (model.nx, model.nu) == (mode.states.size, mode.points.size)
    assert model.path_rows.size == model.n_path
    s = np.linspace(0.0, 1.0, 7, endpoint=False)
    x, u = mode.state_guess(s), mode.point_guess(s)
    assert x.shape == (7, mode.states.size) and u.shape == (7, mode.points.size)
    for k, sk in enumerate(s):
        _, path, _ = model.function(x[k], u[k], sk / SEED.genes[2], P, model.constants)
        path = np.asarray(path).ravel()
        for row in SPLITS[name]:
            np.testing.assert_allclose(path[model.path_rows[row]], 0.0, atol=1e-9, err_msg=f"{name}: {row} at s={sk}")
    # the guess's power parts are the non-negative parts of the same split
    for block in ("power_plus", "power_minus") if "power_plus" in mode.points else ("electrical_plus",):
        assert np.all(u[:, mode.points[block]] >= 0.0)


def test_interval_layout_is_the_transcribed_problems():
    ocp = PeriodicFlightOCP.of(MechanismDrive(MODEL, FlightOCPSettings(10.0), SEED, OSCILLATING),
                               Collocation(3, 3, "radau"))
    problem, _ = ocp.build()
    model = ocp.mode.point_model(ocp.parameters())
    held = ocp.mode.held_controls()
    layout = IntervalLayout(model.nx, model.nu, model.n_path, model.n_integrands, 3, len(held), model.n_check)
    block = problem.local_blocks[0]
    assert block.function.size1_out(0) == layout.rows.size and block.function.size1_in(0) == layout.z.size
    assert problem.local_groups[:5] == [(n, layout.rows[n].stop - layout.rows[n].start) for n in layout.rows.names]
    # each point's rows and variables tile the interval without overlap
    covered = np.concatenate([np.arange(r.start, r.stop) for k in range(3) for name, r in layout.point_rows(k).items()
                              if name != "interval integrals"])
    assert len(set(covered)) == len(covered) == 3 * (model.nx + model.n_path)
    assert sorted(np.concatenate([layout.point_state(k) for k in range(3)])) == list(layout.z.indices("xc"))


def test_the_modes_declare_what_the_record_and_verification_read():
    assert {type(_mode(n)) for n in SPLITS} == {FreeJoints, WindTunnel, SinusoidalJoints, MechanismDrive}
    assert _mode("wind tunnel").record_mode == "wind_tunnel" and not _mode("wind tunnel").body_is_free
    assert _mode("free joints").joints_are_states and not _mode("sinusoidal joints").joints_are_states
    assert not _mode("mechanism").compiles_on_first_use
    assert _mode("free joints").compile_policy("auto") == "background"   # compiled behind a first solve
    assert _mode("mechanism").compile_policy("auto") == "programs"   # the full library: minutes of gcc, only when asked
    assert _mode("free joints").compile_policy("never") == "never"


def test_modes_are_registered_by_name_and_chosen_by_the_settings():
    from robur_opt.ocp.modes import mode_named, registered_modes

    assert list(registered_modes()) == ["free_joints", "mechanism", "sinusoidal_joints", "wind_tunnel"]
    for name, settings in (("free_joints", FlightOCPSettings(10.0)), ("wind_tunnel", FlightOCPSettings(10.0, wind_tunnel=True)),
                           ("sinusoidal_joints", FlightOCPSettings(10.0, sinusoidal_joints=True))):
        assert mode_for(MODEL, settings, SEED).mode_name == name
    assert isinstance(mode_named("mechanism", MODEL, FlightOCPSettings(10.0), SEED, mechanism=OSCILLATING),
                      MechanismDrive)
    with pytest.raises(Exception, match="must be one of free_joints, mechanism"):
        mode_named("hover", MODEL, FlightOCPSettings(10.0), SEED)


def test_a_new_mode_is_one_registered_class():
    """A mode defined and registered in one place (here: free joints with the body level at the start of the
    beat, one boundary condition more) is chosen by its settings and built like the others, no other module
    touched."""
    from robur_opt.ocp.modes.registry import register_mode, unregister_mode

    @register_mode("level_start", "free joints, the body level at the start of the beat",
                   chooses=lambda settings: settings.speed_m_s == 9.75)
    class LevelStart(FreeJoints):
        def boundary_constraints(self, problem, X0, means, scale):
            super().boundary_constraints(problem, X0, means, scale)
            problem.constrain("level start", X0[self.states.index("body", 2)], 0.0, 0.0, 0.1)

    try:
        mode = mode_for(MODEL, FlightOCPSettings(9.75), SEED)
        assert isinstance(mode, LevelStart) and mode.mode_name == "level_start"
        problem, _ = PeriodicFlightOCP.of(mode, Collocation(3, 3)).build()
        assert "level start" in [name for name, _ in problem.constraint_groups()]
        assert type(mode_for(MODEL, FlightOCPSettings(10.0), SEED)) is FreeJoints
    finally:
        unregister_mode("level_start")
    assert "level_start" not in __import__("robur_opt.ocp.modes", fromlist=["x"]).registered_modes()

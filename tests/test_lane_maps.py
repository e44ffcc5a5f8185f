"""Calls of one point Function grouped into lane maps and compiled as SIMD lane code: the values CasADi's
virtual machine gives point by point, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime import codegen, lane_maps, lanes
from robur_opt.ocp.interval_assembly import symmetric_from_upper
from robur_opt.ocp.interval_derivatives import IntervalFunctions


def _point() -> ca.Function:
    """A point Hessian and gradient with the operations a flight model uses (and an empty input)."""
    x, u, empty, s = ca.SX.sym("x", 3), ca.SX.sym("u", 2), ca.SX.sym("empty", 0), ca.SX.sym("s")
    value = (ca.sin(x[0]) * u[0] + x[1] * x[2] * u[1] + ca.fmax(x[0], u[1]) ** 2
             + ca.if_else(x[2] > 0.3, ca.exp(x[1]), ca.atan2(x[0], x[2])) * s + ca.fabs(u[0]) * x[1] ** 3
             + ca.sqrt(1 + x[0] ** 2) / (2 + ca.cos(u[1])) + ca.tanh(s * x[2]))
    y = ca.vertcat(x, u)
    return ca.Function("probe_point_hess", [x, u, empty, s],
                       [ca.cse(ca.triu(ca.hessian(value, y)[0])), ca.gradient(value, y)])


def _sums(point: ca.Function, points: int, lanes: bool) -> ca.Function:
    X, U, E, S = ca.MX.sym("X", 3, points), ca.MX.sym("U", 2, points), ca.MX.sym("E", 0, 1), ca.MX.sym("S", points)
    calls = [[X[:, r], U[:, r], E, S[r]] for r in range(points)]
    outputs = lane_maps.call_in_lanes(point, calls) if lanes else [point.call(call) for call in calls]
    hessian = sum((r + 1) * out[0] for r, out in enumerate(outputs))
    gradient = sum((r + 1) * out[1] for r, out in enumerate(outputs))
    return ca.Function("probe_interval", [X, U, E, S], [hessian, gradient])


@pytest.mark.skipif(not codegen.compilation_enabled(), reason="no C compiler")
@pytest.mark.parametrize("programs", [False, "straight-heap", True, "heap"],
                         ids=["straight-line", "straight-line-heap", "programs", "programs-heap"])
@pytest.mark.parametrize("points", [3, 5])
def test_lane_maps_compile_to_the_point_by_point_values_bit_for_bit(tmp_path, points, programs, monkeypatch):
    """Three points (one map, a padding lane) and five (two maps): the compiled lane code (a straight line
    of C, or a lane program: the operations reordered, the slots allocated again, the work array on the
    stack or the heap), the map in the virtual machine and the point-by-point Function agree to the last
    bit."""
    if programs in ("heap", "straight-heap"):
        monkeypatch.setattr(lanes, "HEAP_BYTES", 0)
        programs = programs == "heap"
    point = _point()
    in_lanes, point_by_point = _sums(point, points, True), _sums(point, points, False)
    sources = codegen.write_sources([in_lanes], tmp_path, lane_programs=programs)
    names = ["probe_interval.c", "probe_interval__probe_point_hess_lanes.c"]
    parts = [] if programs else ["probe_interval__probe_point_hess_lanes_1.c"]
    assert [source.name for source in sources] == names + parts
    assert "probe_interval__probe_point_hess_lane_kernel(in, out);" in sources[0].read_text()   # the map's body
    lane_code = sources[1].read_text()
    if programs:
        assert "probe_interval__probe_point_hess_lane_kernel_runs[r][0]" in lane_code and "_part0(" not in lane_code
        assert ("aligned_alloc" in lane_code) == (lanes.HEAP_BYTES == 0)
    else:   # the entry declares and calls the parts, a file of its own defines them
        assert lane_code.count("probe_interval__probe_point_hess_lane_kernel_part0(") == 2
        assert ("aligned_alloc" in lane_code) == (lanes.HEAP_BYTES == 0)
        assert "void probe_interval__probe_point_hess_lane_kernel_part0(" in sources[2].read_text()
    library = tmp_path / "probe.so"
    flags = ("-O0" if programs else "-Og", "-fPIC", "-shared", *lane_maps.compile_flags())
    assert codegen.build_library(sources, library, flags, "probe")
    compiled = ca.external("probe_interval", str(library))
    rng = np.random.default_rng(5)
    for _ in range(50):
        arguments = [rng.normal(size=(3, points)), rng.normal(size=(2, points)), np.zeros((0, 1)),
                     rng.normal(size=points)]
        expected = [np.asarray(v) for v in point_by_point(*arguments)]
        for function in (compiled, in_lanes):
            for value, reference in zip(function(*arguments), expected):
                np.testing.assert_array_equal(np.asarray(value), reference)


def test_a_symmetric_hessian_is_rebuilt_from_its_upper_triangle_bit_for_bit():
    """CasADi's Hessian is symmetric node for node, so its upper triangle (what the check points' Hessian
    Function returns, for a smaller work array) rebuilds the full matrix with no rounding."""
    point = _point()
    x, u, empty, s = point.sx_in()
    value = ca.dot(point.call([x, u, empty, s])[1], ca.vertcat(x, u)) * s   # a function with a dense Hessian
    full = ca.Function("full", [x, u, s], [ca.hessian(value, ca.vertcat(x, u))[0]])
    upper = ca.Function("upper", [x, u, s], [ca.triu(ca.hessian(value, ca.vertcat(x, u))[0])])
    X, U, S = ca.MX.sym("X", 3), ca.MX.sym("U", 2), ca.MX.sym("S")
    rebuilt = ca.Function("rebuilt", [X, U, S], [symmetric_from_upper(upper(X, U, S))])
    assert rebuilt.sparsity_out(0) == full.sparsity_out(0)
    rng = np.random.default_rng(2)
    for _ in range(50):
        arguments = [rng.normal(size=3), rng.normal(size=2), rng.normal()]
        np.testing.assert_array_equal(np.asarray(rebuilt(*arguments)), np.asarray(full(*arguments)))


def test_a_point_with_a_large_work_array_is_called_point_by_point(tmp_path, monkeypatch):
    """Above :data:`lane_maps.MAP_WORK_BYTES_LIMIT` a point is called once per point, as the virtual machine
    calls it (no map, no padding lane); above :data:`lane_maps.WORK_BYTES_LIMIT` only, it is mapped and its
    lane code written both ways, its work array on the heap above 512 kB; the same values every way."""
    below = 8 * lane_maps.LANES * (_point().sz_w() - 1)
    monkeypatch.setattr(lane_maps, "MAP_WORK_BYTES_LIMIT", below)
    in_lanes = _sums(_point(), 3, True)
    sources = codegen.write_sources([in_lanes], tmp_path / "unmapped")
    assert len(sources) == 1
    source = sources[0].read_text()
    assert "lane_kernel" not in source and "probe_point_hess_lanes" not in source
    arguments = [np.full((3, 3), 0.4), np.full((2, 3), 0.7), np.zeros((0, 1)), np.array([0.1, 0.2, 0.3])]
    for value, reference in zip(in_lanes(*arguments), _sums(_point(), 3, False)(*arguments)):
        np.testing.assert_array_equal(np.asarray(value), np.asarray(reference))
    monkeypatch.setattr(lane_maps, "MAP_WORK_BYTES_LIMIT", 1 << 30)
    monkeypatch.setattr(lane_maps, "WORK_BYTES_LIMIT", below)
    mapped = _sums(_point(), 3, True)
    assert any(f.name().endswith(lane_maps.SUFFIX) for f in mapped.find_functions())
    assert len(codegen.write_sources([mapped], tmp_path / "straight")) == 3
    assert len(codegen.write_sources([mapped], tmp_path / "programs", lane_programs=True)) == 2


def test_lanes_off_compiles_the_hessian_the_virtual_machine_runs(monkeypatch):
    """``ROBUR_OPT_POINT_LANES=0``: the library is generated from the derivatives themselves, not their lane
    form."""
    x = ca.SX.sym("x")
    plain = ca.Function("h", [x], [x * x])
    lanes = ca.Function("l", [x], [x])
    functions = IntervalFunctions(plain, lambda: (plain, plain), in_lanes=lambda jacobian, hessian: (lanes, lanes))
    assert functions.derivatives_to_compile == (lanes, lanes)
    monkeypatch.setenv("ROBUR_OPT_POINT_LANES", "0")
    assert functions.derivatives_to_compile == (plain, plain)


def test_the_flight_derivatives_in_lane_maps_are_the_derivatives_bit_for_bit():
    """The free-flight interval Jacobian and Hessian as compiled (their points in lane maps), run by the
    virtual machine, give the values of the point-by-point Functions at a random point, to the last bit."""
    from robur_opt.models.dynamics import default_flight_model
    from robur_opt.ocp.collocation import Collocation
    from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
    from robur_opt.ocp.seed import default_seed

    model = default_flight_model()
    ocp = PeriodicFlightOCP(model, FlightOCPSettings(10.0), Collocation(4, 3, "radau"), default_seed(model, 10.0))
    block = ocp.build()[0].local_blocks[0]
    rng = np.random.default_rng(7)
    for plain, in_lanes in zip((block.jacobian, block.hessian), block.derivatives.derivatives_to_compile):
        assert any(f.name().endswith(lane_maps.SUFFIX) for f in in_lanes.find_functions())
        arguments = [rng.normal(size=block.z_indices.size) * 0.1 + 1.0, np.array(block.timing)]
        arguments += [rng.normal(size=plain.size1_in(i)) * 0.1 + 1.0 for i in range(2, plain.n_in() - 1)]
        arguments.append(block.scales)
        np.testing.assert_array_equal(np.asarray(in_lanes(*arguments)), np.asarray(plain(*arguments)))

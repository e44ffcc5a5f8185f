"""The vectorised simulator: the lane code computes what the SX Function computes (bit for bit with libm,
to a few ulp with libmvec), its flights equal the CasADi-mapped path's, and without a compiler the
simulator falls back to CasADi's virtual machine."""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime.codegen import compilation_enabled, compiled_source
from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.wingbeat import N_GENES, default_genes, gene_bounds
from robur_opt.simulation.flight import FlightSimulator
from robur_opt.runtime.lanes import VECTOR_MATH_HEADER, UnsupportedOperation, lane_source
from robur_opt.runtime.vectorised import has_avx2

MODEL = default_flight_model()
needs_compiler = pytest.mark.skipif(not compilation_enabled(), reason="no C compiler")


def _every_operation() -> ca.Function:
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    expressions = [a + b, a - b, a * b, a / b, -a, a ** 2, 2 * a, 1 / b, ca.sqrt(ca.fabs(a) + 1), ca.sin(a),
                   ca.cos(b), ca.tan(c / 3), ca.tanh(a), ca.exp(c / 4), ca.log(ca.fabs(b) + 1), ca.atan2(a, c),
                   ca.fmax(a, b), ca.fmin(b, c), ca.if_else(a > b, c, a * c), ca.fabs(a) ** 3.5,
                   ca.asin(ca.tanh(b)), ca.acos(ca.tanh(c)), ca.atan(a), ca.sinh(c / 4), ca.cosh(a / 4),
                   ca.floor(a), ca.ceil(b), ca.sign(c), ca.hypot(a, b), ca.fmod(a, 0.7), 3.25 + 0 * a]
    return ca.Function("every_op", [x], [ca.vertcat(*expressions)])


def _lane_library(function: ca.Function, lanes: int, vector_math: bool) -> ctypes.CDLL:
    source = ("#include <math.h>\n" + (VECTOR_MATH_HEADER if vector_math else "") + f"#define LANES {lanes}\n"
              + lane_source(function, "lanes_probe", lanes, vector_math)
              + "void probe(const double* a, double* b) { const double* in[1] = {a}; double* out[1] = {b};"
                " lanes_probe(in, out); }\n")
    flags = ("-O2", "-ffp-contract=off", "-fno-math-errno") + (("-mavx2",) if lanes == 4 else ())
    library = compiled_source("lanes_probe", source, flags, ("-lmvec",) if vector_math else ())
    return ctypes.CDLL(str(library))


@needs_compiler
@pytest.mark.parametrize("lanes, vector_math", [(2, False), (4, False), (4, True)])
def test_lane_code_equals_the_sx_function(lanes, vector_math):
    if lanes == 4 and not has_avx2():
        pytest.skip("no AVX2")
    function = _every_operation()
    library = _lane_library(function, lanes, vector_math)
    rng = np.random.default_rng(4)
    for _ in range(20):
        X = rng.normal(scale=2.0, size=(3, lanes))
        out = np.zeros((function.nnz_out(0), lanes))
        pointer = ctypes.POINTER(ctypes.c_double)
        library.probe(np.ascontiguousarray(X).ctypes.data_as(pointer), out.ctypes.data_as(pointer))
        expected = np.hstack([np.array(function(X[:, lane])) for lane in range(lanes)])
        if vector_math:
            np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-15)   # a few ulp, amplified by acos
        else:
            np.testing.assert_array_equal(out, expected)


def test_non_elementwise_functions_are_refused():
    x = ca.MX.sym("x", 2)
    with pytest.raises(UnsupportedOperation):
        lane_source(ca.Function("mx", [x], [ca.sin(x)]), "mx", 4)


def _population(size: int, seed: int = 5) -> np.ndarray:
    lower, upper = gene_bounds(MODEL.config)
    rng = np.random.default_rng(seed)
    near = np.clip(default_genes(MODEL.config) + 0.02 * (upper - lower) * rng.normal(size=(size, N_GENES)),
                   lower, upper)
    near[-2:] = lower + (upper - lower) * rng.uniform(size=(2, N_GENES))   # some diverge early
    return near


@needs_compiler
def test_vectorised_flights_equal_the_mapped_ones():
    genes = _population(7)   # not a multiple of the lanes: the last block is padded
    mapped, mapped_record = FlightSimulator(MODEL, duration_s=1.0, vectorised=False).run(genes, 10.0, record=True)
    vector_simulator = FlightSimulator(MODEL, duration_s=1.0, threads=2)
    assert vector_simulator._vector_chunk is not None
    vector, vector_record = vector_simulator.run(genes, 10.0, record=True)
    np.testing.assert_array_equal(mapped.diverged, vector.diverged)
    assert mapped.divergence_reason == vector.divergence_reason
    flying = ~mapped.diverged
    assert flying.sum() >= 4
    for key in ("specific_power_W_per_kg", "horizontality_m", "mean_power_W", "aero_power_W"):
        np.testing.assert_allclose(getattr(vector, key)[flying], getattr(mapped, key)[flying], rtol=1e-10)
    for a, b in zip(mapped_record, vector_record):
        assert a.shape == b.shape
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)


@needs_compiler
def test_exact_lanes_reproduce_the_mapped_flight_bit_for_bit(monkeypatch):
    import robur_opt.simulation.flight as flight

    class ExactChunk(flight.VectorisedChunk):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, vector_math=False, **kwargs)

    monkeypatch.setattr(flight, "VectorisedChunk", ExactChunk)
    genes = _population(5)
    mapped = FlightSimulator(MODEL, duration_s=0.5, vectorised=False).run(genes, 10.0)[0]
    exact = FlightSimulator(MODEL, duration_s=0.5).run(genes, 10.0)[0]
    np.testing.assert_array_equal(exact.final_state, mapped.final_state)


def test_without_a_compiler_the_virtual_machine_runs(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    simulator = FlightSimulator(MODEL, duration_s=0.2)
    assert simulator._vector_chunk is None
    genes = _population(3)
    result = simulator.run(genes, 10.0)[0]
    monkeypatch.delenv("CC")
    reference = FlightSimulator(MODEL, duration_s=0.2, vectorised=False, compile_to_c=False).run(genes, 10.0)[0]
    np.testing.assert_allclose(result.final_state, reference.final_state, rtol=1e-12)

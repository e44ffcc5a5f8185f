"""Compiled functions called directly: the same numbers as CasADi's own call, and a fallback without a
compiler."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robur_opt.runtime import codegen, compiled_call
from robur_opt.models.dynamics import default_flight_model


@pytest.mark.skipif(not codegen.compilation_enabled(), reason="no C compiler")
def test_direct_call_equals_the_function_call():
    model = default_flight_model()
    direct = model.body_acceleration
    assert isinstance(direct, compiled_call.DirectCall)
    rng = np.random.default_rng(2)
    for _ in range(10):
        arguments = [rng.normal(size=7), rng.normal(size=7), rng.normal(size=4), np.array([0.25, 7.0]),
                     model.parameter_values]
        expected = np.array(model.dynamics(*arguments, ca.DM(0, 1))[0]).ravel()
        np.testing.assert_allclose(direct(*arguments)[0], expected, rtol=1e-13, atol=1e-13)


def test_direct_call_falls_back_to_the_function_without_a_compiler(monkeypatch):
    monkeypatch.setenv("ROBUR_OPT_NO_COMPILE", "1")
    x = ca.SX.sym("x", 2)
    function = ca.Function("direct_probe", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[0] ** 2), x[1]])
    call = compiled_call.direct_call(function)
    assert not isinstance(call, compiled_call.DirectCall)
    first, second = call(np.array([0.5, 2.0]))
    np.testing.assert_array_equal(first, [np.sin(0.5) * 2.0, 0.25])
    np.testing.assert_array_equal(second, [2.0])


@pytest.mark.parametrize("policy", ["always", "background"])
def test_a_builder_that_breaks_falls_back_to_the_virtual_machine(monkeypatch, tmp_path, caplog, policy):
    """Fail closed: any exception while a library is generated, built or deferred is one warning, and the
    virtual machine's Functions (the same values) are returned; nothing half-built stays in the cache."""
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    monkeypatch.delenv("ROBUR_OPT_NO_COMPILE", raising=False)
    monkeypatch.setattr(codegen, "compilation_enabled", lambda: True)

    def broken(*args, **kwargs):
        raise RuntimeError("a generator that breaks")

    monkeypatch.setattr(codegen, "write_sources", broken)
    monkeypatch.setattr(codegen.background_build, "start_after_this_solve", broken)
    x = ca.SX.sym("x", 2)
    function = ca.Function("fail_closed_probe", [x], [ca.sin(x[0]) * x[1]])
    with caplog.at_level("WARNING"):
        [result] = codegen.compiled_group("fail_closed_probe", [function], f"probe-{policy}", policy)
    assert result is function
    assert float(result(np.array([0.5, 2.0]))) == np.sin(0.5) * 2.0
    assert "a generator that breaks" in caplog.text and "virtual machine" in caplog.text
    assert not list(tmp_path.glob("*.so"))


def test_a_compile_that_breaks_falls_back_for_one_function(monkeypatch, tmp_path, caplog):
    monkeypatch.setenv("ROBUR_OPT_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "compilation_enabled", lambda: True)
    monkeypatch.setattr(codegen, "compiled_source", lambda *a, **k: (_ for _ in ()).throw(MemoryError("gcc")))
    x = ca.SX.sym("x")
    function = ca.Function("fail_closed_single", [x], [x**2])
    with caplog.at_level("WARNING"):
        assert codegen.compiled(function) is function
    assert "MemoryError" in caplog.text

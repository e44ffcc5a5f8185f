"""A compiled CasADi Function called directly through ``ctypes``: what an adaptive integrator's right-hand
side, evaluated one point at a time, needs (about 5 us a call where ``Function.__call__`` costs about 140 us
here); the Function itself behind the same interface where no compiled library can be had."""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.runtime.codegen import compiled_library

LOG = logging.getLogger(__name__)


class DirectCall:
    """A compiled Function with dense inputs and outputs, called through ``ctypes`` with preallocated
    buffers: about 5 us a call where ``Function.__call__`` costs about 140 us here, which dominates an
    adaptive integrator's right-hand side evaluated one point at a time.  Returns the outputs as numpy
    vectors (copies).  Not thread-safe: one instance per thread."""

    def __init__(self, function: ca.Function, library: Path) -> None:
        handle = ctypes.CDLL(str(library))
        name = function.name()
        if getattr(handle, f"{name}_casadi_int_size")() != ctypes.sizeof(ctypes.c_longlong):
            raise RuntimeError(f"{library}: casadi_int is not 64 bits")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(handle, f"{name}_work")(*(ctypes.byref(size) for size in sizes))
        n_arg, n_res, n_iw, n_w = (max(int(size.value), 1) for size in sizes)
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"{name}: input {i} is not dense")
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"{name}: output {i} is not dense")
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self.arg = (ctypes.c_void_p * n_arg)(*[a.ctypes.data for a in self.inputs])
        self.res = (ctypes.c_void_p * n_res)(*[r.ctypes.data for r in self.outputs])
        self.iw = (ctypes.c_longlong * n_iw)()
        self.w = (ctypes.c_double * n_w)()
        self.entry = getattr(handle, name)
        self.entry.restype = ctypes.c_int
        self.handle = handle

    def __call__(self, *values: Any) -> list[np.ndarray]:
        for buffer, value in zip(self.inputs, values):
            buffer[:] = np.ravel(value, order="F")
        if self.entry(self.arg, self.res, self.iw, self.w, 0):
            raise RuntimeError("the compiled function reported an evaluation error")
        return [output.copy() for output in self.outputs]


def direct_call(function: ca.Function) -> Callable[..., list[np.ndarray]]:
    """``function`` as a fast point-wise callable returning numpy outputs: a :class:`DirectCall` of its
    compiled library, or (no compiler, or a sparse signature) the Function itself behind the same
    interface."""
    library = compiled_library(function)
    if library is not None:
        try:
            return DirectCall(function, library)
        except (OSError, AttributeError, RuntimeError, ValueError) as error:
            LOG.warning("direct call of %s unavailable (%s): calling the Function", function.name(), error)

    def call(*values: Any) -> list[np.ndarray]:
        out = function(*values)
        out = out if isinstance(out, (list, tuple)) else [out]
        return [np.asarray(value, float).ravel(order="F") for value in out]
    return call

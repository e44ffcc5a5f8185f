"""An SX Function's lane code as a *program*: its operations as a table of data that one small interpreter
runs on :data:`robur_opt.runtime.lane_maps.LANES` points at once, instead of a straight line of C.

gcc spends about 0.15 ms on each line of straight-line lane code (:mod:`robur_opt.runtime.lanes`): the
mechanism's point and check Hessians, 850,000 operations, take two minutes and 2 GB of it.  A table of the
same operations is data: gcc reads its 12 bytes an operation in a few seconds, and the interpreter beside it
is a few dozen lines.  The interpreter pays a dispatch per operation, so the operations are first reordered
into *runs* of one kind (a multiplication after a multiplication, ...): each run is one tight loop, with no
jump to predict inside it.  The reordering respects every dependency (an operation runs after the
operations that make its operands), takes an operation at most :data:`RUN_WINDOW` places ahead of CasADi's
order, and the work slots are allocated again for the new order (a freed slot reused first, while it is
still in the cache).

Each operation is CasADi's own, written as :mod:`robur_opt.runtime.lanes` writes it, on the same operands:
reordering independent operations changes no rounding, so every lane computes bit for bit what CasADi's
virtual machine and the straight-line lane code compute (tested).  What it costs: a call about twice the
straight-line code's time (docs/measurements.md), for a library built in seconds; it serves the solves that
would otherwise wait for gcc or run in the virtual machine.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from robur_opt.runtime.compiler import build_source, compilation_enabled
from robur_opt.runtime.lanes import (BINARY, LANES_TYPE, UNARY, WHOLE_VECTOR, UnsupportedOperation, _literal,
                                    work_array)

RUN_WINDOW = 4096
"""How far ahead of CasADi's order (in operations) the scheduler may take an operation to lengthen a run:
on the mechanism's point Hessian 15,856 runs of 25 operations on average, for 8 % more work slots
(docs/measurements.md)."""
PROGRAM_CODE_VERSION = 2
"""The version of the C this module writes, part of a lane-program library's cache key: raise it whenever
that C changes."""
OPTIMISATION = "O2"
"""gcc's optimisation level for a program's file (``#pragma GCC optimize``): the interpreter is small."""


class LaneProgram:
    """The operations of an SX Function, reordered into runs of one kind, with work slots allocated for that
    order (by ``lane_schedule.c``, compiled once: Python took 4 s for the 400,000 operations of a point
    Hessian): ``runs`` (operation, length), ``rows`` (output slot or output index, first and second operand;
    an input's row is (slot, input, nonzero), an output's (output, slot, nonzero), a constant's (slot, 0,
    index in ``constants``); an (n, 3) array), ``slots`` (the work array's length)."""

    def __init__(self, function: ca.Function, window: int = RUN_WINDOW) -> None:
        if not function.is_a("SXFunction"):
            raise UnsupportedOperation(f"{function.name()} is not an SX Function")
        n = function.n_instructions()
        op = np.array([function.instruction_id(k) for k in range(n)], np.int32)
        for kind in np.unique(op).tolist():
            if kind == ca.OP_PARAMETER:
                raise UnsupportedOperation(f"{function.name()}: free parameters")
            if kind not in UNARY and kind not in BINARY and kind not in (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST):
                raise UnsupportedOperation(f"{function.name()}: operation {kind} is not elementwise")
        arity = np.full(n, 2, np.int32)
        arity[np.isin(op, list(UNARY))] = 1
        arity[(op == ca.OP_INPUT) | (op == ca.OP_CONST)] = 0
        arity[op == ca.OP_OUTPUT] = -1
        fields = np.zeros((3, n), np.int32)   # CasADi's o, a, b
        self.constants: list[float] = []
        for k in range(n):
            kind = int(op[k])
            if kind == ca.OP_CONST:
                fields[0, k], fields[2, k] = function.instruction_output(k)[0], len(self.constants)
                self.constants.append(float(function.instruction_constant(k)))
            elif kind == ca.OP_OUTPUT:
                (fields[1, k],), (fields[0, k], fields[2, k]) = function.instruction_input(k)[:1], \
                    function.instruction_output(k)
            else:
                fields[0, k] = function.instruction_output(k)[0]
                operands = function.instruction_input(k)
                fields[1, k] = operands[0]
                if arity[k] != 1:
                    fields[2, k] = operands[1]
        scheduled = np.zeros((4, n), np.int32)
        slots = _scheduler()(n, max(function.sz_w(), 1), window, *(_pointer(x) for x in (op, arity, *fields)),
                             *(_pointer(x) for x in scheduled))
        if slots < 0:
            raise MemoryError(f"lane_schedule: out of memory for {function.name()}")
        self.slots = int(slots)
        self.ops = scheduled[0].tolist()
        self.rows = scheduled[1:].T.copy()   # (n, 3)
        change = np.flatnonzero(np.diff(scheduled[0])) + 1
        bounds = np.concatenate([[0], change, [n]]) if n else np.zeros(1, int)
        self.runs = [(int(scheduled[0, start]), int(stop - start)) for start, stop in zip(bounds[:-1], bounds[1:])]

    def source(self, name: str, lanes: int) -> str:
        """C source of ``static void name(const double* const* in, double* const* out)``, the same entry as
        :func:`robur_opt.runtime.lanes.lane_source` writes (the including source defines ``LANES`` and
        includes ``math.h``).  Its rows hold byte offsets, not slots and nonzeros (no shift an operand:
        about a tenth off a call, docs/measurements.md)."""
        table = self.rows.astype(np.int64)
        ops = np.asarray(self.ops)
        scale = np.full(table.shape, 8 * lanes, np.int64)   # the bytes of one lane vector
        scale[ops == ca.OP_INPUT, 1] = 1   # the input's index
        scale[ops == ca.OP_OUTPUT, 0] = 1   # the output's index
        scale[ops == ca.OP_CONST, 1:] = 1   # the constant's index
        table *= scale
        if table.size and table.max() > np.iinfo(np.int32).max:
            raise UnsupportedOperation(f"{name}: a work array of {self.slots} lane vectors")
        rows = ",".join(f"{{{o},{a},{b}}}" for o, a, b in table.tolist())
        runs = ",".join(f"{{{op},{length}}}" for op, length in self.runs)
        constants = ",".join(_literal(value) for value in self.constants) or "0."
        cases = "\n".join(f"      case {op}: for (; c < end; ++c) {_statement(op)} break;"
                          for op in sorted(set(self.ops)))
        work, release = work_array(max(self.slots, 1), lanes)
        return f"""#include <stdlib.h>
{LANES_TYPE}static const int {name}_rows[][3] = {{{rows}}};
static const int {name}_runs[][2] = {{{runs}}};
static const double {name}_constants[] = {{{constants}}};
static void {name}(const double* const* in, double* const* out) {{
  {work}
  char* wb = (char*) w;
  const int (*c)[3] = {name}_rows;
  const double* constants = {name}_constants;
  int r, l;
  (void) l; (void) constants;
  for (r = 0; r < {len(self.runs)}; ++r) {{
    const int (*end)[3] = c + {name}_runs[r][1];
    switch ({name}_runs[r][0]) {{
{cases}
      default: c = end;
    }}
  }}
{release}
}}
"""


def _statement(op: int) -> str:
    """The C statement of one row ``c`` of operation ``op`` (``wb`` the work array of lane vectors, in bytes)."""
    o, a, b = (f"(*(lanes_t*) (wb + (*c)[{k}]))" for k in range(3))
    if op == ca.OP_INPUT:
        return "__builtin_memcpy(wb + (*c)[0], (const char*) in[(*c)[1]] + (*c)[2], sizeof(lanes_t));"
    if op == ca.OP_OUTPUT:
        return "__builtin_memcpy((char*) out[(*c)[0]] + (*c)[2], wb + (*c)[1], sizeof(lanes_t));"
    if op == ca.OP_CONST:
        return f"for (l = 0; l < LANES; ++l) {o}[l] = constants[(*c)[2]];"
    template = UNARY.get(op) or BINARY[op]
    if op in WHOLE_VECTOR:
        return f"{o} = " + template.format(a, b) + ";"
    return f"for (l = 0; l < LANES; ++l) {o}[l] = " + template.format(f"{a}[l]", f"{b}[l]") + ";"


def _pointer(array: np.ndarray) -> ctypes.c_void_p:
    return array.ctypes.data_as(ctypes.c_void_p)


@functools.lru_cache(maxsize=1)
def _scheduler() -> Callable[..., int]:
    """``lane_schedule`` of ``lane_schedule.c``, compiled once (cached like every library)."""
    source = (Path(__file__).with_name("lane_schedule.c")).read_text()
    library = build_source("lane_schedule", source, ("-O2",)) if compilation_enabled() else None
    if library is None:
        raise UnsupportedOperation("lane programs need a C compiler: lane_schedule.c did not compile")
    function = ctypes.CDLL(str(library)).lane_schedule
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.c_int] * 3 + [ctypes.c_void_p] * 9
    return function


def lane_program_source(function: ca.Function, name: str, lanes: int, window: int = RUN_WINDOW) -> str:
    """:meth:`LaneProgram.source` of ``function`` on ``lanes`` points (the including source's ``LANES``): the
    drop-in for :func:`robur_opt.runtime.lanes.lane_source` where a library must build in seconds."""
    return LaneProgram(function, window).source(name, lanes)

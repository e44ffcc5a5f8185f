"""An SX Function as C code that evaluates several individuals at once, one per SIMD lane.

CasADi's own C code for an SX Function evaluates one individual: a straight line of scalar operations the C
compiler cannot vectorise.  :func:`lane_source` writes the same straight line with every work variable a
small array of ``lanes`` values (``w[k][lane]``) and every operation a loop over the lanes: each loop is
one vector instruction for the compiler (``-O3 -mavx2``: four doubles).  The operations, their order and
their constants are CasADi's own, written as CasADi's code generator writes them (``sq(x) = x*x``,
``twice(x) = 2.*x``, libm's ``sin``, ``atan2``, ...), and the code is compiled without contraction into
fused multiply-adds: every lane computes bit for bit what the scalar function computes.

Only elementwise operations are supported (the simulator's right-hand side uses nothing else);
:class:`UnsupportedOperation` names any other, and callers fall back to the scalar path.
"""

from __future__ import annotations

import math

import casadi as ca

UNARY = {
    ca.OP_NEG: "(-{0})", ca.OP_SQ: "({0}*{0})", ca.OP_TWICE: "(2.*{0})", ca.OP_INV: "(1./{0})",
    ca.OP_SQRT: "sqrt({0})", ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})",
    ca.OP_TANH: "tanh({0})", ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_FABS: "fabs({0})",
    ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})", ca.OP_ATAN: "atan({0})", ca.OP_SINH: "sinh({0})",
    ca.OP_COSH: "cosh({0})", ca.OP_FLOOR: "floor({0})", ca.OP_CEIL: "ceil({0})", ca.OP_ASSIGN: "{0}",
    ca.OP_NOT: "(!{0})", ca.OP_SIGN: "(({0})<0 ? -1. : (({0})>0 ? 1. : ({0})))", ca.OP_LOG1P: "log1p({0})",
    ca.OP_EXPM1: "expm1({0})",
}
BINARY = {
    ca.OP_ADD: "({0}+{1})", ca.OP_SUB: "({0}-{1})", ca.OP_MUL: "({0}*{1})", ca.OP_DIV: "({0}/{1})",
    ca.OP_ATAN2: "atan2({0},{1})", ca.OP_FMAX: "fmax({0},{1})", ca.OP_FMIN: "fmin({0},{1})",
    ca.OP_POW: "pow({0},{1})", ca.OP_CONSTPOW: "pow({0},{1})", ca.OP_HYPOT: "hypot({0},{1})",
    ca.OP_COPYSIGN: "copysign({0},{1})", ca.OP_FMOD: "fmod({0},{1})", ca.OP_LT: "({0}<{1})",
    ca.OP_LE: "({0}<={1})", ca.OP_EQ: "({0}=={1})", ca.OP_NE: "({0}!={1})", ca.OP_AND: "({0}&&{1})",
    ca.OP_OR: "({0}||{1})", ca.OP_IF_ELSE_ZERO: "({0}?{1}:0)",
}


VECTOR_MATH = {ca.OP_SIN: "_ZGVdN4v_sin", ca.OP_COS: "_ZGVdN4v_cos", ca.OP_TANH: "_ZGVdN4v_tanh",
               ca.OP_ATAN2: "_ZGVdN4vv_atan2", ca.OP_EXP: "_ZGVdN4v_exp", ca.OP_LOG: "_ZGVdN4v_log"}
"""glibc's libmvec AVX2 variants (four doubles; at most 4 ulp from libm) of the transcendental operations."""
VECTOR_MATH_HEADER = "#include <immintrin.h>\n" + "".join(
    f"__m256d {name}(__m256d{', __m256d' if op == ca.OP_ATAN2 else ''});\n" for op, name in VECTOR_MATH.items())


WHOLE_VECTOR = {ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV, ca.OP_ASSIGN, ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV}
"""Operations written on whole vectors (GCC vector extensions): one instruction, no loop to vectorise."""


LANES_TYPE = """#ifndef ROBUR_OPT_LANES_T
#define ROBUR_OPT_LANES_T
typedef double lanes_t __attribute__((vector_size(LANES * sizeof(double))));
#endif
"""
"""The lane vector type (defined once however many lane functions a source holds)."""


class UnsupportedOperation(ValueError):
    """The Function holds an operation :func:`lane_source` does not write."""


def lane_source(function: ca.Function, name: str, lanes: int, vector_math: bool = False) -> str:
    """C source of ``static void name(const double* const* in, double* const* out)`` evaluating ``function``
    on ``LANES`` individuals at once (the including source defines ``LANES`` and includes ``math.h``);
    input and output ``i`` hold ``LANES`` values per nonzero, lane-minor (``in[i][nz * LANES + lane]``).
    ``function`` must be an SX Function of elementwise operations.  ``vector_math`` (four lanes only):
    sin, cos, tanh, atan2, exp and log by libmvec's AVX2 variants (declared in :data:`VECTOR_MATH_HEADER`;
    link with ``-lmvec``), about four times faster than four libm calls and within 4 ulp of them."""
    body, size = _lane_body(function, lanes, vector_math)
    body_text = "\n".join(body)
    return f"""{LANES_TYPE}static void {name}(const double* const* in, double* const* out) {{
  lanes_t w[{size}];
  int l;
{body_text}
}}
"""


HEAP_BYTES = 512 * 1024
"""A work array of split lane code or of a lane program above this size is on the heap, not the stack."""


def lane_source_files(function: ca.Function, name: str, lanes: int, part_lines: int, parts_per_file: int,
                      visibility: str) -> list[str]:
    """:func:`lane_source`'s straight line in parts of ``part_lines`` operations sharing one work array,
    called in turn (gcc's time grows faster than linearly with a function's length: a point Hessian of
    190,000 operations took 377 s at -O1 in one function and 46 s in parts of 1,000; the operations and their
    order are the same), as C files of at most ``parts_per_file`` parts each, compiled side by side (gcc's
    memory grows with a file's size: the mechanism's point Hessian in one file took 2 GB): the first defines ``static void name(in, out)`` and
    declares the parts (``visibility``: shared by the library's files, not exported), the others define
    them.  The work array is on the heap above :data:`HEAP_BYTES` (the lifting line's point Hessian: 1.5 MB)."""
    body, size = _lane_body(function, lanes, False)
    parts = [body[start:start + part_lines] for start in range(0, len(body), part_lines)] or [[]]
    signature = [f"{visibility} void {name}_part{index}" for index in range(len(parts))]
    files = [LANES_TYPE + "".join(_part(signature[index], lines) for index, lines in
                                  enumerate(parts[first:first + parts_per_file], start=first))
             for first in range(0, len(parts), parts_per_file)]
    declarations = "".join(f"{head}(const double* const* in, double* const* out, lanes_t* restrict w);\n"
                           for head in signature)
    calls = "\n".join(f"  {name}_part{index}(in, out, w);" for index in range(len(parts)))
    work, release = work_array(size, lanes)
    entry = f"""#include <stdlib.h>
{LANES_TYPE}{declarations}static void {name}(const double* const* in, double* const* out) {{
  {work}
{calls}
{release}
}}
"""
    return [entry, *files]


def work_array(size: int, lanes: int) -> tuple[str, str]:
    """The C that declares a work array ``w`` of ``size`` lane vectors (on the heap above :data:`HEAP_BYTES`:
    an interval thread's stack is 8 MB; the including source includes ``stdlib.h``) and the C that releases it."""
    if size * 8 * lanes <= HEAP_BYTES:
        return f"lanes_t w[{size}];", ""
    return (f"lanes_t* w = aligned_alloc(sizeof(lanes_t), sizeof(lanes_t) * {size});\n  if (!w) abort();",
            "  free(w);")


def _part(head: str, lines: list[str]) -> str:
    """One part of the straight line: ``head`` (its storage and name) on the shared work array."""
    text = "\n".join(lines)
    return f"""{head}(const double* const* in, double* const* out, lanes_t* restrict w) {{
  int l;
  (void) in; (void) out; (void) l;
{text}
}}
"""


def _lane_body(function: ca.Function, lanes: int, vector_math: bool) -> tuple[list[str], int]:
    """The straight line of ``function``'s operations on the work array ``w`` of lane vectors, one C
    statement an operation, and the work array's length."""
    if vector_math and lanes % 4:
        raise ValueError("vector_math needs a multiple of four lanes (AVX2)")
    if not function.is_a("SXFunction"):
        raise UnsupportedOperation(f"{function.name()} is not an SX Function")
    body = []
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        inputs, outputs = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_INPUT:
            body.append(f"  __builtin_memcpy(&w[{outputs[0]}], in[{inputs[0]}] + {inputs[1]} * LANES, sizeof(lanes_t));")
            continue
        elif op == ca.OP_OUTPUT:
            body.append(f"  __builtin_memcpy(out[{outputs[0]}] + {outputs[1]} * LANES, &w[{inputs[0]}], sizeof(lanes_t));")
            continue
        elif op == ca.OP_CONST:
            line = f"w[{outputs[0]}][l] = {_literal(float(function.instruction_constant(k)))};"
        elif op == ca.OP_PARAMETER:
            raise UnsupportedOperation(f"{function.name()}: free parameters")
        elif vector_math and op in VECTOR_MATH:
            for block in range(0, lanes, 4):
                arguments = ", ".join(f"_mm256_loadu_pd((const double*) &w[{i}] + {block})" for i in inputs)
                body.append(f"  _mm256_storeu_pd((double*) &w[{outputs[0]}] + {block}, {VECTOR_MATH[op]}({arguments}));")
            continue
        elif op in WHOLE_VECTOR:
            operands = [f"w[{i}]" for i in inputs]
            template = UNARY.get(op) or BINARY[op]
            body.append(f"  w[{outputs[0]}] = " + template.format(*operands) + ";")
            continue
        elif op in UNARY:
            line = f"w[{outputs[0]}][l] = " + UNARY[op].format(f"w[{inputs[0]}][l]") + ";"
        elif op in BINARY:
            line = f"w[{outputs[0]}][l] = " + BINARY[op].format(f"w[{inputs[0]}][l]", f"w[{inputs[1]}][l]") + ";"
        else:
            raise UnsupportedOperation(f"{function.name()}: operation {op} is not elementwise")
        body.append(f"  for (l = 0; l < LANES; ++l) {line}")
    return body, max(function.sz_w(), 1)


def _literal(value: float) -> str:
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    return repr(value)

"""Calls of one SX Function at several points, evaluated in SIMD lanes inside a compiled library.

An interval's Lagrangian Hessian sums the Hessians of one *point* Function at its collocation points (three
at degree 3) and, in the mechanism, of one check Function at its four check points: the same straight line
of operations on different values.  :func:`call_in_lanes` writes those calls as one CasADi map over
:data:`LANES` points (the last point repeated to fill the lanes), named ``<point>_lanes``; CasADi's virtual
machine and its C code evaluate that map point after point.  :func:`rewrite_source` then replaces, in the C
CasADi generated, the map's body by a call of :func:`robur_opt.runtime.lanes.lane_source`'s code, which
runs the point Function on all the lanes at once (four doubles per AVX2 instruction), written in a file of
its own and in parts that gcc compiles in reasonable time, and removes the scalar point Function's body that
nothing calls any more.

The lane code performs CasADi's own operations in CasADi's order, without fused multiply-adds: each lane
computes bit for bit what the scalar code computes (tested), so the library gives the same Hessian as the
virtual machine's point-by-point evaluation, only faster.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path
from typing import Any, Sequence

import casadi as ca

from robur_opt.runtime import settings
from robur_opt.runtime.cpu import has_avx2
from robur_opt.runtime.lane_programs import OPTIMISATION as PROGRAM_OPTIMISATION, lane_program_source
from robur_opt.runtime.lanes import UnsupportedOperation, lane_source_files

LOG = logging.getLogger(__name__)

LANES = 4
"""Points evaluated at once: four doubles, one AVX2 register (two SSE2 registers without AVX2)."""
SUFFIX = "_lanes"
"""The name of the map of a point Function ``F`` is ``F_lanes``: what :func:`rewrite_source` looks for."""
PART_LINES = 1000
"""Operations per C function of the lane code (gcc's time grows faster than linearly with a function's
length; docs/ocp.md)."""
PARTS_PER_FILE = 40
"""Parts of a point's lane code per C file, the files compiled side by side: gcc's memory grows with a
file's size (the mechanism's point Hessian, 398 parts in one file, took 2 GB; 40 parts take about 300 MB)."""
OPTIMISATION = "O1"
"""gcc's optimisation level for the lane code (``#pragma GCC optimize``, whatever the library's own flags):
most of -O2's speed for little more than -Og's compile time (docs/measurements.md)."""
WORK_BYTES_LIMIT = 384 * 1024
"""A lane work array (``sz_w`` values of :data:`LANES` doubles) that fits a core's L2 cache with room to
spare (:func:`fits_in_lanes`' default): a larger one runs in lanes too, but gains less (the mechanism's check
Hessian at 862 kB: 1.23x; docs/measurements.md)."""
MAP_WORK_BYTES_LIMIT = 8 * 1024 * 1024
"""The largest lane work array of a point Function called through lane maps (a larger one is called one
point at a time, as the virtual machine calls it, with no padding lane); above 512 kB the lane code keeps
it on the heap (the lifting line's point Hessian: 1.5 MB)."""
VISIBILITY = '__attribute__((visibility("hidden")))'
"""The lane code's entry point is shared by two files of one library, not exported from it."""
CFLAGS = ("-ffp-contract=off",)
"""Flags the lane code needs besides the library's own: no contraction into fused multiply-adds (each lane
must round as the scalar code does); :func:`compile_flags` adds ``-mavx2`` where the processor has it."""


def enabled() -> bool:
    """Whether compiled libraries evaluate point maps in lanes (``ROBUR_OPT_POINT_LANES=0`` turns it off, and
    with it back to CasADi's scalar C)."""
    return settings.point_lanes()


LANE_CODE_VERSION = 2
"""The version of the lane code this module and :mod:`robur_opt.runtime.lanes` write, part of every
interval library's cache key: raise it whenever the C they generate changes (a comment or a docstring
edited does not rebuild anything)."""


def cache_key() -> str:
    """What a compiled library's cache key takes from here: ``off``, or the lane code's version."""
    return f"v{LANE_CODE_VERSION}" if enabled() else "off"


def compile_flags() -> tuple[str, ...]:
    """:data:`CFLAGS`, with ``-mavx2`` where this processor runs AVX2 code (it changes no value: there is no
    fused multiply-add without ``-mfma``)."""
    return CFLAGS + (("-mavx2",) if has_avx2() else ())


def fits_in_lanes(point: ca.Function, limit: int | None = None) -> bool:
    """Whether ``point`` is an SX Function whose lane work array is within ``limit`` (default
    :data:`WORK_BYTES_LIMIT`, what straight-line lane code is written for)."""
    return point.is_a("SXFunction") and point.sz_w() * LANES * 8 <= (WORK_BYTES_LIMIT if limit is None else limit)


def call_in_lanes(point: ca.Function, calls: Sequence[Sequence[Any]]) -> list[list[ca.MX]]:
    """The outputs of ``point`` at each of ``calls`` (each a list of its inputs), through maps of
    :data:`LANES` points named ``<point>_lanes`` (the last group padded with copies of its last call); one
    call at a time where ``point`` is no SX Function or its lane work array would exceed
    :data:`MAP_WORK_BYTES_LIMIT`."""
    if not fits_in_lanes(point, MAP_WORK_BYTES_LIMIT):
        LOG.info("%s is called point by point: no SX Function, or a lane work array of %d kB", point.name(),
                 point.sz_w() * LANES // 128)
        return [point.call(list(call)) for call in calls]
    lanes_map = point.map(f"{point.name()}{SUFFIX}", "serial", LANES, [], [])
    results: list[list[ca.MX]] = []
    for start in range(0, len(calls), LANES):
        group = list(calls[start:start + LANES])
        padded = group + [group[-1]] * (LANES - len(group))
        arguments = [ca.horzcat(*[call[i] for call in padded]) for i in range(point.n_in())]
        outputs = lanes_map.call(arguments)
        blocks = [ca.horzsplit(output, point.size2_out(k)) for k, output in enumerate(outputs)]
        results.extend([blocks[k][lane] for k in range(point.n_out())] for lane in range(len(group)))
    return results


def has_lane_maps(functions: Sequence[ca.Function]) -> bool:
    """Whether any of ``functions`` calls a lane map of an SX Function (what :func:`rewrite_source` rewrites)."""
    return any(called.name().endswith(SUFFIX) for function in functions for called in function.find_functions())


_DEFINITION = r"/\* {name}:\(.*\*/\nstatic int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, " \
              r"casadi_int\* iw, casadi_real\* w, int mem\) \{{\n"


def _body_span(source: str, name: str) -> tuple[int, int, str] | None:
    """Where the body of generated function ``name`` lies in ``source`` (after its opening brace, up to
    and including its closing brace at the start of a line), with its C name; None if absent."""
    match = re.search(_DEFINITION.format(name=re.escape(name)), source)
    if match is None:
        return None
    end = source.find("\n}\n", match.end() - 1)
    return (match.end(), end + 3, match.group(1)) if end >= 0 else None


def _wrapper(point: ca.Function, kernel: str) -> str:
    """The map's new body: CasADi's map lays the lanes out one after the other (input ``i`` of lane ``l``
    at ``l * nnz_i``), the lane code wants them interleaved (``nz * LANES + l``)."""
    lines = ["  casadi_int i, l;", "  (void) iw; (void) w; (void) mem;"]
    inputs, outputs = [], []
    for i in range(point.n_in()):
        n = point.nnz_in(i)
        lines.append(f"  double in{i}[{max(n, 1) * LANES}];")
        inputs.append(f"in{i}")
        if n:
            lines.append(f"  for (l = 0; l < {LANES}; ++l) for (i = 0; i < {n}; ++i) "
                         f"in{i}[i * {LANES} + l] = arg[{i}] ? arg[{i}][l * {n} + i] : 0.;")
    for k in range(point.n_out()):
        lines.append(f"  double out{k}[{max(point.nnz_out(k), 1) * LANES}];")
        outputs.append(f"out{k}")
    lines.append(f"  const double* in[{max(len(inputs), 1)}] = {{{', '.join(inputs) or '0'}}};")
    lines.append(f"  double* out[{max(len(outputs), 1)}] = {{{', '.join(outputs) or '0'}}};")
    lines.append(f"  {kernel}(in, out);")
    for k in range(point.n_out()):
        n = point.nnz_out(k)
        if n:
            lines.append(f"  if (res[{k}]) for (l = 0; l < {LANES}; ++l) for (i = 0; i < {n}; ++i) "
                         f"res[{k}][l * {n} + i] = out{k}[i * {LANES} + l];")
    lines.append("  return 0;")
    return "\n".join(lines) + "\n}\n"


def rewrite_source(path: Path, function: ca.Function, programs: bool = False) -> list[Path]:
    """Rewrite, in the C file ``path`` CasADi generated for ``function``, the body of every map
    ``<point>_lanes`` it calls (of an SX Function) as a call of the point Function's lane code, written in a
    C file of its own beside ``path`` (compiled side by side with the others: gcc's time and memory grow
    with a file's size); returns those files.  A point whose operations the lane code does not write keeps
    CasADi's scalar map.  ``programs``: the lane code as a table run by an interpreter
    (:mod:`robur_opt.runtime.lane_programs`: seconds of gcc, about half the straight line's speed), not
    a straight line of C."""
    source = path.read_text()
    written = []
    for called in function.find_functions():
        if not called.name().endswith(SUFFIX):
            continue
        point_name = called.name()[:-len(SUFFIX)]
        try:
            point = function.find_function(point_name)
        except RuntimeError:
            continue
        span = _body_span(source, called.name())
        if span is None or not point.is_a("SXFunction"):
            continue
        kernel = f"{function.name()}__{point_name}_lane_kernel"
        try:
            files = ([lane_program_source(point, kernel, LANES)] if programs
                     else lane_source_files(point, kernel, LANES, PART_LINES, PARTS_PER_FILE, VISIBILITY))
        except UnsupportedOperation as error:
            LOG.info("%s stays scalar: %s", point_name, error)
            continue
        signature = f"void {kernel}(const double* const* in, double* const* out)"
        entry = f"static {signature} {{"
        if entry not in files[0]:
            raise RuntimeError(f"the lane code has no {entry}")
        files[0] = files[0].replace(entry, f"{VISIBILITY} {signature} {{")
        level = PROGRAM_OPTIMISATION if programs else OPTIMISATION
        header = (f"/* {point_name} on {LANES} points at once, for {function.name()} */\n#include <math.h>\n"
                  f"#define LANES {LANES}\n#pragma GCC optimize (\"{level}\")\n")
        for index, code in enumerate(files):
            lane_file = path.with_name(f"{path.stem}__{point_name}_lanes{f'_{index}' if index else ''}.c")
            lane_file.write_text(header + code)
            written.append(lane_file)
        start, end, _ = span
        source = source[:start] + _wrapper(point, kernel) + source[end:]
        definition = source.rfind("/* ", 0, start)
        source = source[:definition] + f"{VISIBILITY} {signature};\n" + source[definition:]
        scalar = _body_span(source, point_name)
        if scalar is not None and source.count(f"{scalar[2]}(") == 2:   # its definition and the old map's call
            source = source[:scalar[0]] + "  (void) arg; (void) res; (void) iw; (void) w; (void) mem;\n" \
                "  return 1;\n}\n" + source[scalar[1]:]
    if written:
        path.write_text(source)
    return written


def write_sources(functions: Sequence[ca.Function], folder: Path, lane_programs: bool = False) -> list[Path]:
    """The C of each of ``functions`` in a file of its own in ``folder`` (compiled side by side, then linked
    into one library), the maps of points named here rewritten as lane code
    (``lane_programs``: as lane programs, :mod:`robur_opt.runtime.lane_programs`)."""
    sources = []
    for function in functions:
        generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
        generator.add(function)
        source = Path(generator.generate(str(folder) + os.sep))
        sources.append(source)
        sources.extend(rewrite_source(source, function, lane_programs))   # its point maps' lane code, if any
    return sources

"""The simulator's RK4 chunk vectorised across the population: SIMD lanes in C, one thread per core.

The right-hand side (an SX Function) is written by :func:`robur_opt.runtime.lanes.lane_source` to
evaluate ``LANES`` individuals at once; a small C driver runs the RK4 steps of a chunk over blocks of
``LANES`` individuals (the last block padded with copies of its last individual), with the RK4 combination
written in the order of :class:`~robur_opt.simulation.flight.FlightSimulator`'s MX step, so each individual's
states equal the scalar path's to the last bit (tested).  Compiled with ``-O3 -ffp-contract=off`` and, where
the processor has it, AVX2 (four doubles a lane block; two with the SSE2 baseline), cached like every
compiled library (digest-checked).  The call releases the GIL (``ctypes``), so ``threads`` Python threads
run disjoint parts of the population on separate cores.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import logging

import casadi as ca
import numpy as np

from robur_opt.runtime.codegen import compiled_source
from robur_opt.runtime.cpu import has_avx2
from robur_opt.runtime.lanes import VECTOR_MATH_HEADER, UnsupportedOperation, lane_source

LOG = logging.getLogger(__name__)

DRIVER = r"""
#include <math.h>
#include <string.h>
{header}
#define LANES {lanes}
#define NS {n_state}
#define NG {n_genes}
{rhs}
/* Advance n individuals by `steps` RK4 steps.  state: NS x n (individual i in column i), updated in place;
   genes: NG x n; speed, dt: n values.  record (NS x n x steps) or NULL: every state after each step. */
int robur_flight_chunk(int n, int steps, double* state, const double* genes, const double* speed,
                       const double* dt, double* record) {{
  double s[NS * LANES], g[NG * LANES], v[LANES], h[LANES], half[LANES], sixth[LANES];
  double k1[NS * LANES], k2[NS * LANES], k3[NS * LANES], k4[NS * LANES], x[NS * LANES];
  const double* in[3];
  double* out[1];
  int b, k, l, step;
  for (b = 0; b < n; b += LANES) {{
    int m = n - b < LANES ? n - b : LANES;
    for (l = 0; l < LANES; ++l) {{
      int i = b + (l < m ? l : m - 1);
      for (k = 0; k < NS; ++k) s[k * LANES + l] = state[k * n + i];
      for (k = 0; k < NG; ++k) g[k * LANES + l] = genes[k * n + i];
      v[l] = speed[i];
      h[l] = dt[i];
      half[l] = h[l] / 2;
      sixth[l] = h[l] / 6;
    }}
    in[1] = g;
    in[2] = v;
    for (step = 0; step < steps; ++step) {{
      in[0] = s; out[0] = k1; {name}(in, out);
      for (k = 0; k < NS; ++k) for (l = 0; l < LANES; ++l) x[k * LANES + l] = s[k * LANES + l] + half[l] * k1[k * LANES + l];
      in[0] = x; out[0] = k2; {name}(in, out);
      for (k = 0; k < NS; ++k) for (l = 0; l < LANES; ++l) x[k * LANES + l] = s[k * LANES + l] + half[l] * k2[k * LANES + l];
      out[0] = k3; {name}(in, out);
      for (k = 0; k < NS; ++k) for (l = 0; l < LANES; ++l) x[k * LANES + l] = s[k * LANES + l] + h[l] * k3[k * LANES + l];
      out[0] = k4; {name}(in, out);
      for (k = 0; k < NS; ++k) for (l = 0; l < LANES; ++l) {{
        int j = k * LANES + l;
        s[j] = s[j] + sixth[l] * (((k1[j] + 2 * k2[j]) + 2 * k3[j]) + k4[j]);
      }}
      if (record) for (k = 0; k < NS; ++k) for (l = 0; l < m; ++l)
        record[((long) k * n + b + l) * steps + step] = s[k * LANES + l];
    }}
    for (k = 0; k < NS; ++k) for (l = 0; l < m; ++l) state[k * n + b + l] = s[k * LANES + l];
  }}
  return 0;
}}
"""


class VectorisedChunk:
    """``chunk_steps`` RK4 steps of many individuals in one compiled call (see the module docstring)."""

    def __init__(self, rhs: ca.Function, n_state: int, n_genes: int, chunk_steps: int, threads: int,
                 vector_math: bool = True, lanes: int | None = None) -> None:
        self.n_state, self.n_genes, self.steps, self.threads = n_state, n_genes, chunk_steps, max(1, threads)
        self.lanes = lanes or (4 if has_avx2() else 2)
        self.vector_math = vector_math and self.lanes % 4 == 0 and has_avx2()
        flags = ("-O2", "-ffp-contract=off", "-fno-math-errno") + (("-mavx2",) if has_avx2() else ())
        source = DRIVER.format(lanes=self.lanes, n_state=n_state, n_genes=n_genes, name="robur_rhs_lanes",
                               header=VECTOR_MATH_HEADER if self.vector_math else "",
                               rhs=lane_source(rhs, "robur_rhs_lanes", self.lanes, self.vector_math))
        library = compiled_source("flight_chunk_lanes", source, flags, ("-lmvec",) if self.vector_math else ())
        if library is None:
            raise UnsupportedOperation("no compiled vectorised chunk (no compiler)")
        self.library = ctypes.CDLL(str(library))
        self.function = self.library.robur_flight_chunk
        pointer = ctypes.POINTER(ctypes.c_double)
        self.function.argtypes = [ctypes.c_int, ctypes.c_int, pointer, pointer, pointer, pointer, pointer]
        self.function.restype = ctypes.c_int
        self.pool = concurrent.futures.ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    def _call(self, state: np.ndarray, genes: np.ndarray, speed: np.ndarray, dt: np.ndarray,
              record: np.ndarray | None) -> None:
        as_pointer = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
        self.function(state.shape[1], self.steps, as_pointer(state), as_pointer(genes), as_pointer(speed),
                      as_pointer(dt), None if record is None else as_pointer(record))

    def __call__(self, state: np.ndarray, genes: np.ndarray, speed: np.ndarray, dt: np.ndarray,
                 record: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """Advance ``state`` (n_state x n) by one chunk; returns the new states and, with ``record``, every
        state of the chunk (n_state x n x steps)."""
        n = state.shape[1]
        blocks = -(-n // self.lanes)   # whole lane blocks per thread: only the very last block is padded
        shares = np.array_split(np.arange(blocks), min(self.threads, blocks))
        parts = [np.arange(share[0] * self.lanes, min((share[-1] + 1) * self.lanes, n)) for share in shares]
        results = []
        for part in parts:
            columns = slice(part[0], part[-1] + 1)
            arrays = [np.array(state[:, columns], dtype=float, order="C"),   # a copy: the call updates it
                      np.ascontiguousarray(genes[:, columns], dtype=float)]
            arrays += [np.ascontiguousarray(np.broadcast_to(a, (n,))[columns], dtype=float) for a in (speed, dt)]
            trace = np.empty((self.n_state, len(part), self.steps)) if record else None
            results.append((columns, arrays, trace))
        if self.pool is None or len(results) == 1:
            for _, arrays, trace in results:
                self._call(*arrays, trace)
        else:
            list(self.pool.map(lambda r: self._call(*r[1], r[2]), results))
        new_state = np.concatenate([arrays[0] for _, arrays, _ in results], axis=1)
        trace = np.concatenate([t for _, _, t in results], axis=1) if record else None
        return new_state, trace

"""What a solve needs of the process before IPOPT's plugin loads, set in one call, and what actually ran.

:func:`prepare_solve` (the solver calls it before every ``nlpsol``; only the first call does anything) sets,
in this order:

* glibc's allocator thresholds (:data:`MALLOC_KEEP_BYTES`), unless the user set either ``MALLOC_*``;
* MUMPS's BLAS (:mod:`robur_opt.runtime.mumps_blas`, which first sets ``OPENBLAS_NUM_THREADS=1`` unless the
  user set it or ``OMP_NUM_THREADS``: whatever loads the BLAS first, it loads on one thread) and ordering
  (:mod:`robur_opt.runtime.mumps_ordering`).

Nothing of this happens at import.  :func:`solve_provenance` is what each solve's record says ran: the BLAS
MUMPS was bound to, its threads as they were when it loaded, and the ordering the shim itself counted.  Each
step's measured effect and how to turn it off: docs/runtime.md.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading

from robur_opt.runtime.mumps_blas import blas_threads_running, blas_threads_setting, ensure_mumps_blas
from robur_opt.runtime.mumps_ordering import ensure_mumps_ordering, ordering_description

MALLOC_VARIABLES = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")
MALLOC_KEEP_BYTES = (512 * 2**20, 2**30)
"""glibc's ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD``: MUMPS allocates its work arrays afresh at every
factorisation; above glibc's default thresholds each is a new ``mmap`` whose pages the kernel zeroes.  Kept
in the heap, the same memory is reused (the same iterates bit for bit)."""

_lock = threading.Lock()
_prepared = threading.Event()


def prepare_solve() -> None:
    """Set what a solve needs (see the module docstring), once per process; safe from any thread."""
    with _lock:
        if _prepared.is_set():
            return
        _keep_freed_memory()
        ensure_mumps_ordering()   # and MUMPS's BLAS before it
        _prepared.set()


def solve_provenance(pivot_order: int, analyses: int | None) -> dict[str, object]:
    """What ran for a solve told ``mumps_pivot_order = pivot_order`` whose MUMPS analyses the ordering shim
    counted as ``analyses`` (None: no count): ``blas``, ``mumps_ordering``, ``blas_threads``."""
    prepare_solve()
    return {"blas": ensure_mumps_blas(), "mumps_ordering": ordering_description(pivot_order, analyses),
            "blas_threads": blas_threads_setting(), "blas_threads_running": blas_threads_running()}


def _keep_freed_memory() -> bool:
    """Set :data:`MALLOC_KEEP_BYTES` with glibc's ``mallopt`` (not where the user set either ``MALLOC_*``
    variable, nor outside glibc); True when they took effect."""
    if any(name in os.environ for name in MALLOC_VARIABLES) or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:   # another C library (musl): leave its allocator alone
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    mmap_bytes, trim_bytes = MALLOC_KEEP_BYTES
    return bool(libc.mallopt(m_mmap_threshold, mmap_bytes)) and bool(libc.mallopt(m_trim_threshold, trim_bytes))

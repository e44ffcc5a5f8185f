"""The one probe of this processor's instruction sets (Linux: the ``flags`` line of ``/proc/cpuinfo``).

The simulator's lane code and the interval libraries take ``-mavx2`` where AVX2 runs, and MUMPS's fast
BLAS needs AVX2 with FMA; elsewhere (another system, no such file) every probe says no, and the portable
code runs."""

from __future__ import annotations

import functools


@functools.lru_cache(maxsize=1)
def instruction_sets() -> frozenset[str]:
    """The processor's flags (``avx2``, ``fma``, ...), read once; empty where they cannot be read."""
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def has_avx2() -> bool:
    """Whether this processor runs AVX2 code."""
    return "avx2" in instruction_sets()


def has_avx2_fma() -> bool:
    """Whether this processor has AVX2 and FMA (what the Haswell OpenBLAS kernels need)."""
    return {"avx2", "fma"} <= instruction_sets()

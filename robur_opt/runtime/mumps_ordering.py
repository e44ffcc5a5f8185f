"""How MUMPS orders IPOPT's KKT systems: AMF on the compressed graph of 2x2 pivots (MUMPS's ``ICNTL(12) = 2``).

A KKT system's constraint rows have zero diagonals, so MUMPS can only eliminate one together with a
variable, as a 2x2 pivot.  IPOPT's MUMPS interface chooses the fill-reducing ordering (``ICNTL(7)``,
``mumps_pivot_order``) but leaves how a symmetric indefinite matrix is ordered (``ICNTL(12)``) at MUMPS's
automatic choice: the usual ordering of the whole graph, which sends a constraint row's pivot to fronts where
its partner is not yet, so that a quarter of the pivots are delayed up the tree.  ``ICNTL(12) = 2`` pairs
each such row with a variable by MUMPS's weighted matching and orders the compressed graph of the pairs
(AMF here: METIS on the compressed graph fills more), which delays almost none and factorises faster
(docs/measurements.md).

IPOPT has no option for ``ICNTL(12)``.  A small C library, compiled once and cached, whose SONAME is the
casadi wheel's MUMPS (``libcoinmumps.so.3``) defines ``dmumps_c``; loaded before the first IPOPT solver is
made, it is the object the dynamic loader finds when the plugin asks for that library.  It opens the
wheel's own library from its path and calls its ``dmumps_c`` for every job, after setting ``ICNTL(12)``
before each analysis (jobs 1, 4 and 6) of a symmetric matrix that IPOPT asked to order by AMF
(``mumps_pivot_order`` 2, which nothing here asks for otherwise: AMF on the whole graph was slower than
METIS).  So each solve chooses through IPOPT's own option: :func:`mumps_pivot_order` gives AMF (the
compressed graph) or METIS (IPOPT's controls, untouched), and a problem mode may keep METIS
(``FlightMode.mumps_compressed_ordering``: the mechanism does).  Every other control, and the inertia IPOPT
reads from the factorisation, stay MUMPS's and IPOPT's.

The compressed ordering is the default (``ROBUR_OPT_MUMPS_ORDERING`` unset or ``compressed-amf``,
:data:`CHOICES`).  IPOPT's own ordering (METIS, :func:`mumps_pivot_order`) stays, with one line in the log
saying why, when the variable is ``ipopt``, the platform is not Linux, no C compiler works, the wheel's
MUMPS is missing or does not load, or it is loaded already (an IPOPT solver was made first).  Load after
:func:`robur_opt.runtime.mumps_blas.ensure_mumps_blas`: the wheel's MUMPS binds its BLAS as it loads
(:func:`ensure_mumps_ordering` calls it first).
"""

from __future__ import annotations

import _ctypes
import ctypes
import logging
import os
import platform
import threading
from pathlib import Path

import casadi as ca

from robur_opt.runtime import codegen, settings
from robur_opt.runtime.mumps_blas import NotUsed, ensure_mumps_blas, shim_choice

LOG = logging.getLogger(__name__)
CHOICE_VARIABLE = "ROBUR_OPT_MUMPS_ORDERING"
CHOICES = settings.MUMPS_ORDERING_CHOICES
"""``compressed-amf`` (the default, also when the variable is unset): the compressed ordering for the
problems that ask for it.  ``ipopt``: IPOPT's MUMPS controls, METIS, the library not loaded (every solve as
before the library, bit for bit: to reproduce an earlier answer)."""
CASADI_MUMPS = "libcoinmumps.so.3"
"""The SONAME the casadi wheel's IPOPT asks for its MUMPS by."""
COMPRESSED_ORDERING = 2
"""MUMPS's ``ICNTL(12)``: order the compressed graph of the 2x2 pivots a weighted matching pairs."""
AMF, METIS = 2, 5
"""MUMPS's ``ICNTL(7)`` (IPOPT's ``mumps_pivot_order``) with and without the compressed graph: the fastest
measured each way (docs/measurements.md; SCOTCH and PORD are not in the casadi wheel's MUMPS and fall back to
AMF)."""

SOURCE = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "dmumps_c.h"   /* the casadi wheel's own header: its MUMPS's structure */

static void (*wheel_dmumps_c)(DMUMPS_STRUC_C *) = 0;
static int ordering = 0;
static int ordered_with = -1;
static int ordered = 0;

int robur_mumps_open(const char *path, int icntl12, int icntl7) {
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) return 1;
    wheel_dmumps_c = (void (*)(DMUMPS_STRUC_C *)) dlsym(handle, "dmumps_c");
    if (!wheel_dmumps_c) return 2;
    ordering = icntl12;
    ordered_with = icntl7;
    return 0;
}

const char *robur_mumps_error(void) { const char *e = dlerror(); return e ? e : ""; }

int robur_mumps_analyses_ordered(void) { return ordered; }

void dmumps_c(DMUMPS_STRUC_C *id) {
    if (!wheel_dmumps_c) {
        fputs("robur-opt: MUMPS was called before the casadi wheel's library was opened\n", stderr);
        abort();
    }
    /* the analysis of a symmetric matrix IPOPT asked to order by the chosen ICNTL(7) */
    if ((id->job == 1 || id->job == 4 || id->job == 6) && id->sym != 0 && id->icntl[6] == ordered_with) {
        id->icntl[11] = ordering;   /* ICNTL(12) */
        ordered++;
    }
    wheel_dmumps_c(id);
}
"""

_lock = threading.Lock()
_state: dict[str, object] = {}


def ensure_mumps_ordering() -> str:
    """Load the MUMPS library that sets the compressed ordering if it can be (see the module docstring), once
    per process, after MUMPS's BLAS; call before the first ``casadi.nlpsol(..., "ipopt", ...)``.  Returns how
    MUMPS orders (recorded beside each solve)."""
    ensure_mumps_blas()
    with _lock:
        if "description" not in _state:
            try:
                _state["library"] = _load_ordering_library()
                _state["description"] = "AMF on the compressed graph of 2x2 pivots (MUMPS ICNTL(12) = 2)"
                LOG.info("MUMPS orders IPOPT's KKT systems by AMF on the compressed graph of 2x2 pivots")
            except NotUsed as reason:
                _state["description"] = f"METIS, IPOPT's MUMPS controls ({reason})"
                LOG.log(logging.WARNING if reason.bad_setting else logging.INFO,
                        "MUMPS orders by METIS with IPOPT's own controls: %s", reason)
            except Exception as error:   # fail closed: a shim that breaks never fails a solve
                _state.pop("library", None)
                _state["description"] = (f"METIS, IPOPT's MUMPS controls (the shim failed: {type(error).__name__}: "
                                         f"{error})")
                LOG.warning("MUMPS orders by METIS with IPOPT's own controls: the shim failed (%s: %s)",
                            type(error).__name__, error)
        return str(_state["description"])


def compressed_ordering() -> bool:
    """Whether MUMPS orders the compressed graph in this process (after :func:`ensure_mumps_ordering`)."""
    ensure_mumps_ordering()
    return "library" in _state


def mumps_pivot_order(compressed: bool = True) -> int:
    """IPOPT's ``mumps_pivot_order`` for a solve: :data:`AMF`, which the library orders on the compressed
    graph, where it is loaded and ``compressed`` is asked for, else :data:`METIS` with IPOPT's controls."""
    return AMF if compressed and compressed_ordering() else METIS


def ordering_description(pivot_order: int, analyses: int | None = None) -> str:
    """How MUMPS ordered a solve told ``mumps_pivot_order = pivot_order`` (recorded beside it); ``analyses``:
    how many of the solve's MUMPS analyses the library ordered (:func:`analyses_ordered` after the solve
    less before), so that the record says what happened, not what was asked for."""
    description = ensure_mumps_ordering()
    if not compressed_ordering():
        return description
    if pivot_order != AMF:
        return f"IPOPT's MUMPS controls, mumps_pivot_order {pivot_order} (the problem's choice)"
    if analyses == 0:
        return ("AMF, IPOPT's MUMPS controls (the compressed-graph library was loaded but ordered none of this "
                "solve's analyses)")
    return description


def analyses_ordered() -> int:
    """How many MUMPS analyses in this process were given the compressed ordering (0 without the library)."""
    library = _state.get("library")
    return int(library.robur_mumps_analyses_ordered()) if library is not None else 0


def _load_ordering_library() -> ctypes.CDLL:
    choice = shim_choice(settings.mumps_ordering)
    if choice == "ipopt":
        raise NotUsed(f"{CHOICE_VARIABLE}=ipopt")
    if platform.system() != "Linux":
        raise NotUsed(f"not Linux ({platform.system()})")
    wheel = Path(ca.__file__).parent / CASADI_MUMPS
    if not wheel.exists():
        raise NotUsed(f"no {CASADI_MUMPS} in {wheel.parent}")
    headers = wheel.parent / "include" / "coin-or" / "mumps"
    if not (headers / "dmumps_c.h").exists():
        raise NotUsed(f"no dmumps_c.h in {headers}")
    if casadi_mumps_loaded():
        raise NotUsed("casadi's MUMPS was loaded before robur-opt could order it")
    source = f"/* casadi {ca.__version__} */\n{SOURCE}"   # a new wheel's header: a new library
    path = codegen.compiled_source("mumps_ordering", source, ("-O2", f"-I{headers}"),
                                   (f"-Wl,-soname,{CASADI_MUMPS}", "-ldl"))
    if path is None:
        raise NotUsed("no C compiler built the ordering library")
    try:
        library = ctypes.CDLL(str(path), mode=os.RTLD_LOCAL | os.RTLD_NOW)   # found by its SONAME from now on
    except OSError as error:
        raise NotUsed(f"the library did not load: {error}") from None
    library.robur_mumps_open.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int]
    library.robur_mumps_error.restype = ctypes.c_char_p
    if library.robur_mumps_open(str(wheel).encode(), COMPRESSED_ORDERING, AMF) != 0:
        error = library.robur_mumps_error().decode()
        _ctypes.dlclose(library._handle)   # frees the SONAME for the wheel's own library
        raise NotUsed(f"casadi's MUMPS did not open: {error}")
    return library


def casadi_mumps_loaded() -> bool:
    """Whether the casadi wheel's MUMPS is mapped into this process (an IPOPT solver was made before this
    module ran): then its ``dmumps_c`` is IPOPT's for good."""
    try:
        return "libcoinmumps" in Path("/proc/self/maps").read_text()
    except OSError:
        return False

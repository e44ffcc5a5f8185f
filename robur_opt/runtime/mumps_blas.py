"""The BLAS that IPOPT's MUMPS factorises with: an AVX2 OpenBLAS in place of the casadi wheel's Core 2 build.

The casadi wheel links its IPOPT plugin (IPOPT and MUMPS) against its own OpenBLAS,
``libcasadi-tp-openblas.so.0``, built for the Core 2 only (SSE3, no AVX, no FMA): a fifth of a mechanism
solve was spent in it (docs/ocp.md).  The ``scipy-openblas32`` wheel is the OpenBLAS numpy and scipy are
built with: the same LP64 interface (32-bit integers), every kernel up to AVX-512, its symbols prefixed
``scipy_``.  Here a small library of jumps, one per BLAS and LAPACK function casadi's library exports
(``dgemm_: jmp scipy_dgemm_``), is compiled once and cached; its SONAME is casadi's.  Loaded before the
first IPOPT solver is made, it is the object the dynamic loader finds when the plugin asks for
``libcasadi-tp-openblas.so.0``: MUMPS and IPOPT bind to it, and the wheel's own library is never loaded.

* The kernels are pinned to OpenBLAS's Haswell set (AVX2 and FMA; ``OPENBLAS_CORETYPE``, unless the user
  set it), not chosen per processor, so every machine with AVX2 factorises with the same arithmetic: a
  solve's path (the mechanism's above all) depends on rounding.  The answers differ from casadi's BLAS in
  the last digits (free flight, N = 50: the same 77 iterations, the optimum to 1e-14), and a chaotic path
  may end in another local optimum.
* casadi's own BLAS runs instead, with one line in the log saying why, when ``ROBUR_OPT_MUMPS_BLAS=casadi``
  is set (to reproduce an earlier answer), when the processor lacks AVX2 or FMA, the package is missing,
  no C compiler works, the platform is not Linux on x86-64, a function MUMPS or IPOPT imports is missing from
  ``scipy-openblas32``, or casadi's library is loaded already (an IPOPT solver was made first).
* The thread count is OpenBLAS's environment's (``OPENBLAS_NUM_THREADS``: one, set by
  :mod:`robur_opt.ocp.solver` unless the user set it), read when the library loads.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import logging
import os
import platform
import struct
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca

from robur_opt.errors import UserInputError
from robur_opt.runtime import codegen, settings
from robur_opt.runtime.cpu import has_avx2_fma

LOG = logging.getLogger(__name__)
CHOICE_VARIABLE = "ROBUR_OPT_MUMPS_BLAS"
CHOICES = settings.MUMPS_BLAS_CHOICES
CASADI_BLAS = "libcasadi-tp-openblas.so.0"
"""The SONAME the casadi wheel's IPOPT and MUMPS ask for."""
PLUGIN_LIBRARIES = ("libcoinmumps.so", "libipopt.so")
"""The casadi libraries whose BLAS and LAPACK imports the jumps must cover."""
PREFIX = "scipy_"
KERNELS = "Haswell"
"""OpenBLAS's ``OPENBLAS_CORETYPE`` for the loaded library (AVX2 + FMA)."""

BLAS_THREADS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")

_lock = threading.Lock()
_state: dict[str, Any] = {}


def blas_threads_setting() -> str:
    """The BLAS thread setting MUMPS's BLAS loaded with (``NAME=value``, or ``default``): as it was when
    :func:`ensure_mumps_blas` loaded it, as it stands before."""
    if "threads_setting" in _state:
        return str(_state["threads_setting"])
    return next((f"{name}={os.environ[name]}" for name in BLAS_THREADS_VARIABLES if name in os.environ), "default")


def blas_threads_running() -> int | None:
    """How many threads the loaded scipy-openblas32 runs (its own count), or None (casadi's BLAS)."""
    return _state.get("threads_running")


def ensure_mumps_blas() -> str:
    """Load the AVX2 OpenBLAS for MUMPS and IPOPT if it can be (see the module docstring), once per process;
    call before the first ``casadi.nlpsol(..., "ipopt", ...)``.  Returns what MUMPS runs on (recorded
    beside each solve): ``"scipy-openblas32 <version>, OpenBLAS <kernels>"`` or ``"casadi's OpenBLAS
    (<why>)"``."""
    with _lock:
        if "description" not in _state:
            if not any(name in os.environ for name in BLAS_THREADS_VARIABLES):
                # one thread, set before any BLAS loads (this one, or casadi's with the IPOPT plugin): as fast
                # at half the CPU, and the answer no longer depends on the core count; a user's setting is kept
                os.environ["OPENBLAS_NUM_THREADS"] = "1"
            _state["threads_setting"] = blas_threads_setting()
            try:
                _state["description"] = _load_fast_blas()
            except NotUsed as reason:
                _state["description"] = f"casadi's OpenBLAS ({reason})"
                LOG.log(logging.WARNING if reason.bad_setting else logging.INFO,
                        "MUMPS runs on casadi's own OpenBLAS (Core 2 kernels): %s", reason)
            except Exception as error:   # fail closed: a shim that breaks (a renamed casadi file) never fails a solve
                _state["description"] = f"casadi's OpenBLAS (the shim failed: {type(error).__name__}: {error})"
                LOG.warning("MUMPS runs on casadi's own OpenBLAS: the shim failed (%s: %s)",
                            type(error).__name__, error)
        return _state["description"]


class NotUsed(Exception):
    """Why the casadi wheel's own library or controls stay (a message for the log and the record; also
    :mod:`robur_opt.runtime.mumps_ordering`'s); ``bad_setting``: the user's setting is not one of the allowed
    choices (a warning, not an information)."""

    def __init__(self, message: str, bad_setting: bool = False) -> None:
        super().__init__(message)
        self.bad_setting = bad_setting


def shim_choice(read: Callable[[], str]) -> str:
    """A shim's setting (``read``: its :mod:`robur_opt.runtime.settings` function); a bad value (a script that
    skipped ``check_settings``) is the fallback, warned of, not an error in the middle of a solve."""
    try:
        return read()
    except UserInputError as bad:
        raise NotUsed(str(bad), bad_setting=True) from None


def _load_fast_blas() -> str:
    choice = shim_choice(settings.mumps_blas)
    if choice == "casadi":
        raise NotUsed(f"{CHOICE_VARIABLE}=casadi")
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        raise NotUsed(f"not Linux on x86-64 ({platform.system()} {platform.machine()})")
    if not has_avx2_fma():
        raise NotUsed("the processor lacks AVX2 or FMA")
    if casadi_blas_loaded():
        raise NotUsed("casadi's library was loaded before robur-opt could replace it")
    library, version = scipy_openblas_library()
    casadi_folder = Path(ca.__file__).parent
    provided = set(exported_functions(library, PREFIX))
    needed = set().union(*(imported_symbols(casadi_folder / name) for name in PLUGIN_LIBRARIES))
    replaced = exported_functions(casadi_folder / CASADI_BLAS)
    missing = sorted(name for name in needed & set(replaced) if name not in provided)
    if missing:
        raise NotUsed(f"scipy-openblas32 {version} lacks {', '.join(missing[:5])}")
    names = [name for name in replaced if name in provided]
    jumps = codegen.compiled_source("mumps_blas", jump_source(names), ("-x", "assembler"),
                                    (f"-Wl,-soname,{CASADI_BLAS}", f"-L{library.parent}", f"-l:{library.name}"))
    if jumps is None:
        raise NotUsed("no C compiler built the jump library")
    pinned = "OPENBLAS_CORETYPE" not in os.environ   # a user's own choice of kernels is kept
    if pinned:
        os.environ["OPENBLAS_CORETYPE"] = KERNELS   # read once, as the library loads
    try:
        blas = ctypes.CDLL(str(library), mode=os.RTLD_LOCAL | os.RTLD_NOW)
        ctypes.CDLL(str(jumps), mode=os.RTLD_LOCAL | os.RTLD_NOW)   # found by its SONAME from now on
    except OSError as error:
        raise NotUsed(f"the library did not load: {error}") from None
    finally:
        if pinned:
            os.environ.pop("OPENBLAS_CORETYPE", None)
    corename = blas.scipy_openblas_get_corename
    corename.restype = ctypes.c_char_p
    kernels = corename().decode()
    _state["threads_running"] = int(blas.scipy_openblas_get_num_threads())
    LOG.info("MUMPS runs on scipy-openblas32 %s (%s kernels): %s", version, kernels, library)
    return f"scipy-openblas32 {version}, OpenBLAS {kernels} kernels"


def scipy_openblas_library() -> tuple[Path, str]:
    """The ``scipy-openblas32`` package's library and version, found without importing the package (its
    import loads the library, before the kernels could be pinned)."""
    spec = importlib.util.find_spec("scipy_openblas32")
    if spec is None or not spec.submodule_search_locations:
        raise NotUsed("the scipy-openblas32 package is not installed")
    folder = Path(list(spec.submodule_search_locations)[0]) / "lib"
    libraries = sorted(folder.glob("libscipy_openblas*.so"))
    if not libraries:
        raise NotUsed(f"no libscipy_openblas*.so in {folder}")
    return libraries[0], importlib.metadata.version("scipy-openblas32")


def jump_source(names: list[str]) -> str:
    """x86-64 assembly defining each of ``names`` as a jump to its :data:`PREFIX`-ed namesake (a tail call:
    the arguments, Fortran's hidden string lengths included, pass through untouched)."""
    lines = [".text"]
    for name in names:
        lines += [f".globl {name}", f".type {name},@function", f"{name}:", f"    jmp {PREFIX}{name}@PLT"]
    lines.append('.section .note.GNU-stack,"",@progbits')
    return "\n".join(lines) + "\n"


def casadi_blas_loaded() -> bool:
    """Whether the casadi wheel's own BLAS is mapped into this process (an IPOPT solver was made before this
    module ran): then it can no longer be replaced."""
    try:
        return "libcasadi-tp-openblas" in Path("/proc/self/maps").read_text()
    except OSError:
        return False


def _dynamic_symbols(library: Path) -> list[tuple[str, int, int]]:
    """``(name, st_info, st_shndx)`` of each entry of an ELF64 little-endian library's dynamic symbol table."""
    with open(library, "rb") as handle:
        header = handle.read(64)
        if header[:4] != b"\x7fELF" or header[4] != 2 or header[5] != 1:
            raise NotUsed(f"{library} is not a 64-bit little-endian ELF library")
        section_offset, = struct.unpack_from("<Q", header, 0x28)
        entry_size, count = struct.unpack_from("<HH", header, 0x3A)
        handle.seek(section_offset)
        table = handle.read(entry_size * count)
        sections = [struct.unpack_from("<IIQQQQIIQQ", table, k * entry_size) for k in range(count)]
        symbols = next((s for s in sections if s[1] == 11), None)   # SHT_DYNSYM
        if symbols is None:
            return []
        strings = sections[symbols[6]]
        handle.seek(strings[4])
        names = handle.read(strings[5])
        handle.seek(symbols[4])
        data = handle.read(symbols[5])
    out = []
    for offset in range(0, len(data), 24):
        name_at, info, _, shndx = struct.unpack_from("<IBBH", data, offset)
        out.append((names[name_at:names.index(b"\0", name_at)].decode(), info, shndx))
    return out


def exported_functions(library: Path, prefix: str = "") -> list[str]:
    """The global or weak functions ``library`` defines whose names start with ``prefix`` (prefix removed)."""
    return [name[len(prefix):] for name, info, shndx in _dynamic_symbols(library)
            if info & 0xF == 2 and info >> 4 in (1, 2) and shndx != 0 and name.startswith(prefix)]


def imported_symbols(library: Path) -> set[str]:
    """The symbols ``library`` needs from other objects (undefined in its dynamic symbol table)."""
    return {name for name, _, shndx in _dynamic_symbols(library) if shndx == 0 and name}

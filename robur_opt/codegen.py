"""Compile CasADi Functions to C once and cache the shared library.

The cache folder is ``$ROBUR_OPT_CACHE`` or ``~/.cache/robur-opt``.  Set ``ROBUR_OPT_NO_COMPILE=1`` to run
every Function in CasADi's virtual machine instead (slower, no compiler needed).  If no C compiler works,
the virtual machine is used and the fallback is logged.  Libraries are written to a temporary name and
renamed into place, so a crash never leaves a half-written library in the cache.

Two entry points: :func:`compiled` (one Function, keyed by the hash of its generated C: for small Functions
such as the simulator's RK4 chunk) and :func:`compiled_group` (several Functions in one library, keyed by a
caller-given string that determines them, so a cache hit costs no code generation: for the OCP's interval
derivatives, whose C takes seconds to generate and minutes to compile).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Sequence

import casadi as ca

LOG = logging.getLogger(__name__)
COMPILE_FLAGS = tuple(os.environ.get("ROBUR_OPT_CFLAGS", "-O2").split()) + ("-fPIC", "-shared")
COMPILE_POLICIES = ("never", "cached", "always")
"""``never``: CasADi's virtual machine; ``cached``: a compiled library if one is in the cache, else the
virtual machine; ``always``: compile on a cache miss (and wait for it)."""


def cache_folder() -> Path:
    """Where compiled libraries are kept."""
    return Path(os.environ.get("ROBUR_OPT_CACHE", Path.home() / ".cache" / "robur-opt"))


def compilation_enabled() -> bool:
    """False when ``ROBUR_OPT_NO_COMPILE`` is set or no C compiler is found."""
    return not os.environ.get("ROBUR_OPT_NO_COMPILE") and shutil.which(os.environ.get("CC", "gcc")) is not None


def _build(source_path: Path, library: Path, flags: Sequence[str], label: str) -> bool:
    """Compile ``source_path`` into ``library`` atomically; False (logged) if the compiler fails."""
    temporary = library.with_name(f".{library.name}.{os.getpid()}.tmp")
    command = [os.environ.get("CC", "gcc"), *flags, str(source_path), "-o", str(temporary), "-lm"]
    LOG.info("compiling %s (%d kB of C, %s), cached as %s", label, source_path.stat().st_size // 1024,
             " ".join(flags), library)
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        LOG.warning("compilation of %s failed, using CasADi's virtual machine: %s", label, result.stderr[-2000:])
        temporary.unlink(missing_ok=True)
        return False
    os.replace(temporary, library)
    LOG.info("compiled %s in %.0f s", label, time.perf_counter() - start)
    return True


def compiled(function: ca.Function, with_jacobians: bool = False) -> ca.Function:
    """The same Function, compiled to C (cached); the input Function itself if compilation is off or fails."""
    if not compilation_enabled():
        return function
    name = function.name()
    with tempfile.TemporaryDirectory() as scratch:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        if with_jacobians:
            generator.add(function.jacobian())
        source_path = Path(generator.generate(scratch + os.sep))
        source = source_path.read_bytes()
        digest = hashlib.sha256(source + " ".join(COMPILE_FLAGS).encode() + ca.__version__.encode()).hexdigest()[:20]
        folder = cache_folder()
        folder.mkdir(parents=True, exist_ok=True)
        library = folder / f"{name}_{digest}.so"
        if not library.exists() and not _build(source_path, library, COMPILE_FLAGS, name):
            return function
    return ca.external(name, str(library))


def group_library(name: str, key: str, flags: Sequence[str]) -> Path:
    """The cache path of the library :func:`compiled_group` keeps for ``key``."""
    digest = hashlib.sha256((key + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
    return cache_folder() / f"{name}_{digest}.so"


def compiled_group(name: str, functions: Sequence[ca.Function], key: str, policy: str,
                   flags: Sequence[str] = COMPILE_FLAGS) -> list[ca.Function]:
    """``functions`` compiled into one library named ``name`` (cached under the hash of ``key``, which must
    determine the functions, e.g. the serialisation of the Function they derive from), by ``policy`` (see
    :data:`COMPILE_POLICIES`).  Returns the compiled Functions, or the inputs themselves when the policy,
    the environment or the compiler says no."""
    if policy not in COMPILE_POLICIES:
        raise ValueError(f"compile={policy!r} must be one of {', '.join(COMPILE_POLICIES)}")
    if policy == "never" or not compilation_enabled():
        return list(functions)
    library = group_library(name, key, flags)
    if not library.exists():
        if policy == "cached":
            LOG.info("no compiled %s in the cache: running CasADi's virtual machine (compile='always' builds it)",
                     name)
            return list(functions)
        library.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as scratch:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            for function in functions:
                generator.add(function)
            if not _build(Path(generator.generate(scratch + os.sep)), library, flags, name):
                return list(functions)
    return [ca.external(function.name(), str(library)) for function in functions]

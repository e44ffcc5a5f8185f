"""Compile CasADi Functions to C once and cache the shared library by the hash of its source.

The cache folder is ``$ROBUR_OPT_CACHE`` or ``~/.cache/robur-opt``.  Set ``ROBUR_OPT_NO_COMPILE=1`` to run
every Function in CasADi's virtual machine instead (slower, no compiler needed).  If no C compiler works,
the virtual machine is used and the fallback is logged.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

LOG = logging.getLogger(__name__)
COMPILE_FLAGS = tuple(os.environ.get("ROBUR_OPT_CFLAGS", "-O2").split()) + ("-fPIC", "-shared")


def cache_folder() -> Path:
    """Where compiled libraries are kept."""
    return Path(os.environ.get("ROBUR_OPT_CACHE", Path.home() / ".cache" / "robur-opt"))


def compilation_enabled() -> bool:
    """False when ``ROBUR_OPT_NO_COMPILE`` is set or no C compiler is found."""
    return not os.environ.get("ROBUR_OPT_NO_COMPILE") and shutil.which(os.environ.get("CC", "gcc")) is not None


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
        if not library.exists():
            temporary = folder / f".{library.name}.{os.getpid()}.tmp"
            command = [os.environ.get("CC", "gcc"), *COMPILE_FLAGS, str(source_path), "-o", str(temporary), "-lm"]
            LOG.info("compiling %s (%d kB of C), cached as %s", name, len(source) // 1024, library)
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                LOG.warning("compilation of %s failed, using CasADi's virtual machine: %s", name, result.stderr[-2000:])
                temporary.unlink(missing_ok=True)
                return function
            os.replace(temporary, library)
    return ca.external(name, str(library))

"""Compile CasADi Functions to C once and cache the shared library (built and digest-checked by
:mod:`robur_opt.runtime.compiler`).

The cache folder is ``$ROBUR_OPT_CACHE`` or ``~/.cache/robur-opt``.  Set ``ROBUR_OPT_NO_COMPILE=1`` to run
every Function in CasADi's virtual machine instead (slower, no compiler needed).  If no C compiler works,
the virtual machine is used and the fallback is logged.

Two entry points: :func:`compiled` (one Function, keyed by the hash of its generated C: for small Functions
such as the simulator's RK4 chunk) and :func:`compiled_group` (several Functions in one library, keyed by a
caller-given string that determines them, so a cache hit costs no code generation: for the OCP's interval
derivatives, whose C takes seconds to generate and minutes to compile).

:func:`compile_beside` starts one Function's library on a thread (gcc in a subprocess: the thread holds no
interpreter lock while it waits, and touches no CasADi object) for a step that comes later, while this
thread goes on (the verification's right-hand side, compiled while IPOPT runs); a later request for the
same library waits for that thread instead of compiling it again.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Sequence

import casadi as ca

from robur_opt.runtime import background_build, settings
from robur_opt.runtime.compiler import (_load, _usable, build_library, cache_folder, cache_writable, exclusive_build,
                                      compilation_enabled, write_sources)
from robur_opt.errors import UserInputError

LOG = logging.getLogger(__name__)
OPTIMISATION_FLAGS = settings.flags("ROBUR_OPT_CFLAGS", "-O2")
COMPILE_FLAGS = OPTIMISATION_FLAGS + ("-fPIC", "-shared")
COMPILE_POLICIES = ("never", "cached", "auto", "background", "always")
"""``never``: CasADi's virtual machine; ``cached``: a compiled library if one is in the cache, else the
virtual machine; ``background``: on a cache miss, run the virtual machine now and compile in a detached
process for the next runs, started once the solve ends (:mod:`robur_opt.runtime.background_build`); ``always``: compile on a cache miss
and wait for it; ``auto`` (a solve's default): ``background`` for a problem kind whose compilation is
affordable (about a minute, once per kind: the interval functions take the scales and the wind
tunnel's speed as inputs, so one library serves every seed and speed), ``cached`` for one whose compilation
is not (the mechanism in the loop: minutes and GBs); the problem decides
(:meth:`robur_opt.ocp.periodic_flight.PeriodicFlightOCP.compile_policy`); here ``auto`` means ``always``."""


@functools.lru_cache(maxsize=16)
def _function_source(function: ca.Function, with_jacobians: bool = False) -> str:
    """The C :func:`compiled_library` compiles for ``function`` (and its Jacobian); kept for the same
    Function object (identity), so that :func:`compile_beside` and the later call generate it once."""
    with tempfile.TemporaryDirectory() as scratch:
        generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
        generator.add(function)
        if with_jacobians:
            generator.add(function.jacobian())
        source = Path(generator.generate(scratch + os.sep)).read_text()
    return f"/* CasADi {ca.__version__} */\n" + source


def compiled_library(function: ca.Function, with_jacobians: bool = False) -> Path | None:
    """The cached shared library of ``function`` (and its Jacobian), built on a miss; None when compilation
    is off or fails."""
    if not compilation_enabled():
        return None
    try:
        return compiled_source(function.name(), _function_source(function, with_jacobians), OPTIMISATION_FLAGS)
    except Exception as error:   # fail closed: the virtual machine, one line
        LOG.warning("compiling %s failed (%s: %s): using CasADi's virtual machine", function.name(),
                    type(error).__name__, error)
        return None


_BESIDE: dict[Path, threading.Thread] = {}
"""Libraries being compiled by :func:`compile_beside`, with the thread compiling each."""
_BESIDE_FAILED: set[Path] = set()
"""Libraries a :func:`compile_beside` thread failed to compile (logged there): not tried again."""


def compile_beside(function: ca.Function) -> bool:
    """Start compiling :func:`compiled_library`'s library of ``function`` on a daemon thread, unless it is
    cached (or compilation is off); the C is generated here first.  Returns whether a thread was started.
    :func:`compiled_library` of the same Function waits for that thread, and then finds the library (or,
    had the compiler failed, falls back as it would have)."""
    if not compilation_enabled():
        return False
    name, source = function.name(), _function_source(function)
    library = _source_library(name, source, OPTIMISATION_FLAGS)
    if library in _BESIDE or _usable(library) or not cache_writable():
        return False

    def build() -> None:
        try:
            built = compiled_source(name, source, OPTIMISATION_FLAGS) is not None
        except Exception as error:   # fail closed (a full disk, a read-only cache, a broken compiler): one line
            LOG.warning("could not compile %s into %s: %s", name, library.parent, error)
            built = False
        if not built:
            _BESIDE_FAILED.add(library)

    thread = threading.Thread(target=build, name=f"robur-opt-compile-{name}", daemon=True)
    _BESIDE[library] = thread
    thread.start()
    return True


def wait_for_beside_builds() -> None:
    """Return once every :func:`compile_beside` thread has ended."""
    for library in list(_BESIDE):
        _join_beside(library)


def _join_beside(library: Path) -> None:
    thread = _BESIDE.get(library)
    if thread is not None and thread is not threading.current_thread():
        thread.join()
        _BESIDE.pop(library, None)


def compiled(function: ca.Function, with_jacobians: bool = False) -> ca.Function:
    """The same Function, compiled to C (cached); the input Function itself if compilation is off or fails."""
    library = compiled_library(function, with_jacobians)
    loaded = None if library is None else _load([function.name()], library)
    return function if loaded is None else loaded[0]


def compiled_source(name: str, source: str, flags: Sequence[str], libraries: Sequence[str] = ()) -> Path | None:
    """A shared library of generated C ``source`` linked with ``libraries`` (cached under the hash of the
    source, flags and libraries, digest-checked like the others); None when compilation is off or fails
    (logged)."""
    if not compilation_enabled():
        return None
    library = _source_library(name, source, flags, libraries)
    _join_beside(library)   # being compiled on another thread: wait for it instead of compiling it twice
    if _usable(library):
        return library
    if library in _BESIDE_FAILED or not cache_writable():
        return None
    with exclusive_build(library), tempfile.TemporaryDirectory() as scratch:
        if _usable(library):   # another process built it while this one waited
            return library
        source_path = Path(scratch) / f"{name}.c"
        source_path.write_text(source)
        if not build_library([source_path], library, (*flags, "-fPIC", "-shared"), name, libraries):
            return None
    return library


def _source_library(name: str, source: str, flags: Sequence[str], libraries: Sequence[str] = ()) -> Path:
    """The cache path :func:`compiled_source` keeps the library of ``source`` at."""
    digest = hashlib.sha256((source + " ".join(flags) + " ".join(libraries)).encode()).hexdigest()[:20]
    return cache_folder() / f"{name}_{digest}.so"


def group_library(name: str, key: str, flags: Sequence[str]) -> Path:
    """The cache path of the library :func:`compiled_group` keeps for ``key``."""
    digest = hashlib.sha256((key + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
    return cache_folder() / f"{name}_{digest}.so"


def compiled_group(name: str, functions: Sequence[ca.Function] | Callable[[], Sequence[ca.Function]], key: str,
                   policy: str, flags: Sequence[str] = COMPILE_FLAGS, names: Sequence[str] | None = None,
                   to_compile: Callable[[list[ca.Function]], list[ca.Function]] | None = None) -> list[ca.Function]:
    """``functions`` compiled into one library named ``name`` (cached under the hash of ``key``, which must
    determine the functions, e.g. the serialisation of the Function they derive from), by ``policy`` (see
    :data:`COMPILE_POLICIES`).  Returns the compiled Functions, or the inputs themselves when the policy,
    the environment or the compiler says no.

    ``functions`` may be a callable that derives them, with their ``names``: it is called only when they are
    needed (to generate the library, or to run in the virtual machine), so a cached library costs no
    derivation.  ``to_compile(derived)``: the Functions the library is generated from, when they differ from
    those the virtual machine runs (same names and values, another structure: lane maps)."""
    if policy not in COMPILE_POLICIES:
        raise UserInputError(f"compile={policy!r} must be one of {', '.join(COMPILE_POLICIES)}")
    if callable(functions):
        if names is None:
            raise ValueError("compiled_group: derived functions need their names")
        derive = functions
    else:
        names = names or [function.name() for function in functions]
        derive = lambda: list(functions)  # noqa: E731
    if policy == "never" or not compilation_enabled():
        return list(derive())
    library = group_library(name, key, flags)
    if not _usable(library):
        if policy == "cached" or not cache_writable():
            LOG.info("no compiled %s in the cache: running CasADi's virtual machine (compile='always' builds it)",
                     name)
            return list(derive())
        derived = list(derive())
        if [function.name() for function in derived] != list(names):
            raise ValueError(f"compiled_group: derived {[f.name() for f in derived]}, named {list(names)}")
        try:
            if not _build_or_defer(library, derived, to_compile, flags, name, policy):
                return derived
        except Exception as error:   # fail closed: a builder that breaks never fails a solve
            LOG.warning("compiling %s failed (%s: %s): using CasADi's virtual machine", name, type(error).__name__,
                        error)
            return derived
    loaded = _load(list(names), library)
    return list(derive()) if loaded is None else loaded


def _build_or_defer(library: Path, derived: list[ca.Function],
                    to_compile: Callable[[list[ca.Function]], list[ca.Function]] | None, flags: Sequence[str],
                    name: str, policy: str) -> bool:
    """Build ``library`` now (``always``), or defer it to a background builder (``background``: False, this
    run uses the virtual machine); whether the library is there to load."""
    generated = list(to_compile(derived)) if to_compile is not None else derived
    if policy == "background":
        if background_build.start_after_this_solve(library, generated, flags, name):
            print(f"robur-opt: compiling {name} in the background once this solve ends, for the next runs "
                  f"(once, cached in {library.parent}); this run uses CasADi's virtual machine",
                  file=sys.stderr, flush=True)
        return False
    library.parent.mkdir(parents=True, exist_ok=True)
    with exclusive_build(library), tempfile.TemporaryDirectory() as scratch:
        if _usable(library):   # another process built it while this one waited
            return True
        if not build_library(write_sources(generated, Path(scratch)), library, flags, name):
            return False
    background_build.failure_path(library).unlink(missing_ok=True)
    return True

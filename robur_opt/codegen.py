"""Compile CasADi Functions to C once and cache the shared library.

The cache folder is ``$ROBUR_OPT_CACHE`` or ``~/.cache/robur-opt``.  Set ``ROBUR_OPT_NO_COMPILE=1`` to run
every Function in CasADi's virtual machine instead (slower, no compiler needed).  If no C compiler works,
the virtual machine is used and the fallback is logged.  Libraries are written to a temporary name and
renamed into place, so a crash never leaves a half-written library in the cache.  Beside each library its
SHA-256 digest, recorded at build time (``NAME.so.sha256``), is checked before the library is loaded: a
truncated, swapped or damaged library is never loaded (loading a truncated one kills the process); it is
removed and rebuilt, or, where the policy does not compile, the virtual machine runs instead, with one
warning line.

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
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Sequence

import casadi as ca

from robur_opt import background_build, environment, lane_maps
from robur_opt.errors import UserInputError

LOG = logging.getLogger(__name__)
OPTIMISATION_FLAGS = environment.flags("ROBUR_OPT_CFLAGS", "-O2")
COMPILE_FLAGS = OPTIMISATION_FLAGS + ("-fPIC", "-shared")
COMPILE_POLICIES = ("never", "cached", "auto", "background", "always")
"""``never``: CasADi's virtual machine; ``cached``: a compiled library if one is in the cache, else the
virtual machine; ``background``: on a cache miss, run the virtual machine now and compile in a detached
process for the next runs, started once the solve ends (:mod:`robur_opt.background_build`); ``always``: compile on a cache miss
and wait for it; ``auto`` (a solve's default): ``background`` for a problem kind whose compilation is
affordable (about a minute, once per kind: the interval functions take the scales and the wind
tunnel's speed as inputs, so one library serves every seed and speed), ``cached`` for one whose compilation
is not (the mechanism in the loop: minutes and GBs); the problem decides
(:meth:`robur_opt.ocp.periodic_flight.PeriodicFlightOCP.compile_policy`); here ``auto`` means ``always``."""


def cache_folder() -> Path:
    """Where compiled libraries are kept."""
    return environment.cache_folder()


_WRITABLE: dict[Path, bool] = {}
"""Whether each cache folder this process probed takes new files (probed once, on first need)."""


def cache_writable() -> bool:
    """Whether the cache folder takes new files (a probe file made and removed once per process); a folder
    that does not is said once on stderr, and nothing is compiled or cached in this run (the libraries
    already there still load)."""
    folder = cache_folder()
    if folder not in _WRITABLE:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            handle, probe = tempfile.mkstemp(dir=folder, prefix=".probe-")
            os.close(handle)
            os.unlink(probe)
            _WRITABLE[folder] = True
        except OSError as error:
            _WRITABLE[folder] = False
            print(f"robur-opt: the compile cache {folder} is not writable ({error.strerror or error}): this run "
                  "compiles and caches nothing, and runs in CasADi's virtual machine what is not cached already "
                  "(ROBUR_OPT_CACHE names another folder)", file=sys.stderr, flush=True)
    return _WRITABLE[folder]


def compilation_enabled() -> bool:
    """False when ``ROBUR_OPT_NO_COMPILE`` is set or no C compiler is found."""
    return not environment.no_compile() and shutil.which(os.environ.get("CC", "gcc")) is not None


def _digest_path(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def library_intact(library: Path) -> bool:
    """True when ``library`` exists and matches the digest recorded when it was built."""
    try:
        return library.is_file() and _sha256(library) == _digest_path(library).read_text().strip()
    except OSError:
        return False


def _usable(library: Path) -> bool:
    """Whether a cached library may be loaded; a damaged one (present, digest wrong) is removed, warned of."""
    if library_intact(library):
        return True
    if library.exists():
        LOG.warning("cached library %s does not match its recorded digest (damaged or replaced): removed, "
                    "it will be rebuilt or CasADi's virtual machine used", library)
        for path in (library, _digest_path(library)):
            try:
                path.unlink(missing_ok=True)
            except OSError:   # a read-only cache: it stays, never loaded
                pass
    return False


def _load(names: Sequence[str], library: Path) -> list[ca.Function] | None:
    """The Functions of a verified library, or None (warned) if CasADi cannot load them."""
    try:
        return [ca.external(name, str(library)) for name in names]
    except RuntimeError as error:
        LOG.warning("cached library %s cannot be loaded (%s): using CasADi's virtual machine",
                    library, str(error).splitlines()[0] if str(error) else "unknown error")
        return None


def build_library(sources: Sequence[Path], library: Path, flags: Sequence[str], label: str,
                  libraries: Sequence[str] = ()) -> bool:
    """Compile each of ``sources`` to an object (as many at a time as the machine has cores: gcc's time grows
    faster than a file's size, so one file per function, the biggest first), then link them with
    ``libraries`` into ``library`` atomically, its digest recorded first; False (logged) if the compiler
    fails."""
    compiler = os.environ.get("CC", "gcc")
    compile_flags = [flag for flag in flags if flag != "-shared"]
    size_kB = sum(source.stat().st_size for source in sources) // 1024
    parallel = max(1, min(len(sources), os.cpu_count() or 1))
    LOG.info("compiling %s (%d kB of C in %d files, %s), cached as %s", label, size_kB, len(sources),
             " ".join(flags), library)
    side_by_side = f" in {len(sources)} files, {parallel} at a time" if len(sources) > 1 else ""
    print(f"robur-opt: compiling {label} once ({size_kB} kB of C{side_by_side}, cached in {library.parent}) ...",
          file=sys.stderr, flush=True)
    start = time.perf_counter()
    objects = [source.with_suffix(".o") for source in sources]
    pending = sorted(zip(sources, objects), key=lambda pair: -pair[0].stat().st_size)   # the biggest first
    running: list[subprocess.Popen] = []
    failed = ""
    while pending or running:
        while pending and len(running) < parallel:
            source, target = pending.pop(0)
            running.append(subprocess.Popen([compiler, *compile_flags, "-c", str(source), "-o", str(target)],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        process = running.pop(0)
        _, error = process.communicate()
        if process.returncode != 0:
            failed = failed or error[-2000:]
    temporary = library.with_name(f".{library.name}.{os.getpid()}.tmp")
    if not failed:
        result = subprocess.run([compiler, "-shared", *map(str, objects), "-o", str(temporary), *libraries, "-lm"],
                                capture_output=True, text=True)
        failed = "" if result.returncode == 0 else result.stderr[-2000:] or "link failed"
    if failed:
        LOG.warning("compilation of %s failed, using CasADi's virtual machine: %s", label, failed)
        temporary.unlink(missing_ok=True)
        return False
    digest_temporary = library.with_name(f".{library.name}.{os.getpid()}.sha256.tmp")
    digest_temporary.write_text(_sha256(temporary) + "\n")
    os.replace(digest_temporary, _digest_path(library))
    os.replace(temporary, library)
    LOG.info("compiled %s in %.0f s", label, time.perf_counter() - start)
    return True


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
    return compiled_source(function.name(), _function_source(function, with_jacobians), OPTIMISATION_FLAGS)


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
        except OSError as error:   # a full disk, a read-only cache: one line here, the virtual machine later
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
    with tempfile.TemporaryDirectory() as scratch:
        source_path = Path(scratch) / f"{name}.c"
        source_path.write_text(source)
        if not build_library([source_path], library, (*flags, "-fPIC", "-shared"), name, libraries):
            return None
    return library


def _source_library(name: str, source: str, flags: Sequence[str], libraries: Sequence[str] = ()) -> Path:
    """The cache path :func:`compiled_source` keeps the library of ``source`` at."""
    digest = hashlib.sha256((source + " ".join(flags) + " ".join(libraries)).encode()).hexdigest()[:20]
    return cache_folder() / f"{name}_{digest}.so"


def write_sources(functions: Sequence[ca.Function], folder: Path) -> list[Path]:
    """The C of each of ``functions`` in a file of its own in ``folder`` (compiled side by side, then linked
    into one library), the maps of points named for :mod:`robur_opt.lane_maps` rewritten as lane code."""
    sources = []
    for function in functions:
        generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
        generator.add(function)
        source = Path(generator.generate(str(folder) + os.sep))
        sources.append(source)
        sources.extend(lane_maps.rewrite_source(source, function))   # its point maps' lane code, if any
    return sources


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
        generated = list(to_compile(derived)) if to_compile is not None else derived
        if policy == "background":
            if background_build.start_after_this_solve(library, generated, flags, name):
                print(f"robur-opt: compiling {name} in the background once this solve ends, for the next runs "
                      f"(once, cached in {library.parent}); this run uses CasADi's virtual machine",
                      file=sys.stderr, flush=True)
            return derived
        library.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as scratch:
            if not build_library(write_sources(generated, Path(scratch)), library, flags, name):
                return derived
        background_build.failure_path(library).unlink(missing_ok=True)
    loaded = _load(list(names), library)
    return list(derive()) if loaded is None else loaded

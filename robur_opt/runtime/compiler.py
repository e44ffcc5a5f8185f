"""The compile cache's ground floor: where libraries are kept, whether the cache takes new files, whether a
C compiler runs, and the build of generated C into a digest-checked shared library.

Libraries are written to a temporary name and renamed into place, so a crash never leaves a half-written
library in the cache.  Beside each library its SHA-256 digest, recorded at build time (``NAME.so.sha256``),
is checked before the library is loaded: a truncated, swapped or damaged library is never loaded (loading
a truncated one kills the process); it is removed and rebuilt, or, where the policy does not compile, the
virtual machine runs instead, with one warning line.  :mod:`robur_opt.runtime.codegen` (in this process)
and :mod:`robur_opt.runtime.background_build` (in a detached one) both build through here.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator, Sequence

import casadi as ca

from robur_opt.runtime import settings

LOG = logging.getLogger("robur_opt.runtime.codegen")


def cache_folder() -> Path:
    """Where compiled libraries are kept."""
    return settings.cache_folder()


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
    return not settings.no_compile() and shutil.which(os.environ.get("CC", "gcc")) is not None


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
    except Exception as error:
        LOG.warning("cached library %s cannot be loaded (%s): using CasADi's virtual machine",
                    library, str(error).splitlines()[0] if str(error) else "unknown error")
        return None


@contextlib.contextmanager
def exclusive_build(library: Path) -> Iterator[None]:
    """Hold the right to build ``library`` among this machine's processes (an exclusive ``flock`` on a file
    beside it, released by the kernel however the holder ends): two processes that miss the same library
    at once (a study's workers, the test suite's) would each run gcc; the second waits here, then finds
    the library the first built (the caller checks again inside the block)."""
    import fcntl

    library.parent.mkdir(parents=True, exist_ok=True)
    with open(library.with_name(f".{library.name}.compiling"), "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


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


def source_library(name: str, source: str, flags: Sequence[str], libraries: Sequence[str] = ()) -> Path:
    """The cache path the library of generated C ``source`` is kept at (the hash of the source, flags and
    libraries)."""
    digest = hashlib.sha256((source + " ".join(flags) + " ".join(libraries)).encode()).hexdigest()[:20]
    return cache_folder() / f"{name}_{digest}.so"


def build_source(name: str, source: str, flags: Sequence[str], libraries: Sequence[str] = ()) -> Path | None:
    """:func:`source_library` of ``source``, built on a miss (one process at a time, the others wait for it);
    None when the cache takes no files or the compiler fails (logged)."""
    library = source_library(name, source, flags, libraries)
    if _usable(library):
        return library
    if not cache_writable():
        return None
    with exclusive_build(library), tempfile.TemporaryDirectory() as scratch:
        if _usable(library):   # another process built it while this one waited
            return library
        source_path = Path(scratch) / f"{name}.c"
        source_path.write_text(source)
        if not build_library([source_path], library, (*flags, "-fPIC", "-shared"), name, libraries):
            return None
    return library

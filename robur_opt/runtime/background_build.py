"""A compiled library built behind the command that first needs it.

On a cache miss under the ``background`` compile policy (:data:`robur_opt.runtime.codegen.COMPILE_POLICIES`, the
default for the free-joint, sinusoid and wind-tunnel problems), the command takes the library's lock, goes
on in CasADi's virtual machine and, once that solve has ended (:func:`start_after_this_solve`), saves the
Functions (CasADi's own serialisation: 0.3 s for free flight, where generating their C takes 0.8 s) and
starts a detached process at the lowest priority that generates the C and runs gcc: a new user's first
solve waits for no compiler (gcc takes about a minute for free flight, several times that solve) and shares
the cores with none, and the next solve, or a later one in the same process, finds the library in the
cache.

The builder is one process per library: a lock file beside the library (``NAME.so.building``, holding the
builder's process id and its scratch folder, or the id of the command that will start it) keeps a second
command from starting another; a lock whose process is gone (killed, the machine rebooted) is taken over,
its scratch folder removed.  The builder writes the library like any other
(:func:`robur_opt.runtime.compiler.build_library`: a temporary name renamed into place, digest first), removes its
scratch folder and its lock, and on failure leaves ``NAME.so.failed`` with the compiler's message, so later commands do not retry in the background (``compile='always'`` does, in the
foreground).  It ends on its own even when the command that started it has ended or was interrupted.

    python -m robur_opt.runtime.background_build SCRATCH LIBRARY LABEL FLAG...   (what the command starts: SCRATCH
                                                                        holds the saved Functions)
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator, Sequence

import casadi as ca

from robur_opt.runtime import compiler, lane_maps

LOG = logging.getLogger(__name__)

LOCK_SUFFIX = ".building"
FAILED_SUFFIX = ".failed"
UNWRITTEN_LOCK_S = 60.0
"""A lock with no process id in it yet is another command's in the middle of starting its builder; after
this long it is a crashed one's."""


def lock_path(library: Path) -> Path:
    """The lock a builder of ``library`` holds while it runs."""
    return library.with_name(library.name + LOCK_SUFFIX)


def failure_path(library: Path) -> Path:
    """Where a failed background build of ``library`` leaves the compiler's message."""
    return library.with_name(library.name + FAILED_SUFFIX)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's process: alive
        return True
    return True


def building(library: Path) -> bool:
    """True while a live builder holds the lock of ``library``."""
    lock = lock_path(library)
    try:
        content = lock.read_text()
        age = time.time() - lock.stat().st_mtime
    except OSError:
        return False
    try:
        pid = int(json.loads(content)["pid"])
    except (ValueError, KeyError, TypeError):
        return age < UNWRITTEN_LOCK_S
    return _alive(pid)


def _take_over(lock: Path) -> None:
    """Remove a dead builder's lock and its scratch folder (only a folder of the cache's own naming)."""
    try:
        scratch = Path(json.loads(lock.read_text())["scratch"])
        if scratch.parent == lock.parent and scratch.name.startswith(".build-"):
            shutil.rmtree(scratch, ignore_errors=True)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    lock.unlink(missing_ok=True)


def _claim(library: Path) -> bool:
    """Create the lock of ``library`` (empty) if no live builder holds it; True when this process now holds
    it."""
    lock = lock_path(library)
    for _ in range(2):
        try:
            os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
            return True
        except FileExistsError:
            if building(library):
                return False
            _take_over(lock)
    return False


def wait_for(library: Path, timeout_s: float = 600.0, poll_s: float = 0.5) -> bool:
    """Wait until no builder holds the lock of ``library`` (or ``timeout_s`` passed); True when the build
    ended within the time (benchmarks and tests wait for it; commands never do)."""
    deadline = time.monotonic() + timeout_s
    while building(library):
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


def start(library: Path, functions: Sequence[ca.Function], flags: Sequence[str], label: str) -> bool:
    """Build ``library`` of ``functions`` behind the caller: they are saved into a scratch folder of the
    cache, and a detached, lowest-priority process generates their C (one file each), compiles and links it.
    False (nothing started) when another live process is building it, or when an earlier background build
    failed."""
    if not _may_claim(library, label):
        return False
    _launch(library, functions, flags, label)
    return True


def start_after_this_solve(library: Path, functions: Sequence[ca.Function], flags: Sequence[str],
                           label: str) -> bool:
    """:func:`start`, with the builder started only by :func:`start_pending` (at the end of the solve that
    needed the library, :func:`robur_opt.ocp.run.solve_ocp`, or at this process's exit): the lock is taken
    now, holding this process's id, so no other command starts a second builder meanwhile.  A builder
    beside the solve slowed a first, cold ``robur-opt solve --speed 10`` from 8.9 s to 14.3-16.0 s (IPOPT in
    the virtual machine 3.8 s against 7.5-7.9 s), lowest priority or not (docs/measurements.md)."""
    if not _may_claim(library, label):
        return False
    _write_lock(library, {"pid": os.getpid(), "scratch": None})
    _PENDING.append((os.getpid(), library, list(functions), tuple(flags), label))
    _start_pending_at_exit()
    return True


@functools.lru_cache(maxsize=1)
def _start_pending_at_exit() -> None:
    """Register :func:`start_pending` as an exit hook, once, when a first build is deferred (never at
    import): what a process deferred and did not start itself is started as it exits."""
    atexit.register(start_pending)


_PENDING: list[tuple[int, Path, list[ca.Function], tuple[str, ...], str]] = []
"""Builds :func:`start_after_this_solve` deferred: the process that deferred each, its library, Functions,
flags and label (a forked worker inherits the list and leaves it alone)."""


_HELD = [0]
"""How many :func:`builds_held` blocks this process is in."""


@contextlib.contextmanager
def builds_held() -> Iterator[None]:
    """Hold the builders this process defers until the block ends, not each solve's end: a command of several
    solves (the demo) that started a builder after its first solve would run the later ones beside gcc,
    which slows them whatever its priority (the caches and memory it takes; the demo's mechanism stage 41 s
    instead of about 20 s, docs/measurements.md).  The builders start at the block's end."""
    _HELD[0] += 1
    try:
        yield
    finally:
        _HELD[0] -= 1
        start_pending()


def start_pending() -> int:
    """Start the builders this process deferred (:func:`start_after_this_solve`), unless a
    :func:`builds_held` block holds them; how many were started."""
    if _HELD[0]:
        return 0
    started = 0
    for entry in [e for e in _PENDING if e[0] == os.getpid()]:
        _PENDING.remove(entry)
        _, library, functions, flags, label = entry
        try:
            _launch(library, functions, flags, label)
            started += 1
        except Exception as error:   # at exit above all: one line, never a traceback; the lock freed
            LOG.warning("the background compilation of %s did not start: %s", library.name, error)
    return started



def _may_claim(library: Path, label: str) -> bool:
    """Whether this process may build ``library`` (no earlier background build failed) and now holds its lock."""
    if failure_path(library).exists():
        LOG.info("an earlier background compilation of %s failed (%s): not retried in the background; "
                 "compile='always' retries in the foreground", label, failure_path(library))
        return False
    library.parent.mkdir(parents=True, exist_ok=True)
    if not _claim(library):
        LOG.info("%s is being compiled by another process: this run uses CasADi's virtual machine", label)
        return False
    return True


SAVE_TIMEOUT_S = 600
"""How long the forked builder may take to save its Functions before it is ended (a stuck child would hold
the library's lock; ended, its lock is a dead builder's, taken over by the next command)."""


def _launch(library: Path, functions: Sequence[ca.Function], flags: Sequence[str], label: str) -> None:
    """Start the detached builder of ``library`` (whose lock this process holds) and hand it the lock.  The
    builder is a fork of this process that saves ``functions`` into a scratch folder itself, then becomes
    the builder (``exec``): the command that deferred it goes on, or exits, without waiting for the saving
    (the demo's four libraries took about 7 s, the mechanism's Jacobian and Hessian 90 MB).  Forked twice,
    the builder is no child of this process (no zombie in a long session); the first fork writes the lock
    with the builder's process id before this process goes on.  Where the builder fails to save or to
    start, it removes the folder and the lock."""
    lock = lock_path(library)
    scratch = Path(tempfile.mkdtemp(prefix=".build-", dir=library.parent))
    command = [sys.executable, "-m", "robur_opt.runtime.background_build", str(scratch), str(library), label, *flags]
    try:
        child = os.fork()
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        lock.unlink(missing_ok=True)
        raise
    if child:
        os.waitpid(child, 0)   # the first fork ends as soon as the lock names the builder
        return
    try:   # the first fork: nothing of the parent's Python state runs here but what follows
        builder = os.fork()
        if builder:
            _write_lock(library, {"pid": builder, "scratch": str(scratch)})
            os._exit(0)
        _become_builder(functions, scratch, command)
    except BaseException:
        pass
    shutil.rmtree(scratch, ignore_errors=True)   # only reached when a fork, the saving or the exec failed
    lock.unlink(missing_ok=True)
    os._exit(1)


def _become_builder(functions: Sequence[ca.Function], scratch: Path, command: list[str]) -> None:
    """In the forked builder: save ``functions`` into ``scratch`` (within :data:`SAVE_TIMEOUT_S`), send its
    output to ``build.log`` there, and ``exec`` the builder's ``command``, in a session of its own (an interrupt
    of the command's terminal does not reach it, and it leads the process group its watchdog ends)."""
    os.setsid()
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(SAVE_TIMEOUT_S)
    for k, function in enumerate(functions):   # numbered: the library's order
        function.save(str(scratch / f"{k:03d}_{function.name()}.casadi"))
    signal.alarm(0)
    log = os.open(scratch / "build.log", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.chdir(scratch)
    os.execv(sys.executable, command)


def _write_lock(library: Path, content: dict[str, object]) -> None:
    """Replace the lock's content in one step (who holds it, and the scratch folder once there is one)."""
    lock = lock_path(library)
    temporary = lock.with_name(f".{lock.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(content))
    os.replace(temporary, lock)


def main(argv: Sequence[str]) -> int:
    """The builder: generate the C of the Functions saved in ``SCRATCH``, compile and link it into
    ``LIBRARY``, then clean up."""
    scratch, library, label, flags = Path(argv[0]), Path(argv[1]), argv[2], list(argv[3:])
    try:
        os.nice(19)
    except OSError:
        pass
    watchdog = _end_group_with_this_process()
    built = False
    try:
        _wait_for_other_builders(library.parent)
        functions = [ca.Function.load(str(path)) for path in sorted(scratch.glob("*.casadi"))]
        built = compiler.build_library(lane_maps.write_sources(functions, scratch), library, flags, label)
    finally:
        if not built:
            message = (scratch / "build.log").read_text()[-2000:] if (scratch / "build.log").exists() else ""
            failure_path(library).write_text(message or "the compiler failed\n")
        shutil.rmtree(scratch, ignore_errors=True)
        lock_path(library).unlink(missing_ok=True)
        if watchdog:
            os.kill(watchdog, signal.SIGKILL)
            os.waitpid(watchdog, 0)
    return 0 if built else 1


QUEUE_FILE = ".builders.queue"
"""Beside the libraries: the builders of one cache folder take turns on it (:func:`_wait_for_other_builders`)."""


def _wait_for_other_builders(folder: Path) -> None:
    """Wait until no other builder of ``folder`` is compiling, then hold the turn until this process ends (an
    exclusive ``flock``, released by the kernel however the process ends).  A cold demo leaves three
    builders: side by side they ran six gcc processes and about 6 GB at once; in turn, one builder's
    (the mechanism's 2 GB), for about the same wall time on two cores (each already runs two gcc)."""
    import fcntl

    handle = open(folder / QUEUE_FILE, "a")   # kept open (and locked) until the process ends
    fcntl.flock(handle, fcntl.LOCK_EX)
    _QUEUE_TURN.append(handle)


_QUEUE_TURN: list = []
"""The open, locked queue file of this builder (held, not closed, until it exits)."""
WATCH_INTERVAL_S = 0.5


def _end_group_with_this_process() -> int:
    """Fork a watchdog that kills this builder's process group (gcc and its cc1 children: a gigabyte and a
    minute or more of work for the mechanism) should the builder die without ending them (``kill -9``); the
    builder kills it when done.  Only where the builder leads its own group (:func:`_launch` starts it in a
    session of its own), so nothing else is ever hit.  Returns the watchdog's process id, or 0."""
    if os.getpgid(0) != os.getpid():
        return 0
    builder = os.getpid()
    watchdog = os.fork()
    if watchdog == 0:   # the watchdog: a sleeping loop, no Python object of the builder's touched
        try:
            while os.getppid() == builder:
                time.sleep(WATCH_INTERVAL_S)
            os.killpg(builder, signal.SIGKILL)   # the builder died first: its compilers too (and this)
        finally:
            os._exit(0)
    return watchdog


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    sys.exit(main(sys.argv[1:]))

"""Figures drawn to PNG bytes in a forked process that imported matplotlib while this one computed.

A command that ends by writing a figure (``robur-opt solve``: ``wingbeat.png``) starts the renderer first
(:func:`start`): the forked process imports matplotlib (up to a second, a tenth of a cached solve) on the
other core while this one solves, then draws each figure it is sent.  The figure is
the same bit for bit as one drawn here (:func:`render_png` draws here when no renderer runs, in a process
forked from the one that started it, or when the renderer failed: logged).  A caller that knows its figure
before it is done computing sends it ahead (:func:`prefetch`: ``solve`` sends ``wingbeat.png`` before it
re-simulates the answer), and the later :func:`render_png` of the same figure takes that reply.  The
renderer writes no file:
the caller stages the bytes with its other files (:class:`robur_opt.io.FileSet`).  It ignores Ctrl-C (the
parent decides), ends quietly when terminated and ends with its parent.  Every exit of the process that
started it ends it within a second (:func:`stop`: called by the command line on every exit path and at
interpreter exit): the pipe is closed and, should the renderer still be importing, it is killed.  It is
forked with SIGINT and SIGTERM blocked, so that no signal reaches it before its own handlers are set (a
SIGTERM that did was lost, and the parent then waited for it for ever at exit).
"""

from __future__ import annotations

import atexit
import functools
import io
import logging
import multiprocessing
import os
import pickle
import signal
import threading
from dataclasses import dataclass
from multiprocessing.reduction import ForkingPickler
from typing import Any, Callable

from robur_opt.runtime.forked_tasks import may_fork

LOG = logging.getLogger(__name__)

Draw = Callable[..., Any]
"""``draw(*args) -> matplotlib.figure.Figure``: a module-level function (it is sent to the renderer by
name), its arguments plain values (arrays, numbers, strings)."""


@dataclass
class _Renderer:
    process: Any
    connection: Any
    owner: int            # the process that started it: the only one that may talk to it
    lock: threading.Lock
    pending: bytes | None = None   # the job :func:`prefetch` sent, pickled, whose reply is not read yet


_RENDERER: _Renderer | None = None
STOP_GRACE_S = 0.2
"""How long :func:`stop` lets the renderer return on its own (it returns at once when idle) before it is
killed: it writes no file, so killing it loses nothing."""
REPLY_TIMEOUT_S = 120.0
"""How long :func:`render_png` waits for the renderer before drawing the figure itself (one takes about a
second)."""


def start() -> bool:
    """Start the renderer unless one this process started runs already, where this process may fork
    (:func:`robur_opt.runtime.forked_tasks.may_fork`).  Returns whether a renderer runs."""
    global _RENDERER
    if _RENDERER is not None and _RENDERER.owner == os.getpid() and _RENDERER.process.is_alive():
        return True
    if not may_fork():
        return False
    context = multiprocessing.get_context("fork")
    ours, theirs = context.Pipe()
    process = context.Process(target=_serve, args=(theirs, ours, os.getpid()), name="robur-opt-figures",
                              daemon=True)
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS)   # the child unblocks them, handlers set
    try:
        process.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    theirs.close()
    _RENDERER = _Renderer(process, ours, os.getpid(), threading.Lock())
    _stop_at_exit()
    return True


@functools.lru_cache(maxsize=1)
def _stop_at_exit() -> None:
    """Register :func:`stop` as an exit hook, once, when the first renderer starts (never at import): it runs
    before multiprocessing's own hook (registered earlier), which would wait for the renderer."""
    atexit.register(stop)


_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def stop() -> None:
    """End the renderer this process started, if any (it also ends with this process)."""
    global _RENDERER
    renderer, _RENDERER = _RENDERER, None
    if renderer is not None and renderer.owner == os.getpid():
        renderer.connection.close()   # the renderer returns at the end of its pipe
        renderer.process.join(timeout=STOP_GRACE_S)
        if renderer.process.is_alive():
            renderer.process.kill()
            renderer.process.join(timeout=1.0)


def prefetch(draw: Draw, args: tuple[Any, ...], **savefig_kwargs: Any) -> bool:
    """Send the figure of ``draw(*args)`` to the renderer now, to be drawn while this process goes on; the
    next :func:`render_png` of the same figure (the same function, arguments and options, compared
    pickled) takes its PNG.  Returns whether it was sent (False: no renderer runs here, or it failed)."""
    renderer = _own_renderer()
    if renderer is None:
        return False
    job = _pickled(draw, args, savefig_kwargs)
    with renderer.lock:
        try:
            _discard_pending(renderer)
            renderer.connection.send_bytes(job)
        except (OSError, EOFError) as error:
            _failed(f"{type(error).__name__}: {error}")
            return False
        renderer.pending = job
    return True


def render_png(draw: Draw, args: tuple[Any, ...], **savefig_kwargs: Any) -> bytes:
    """The PNG of ``draw(*args)`` saved with ``savefig_kwargs``: by the renderer when this process started
    one (the reply to :func:`prefetch` when that sent this figure), else (or when it failed) drawn here."""
    renderer = _own_renderer()
    if renderer is not None:
        with renderer.lock:
            try:
                job = _pickled(draw, args, savefig_kwargs)
                if renderer.pending != job:   # another figure was sent ahead: its reply is not this one
                    _discard_pending(renderer)
                    renderer.connection.send_bytes(job)
                renderer.pending = None
                status, value = _reply(renderer)
            except (OSError, EOFError, pickle.PickleError, TypeError, AttributeError) as error:
                status, value = "failed", f"{type(error).__name__}: {error}"
            if status == "ok":
                return value
            _failed(value)
    return _png(draw, args, savefig_kwargs)


def _own_renderer() -> _Renderer | None:
    """The renderer this process started, if one runs."""
    renderer = _RENDERER
    return renderer if renderer is not None and renderer.owner == os.getpid() else None


def _pickled(draw: Draw, args: tuple[Any, ...], savefig_kwargs: dict[str, Any]) -> bytes:
    """A job as the pipe sends it (equal figures pickle to equal bytes: arrays by value, functions by name)."""
    return bytes(ForkingPickler.dumps((draw, args, savefig_kwargs)))


def _reply(renderer: _Renderer) -> tuple[str, Any]:
    """The renderer's reply to the job it was sent last: ``("ok", png)``, or a failure and why."""
    if renderer.connection.poll(REPLY_TIMEOUT_S):
        return renderer.connection.recv()
    return "failed", f"no figure within {REPLY_TIMEOUT_S:g} s"


def _discard_pending(renderer: _Renderer) -> None:
    """Read and drop the reply to a job sent ahead that nobody asked for (the pipe answers in order)."""
    if renderer.pending is not None:
        renderer.pending = None
        status, value = _reply(renderer)
        if status == "failed":
            raise OSError(value)


def _failed(why: str) -> None:
    """Report a failed renderer and end it: this process draws its figures itself from now on."""
    global _RENDERER
    LOG.warning("the figure process failed (%s): drawing the figure here", why)
    if _RENDERER is not None:
        _RENDERER.process.kill()
        _RENDERER.process.join(timeout=1.0)
    _RENDERER = None


def _png(draw: Draw, args: tuple[Any, ...], savefig_kwargs: dict[str, Any]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = draw(*args)
    try:
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", **savefig_kwargs)
        return buffer.getvalue()
    finally:
        plt.close(figure)


def _serve(connection: Any, parents_end: Any, parent: int) -> None:
    """The renderer: import matplotlib, then draw what is sent until the pipe closes (``parents_end``, the
    copy of the other end the fork gave this process, closed first: else the pipe never closes)."""
    from robur_opt.runtime.worker_process import exit_with_parent

    parents_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not the command's handler: ended, it just ends
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD_SIGNALS)   # blocked by :func:`start` across the fork
    exit_with_parent(parent)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401  (the import is what this process is for)

    while True:
        try:
            draw, args, savefig_kwargs = connection.recv()
        except (EOFError, OSError):
            return
        try:
            reply: tuple[str, Any] = ("ok", _png(draw, args, savefig_kwargs))
        except Exception as error:   # reported to the parent, which draws the figure itself
            reply = ("error", f"{type(error).__name__}: {error}")
        connection.send(reply)

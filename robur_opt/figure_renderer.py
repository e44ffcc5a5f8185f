"""Figures drawn to PNG bytes in a forked process that imported matplotlib while this one computed.

A command that ends by writing a figure (``robur-opt solve``: ``wingbeat.png``) starts the renderer first
(:func:`start`): the forked process imports matplotlib (half a second to a second on this machine, a tenth of
a cached solve) on the other core while this one solves, then draws each figure it is sent.  The figure is
the same bit for bit as one drawn here (:func:`render_png` draws here when no renderer runs, in a process
forked from the one that started it, or when the renderer failed: logged).  The renderer writes no file:
the caller stages the bytes with its other files (:class:`robur_opt.io.FileSet`).  It ignores Ctrl-C (the
parent decides), ends quietly when terminated (the parent's exit terminates it) and ends with its parent.
"""

from __future__ import annotations

import io
import logging
import multiprocessing
import os
import pickle
import signal
import threading
from dataclasses import dataclass
from typing import Any, Callable

from robur_opt.forked_tasks import may_fork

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


_RENDERER: _Renderer | None = None
REPLY_TIMEOUT_S = 120.0
"""How long :func:`render_png` waits for the renderer before drawing the figure itself (one takes about a
second)."""


def start() -> bool:
    """Start the renderer unless one this process started runs already, where this process may fork
    (:func:`robur_opt.forked_tasks.may_fork`).  Returns whether a renderer runs."""
    global _RENDERER
    if _RENDERER is not None and _RENDERER.owner == os.getpid() and _RENDERER.process.is_alive():
        return True
    if not may_fork():
        return False
    context = multiprocessing.get_context("fork")
    ours, theirs = context.Pipe()
    process = context.Process(target=_serve, args=(theirs, ours, os.getpid()), name="robur-opt-figures",
                              daemon=True)
    process.start()
    theirs.close()
    _RENDERER = _Renderer(process, ours, os.getpid(), threading.Lock())
    return True


def stop() -> None:
    """End the renderer this process started, if any (it also ends with this process)."""
    global _RENDERER
    renderer, _RENDERER = _RENDERER, None
    if renderer is not None and renderer.owner == os.getpid():
        renderer.connection.close()   # the renderer returns at the end of its pipe
        renderer.process.join(timeout=5.0)
        if renderer.process.is_alive():
            renderer.process.kill()


def render_png(draw: Draw, args: tuple[Any, ...], **savefig_kwargs: Any) -> bytes:
    """The PNG of ``draw(*args)`` saved with ``savefig_kwargs``: by the renderer when this process started
    one, else (or when it failed) drawn here."""
    global _RENDERER
    renderer = _RENDERER
    if renderer is not None and renderer.owner == os.getpid():
        with renderer.lock:
            try:
                renderer.connection.send((draw, args, savefig_kwargs))
                if renderer.connection.poll(REPLY_TIMEOUT_S):
                    status, value = renderer.connection.recv()
                else:
                    status, value = "failed", f"no figure within {REPLY_TIMEOUT_S:g} s"
            except (OSError, EOFError, pickle.PickleError, TypeError, AttributeError) as error:
                status, value = "failed", f"{type(error).__name__}: {error}"
            if status == "ok":
                return value
            LOG.warning("the figure process failed (%s): drawing the figure here", value)
            renderer.process.kill()
            _RENDERER = None
    return _png(draw, args, savefig_kwargs)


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
    from robur_opt.worker_process import exit_with_parent

    parents_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not the command's handler: ended, it just ends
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

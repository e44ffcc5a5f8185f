"""Modules a command will need later, imported on a second thread while this one waits in compiled code.

CasADi releases the interpreter lock while a Function runs, so while IPOPT solves, a thread can import what
the next step needs: ``scipy.integrate`` (for the verification's DOP853; most of a second to import, with
the ``scipy.optimize``, ``scipy.special`` and ``scipy.linalg`` it brings) is imported beside the solve
instead of after it.  An import that fails here is left for the step that needs the module: it imports it
again and reports the error where it belongs.  :func:`wait` ends the thread; a process forks only once it
has ended (:func:`robur_opt.runtime.forked_tasks.may_fork`), since an import lock held at a fork stays held in the
child.
"""

from __future__ import annotations

import importlib
import sys
import threading

_THREAD: threading.Thread | None = None


def start(*modules: str) -> bool:
    """Import ``modules`` (dotted names) on a daemon thread unless all are imported already.  Returns whether
    a thread was started (one at a time: a second call waits for the first thread)."""
    global _THREAD
    missing = [name for name in modules if name not in sys.modules]
    if not missing:
        return False
    wait()
    _THREAD = threading.Thread(target=_import_all, args=(missing,), name="robur-opt-imports", daemon=True)
    _THREAD.start()
    return True


def wait() -> None:
    """Return once the thread :func:`start` began has ended (at once when none runs)."""
    global _THREAD
    thread, _THREAD = _THREAD, None
    if thread is not None and thread is not threading.current_thread():
        thread.join()


def _import_all(modules: list[str]) -> None:
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception:   # noqa: BLE001 - imported again, and reported, by the step that needs it
            pass

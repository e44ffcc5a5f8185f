"""What a worker process of one of robur-opt's pools does when it starts (the GA's and the study's pools, the
forked side-by-side tasks): it ignores Ctrl-C, which reaches the whole process group, so that the parent
alone decides (an OCP solve's own handler still stops it at its next iteration, see
:mod:`robur_opt.ocp.solver`); it maps its OCPs' interval functions on one thread, since the pool already
spreads the work over the cores (unless ``$ROBUR_OPT_THREADS`` says); and it ends once its parent died."""

from __future__ import annotations

import os
import signal
import threading
import time

from robur_opt.runtime.settings import INTERVAL_THREADS_VARIABLE

PARENT_CHECK_INTERVAL_S = 1.0


def exit_with_parent(parent_pid: int) -> None:
    """Start a daemon thread that ends this process once ``parent_pid`` is no longer its parent (a ``kill -9``
    of the parent leaves no orphaned workers behind: they notice within ``PARENT_CHECK_INTERVAL_S``)."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_INTERVAL_S)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def start_worker(parent_pid: int) -> None:
    """Pool-worker initializer (see the module docstring); ``parent_pid``: the pool's process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if not os.environ.get(INTERVAL_THREADS_VARIABLE, "").strip():   # unset or empty: one thread here
        os.environ[INTERVAL_THREADS_VARIABLE] = "1"
    exit_with_parent(parent_pid)

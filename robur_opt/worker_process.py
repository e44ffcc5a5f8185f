"""What a worker process of one of robur-opt's pools does when it starts: end itself once its parent died."""

from __future__ import annotations

import os
import threading
import time

PARENT_CHECK_INTERVAL_S = 1.0


def exit_with_parent(parent_pid: int) -> None:
    """Start a daemon thread that ends this process once ``parent_pid`` is no longer its parent (a ``kill -9``
    of the parent leaves no orphaned workers behind: they notice within ``PARENT_CHECK_INTERVAL_S``)."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_INTERVAL_S)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()

"""The background import: the module is imported on the second thread, a module that cannot be imported
costs nothing there (the step that needs it reports the error), and a process about to fork waits for the
thread, so that the fork is still allowed (:func:`robur_opt.runtime.forked_tasks.may_fork`).  Run in a fresh
interpreter, where no other thread runs and scipy.integrate is not imported yet."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys, threading
from robur_opt.runtime import background_import, forked_tasks
assert "scipy.integrate" not in sys.modules
assert background_import.start("scipy.integrate", "robur_opt_no_such_module")
assert threading.active_count() == 2 or "scipy.integrate" in sys.modules
assert forked_tasks.may_fork(), "the fork was refused: the import thread was not waited for"
assert "scipy.integrate" in sys.modules and threading.active_count() == 1
assert not background_import.start("scipy.integrate"), "started again for a module already imported"
try:
    import robur_opt_no_such_module
except ModuleNotFoundError:
    print("done")
"""


def test_imported_beside_and_waited_for_before_a_fork():
    result = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "done", result.stderr
    assert result.stderr == ""

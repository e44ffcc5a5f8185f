"""A study killed (SIGKILL) between its stages and run again writes the same study.csv as one never killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def test_tiny_study_resumes_after_kill_9_to_the_same_table(tmp_path, tiny_study):
    """The kill and the resume, like a user's, are separate processes; so is their reference (a process's
    earlier tests leave state that can move a sinusoid solve into another local optimum at N = 8); one speed:
    the kill falls between its stages, and the resume must take the stages done and run the rest."""
    def command(folder):
        return [sys.executable, "-c", "import sys; from robur_opt.cli.main import main; sys.exit(main(sys.argv[1:]))",
                "study", "--speeds", "10", *tiny_study, "--out", str(folder)]

    fresh = tmp_path / "fresh"
    assert subprocess.run(command(fresh), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    killed = tmp_path / "killed"
    process = subprocess.Popen(command(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    between = killed / "runs" / "v10_run0_folding" / "sinusoid.json"
    deadline = time.monotonic() + 300
    while not between.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert between.exists() and not (killed / "runs" / "v10_run0_folding" / "ocp.json").exists()
    assert not (killed / "study.csv").exists()
    assert subprocess.run(command(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    assert (killed / "study.csv").read_text() == (fresh / "study.csv").read_text()

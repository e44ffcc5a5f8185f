"""The figure renderer: a figure drawn in the forked process is the one drawn here, bit for bit, a figure
sent ahead is drawn once and taken by the render that asks for it (and never given to another), and a
renderer that died costs the figure nothing (it is drawn here).  Each test runs in a fresh interpreter: the
renderer is only started from a process that runs no other threads, which the test process need not be."""

from __future__ import annotations

import subprocess
import sys

COMMON = """
import os
import numpy as np
from robur_opt.runtime import figure_renderer

def draw(values, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, 2, figsize=(4, 2))
    axes[0].plot(values)
    axes[1].plot(np.cumsum(values), "--")
    figure.suptitle(title)
    return figure

def pid_figure(_):
    return draw(np.arange(3.0), str(os.getpid()))

def counted(path, values, title):
    with open(path, "a") as tally:   # one mark per drawing, whichever process draws
        tally.write("x")
    return draw(values, title)

assert figure_renderer.start(), "no renderer"
values = np.sin(np.linspace(0.0, 6.0, 200))
"""


def _run(script: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", COMMON + script], capture_output=True, text=True, timeout=240)


def test_a_figure_drawn_by_the_renderer_is_the_one_drawn_here():
    result = _run("""
there = figure_renderer.render_png(draw, (values, "a title"), dpi=60)
here = figure_renderer._png(draw, (values, "a title"), {"dpi": 60})
assert there[:8] == b"\\x89PNG\\r\\n\\x1a\\n" and there == here, "the renderer's PNG differs from this process's"
# drawn in the other process: a figure of the drawing process's id differs from ours
assert figure_renderer.render_png(pid_figure, (0,)) != figure_renderer._png(pid_figure, (0,), {}), "drawn here"
assert figure_renderer._RENDERER.process.is_alive()
figure_renderer.stop()
print("done")
""")
    assert result.returncode == 0 and result.stdout.strip() == "done", result.stderr
    assert result.stderr == ""


def test_a_figure_sent_ahead_is_drawn_once_and_taken_by_its_render(tmp_path):
    result = _run(f"""
tally = {str(tmp_path / "tally")!r}
assert figure_renderer.prefetch(counted, (tally, values, "ahead"), dpi=60)
png = figure_renderer.render_png(counted, (tally, values, "ahead"), dpi=60)
assert open(tally).read() == "x", "drawn more than once"
assert png == figure_renderer._png(draw, (values, "ahead"), {{"dpi": 60}}), "not the figure"
# sent ahead but another figure asked for: that one is drawn, and the pipe stays in step
assert figure_renderer.prefetch(draw, (values, "not asked for"))
other = figure_renderer.render_png(draw, (-values, "asked for"))
assert other == figure_renderer._png(draw, (-values, "asked for"), {{}}), "the figure sent ahead was given instead"
assert figure_renderer.render_png(draw, (values, "next")) == figure_renderer._png(draw, (values, "next"), {{}})
figure_renderer.stop()
print("done")
""")
    assert result.returncode == 0 and result.stdout.strip() == "done", result.stderr
    assert result.stderr == ""


def test_a_dead_renderer_costs_the_figure_nothing():
    result = _run("""
figure_renderer._RENDERER.process.kill()
figure_renderer._RENDERER.process.join()
png = figure_renderer.render_png(draw, (values, "after"))
assert png == figure_renderer._png(draw, (values, "after"), {}), "not the figure"
assert figure_renderer._RENDERER is None
print("done")
""")
    assert result.returncode == 0 and result.stdout.strip() == "done", result.stderr
    assert "the figure process failed" in result.stderr and "drawing the figure here" in result.stderr

"""The figure renderer: a figure drawn in the forked process is the one drawn here, bit for bit, and a
renderer that died costs the figure nothing (it is drawn here)."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from robur_opt import figure_renderer


def _draw(values: np.ndarray, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(4, 2))
    axes[0].plot(values)
    axes[1].plot(np.cumsum(values), "--")
    figure.suptitle(title)
    return figure


def _pid_figure(_: int):
    return _draw(np.arange(3.0), str(os.getpid()))


@pytest.fixture
def renderer():
    if not figure_renderer.start():
        pytest.skip("no renderer here: fork unavailable, or this process runs other threads")
    yield figure_renderer._RENDERER
    figure_renderer.stop()


def test_a_figure_drawn_by_the_renderer_is_the_one_drawn_here(renderer):
    values = np.sin(np.linspace(0.0, 6.0, 200))
    drawn_there = figure_renderer.render_png(_draw, (values, "a title"), dpi=60)
    drawn_here = figure_renderer._png(_draw, (values, "a title"), {"dpi": 60})
    assert drawn_there[:8] == b"\x89PNG\r\n\x1a\n" and drawn_there == drawn_here
    # and it was drawn in the other process: a figure of the drawing process's id differs from ours
    assert figure_renderer.render_png(_pid_figure, (0,)) != figure_renderer._png(_pid_figure, (0,), {})
    assert renderer.process.is_alive()


def test_a_dead_renderer_costs_the_figure_nothing(renderer, caplog):
    renderer.process.kill()
    renderer.process.join()
    values = np.linspace(0.0, 1.0, 50)
    with caplog.at_level(logging.WARNING, logger="robur_opt.figure_renderer"):
        png = figure_renderer.render_png(_draw, (values, "after"))
    assert png == figure_renderer._png(_draw, (values, "after"), {})
    assert "drawing the figure here" in caplog.text and figure_renderer._RENDERER is None

"""The machinery that makes the models fast, kept apart from them: the compile cache and its builders, the
SIMD lane code, the native shims of IPOPT's MUMPS, the process utilities, the figure renderer and the one
settings module that parses every ``ROBUR_OPT_*`` variable.

The domain packages (``models``, ``simulation``, ``ga``, ``ocp``, ``study``, ``control``, the command line)
use only the names below (``from robur_opt.runtime import compiled``), never a submodule
(``tests/test_architecture.py`` reads every import and fails on one).  Each name is loaded on first use, so
importing this package costs nothing and does nothing: no variable is set, no exit hook registered, no
library loaded.  What a solve needs of the process is set by :func:`prepare_solve`, and
:func:`solve_provenance` says what actually ran.  How each part works, its measured effect and how to turn it
off: docs/runtime.md.
"""

from __future__ import annotations

import importlib
from typing import Any

_PUBLIC: dict[str, tuple[str, str]] = {
    # settings: every ROBUR_OPT_* variable, parsed strictly (a bad value is one line naming it)
    "check_settings": ("settings", "check_all"),
    "interval_threads_setting": ("settings", "interval_threads"),
    "population_map": ("settings", "population_map"),
    "ocp_compile_flags": ("settings", "ocp_compile_flags"),
    # the compile cache
    "COMPILE_POLICIES": ("codegen", "COMPILE_POLICIES"),
    "cache_folder": ("compiler", "cache_folder"),
    "cache_writable": ("compiler", "cache_writable"),
    "compilation_enabled": ("compiler", "compilation_enabled"),
    "compiled": ("codegen", "compiled"),
    "compiled_group": ("codegen", "compiled_group"),
    "compile_beside": ("codegen", "compile_beside"),
    "runs_lane_programs": ("codegen", "runs_lane_programs"),
    "direct_call": ("compiled_call", "direct_call"),
    "start_pending_builds": ("background_build", "start_pending"),
    "builds_held": ("background_build", "builds_held"),
    # SIMD lanes: the simulator's RK4 chunk and the OCP's point maps
    "VectorisedChunk": ("vectorised", "VectorisedChunk"),
    "UnsupportedOperation": ("lanes", "UnsupportedOperation"),
    "call_in_lanes": ("lane_maps", "call_in_lanes"),
    "lanes_enabled": ("lane_maps", "enabled"),
    "lane_cache_key": ("lane_maps", "cache_key"),
    "lane_compile_flags": ("lane_maps", "compile_flags"),
    # IPOPT's MUMPS: set before a solve, and what ran
    "prepare_solve": ("solve_setup", "prepare_solve"),
    "solve_provenance": ("solve_setup", "solve_provenance"),
    "analyses_ordered": ("mumps_ordering", "analyses_ordered"),
    "mumps_pivot_order": ("mumps_ordering", "mumps_pivot_order"),
    "METIS": ("mumps_ordering", "METIS"),
    # processes and threads
    "run_forked": ("forked_tasks", "run_forked"),
    "forked_workers": ("forked_tasks", "forked_workers"),
    "start_worker": ("worker_process", "start_worker"),
    "import_beside": ("background_import", "start"),
    # figures drawn on the other core
    "start_figure_renderer": ("figure_renderer", "start"),
    "stop_figure_renderer": ("figure_renderer", "stop"),
    "prefetch_figure": ("figure_renderer", "prefetch"),
    "render_png": ("figure_renderer", "render_png"),
    # numerics without scipy.optimize
    "bracketed_root": ("root_finding", "bracketed_root"),
    "NoRootBracketed": ("root_finding", "NoRootBracketed"),
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its submodule on first use."""
    if name not in _PUBLIC:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _PUBLIC[name]
    value = getattr(importlib.import_module(f"{__name__}.{module}"), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))

"""The package's structure as facts read from its source: the domain reaches the runtime machinery only
through :mod:`robur_opt.runtime`'s public names, the runtime imports nothing of the domain, no two modules
import each other (directly or round a longer cycle), and importing any module has no side effect."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import robur_opt
import robur_opt.runtime

PACKAGE = Path(robur_opt.__file__).parent
RUNTIME = "robur_opt.runtime"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _type_checking_lines(tree: ast.AST) -> set[int]:
    """Lines of imports under ``if TYPE_CHECKING:`` (never run: no edge of the import graph)."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for inner in node.body:
                lines.update(n.lineno for n in ast.walk(inner) if hasattr(n, "lineno"))
    return lines


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """``(imported module, imported name or None, line)`` for every robur_opt import that runs, at any depth
    of ``module`` (a function's own imports too); ``from P import N`` is the module ``P.N`` where one exists."""
    tree = ast.parse(MODULES[module].read_text())
    skipped = _type_checking_lines(tree)
    found = []
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skipped:
            continue
        if isinstance(node, ast.Import):
            found += [(alias.name, None, node.lineno) for alias in node.names if alias.name.startswith("robur_opt")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("robur_opt"):
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.append((submodule, None, node.lineno) if submodule in MODULES
                             else (node.module, alias.name, node.lineno))
    return found


def test_the_domain_uses_only_the_runtime_public_names() -> None:
    public = set(robur_opt.runtime.__all__)
    wrong = [f"{module}:{line} imports {target}{'.' + name if name else ''}"
             for module in MODULES if not module.startswith(RUNTIME)
             for target, name, line in imports(module)
             if target.startswith(RUNTIME) and (target != RUNTIME or name not in public)]
    assert wrong == []


def test_every_public_runtime_name_resolves() -> None:
    for name in robur_opt.runtime.__all__:
        assert getattr(robur_opt.runtime, name) is not None, name


def test_the_runtime_imports_nothing_of_the_domain() -> None:
    allowed = (RUNTIME, "robur_opt.errors")
    wrong = [f"{module}:{line} imports {target}" for module in MODULES if module.startswith(RUNTIME)
             for target, _, line in imports(module) if not target.startswith(allowed)]
    assert wrong == []


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module in the import graph (Tarjan)."""
    graph = {module: sorted({target for target, _, _ in imports(module) if target in MODULES and target != module})
             for module in MODULES}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for successor in graph[node]:
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for node in graph:
        if node not in index:
            visit(node)
    return components


def test_no_import_cycles() -> None:
    assert _cycles() == []


def test_a_cycle_is_found_where_there_is_one(monkeypatch) -> None:
    """The cycle search itself: two modules made to import each other are one component."""
    original = imports

    def with_cycle(module: str) -> list[tuple[str, str | None, int]]:
        extra = {"robur_opt.errors": [("robur_opt.io", None, 1)], "robur_opt.io": [("robur_opt.errors", None, 1)]}
        return original(module) + extra.get(module, [])

    monkeypatch.setitem(globals(), "imports", with_cycle)
    assert ["robur_opt.errors", "robur_opt.io"] in _cycles()


IMPORT_EVERYTHING = """
import atexit, os, sys
import multiprocessing.util, concurrent.futures.process, logging   # the standard library's own exit hooks
hooks, variables = atexit._ncallbacks(), dict(os.environ)
import importlib, pkgutil, robur_opt
for module in pkgutil.walk_packages(robur_opt.__path__, "robur_opt."):
    importlib.import_module(module.name)
changed = sorted(k for k in set(os.environ) | set(variables) if os.environ.get(k) != variables.get(k))
print(atexit._ncallbacks() - hooks, changed)
"""


def test_importing_any_module_sets_nothing() -> None:
    """No environment variable set and no exit hook registered by importing every module of the package
    (what a solve needs is set by robur_opt.runtime.prepare_solve, when it runs)."""
    result = subprocess.run([sys.executable, "-c", IMPORT_EVERYTHING], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split("\n")[0] == "0 []"


PREPARE = """
import os, json
import robur_opt.runtime as runtime
import robur_opt.ocp.run, robur_opt.pipeline   # importing the solve's modules sets nothing
before = os.environ.get("OPENBLAS_NUM_THREADS")
runtime.prepare_solve()
runtime.prepare_solve()   # once only
print(json.dumps({"before": before, "after": os.environ.get("OPENBLAS_NUM_THREADS"),
                  "record": runtime.solve_provenance(runtime.METIS, None)}))
"""


def _prepared(**variables: str) -> dict:
    import json
    import os

    environment = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    result = subprocess.run([sys.executable, "-c", PREPARE], capture_output=True, text=True, timeout=120,
                            env={**environment, **variables})
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_prepare_solve_sets_one_blas_thread_and_records_it() -> None:
    own = _prepared()
    assert own["before"] is None and own["after"] == "1"
    assert own["record"]["blas_threads"] == "OPENBLAS_NUM_THREADS=1"
    assert own["record"]["blas"] and own["record"]["mumps_ordering"]
    if own["record"]["blas"].startswith("scipy-openblas32"):
        assert own["record"]["blas_threads_running"] == 1   # the library's own count


def test_whichever_entry_point_loads_the_blas_first_loads_it_on_one_thread() -> None:
    """The ordering query a solve's settings make before the solve (mumps_pivot_order) loads MUMPS's BLAS: on
    one thread too (it once loaded on two, and two solves side by side ran 5x slower)."""
    code = ("import json, robur_opt.runtime as r\nr.mumps_pivot_order(True)\n"
            "print(json.dumps(r.solve_provenance(r.METIS, None)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                            env={k: v for k, v in __import__("os").environ.items()
                                 if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")})
    record = __import__("json").loads(result.stdout.strip().splitlines()[-1])
    assert record["blas_threads"] == "OPENBLAS_NUM_THREADS=1"
    if record["blas"].startswith("scipy-openblas32"):
        assert record["blas_threads_running"] == 1


def test_prepare_solve_keeps_the_users_threads() -> None:
    users = _prepared(OMP_NUM_THREADS="2")
    assert users["after"] is None and users["record"]["blas_threads"] == "OMP_NUM_THREADS=2"

"""The derivatives of one collocation interval, assembled from its points, derived once and reused.

Of an interval's equations only the model terms are nonlinear, and each involves one collocation point (or
one between-point check): the interval's Jacobian and Lagrangian Hessian are sums of small point Jacobians
and Hessians placed by constant maps (:mod:`robur_opt.ocp.interval_assembly`).  :func:`interval_functions`
keeps what it derived for a point model, scales and scheme in memory, so the crank-mode combinations of a
mechanism solve, a sweep's speeds with one seed, or repeated solves derive them once (the derivation of the
mechanism's point Hessians takes 10-15 s); :func:`compiled_interval_functions` runs them as compiled C,
cached on disk.
"""

from __future__ import annotations

import hashlib
import logging
import os
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import casadi as ca
import numpy as np

from robur_opt.runtime import (cache_folder, cache_writable, compiled_group, lane_cache_key, lane_compile_flags,
                               lanes_enabled, ocp_compile_flags)

if TYPE_CHECKING:
    from robur_opt.ocp.collocation import Collocation, PointModel

LOG = logging.getLogger(__name__)

INTERVAL_LINK_FLAGS = ("-fPIC", "-shared")
"""gcc flags for the interval functions after the optimisation flags (``$ROBUR_OPT_OCP_CFLAGS``, default -Og:
as fast a library as -O1, the same iterates bit for bit, for two thirds of gcc's time; docs/measurements.md)."""
INTERVAL_DERIVATIVES_VERSION = "point-jacobian-hessian-5-lane-maps"
"""Part of the cache key of compiled interval functions, with the serialisation of the interval Function
(which holds the model and the transcription's expressions) and the lane code's key
(:func:`robur_opt.runtime.lane_maps.cache_key`).  Change it whenever the way the Jacobian and Hessian are derived
from the interval Function changes (this module, :mod:`robur_opt.ocp.interval_assembly`): an explicit
version, not a digest of source text, so that editing a comment or a check forces no rebuild."""
DERIVATIVES_FILE_FORMAT = "keyed-1"
"""Part of the name of a ``derivatives_*.casadi`` file: the file holds its key, the Jacobian and the Hessian,
and :data:`END_MARK` (CasADi's file serialisation)."""


_DERIVED: OrderedDict[str, "IntervalFunctions"] = OrderedDict()
DERIVED_KEPT = 4
"""How many derived interval functions stay in memory (least recently used dropped)."""


@dataclass(frozen=True)
class ScaleLayout:
    """Where each group lies in the ``scales`` input of the interval functions: the scales of the states, the
    point variables, the parameters, the lifted integrals, the path constraints and the checks, then the
    model's constants (its named parameters).  They are inputs, not numbers in the expressions, so one
    Function, and one compiled library, serves every seed, speed and vehicle."""

    sizes: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, model: "PointModel", n_params: int) -> "ScaleLayout":
        return cls((("state", model.nx), ("point", model.nu), ("params", n_params),
                    ("integrals", model.n_integrands), ("path", model.n_path), ("check", model.n_check),
                    ("constants", model.n_constants)))

    @property
    def size(self) -> int:
        return sum(n for _, n in self.sizes)

    @property
    def n_params(self) -> int:
        return dict(self.sizes)["params"]

    def split(self, scales: Any) -> dict[str, Any]:
        """The groups of a ``scales`` vector (symbolic or numeric), by name."""
        out, start = {}, 0
        for name, n in self.sizes:
            out[name] = scales[start:start + n]
            start += n
        return out

    def vector(self, **groups: np.ndarray) -> np.ndarray:
        """The ``scales`` vector of named groups."""
        return np.concatenate([np.broadcast_to(np.asarray(groups[name], float), (n,)) for name, n in self.sizes])


DERIVATIVES_FILES_KEPT = 8
"""How many ``derivatives_*.casadi`` files the cache keeps (the least recently used beyond are deleted when
another is written): each solve kind, scheme and code version makes its own, the mechanism's near 90 MB."""


def prune_derivatives(folder: Path, keep: int = DERIVATIVES_FILES_KEPT) -> list[Path]:
    """Delete all but the ``keep`` most recently used derivatives files in ``folder`` (files this module
    made, by their name); returns those deleted."""
    files = sorted(folder.glob("derivatives_*.casadi"), key=lambda f: f.stat().st_mtime, reverse=True)
    removed = []
    for stale in files[keep:]:
        try:
            stale.unlink()
            removed.append(stale)
        except OSError:   # another process removed or holds it: leave it
            pass
    return removed


END_MARK = "end of the interval derivatives"
"""The last entry of a ``derivatives_*.casadi`` file: a file cut short lacks it."""


def _read_derivatives(path: Path, key: str | None) -> tuple[ca.Function, ca.Function] | None:
    """The Jacobian and Hessian stored at ``path`` if the file holds ``key`` and reads whole, else None; a
    file that does not deserialise raises (CasADi's error)."""
    stored = ca.FileDeserializer(str(path))
    if stored.unpack() != key:
        return None
    jacobian, hessian = stored.unpack()
    return (jacobian, hessian) if stored.unpack() == END_MARK else None


class IntervalFunctions:
    """An interval Function with its Jacobian and Lagrangian Hessian, derived on first use.

    Their derivation (the point Hessians above all) takes seconds, for the mechanism in the loop
    most of its build (docs/measurements.md); a compiled library in the cache is keyed by the interval
    Function alone and needs neither, so a solve with the library cached does not derive them.  When they
    are needed (the virtual machine runs them, or a library is generated) they come from the disk cache
    when a process derived them before (``derivatives_<key>.casadi`` beside the compiled libraries,
    CasADi's own serialisation, which loads about ten times faster than it derives), else they are derived
    and stored there."""

    def __init__(self, function: ca.Function,
                 derive_derivatives: Callable[[], tuple[ca.Function, ca.Function]], key: str | None = None,
                 in_lanes: Callable[[ca.Function, ca.Function], tuple[ca.Function, ca.Function]] | None = None
                 ) -> None:
        self.function = function
        self._derive = derive_derivatives
        self._key = key
        self._in_lanes = in_lanes
        self._derivatives: tuple[ca.Function, ca.Function] | None = None

    def _cache_path(self) -> Path | None:
        if self._key is None:
            return None
        digest = hashlib.sha256(f"{self._key}:{ca.__version__}:{DERIVATIVES_FILE_FORMAT}".encode()).hexdigest()[:20]
        return cache_folder() / f"derivatives_{digest}.casadi"

    def _pair(self) -> tuple[ca.Function, ca.Function]:
        if self._derivatives is None:
            self._derivatives = self._load() or self._derive_and_store()
        return self._derivatives

    def _load(self) -> tuple[ca.Function, ca.Function] | None:
        path = self._cache_path()
        if path is None or not path.exists():
            return None
        try:
            stored = _read_derivatives(path, self._key)
        except Exception as error:   # a damaged file: derive again (and replace it)
            LOG.warning("ignoring the cached interval derivatives %s (%s): deriving them again", path, error)
            return None
        names = (f"{self.function.name()}_jac", f"{self.function.name()}_hess")
        if stored is None or (stored[0].name(), stored[1].name()) != names:
            LOG.warning("ignoring the cached interval derivatives %s: not this interval's (another problem's "
                        "file under its name): deriving them again", path)
            return None
        try:
            os.utime(path)   # recently used: kept by the pruning
        except OSError:
            pass
        return stored

    def _derive_and_store(self) -> tuple[ca.Function, ca.Function]:
        """Derive the pair and store it with its key (checked on load: another problem's file under this name
        is not used), through a temporary name that is read back whole before it is renamed into place (the
        serialiser does not report a failed write: a full disk left a truncated file under the final name)."""
        pair = self._derive()
        path = self._cache_path()
        if path is None or not cache_writable():
            return pair
        scratch = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            serializer = ca.FileSerializer(str(scratch))
            serializer.pack(self._key)
            serializer.pack(list(pair))
            serializer.pack(END_MARK)
            del serializer   # flushes and closes the file
            if _read_derivatives(scratch, self._key) is None:
                raise OSError(f"{scratch} did not read back whole (a full disk?)")
            os.replace(scratch, path)
            prune_derivatives(path.parent)
        except (OSError, RuntimeError) as error:   # a full disk or a read-only cache: the solve goes on
            LOG.warning("could not cache the interval derivatives in %s: %s", path, error)
            try:
                scratch.unlink(missing_ok=True)
            except OSError:
                pass
        return pair

    @property
    def derived(self) -> bool:
        """Whether the Jacobian and Hessian are in memory (derived or loaded)."""
        return self._derivatives is not None

    @property
    def jacobian(self) -> ca.Function:
        """``(z, timing, p, scales) -> `` the interval's constraint Jacobian in ``(z, p)``."""
        return self._pair()[0]

    @property
    def hessian(self) -> ca.Function:
        """``(z, timing, p, lam, scales) ->`` the upper triangle of the interval Lagrangian's Hessian."""
        return self._pair()[1]

    @property
    def derivatives_to_compile(self) -> tuple[ca.Function, ca.Function]:
        """The Jacobian and Hessian a compiled library is generated from: :attr:`jacobian` and
        :attr:`hessian` with their point functions called through lane maps (``in_lanes``:
        :func:`interval_jacobian_in_lanes`, :func:`interval_hessian_in_lanes`), unless lanes are off
        (:func:`robur_opt.runtime.lane_maps.enabled`) or no ``in_lanes`` was given."""
        if self._in_lanes is None or not lanes_enabled():
            return self.jacobian, self.hessian
        return self._in_lanes(self.jacobian, self.hessian)


def interval_functions(derive: Callable[[str], IntervalFunctions], model: "PointModel", collocation: "Collocation",
                       arrays: tuple[np.ndarray, ...]) -> IntervalFunctions:
    """``derive(key)`` (the interval Function, its derivatives derived on first use and cached on disk under
    ``key``), or what it gave before
    for the same point model (its serialised functions), the same held controls (``arrays``) and the same
    scheme and degree.  The functions take the interval's timing and the scales as inputs, so neither N nor
    the scales are part of the key."""
    digest = hashlib.sha256(f"{INTERVAL_DERIVATIVES_VERSION}:{collocation.scheme}:{collocation.degree}".encode())
    for function in (model.function, model.check):
        digest.update(function.serialize().encode() if function is not None else b"-")
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=float).tobytes() + b"|")
    key = digest.hexdigest()
    if key in _DERIVED:
        _DERIVED.move_to_end(key)
        return _DERIVED[key]
    _DERIVED[key] = derived = derive(key)
    while len(_DERIVED) > DERIVED_KEPT:
        _DERIVED.popitem(last=False)
    return derived


def compiled_interval_functions(interval: ca.Function, derive: Callable[[], list[ca.Function]],
                                policy: str, to_compile: Callable[[list[ca.Function]], list[ca.Function]] | None = None
                                ) -> list[ca.Function]:
    """The interval Function, its Jacobian and its Lagrangian Hessian (``derive()``, named
    ``<interval>_jac`` and ``<interval>_hess``, called only when the library must be generated or the
    policy runs the virtual machine) as one compiled library, cached under the interval Function's
    serialisation (which determines the other two), by ``policy`` (``never`` | ``cached`` | ``always``, see
    :data:`robur_opt.runtime.codegen.COMPILE_POLICIES`).  ``to_compile(derived)``: the same three as the library is
    generated from (the derivatives with their points in lane maps:
    :attr:`IntervalFunctions.derivatives_to_compile`)."""
    lanes = lanes_enabled()
    key = (f"{INTERVAL_DERIVATIVES_VERSION}:lanes={lane_cache_key()}:"
           f"{interval.serialize()}")
    names = [interval.name(), f"{interval.name()}_jac", f"{interval.name()}_hess"]
    flags = ocp_compile_flags() + INTERVAL_LINK_FLAGS + (lane_compile_flags() if lanes else ())
    return compiled_group(interval.name(), derive, key, policy, flags, names, to_compile)

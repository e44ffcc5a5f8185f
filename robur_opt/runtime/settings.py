"""The ``ROBUR_OPT_*`` environment variables, each parsed in one place and strictly.

Every variable is read when it is needed (not at import), so a test or a script may set it at any time.  An
empty value means unset.  A value outside what is allowed is one :class:`~robur_opt.errors.UserInputError`
line naming the variable and what it takes (the command line prints it and exits 2), never a silent
default nor a traceback.  The variables (their measured effects: docs/measurements.md):

============================  ==========================================================================
``ROBUR_OPT_CACHE``           the compile cache's folder (default ``~/.cache/robur-opt``)
``ROBUR_OPT_NO_COMPILE``      ``1``/``true``/``yes``/``on``: CasADi's virtual machine only, no C compiler;
                              ``0``/``false``/``no``/``off``: compile (the default)
``ROBUR_OPT_THREADS``         threads an OCP's interval functions are mapped on, 1 to 64
``ROBUR_OPT_WORKERS``         forked processes side by side at most, 1 to 256
``ROBUR_OPT_MAP``             how the simulator's population is mapped: ``serial``, ``thread``, ``openmp``
``ROBUR_OPT_POINT_LANES``     ``0``: the interval libraries without SIMD lane code (a flag as above)
``ROBUR_OPT_LANE_PROGRAMS``   ``0``: a cache miss runs the virtual machine, not a quick library of lane programs
``ROBUR_OPT_CFLAGS``          gcc's optimisation flags for the small libraries (default ``-O2``)
``ROBUR_OPT_OCP_CFLAGS``      gcc's flags for the interval libraries (default ``-Og``)
``ROBUR_OPT_MUMPS_BLAS``      MUMPS's BLAS: ``openblas-haswell`` (the default) or ``casadi``
``ROBUR_OPT_MUMPS_ORDERING``  MUMPS's ordering: ``compressed-amf`` (the default) or ``ipopt``
============================  ==========================================================================
"""

from __future__ import annotations

import os
from pathlib import Path

from robur_opt.errors import UserInputError

TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")
MAP_CHOICES = ("serial", "thread", "openmp")


def raw(name: str) -> str | None:
    """The variable's value with surrounding white space removed; None when unset or empty."""
    value = os.environ.get(name, "").strip()
    return value or None


def flag(name: str, default: bool) -> bool:
    """A yes/no variable (:data:`TRUE_WORDS`, :data:`FALSE_WORDS`, any case)."""
    value = raw(name)
    if value is None:
        return default
    if value.lower() in TRUE_WORDS:
        return True
    if value.lower() in FALSE_WORDS:
        return False
    raise UserInputError(f"${name}={os.environ[name]!r} must be one of {', '.join(TRUE_WORDS + FALSE_WORDS)} "
                         "(or unset)")


def whole(name: str, low: int, high: int, what: str) -> int | None:
    """A whole-number variable in ``[low, high]`` (``what``: what it counts); None when unset."""
    value = raw(name)
    if value is None:
        return None
    try:
        number = int(value)
    except ValueError:
        number = None
    if number is None or not low <= number <= high:
        raise UserInputError(f"${name}={os.environ[name]!r} must be a whole number of {what} in [{low}, {high}] "
                             "(or unset)")
    return number


def choice(name: str, choices: tuple[str, ...], default: str) -> str:
    """A variable that takes one of ``choices``."""
    value = raw(name)
    if value is None:
        return default
    if value not in choices:
        raise UserInputError(f"${name}={os.environ[name]!r} must be one of {', '.join(choices)} (or unset)")
    return value


def flags(name: str, default: str) -> tuple[str, ...]:
    """A variable of compiler flags, split as a shell splits words (no quoting)."""
    return tuple((raw(name) or default).split())


def check_all() -> None:
    """Parse every variable of this module once (a command does before any work, so that a bad value is
    refused before the first solve rather than in the middle of it)."""
    cache_folder()
    no_compile()
    interval_threads()
    workers()
    population_map()
    point_lanes()
    lane_programs()
    mumps_blas()
    mumps_ordering()


def cache_folder() -> Path:
    """``$ROBUR_OPT_CACHE`` (``~`` expanded), else ``~/.cache/robur-opt``."""
    value = raw("ROBUR_OPT_CACHE")
    return Path(value).expanduser() if value is not None else Path.home() / ".cache" / "robur-opt"


def no_compile() -> bool:
    """Whether ``$ROBUR_OPT_NO_COMPILE`` asks for the virtual machine only."""
    return flag("ROBUR_OPT_NO_COMPILE", False)


INTERVAL_THREADS_VARIABLE = "ROBUR_OPT_THREADS"


def interval_threads() -> int | None:
    """``$ROBUR_OPT_THREADS``, or None when unset."""
    return whole(INTERVAL_THREADS_VARIABLE, 1, 64, "threads")


def workers() -> int | None:
    """``$ROBUR_OPT_WORKERS``, or None when unset."""
    return whole("ROBUR_OPT_WORKERS", 1, 256, "processes")


def population_map() -> str:
    """``$ROBUR_OPT_MAP``: CasADi's map parallelisation of the simulator's population (default ``thread``)."""
    return choice("ROBUR_OPT_MAP", MAP_CHOICES, "thread")


def point_lanes() -> bool:
    """``$ROBUR_OPT_POINT_LANES``: whether compiled interval libraries use SIMD lane code (default yes)."""
    return flag("ROBUR_OPT_POINT_LANES", True)


def lane_programs() -> bool:
    """``$ROBUR_OPT_LANE_PROGRAMS``: whether a cache miss of an interval library builds its lane code as lane
    programs for the run at hand (default yes; :mod:`robur_opt.runtime.lane_programs`)."""
    return flag("ROBUR_OPT_LANE_PROGRAMS", True)


MUMPS_BLAS_CHOICES = ("openblas-haswell", "casadi")
MUMPS_ORDERING_CHOICES = ("compressed-amf", "ipopt")


def mumps_blas() -> str:
    """``$ROBUR_OPT_MUMPS_BLAS``: the BLAS MUMPS is bound to (:mod:`robur_opt.runtime.mumps_blas`)."""
    return choice("ROBUR_OPT_MUMPS_BLAS", MUMPS_BLAS_CHOICES, MUMPS_BLAS_CHOICES[0])


def mumps_ordering() -> str:
    """``$ROBUR_OPT_MUMPS_ORDERING``: how MUMPS orders (:mod:`robur_opt.runtime.mumps_ordering`)."""
    return choice("ROBUR_OPT_MUMPS_ORDERING", MUMPS_ORDERING_CHOICES, MUMPS_ORDERING_CHOICES[0])


def ocp_compile_flags() -> tuple[str, ...]:
    """``$ROBUR_OPT_OCP_CFLAGS``: gcc's optimisation flags for the interval libraries (default ``-Og``)."""
    return flags("ROBUR_OPT_OCP_CFLAGS", "-Og")

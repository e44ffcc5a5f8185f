"""The errors a user can act on, and the command line's exit codes.

A :class:`UserInputError` is raised for an argument, a file or a value in a file that is outside what is
allowed; its message is one line that names the argument, the file or the key and what is allowed.  The
command line prints it without a traceback and exits :data:`EXIT_USAGE`.  Anything else that escapes is a
bug: it is printed as an internal error with its traceback (exit :data:`EXIT_INTERNAL`).
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_INFEASIBLE_DESIGN = 1   # linkage check: a margin of the design is violated
EXIT_USAGE = 2            # bad argument, bad input file, unusable output folder, environment fault
EXIT_DIVERGED = 3         # simulate: the flight diverged
EXIT_EMPTY_ARCHIVE = 4    # evolve: no feasible wingbeat found
EXIT_SOLVE_FAILED = 5     # solve, sweep, demo: IPOPT did not converge
EXIT_NOT_VERIFIED = 6     # solve, demo: the re-simulation did not verify the answer
EXIT_REFUSED = 7          # export: the motors, the linkage or the solve's status refuse the set-points
EXIT_INTERNAL = 70        # a bug (EX_SOFTWARE): reported with its traceback
EXIT_INTERRUPTED = 130    # Ctrl-C (SIGINT) or SIGTERM: earlier results left as they were

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_INFEASIBLE_DESIGN: "linkage check: the design violates a margin",
    EXIT_USAGE: "bad input (argument, file, key or output folder), named on one line",
    EXIT_DIVERGED: "simulate: the flight diverged",
    EXIT_EMPTY_ARCHIVE: "evolve: the archive is empty (no feasible wingbeat)",
    EXIT_SOLVE_FAILED: "solve/sweep/demo: IPOPT did not converge",
    EXIT_NOT_VERIFIED: "solve/demo: the answer failed verification; size: no catalogue motor flies a speed",
    EXIT_REFUSED: "export: refused (infeasible, unconverged or unverified) without --force; demo: the motors cannot make the answer",
    EXIT_INTERNAL: "internal error (a bug), with its traceback",
    EXIT_INTERRUPTED: "interrupted; earlier results intact",
}
"""Every exit status the command line can return, with its meaning (documented in README.md)."""


class UserInputError(ValueError):
    """An argument, input file or value is not allowed; the message names it and what is allowed."""


class ConfigError(UserInputError):
    """A configuration file (vehicle, motor, mechanism TOML) is missing a key or holds a value out of range."""


class FolderInUseError(UserInputError):
    """Another robur-opt process is writing into the same run folder."""

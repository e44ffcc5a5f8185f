"""Entry point of the ``robur-opt`` console script.

Exit codes: :data:`robur_opt.errors.EXIT_CODES`.  Bad input (a :class:`~robur_opt.errors.UserInputError`,
or a file the system cannot open) is one line on stderr naming the argument, file or key, exit 2; an
interrupt (SIGINT, SIGTERM) is one line, exit 130, with earlier results left as they were; anything else is
a bug, printed as an internal error with its traceback, exit 70.
"""

from __future__ import annotations

import argparse
import signal
import sys
import traceback
from collections.abc import Sequence

from robur_opt.runtime import check_settings, stop_figure_renderer
from robur_opt.cli import demo, evolve, export, linkage, ptera_check, sensitivity, simulate, size, solve, study
from robur_opt.errors import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_USAGE, UserInputError


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (the usage itself is one ``--help`` away)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, one subparser per subcommand."""
    parser = OneLineParser(
        prog="robur-opt",
        description="Wingbeat design for a bird-sized flapping-wing UAV (SI units; angles in degrees at the CLI).",
    )
    subcommands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo.register(subcommands)
    linkage.register(subcommands)
    simulate.register(subcommands)
    evolve.register(subcommands)
    study.register(subcommands)
    ptera_check.register(subcommands)
    solve.register(subcommands)
    export.register(subcommands)
    sensitivity.register(subcommands)
    size.register(subcommands)
    return parser


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:   # argparse has printed its one-line usage error
        return int(exit_.code or 0)
    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _terminate)   # kill (TERM) ends like Ctrl-C: nothing half-written
    except ValueError:   # not the main thread: leave SIGTERM alone
        previous = None
    try:
        check_settings()
        return int(args.run(args) or 0)
    except UserInputError as error:
        print(f"robur-opt {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:   # an environment fault: disk full, permission, missing file
        where = f" {error.filename}" if error.filename else ""
        print(f"robur-opt {args.command}: error:{where} {error.strerror or error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"robur-opt {args.command}: interrupted; files written before this run are unchanged",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:   # a bug: keep the traceback for the report
        print(f"robur-opt {args.command}: internal error (a bug; please report it with this traceback):",
              file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL
    finally:
        stop_figure_renderer()   # every exit path ends the helper processes this command started
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())

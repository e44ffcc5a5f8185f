"""Entry point of the ``robur-opt`` console script."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from robur_opt.cli import demo, evolve, export, linkage, simulate, solve, study


class UserInputError(ValueError):
    """A command-line argument is outside its allowed range; printed without a traceback."""


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, one subparser per subcommand."""
    parser = argparse.ArgumentParser(
        prog="robur-opt",
        description="Wingbeat design for a bird-sized flapping-wing UAV (SI units; angles in degrees at the CLI).",
    )
    subcommands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo.register(subcommands)
    linkage.register(subcommands)
    simulate.register(subcommands)
    evolve.register(subcommands)
    study.register(subcommands)
    solve.register(subcommands)
    export.register(subcommands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (ValueError, FileNotFoundError) as error:
        print(f"robur-opt {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

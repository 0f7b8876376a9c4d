"""Command line: ``rabbit-pin SUBCOMMAND ...``. It parses, prints and exits; the decisions live
in the package (defaults in the dataclasses, solver choices in the solver registry, output
rules in :mod:`rabbit_pin.outputs`).

``main(argv) -> int`` is what tests call; ``run()`` is the console-script entry point.
:mod:`.parser` holds the argument parser, :mod:`.commands` the subcommands.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from ..errors import RabbitPinError
from .commands import COMMANDS, EXIT_FAILED
from .parser import ArgumentError, get_argument_parser

#: Exit code of bad input (a refused argument, an unusable file).
EXIT_BAD_INPUT = 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = get_argument_parser().parse_args(argv)
    except ArgumentError as exc:
        command = next((a for a in argv if a in COMMANDS), None)
        print(f"rabbit-pin{' ' + command if command else ''}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return COMMANDS[args.command](args)
    except (RabbitPinError, OSError) as exc:  # OSError: a write failed (a full disk)
        print(f"rabbit-pin {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"rabbit-pin {args.command}: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    sys.exit(main())


__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "get_argument_parser", "main", "run"]

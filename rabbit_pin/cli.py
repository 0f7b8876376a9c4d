"""Command line: ``rabbit-pin SUBCOMMAND ...``.

``main(argv) -> int`` is what tests call; ``run()`` is the console-script entry point.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .errors import RabbitPinError


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rabbit-pin",
        description="Optimal stair-climbing gaits for planar under-actuated bipeds (RABBIT).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    info = sub.add_parser("info", help="load a biped URDF and print its model summary")
    info.add_argument("--urdf", default=None, help="URDF path (default: the built-in RABBIT)")
    return parser


def _info(args: argparse.Namespace) -> int:
    from .robot import load_rabbit

    print(load_rabbit(args.urdf).summary())
    return 0


COMMANDS = {"info": _info}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    args = get_argument_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except RabbitPinError as exc:
        print(f"rabbit-pin {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"rabbit-pin {args.command}: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    sys.exit(main())

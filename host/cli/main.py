"""The ``legswing`` command line: a thin layer over importable functions.

Each feature module defines ``register(subparsers)``, adding its
subcommands with a ``func`` default that takes the parsed arguments and
returns an exit code. A user error raised as :class:`UserError` is printed
as one line, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from legswing import __version__
from legswing.host.errors import UserError

__all__ = ["UserError", "build_parser", "main"]

# Modules that register subcommands, in help order.
_COMMANDS: tuple[str, ...] = (
    "legswing.host.cli.twin",
    "legswing.host.cli.replay",
    "legswing.host.cli.sim",
    "legswing.host.cli.log",
    "legswing.host.cli.params",
    "legswing.host.cli.analysis",
    "legswing.host.cli.check",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="legswing",
        description="Event-based, intermittent, discrete adaptive control of an artificial leg.",
    )
    parser.add_argument("--version", action="version", version=f"legswing {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in _COMMANDS:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UserError as exc:
        print(f"legswing {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"legswing {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

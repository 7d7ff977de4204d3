"""The ``legswing`` command line: a thin layer over importable functions.

Each feature module defines ``register(subparsers)``, adding its
subcommands with a ``func`` default that takes the parsed arguments and
returns an exit code.

The one error layer: whatever a command raises reaches the user as one line,
``legswing COMMAND: <message>``, never as a traceback:

- :class:`UserError` (a mistake in the input, the message names the fix): exit 2;
- ``OSError`` (a file that cannot be read or written): the file, the reason and
  the usual fix, exit 2; a ``UnicodeDecodeError`` (a binary file where text was
  expected) likewise;
- Ctrl-C (SIGINT): "interrupted", exit 130 (commands that own a run close it
  first: the logger, the twin);
- anything else is a bug: one line naming it, exit 1; ``LEGSWING_DEBUG=1``
  shows the traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from legswing.host.errors import UserError
from legswing.host.run.folder import RunFolderError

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
    "legswing.host.cli.fit",
    "legswing.host.cli.identify",
    "legswing.host.cli.compare",
    "legswing.host.cli.tune",
)
# The subcommands each of them registers (tests/test_errors.py checks this
# against the modules): main() imports only the module of the command given,
# so `legswing log`, which the twin starts and waits for, does not import
# the twin and numpy to build its parser (0.12 s of CPU).
_OWNERS: dict[str, str] = {
    "twin": "legswing.host.cli.twin",
    "replay": "legswing.host.cli.replay",
    "sim": "legswing.host.cli.sim",
    "log": "legswing.host.cli.log",
    "decode": "legswing.host.cli.log",
    "params": "legswing.host.cli.params",
    "config": "legswing.host.cli.params",
    "start": "legswing.host.cli.params",
    "stop": "legswing.host.cli.params",
    "estop": "legswing.host.cli.params",
    "clear": "legswing.host.cli.params",
    "plot": "legswing.host.cli.analysis",
    "verify": "legswing.host.cli.analysis",
    "check": "legswing.host.cli.check",
    "fit": "legswing.host.cli.fit",
    "identify": "legswing.host.cli.identify",
    "compare": "legswing.host.cli.compare",
    "tune": "legswing.host.cli.tune",
}


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str = "show the version and exit") -> None:
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        import legswing

        print(f"legswing {legswing.__version__}")  # stdout, as argparse's own version action
        parser.exit()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line; ``only``: just that subcommand's module (see _OWNERS)."""
    parser = argparse.ArgumentParser(
        prog="legswing",
        description="Event-based, intermittent, discrete adaptive control of an artificial leg.",
    )
    parser.add_argument("--version", action=_Version)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in (_OWNERS[only],) if only in _OWNERS else _COMMANDS:
        importlib.import_module(name).register(subparsers)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option, if that is all."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word
        if word in ("-h", "--help", "--version"):
            return None  # the top level's own: help lists every command
    return None


_OS_FIXES = {
    errno.ENOENT: "a folder on the path does not exist: check the path",
    errno.EACCES: "choose a place you may write to, or check its permissions",
    errno.EPERM: "choose a place you may write to, or check its permissions",
    errno.EROFS: "the file system is read-only: choose another place",
    errno.EISDIR: "that is a folder: give a file name",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EEXIST: "it exists already and is never overwritten: choose a new name",
    errno.ENOSPC: "the disk is full: free space or choose another disk",
}


def describe_os_error(exc: OSError) -> str:
    """``PATH: reason (fix)`` for an OSError."""
    where = exc.filename if exc.filename is not None else ""
    reason = exc.strerror or str(exc)
    fix = _OS_FIXES.get(exc.errno or -1)
    return f"{where}: {reason}" + (f" ({fix})" if fix else "") if where else reason


def _say(command: str, text: str) -> None:
    print(f"legswing {command}: {text}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser(_command_of(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    command = args.command + (f" {args.action}" if getattr(args, "action", None) else "")
    try:
        return int(args.func(args))
    except (UserError, RunFolderError) as exc:
        _say(args.command, str(exc))
        return 2
    except KeyboardInterrupt:
        _say(args.command, "interrupted")
        return 130
    except OSError as exc:
        _say(command, describe_os_error(exc))
        return 2
    except UnicodeDecodeError as exc:
        _say(command, f"not a text file ({exc.reason} at byte {exc.start}); "
             "expected UTF-8 text such as CSV or JSON")
        return 2
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("LEGSWING_DEBUG"):
            traceback.print_exc()
        _say(command, f"internal error: {type(exc).__name__}: {exc} "
             "(LEGSWING_DEBUG=1 shows the traceback; please report it)")
        return 1


if __name__ == "__main__":
    sys.exit(main())

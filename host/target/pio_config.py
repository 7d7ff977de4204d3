"""Read build flags from ``platformio.ini``: the one source of truth.

setup.py (the Python binding), the Cortex-M7 cross-build and the tests all
take the core's compile flags from here, so no build can drift from what the
Teensy is flashed with. Understands PlatformIO's ``${section.option}``
references, which :mod:`configparser`'s own interpolation does not.
"""

from __future__ import annotations

import configparser
import re
import shlex
from pathlib import Path

_REFERENCE = re.compile(r"\$\{([A-Za-z0-9_:\-]+)\.([A-Za-z0-9_\-]+)\}")
_MAX_DEPTH = 16


class PioConfigError(RuntimeError):
    """platformio.ini is missing a section or option the build needs."""


def _read(path: Path) -> configparser.RawConfigParser:
    parser = configparser.RawConfigParser(inline_comment_prefixes=(";",))
    if not parser.read(path):
        raise PioConfigError(f"cannot read {path}")
    return parser


def resolve(path: Path, section: str, option: str) -> str:
    """Value of ``option`` in ``section`` with every ``${a.b}`` expanded."""
    parser = _read(path)

    def lookup(sec: str, opt: str, depth: int) -> str:
        if depth > _MAX_DEPTH:
            raise PioConfigError(f"{path}: reference loop at ${{{sec}.{opt}}}")
        if not parser.has_option(sec, opt):
            raise PioConfigError(f"{path}: no option '{opt}' in section [{sec}]")
        raw = parser.get(sec, opt)
        return _REFERENCE.sub(lambda m: lookup(m.group(1), m.group(2), depth + 1), raw)

    return " ".join(lookup(section, option, 0).split())


def flags(path: Path, section: str, option: str = "build_flags") -> list[str]:
    """The option as a list of compiler arguments."""
    return shlex.split(resolve(path, section, option))

"""Where the source checkout is.

The Cortex-M7 and Teensy builds need ``firmware/`` and ``platformio.ini``,
which a wheel does not ship. An editable install (``pip install -e .``) runs
from the checkout itself; ``LEGSWING_SOURCE`` points an installed package at
one elsewhere.
"""

from __future__ import annotations

import os
from pathlib import Path

# host/target/source.py: the checkout is the folder above host/.
_HERE_ROOT = Path(__file__).resolve().parents[2]


def source_root() -> Path:
    """The checkout that holds firmware/ and platformio.ini (it may not exist)."""
    configured = os.environ.get("LEGSWING_SOURCE")
    return Path(configured).expanduser().resolve() if configured else _HERE_ROOT


def has_source(root: Path | None = None) -> bool:
    root = source_root() if root is None else root
    return (root / "platformio.ini").is_file() and (root / "firmware").is_dir()


def missing_source_message(what: str) -> str:
    """One line: what needs the checkout, and how to get one."""
    return (
        f"{what} needs a source checkout of legswing (firmware/ and platformio.ini), "
        "which an installed wheel does not include: clone the repository and run "
        "'pip install -e .' there, or set LEGSWING_SOURCE to the checkout's folder"
    )

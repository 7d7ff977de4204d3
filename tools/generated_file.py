"""Write a generated file, or with ``--check`` say whether it is up to date (exit 1 if not).

The generators of examples/ share this command line (tools/gen_rig_params.py,
tools/gen_swing_example.py); tools/gen_protocol.py checks several files at once.
"""

from __future__ import annotations

from pathlib import Path


def write_or_check(path: Path, text: str, argv: list[str], tool: str) -> int:
    """``text`` into ``path``; with ``--check`` in ``argv`` only compare: 0 same, 1 stale."""
    if "--check" in argv:
        same = path.exists() and path.read_text() == text
        print(f"{path}: {'up to date' if same else f'differs: run {tool}'}")
        return 0 if same else 1
    path.write_text(text)
    print(f"wrote {path}")
    return 0

"""examples/swing.csv is what its README says: today's twin trial, replayed to the same end."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import load_tool

ROOT = Path(__file__).resolve().parent.parent


def test_swing_csv_is_what_todays_twin_records() -> None:
    module = load_tool("gen_swing_example")
    assert (ROOT / "examples" / "swing.csv").read_text() == module.twin_stream(), \
        "examples/swing.csv is stale: run `python tools/gen_swing_example.py`"

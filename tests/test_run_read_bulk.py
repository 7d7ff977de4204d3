"""The run reader's bulk path gives exactly the row parser's values."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

import legswing.host.run.read as R
from legswing.host.run.columns import COLUMNS
from legswing.host.run.folder import CSV_NAME, SIDECAR_NAME


def _key(v: object) -> object:
    return ("f", struct.pack("<d", v)) if isinstance(v, float) else (type(v).__name__, v)


def _both(path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[object, object]:
    def outcome() -> object:
        try:
            run = R.read_run(path)
        except R.RunFolderError as exc:
            return str(exc)
        return {k: [_key(v) for v in col] for k, col in run.columns.items()}

    bulk = outcome()
    monkeypatch.setattr(R, "_parse_bulk", lambda *a: None)
    return bulk, outcome()


def _folder(tmp_path: Path, body: str) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / SIDECAR_NAME).write_text(json.dumps({"format": 1}))
    (run / CSV_NAME).write_text(body)
    return run


NAMES = [name for name, _ in COLUMNS][:8]
HEADER = ",".join(NAMES) + "\n"


@pytest.mark.parametrize("rows", [
    "1,2,3,4,5,6,7,8\n",
    ",,,,,,,\n",
    "0.5,-0.0,nan,inf,-inf,1e-300,5e-324,12\n",
    "1,2,3,4,5,6,7,8\n1,2,3\n",  # short row: the row parser's message
    "1, 2,3,4,5,6,7,8\n",  # a space: the row parser decides
    "1,2,3,4,5,6,7,x\n",
    "1,2,3,4,5,6,7,8\n1,2,3,4,5,6,7,8",  # cut last line
])
def test_bulk_equals_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, rows: str) -> None:
    bulk, by_rows = _both(_folder(tmp_path, HEADER + rows), monkeypatch)
    assert bulk == by_rows

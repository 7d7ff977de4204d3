"""Run folders, the continuously flushed CSV and the atomic sidecar."""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path

import pytest

from legswing.host.run.columns import COLUMNS, NAMES
from legswing.host.run.folder import (
    CSV_NAME,
    SIDECAR_NAME,
    RunFolderError,
    create_run_dir,
    read_sidecar,
    write_json_atomic,
)
from legswing.host.run.read import read_run
from legswing.host.run.tickcsv import TickCsv


def test_run_dirs_never_reuse_a_name(tmp_path: Path) -> None:
    t = 1_700_000_000.0  # one fixed second: every call collides on the stamp
    a = create_run_dir(tmp_path, now=t)
    (a / "keep.txt").write_text("earlier run")
    b = create_run_dir(tmp_path, now=t)
    c = create_run_dir(tmp_path, now=t)
    assert len({a, b, c}) == 3
    assert [p.name.rsplit("-", 1)[1] for p in (a, b, c)] == ["1", "2", "3"]
    assert (a / "keep.txt").read_text() == "earlier run"  # untouched


def test_run_dir_refuses_a_file_as_parent(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(RunFolderError, match="file"):
        create_run_dir(f)


def test_csv_file_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / CSV_NAME
    path.write_text("old\n")
    with pytest.raises(FileExistsError):
        TickCsv(path, NAMES)
    assert path.read_text() == "old\n"


def test_json_is_replaced_atomically(tmp_path: Path) -> None:
    path = tmp_path / SIDECAR_NAME
    write_json_atomic(path, {"n": 1})
    write_json_atomic(path, {"n": 2, "x": math.nan})
    assert json.loads(path.read_text())["n"] == 2
    assert not list(tmp_path.glob("*.tmp"))  # the temp file was renamed, not left


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_csv_round_trips_every_float_bit_and_flushes_on_time(tmp_path: Path) -> None:
    run = create_run_dir(tmp_path)
    write_json_atomic(run / SIDECAR_NAME, {"params": {}})
    csv = TickCsv(run / CSV_NAME, NAMES, flush_s=0.25, now=0.0)
    values = [0.1, -0.0, 5e-324, 1e300, math.inf, -math.inf, 1 / 3, -2.5e-17]
    kinds = dict(COLUMNS)
    for k, v in enumerate(values):
        row = [None] * len(NAMES)
        row[NAMES.index("t_us")] = k
        row[NAMES.index("theta")] = v
        row[NAMES.index("seq")] = 4294967295  # u32 max survives as an int
        csv.write_rows([row])
    csv.service(0.1)  # before flush_s: still buffered in this process
    assert (run / CSV_NAME).read_text().count("\n") == 1  # header only
    csv.service(0.3)  # flush_s reached: in the kernel, safe from kill -9
    assert (run / CSV_NAME).read_text().count("\n") == 1 + len(values)
    csv.close()
    back = read_run(run)
    assert [_bits(float(x)) for x in back.columns["theta"]] == [_bits(v) for v in values]
    assert back.columns["seq"] == [4294967295] * len(values)
    assert back.columns["omega"] == [None] * len(values)  # empty cell = not reported
    assert kinds["theta"] == "f" and kinds["seq"] == "i"


def test_reader_drops_a_line_cut_by_a_kill(tmp_path: Path) -> None:
    run = create_run_dir(tmp_path)
    write_json_atomic(run / SIDECAR_NAME, {})
    csv = TickCsv(run / CSV_NAME, NAMES)
    for k in range(3):
        row = [None] * len(NAMES)
        row[NAMES.index("t_us")] = k
        csv.write_rows([row])
    csv.close()
    with open(run / CSV_NAME, "ab") as f:  # what a write cut mid-line leaves
        f.write(b",,,17,0.12")
    assert read_run(run).columns["t_us"] == [0, 1, 2]


def test_reader_names_a_bad_line(tmp_path: Path) -> None:
    run = create_run_dir(tmp_path)
    write_json_atomic(run / SIDECAR_NAME, {})
    (run / CSV_NAME).write_text("t_us,theta\n1,0.5\n2,abc\n")
    with pytest.raises(RunFolderError, match="line 3"):
        read_run(run)
    with pytest.raises(RunFolderError, match="not a run folder"):
        read_sidecar(tmp_path)
    os.remove(run / SIDECAR_NAME)
    with pytest.raises(RunFolderError, match="no run.json"):
        read_run(run)

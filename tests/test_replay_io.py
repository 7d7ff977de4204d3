"""Bulk, chunked replay I/O against the row-by-row definition of the format."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from legswing.host.analysis.replay import (
    ReplayInputError,
    read_stream,
    read_stream_rows,
    replay_file,
    run,
    summarise,
    write_outputs,
    write_outputs_rows,
    write_stream,
)
from legswing.host.analysis.stream_io import format_rows
from legswing.sim.reference.params import Params
from legswing.sim.synthetic import swinging_stream

GOLDEN = Path(__file__).parent / "golden"


def test_bulk_float_text_is_repr() -> None:
    rng = np.random.default_rng(2)
    x = np.concatenate([
        np.frombuffer(rng.bytes(8 * 100_000), dtype=np.float64),  # every bit pattern
        rng.standard_normal(100_000) * 10.0 ** rng.integers(-20, 20, 100_000),
        np.array([0.0, -0.0, 1e16, 1e15, 1e-5, 1e-4, 5e-324, math.inf, -math.inf, math.nan, 0.1]),
    ])
    lines = format_rows([x]).decode().splitlines()
    assert lines == [repr(v) for v in x.tolist()]


def test_bulk_writer_is_byte_identical(tmp_path: Path) -> None:
    stream = read_stream_rows(GOLDEN / "swing_1mo.input.csv")
    outputs = run("native", Params(), stream)
    write_outputs(tmp_path / "bulk.csv", outputs)
    write_outputs_rows(tmp_path / "rows.csv", outputs)
    assert (tmp_path / "bulk.csv").read_bytes() == (tmp_path / "rows.csv").read_bytes()


def test_bulk_reader_equals_row_reader(tmp_path: Path) -> None:
    stream = swinging_stream(5000, seed=4, amplitude=1.0, period_s=1.5, noise=0.003)
    path = tmp_path / "s.csv"
    write_stream(path, stream)
    bulk, rows = read_stream(path), read_stream_rows(path)
    for name in ("t_us", "theta", "omega", "fresh"):
        a, b = getattr(bulk, name), getattr(rows, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name


@pytest.mark.parametrize("body", [
    "t_us,theta,omega\n1,0.5,1.0\n\n2,0.25,-1.0\n",  # blank line: skipped by both
    "omega,t_us,theta,fresh\n1.0,5,0.1,0\n2.0,6,0.2,1\n",  # any column order
    "t_us,theta,omega\n1,\"0.5\",1.0\n",  # quoted field
    "t_us,theta,omega\n1,1_0.5,1.0\n",  # Python's float accepts underscores
    "t_us,theta,omega\n1,0.5,1.0\n   \n",  # whitespace-only line
    "t_us,theta,omega\n1.0,0.5,1.0\n",  # float where the integer belongs
    "t_us,theta,omega\n-1,0.5,1.0\n",
    "t_us,theta,omega\n99999999999999999999,0.5,1.0\n",
    "t_us,theta,omega,fresh\n1,0.5,1.0,2\n",
    "t_us,theta,omega\n1,0.5\n",
    "t_us,theta,omega\n1,0.5,1.0,7\n",
    "t_us,theta\n1,0.5\n",
    "t_us,theta,omega\n1,abc,1.0\n",
    "t_us,theta,omega\n4294967297,nan,inf\n",
    "t_us,theta,omega\n1,+1.5, 2.0\n",  # '+' and spaces: Python's float takes both
    "t_us,theta,omega\n1,1e400,1e-400\n2,5e-324,-0\n",  # overflow, underflow, subnormal
    "t_us,theta,omega\r\n1,0.5,1.0\r\n2,0.25,-1.0\r\n",  # CRLF
    "t_us,theta,omega\n1,0.5,1.0",  # no final newline
    "t_us,theta,omega,fresh\n1,-nan,inf,1\n",
    "t_us,thêta,omega\n1,0.5,1.0\n",  # not ASCII
    "",
])
def test_odd_files_read_exactly_as_row_by_row(tmp_path: Path, body: str) -> None:
    path = tmp_path / "odd.csv"
    path.write_bytes(body.encode())

    def outcome(reader):  # type: ignore[no-untyped-def]
        try:
            s = reader(path)
        except ReplayInputError as exc:
            return str(exc)
        return tuple(getattr(s, n).tobytes() for n in ("t_us", "theta", "omega", "fresh"))

    assert outcome(read_stream) == outcome(read_stream_rows)


def test_chunked_replay_equals_one_pass(tmp_path: Path) -> None:
    stream = swinging_stream(12_345, seed=6, amplitude=1.0, period_s=1.5, noise=0.003)
    src = tmp_path / "in.csv"
    write_stream(src, stream)
    summary = replay_file(src, tmp_path / "chunked.csv", chunk_bytes=4000)
    outputs = run("native", Params(), read_stream_rows(src))
    write_outputs_rows(tmp_path / "whole.csv", outputs)
    assert (tmp_path / "chunked.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert repr(summary) == repr(summarise(Params(), outputs))  # repr: NaN-safe
    assert not (tmp_path / "chunked.csv.partial").exists()


def test_bad_row_late_in_the_stream_leaves_no_output(tmp_path: Path) -> None:
    stream = swinging_stream(3000, seed=1, amplitude=1.0, period_s=1.5, noise=0.0)
    src = tmp_path / "in.csv"
    write_stream(src, stream)
    with src.open("a") as f:
        f.write("5,0.1,oops,1\n")
    with pytest.raises(ReplayInputError, match="line 3002 omega: 'oops' is not a number"):
        replay_file(src, tmp_path / "out.csv", chunk_bytes=2000)
    assert not (tmp_path / "out.csv").exists() and not (tmp_path / "out.csv.partial").exists()

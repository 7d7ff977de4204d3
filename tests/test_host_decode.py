"""Decoding telemetry into tick rows, online and from a raw capture."""

from __future__ import annotations

import random
import struct
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from legswing.host.record.decode import decode_raw
from legswing.host.record.recorder import Recorder
from legswing.host.run.columns import INDEX, NAMES
from legswing.host.run.folder import create_run_dir
from legswing.host.run.read import read_run
from legswing.host.run.rows import telemetry_rows
from legswing.host.wire import codec as P
from tests.host_device import capture, corrupt, record


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_rows_carry_every_tick_input_and_decision_exactly() -> None:
    ticks = [P.TickRecord(t_us=1000 * k + 7, theta=0.1 * k - 0.2, omega=-1.5 + k, fresh=k % 2,
                          hw_faults=32 * (k == 3)) for k in range(5)]
    d = P.Decision(tick=2, event=-1, event_lag=0.0004, z=3.125, acted=1, adapted=2,
                   pred_error=-0.01, u_cmd=2.5, u_applied=2.0, a=[1.0, 0.95, 0.9],
                   b=[0.15, 0.14, -0.14], c=[0.0, 0.1, 0.2])
    cmd = P.AppliedCommand(tick=1, op=int(P.Op.SET_PARAM), param_id=13, value=0.2, status=0)
    msg = P.Telemetry(ticks=ticks, cmds=[cmd], decisions=[d], theta_f=0.25, omega_f=2.5,
                      a=[1.0, 0.95, 0.9], b=[0.15, 0.14, -0.14], c=[0.0, 0.1, 0.2], mode=1,
                      errors=0, overruns=3, seq=41)
    rows = telemetry_rows(msg, 1.5)
    assert len(rows) == P.TICKS_PER_FRAME
    for k, row in enumerate(rows):
        assert row[INDEX["seq"]] == 41 and row[INDEX["tick"]] == k
        assert row[INDEX["t_us"]] == ticks[k].t_us
        assert _bits(row[INDEX["theta"]]) == _bits(ticks[k].theta)  # type: ignore[arg-type]
        assert row[INDEX["fresh"]] == ticks[k].fresh
        assert row[INDEX["hw_faults"]] == ticks[k].hw_faults
        # the decision list names every non-zero tick, so zeros are known
        assert row[INDEX["event"]] == (-1 if k == 2 else 0)
    assert rows[1][INDEX["op"]] == P.Op.SET_PARAM and rows[1][INDEX["op_value"]] == 0.2
    assert rows[0][INDEX["op"]] is None
    assert rows[2][INDEX["z"]] == 3.125 and rows[2][INDEX["b3"]] == -0.14
    assert rows[2][INDEX["adapted"]] == 2
    assert rows[3][INDEX["z"]] is None and rows[3][INDEX["a1"]] is None  # not reported
    assert rows[4][INDEX["theta_f"]] == 0.25 and rows[4][INDEX["mode"]] == 1  # snapshot
    assert rows[4][INDEX["overruns"]] == 3


def test_raw_capture_decodes_to_the_same_rows_as_live(tmp_path: Path) -> None:
    stream, frames = capture(60)
    live = record(stream, tmp_path / "live")
    raw = tmp_path / "raw.bin"
    # in arbitrary chunks, as the port delivered them
    raw.write_bytes(stream)
    summary = decode_raw(raw, tmp_path / "dec")
    assert summary.frames >= len(frames) and summary.bad_frames == 0
    a, b = read_run(live), read_run(summary.run)
    assert a.rows == b.rows == 5 * len(frames)
    assert a.columns == b.columns
    assert b.sidecar["params"]["lambda_a"] == 0.25  # from the ParamAll reply (defaults)
    assert b.sidecar["firmware"]["protocol_version"] == P.PROTOCOL_VERSION


def test_one_percent_corrupted_bytes_lose_only_damaged_frames(tmp_path: Path) -> None:
    _, frames = capture(400)
    rng = random.Random(7)
    damaged = bytearray()
    intact_seqs = []
    prev_delim_ok = True
    n_corrupted = 0
    for seq, f in enumerate(frames):
        g = corrupt(f, 0.01, rng)  # 1 % of the bytes replaced by other values
        n_corrupted += sum(x != y for x, y in zip(f, g, strict=True))
        if g == f and prev_delim_ok:
            intact_seqs.append(seq)
        prev_delim_ok = g[-1] == 0
        damaged += g
    raw = tmp_path / "raw.bin"
    raw.write_bytes(bytes(damaged))
    summary = decode_raw(raw, tmp_path)
    run = read_run(summary.run)
    got = sorted(set(run.columns["seq"]))  # type: ignore[type-var]
    # truth from the generator: exactly the untouched frames come back
    assert got == intact_seqs
    assert run.rows == 5 * len(intact_seqs)
    counters = run.sidecar["counters"]
    assert counters["bad_frames"] > 0 and counters["telemetry_frames"] == len(intact_seqs)
    # every damaged chunk between delimiters is counted once by reason
    chunks = [c for c in bytes(damaged).split(b"\x00") if c]
    whole = set(frames)
    bad_chunks = [c for c in chunks if c + b"\x00" not in whole]
    first_lost = chunks[0] + b"\x00" not in whole  # dropped silently: opened mid-stream
    assert counters["bad_frames"] == len(bad_chunks) - first_lost
    assert counters["frames"] == len(chunks) - len(bad_chunks)
    assert 0.008 < n_corrupted / len(damaged) < 0.012


def test_truncated_capture_keeps_every_whole_frame(tmp_path: Path) -> None:
    stream, frames = capture(30)
    cut = stream[: len(stream) - len(frames[-1]) // 2]  # the last frame half-written
    raw = tmp_path / "raw.bin"
    raw.write_bytes(cut)
    summary = decode_raw(raw, tmp_path)
    run = read_run(summary.run)
    assert run.rows == 5 * (len(frames) - 1)
    assert summary.bad_frames == 0  # an unfinished frame is not a damaged one


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=3000), st.integers(0, 2**32 - 1))
def test_garbage_never_crashes_the_recorder(tmp_path_factory, junk: bytes, seed: int) -> None:
    stream, _ = capture(3, seed=seed % 5)
    rng = random.Random(seed)
    cut = rng.randrange(len(stream))
    run = create_run_dir(tmp_path_factory.mktemp("g"))
    rec = Recorder(run, source="fuzz", host_clock=False)
    rec.feed(stream[:cut] + junk + stream[cut:], None)
    rec.close("fuzz")
    back = read_run(run)
    assert back.rows % 5 == 0 and set(back.columns) == set(NAMES)

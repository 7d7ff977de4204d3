"""The bulk telemetry path (host/wire/bulk.py) writes exactly what the row path wrote.

Each stream is recorded twice: by the Recorder as it is (BulkFrameDecoder,
plain frames formatted in one ``%``) and by a Recorder whose decoder is the
plain FrameDecoder (every frame a Telemetry dataclass through
``telemetry_rows`` and ``TickCsv.write_rows``). ticks.csv must be the same
bytes and every counter the same.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from cobs import cobs
from hypothesis import given, settings
from hypothesis import strategies as st

from legswing import _native  # type: ignore[attr-defined]  # compiled extension
from legswing.host.record.recorder import Recorder
from legswing.host.run.folder import CSV_NAME, SIDECAR_NAME, create_run_dir
from legswing.host.run.swings import SWINGS_NAME
from legswing.host.wire import bulk
from legswing.host.wire import codec as P
from tests.host_device import NativeDevice, capture, corrupt


def _record(tmp: Path, stream: bytes, *, row_path: bool,
            host_s: float | None) -> tuple[bytes, dict, bytes, dict]:
    """ticks.csv, the counters and status, swings.csv, the sidecar without its clocks."""
    run = create_run_dir(tmp / ("rows" if row_path else "bulk"))
    rec = Recorder(run, source="test", host_clock=host_s is not None)
    if row_path:
        rec.decoder = P.FrameDecoder()
    rng = random.Random(5)
    i = 0
    while i < len(stream):  # reads of random sizes, as a port delivers them
        n = rng.randrange(1, 3000)
        rec.feed(stream[i:i + n], host_s)
        i += n
    rec.close("test")
    counters = rec.counters()
    sidecar = json.loads((run / SIDECAR_NAME).read_text())
    for key in ("started", "started_unix", "host", "ended"):
        sidecar.pop(key)
    return ((run / CSV_NAME).read_bytes(), {**counters, "status": vars(rec.refresh_status())},
            (run / SWINGS_NAME).read_bytes(), sidecar)


def _stream(corruption: float) -> bytes:
    commands = {i: [P.SetParam(id=P.param_id("lambda_a"), value=0.2 + 0.01 * i),
                    P.GetAllParams()] for i in range(5, 400, 37)}
    stream, frames = capture(1500, device=NativeDevice(seed=3), commands=commands)
    if corruption:
        stream = corrupt(stream, corruption, random.Random(9))
    return stream


@pytest.mark.parametrize("corruption", [0.0, 0.002])
@pytest.mark.parametrize("host_s", [None, 0.125, 1e-7])
def test_bulk_path_writes_the_row_paths_bytes(tmp_path: Path, corruption: float,
                                              host_s: float | None) -> None:
    stream = _stream(corruption)
    bulk_csv, bulk_counters, bulk_swings, bulk_sidecar = _record(tmp_path, stream, row_path=False,
                                                                 host_s=host_s)
    rows_csv, rows_counters, rows_swings, rows_sidecar = _record(tmp_path, stream, row_path=True,
                                                                 host_s=host_s)
    assert bulk_csv == rows_csv
    assert bulk_counters == rows_counters
    assert bulk_swings == rows_swings and bulk_swings.count(b"\n") > 10
    assert bulk_sidecar == rows_sidecar and bulk_sidecar["param_snapshots"]
    assert bulk_counters["telemetry_frames"] > 500


def test_most_frames_take_the_fast_path_and_the_rest_do_not() -> None:
    stream = _stream(0.0)
    got = bulk.BulkFrameDecoder().feed(stream)
    plain = [m for m in got if isinstance(m, bulk.PlainTelemetry)]
    full = [m for m in got if isinstance(m, P.Telemetry)]
    assert len(plain) > 0.9 * (len(plain) + len(full))
    assert full and all(m.cmds or m.decisions for m in full)
    assert not any(isinstance(m, P.Telemetry) for m in got if isinstance(m, bulk.PlainTelemetry))


def test_a_frame_with_a_bad_crc_is_counted_as_before() -> None:
    stream, frames = capture(20, device=NativeDevice(seed=4))
    good = frames[10]
    raw = bytearray(P.cobs_decode(good[:-1]))
    raw[20] ^= 0x01  # a theta bit: CRC now wrong, COBS still valid
    bad = P.cobs_encode(bytes(raw)) + b"\x00"
    for dec in (bulk.BulkFrameDecoder(), P.FrameDecoder()):
        msgs = dec.feed(b"\x00" + b"".join(frames[:10]) + bad + b"".join(frames[11:]))
        assert dec.stats.crc_errors == 1
        assert len(msgs) == 19


@settings(max_examples=400, deadline=None)
@given(st.binary(min_size=1, max_size=600).map(lambda b: b.replace(b"\x00", b"\x01")))
def test_the_cobs_package_decodes_as_the_hand_written_decoder(data: bytes) -> None:
    """Every zero-free input: the same bytes, or both refuse it."""
    try:
        want: bytes | None = P.cobs_decode(data)
    except P.CobsError:
        want = None
    try:
        got: bytes | None = cobs.decode(data)
    except cobs.DecodeError:
        got = None
    assert got == want


@given(st.binary(max_size=600))
def test_cobs_package_round_trips_the_encoder(data: bytes) -> None:
    assert cobs.decode(P.cobs_encode(data)) == data


_FRAMES = capture(300, device=NativeDevice(seed=6),
                  commands={i: [P.SetParam(id=P.param_id("lambda_a"), value=0.3)]
                            for i in range(3, 300, 41)})[1]


def _python_plain(chunk: bytes) -> bytes | None:
    """What the Python side would take as a plain frame: the cobs package, then bulk._plain."""
    try:
        raw = cobs.decode(chunk)
    except cobs.DecodeError:
        return None
    return raw if bulk._plain(raw) else None


@settings(max_examples=400, deadline=None)
@given(st.integers(0, len(_FRAMES) - 1), st.lists(st.tuples(st.integers(0, 400), st.integers(1, 255)),
                                                   max_size=3),
       st.sampled_from(["keep", "cut", "extend"]))
def test_the_native_plain_test_keeps_exactly_what_the_python_one_keeps(
        k: int, flips: list[tuple[int, int]], shape: str) -> None:
    """Real frames (plain, with commands, with decisions), damaged or not: the
    native test (the firmware's COBS and CRC) returns the same bytes as the
    cobs package and bulk._plain, or None where they refuse."""
    chunk = bytearray(_FRAMES[k][:-1])
    for at, delta in flips:
        if at < len(chunk):
            chunk[at] = (chunk[at] + delta) & 0xFF or 1  # stays zero-free, as a split chunk is
    if shape == "cut":
        del chunk[len(chunk) // 2:]
    elif shape == "extend":
        chunk += b"\x07\x01\x02"
    data = bytes(chunk)
    [got] = _native.proto_plain_frames([data], bulk.PLAIN_SIZE, P.PROTOCOL_VERSION,
                                       P.Telemetry.TYPE, bulk._N_CMDS_AT)
    assert got == _python_plain(data)


def test_most_real_frames_are_plain_for_the_native_test_too() -> None:
    chunks = [f[:-1] for f in _FRAMES]
    got = _native.proto_plain_frames(chunks, bulk.PLAIN_SIZE, P.PROTOCOL_VERSION,
                                     P.Telemetry.TYPE, bulk._N_CMDS_AT)
    assert got == [_python_plain(c) for c in chunks]
    assert 0.8 * len(chunks) < sum(g is not None for g in got) < len(chunks)

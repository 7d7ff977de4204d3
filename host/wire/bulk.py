"""The common telemetry frame, decoded and turned into CSV text in bulk.

Nearly every frame of the 200 Hz stream is *plain*: a Telemetry frame with
no command entries and no decisions (those come a few times a second, at
events and commands). Its payload then has one fixed layout, so a batch of
them is one NumPy structured array (:data:`PLAIN_DTYPE`) and its CSV text
two calls of ``legswing._native.format_rows`` (floats exactly as ``repr``).
:class:`BulkFrameDecoder` returns such a frame as a :class:`PlainTelemetry`
(its bytes, no dataclasses); every other frame, and every frame that is not
plainly good, goes through :class:`FrameDecoder`'s own path, so errors are
counted by the same rules.

The text is exactly :func:`legswing.host.run.rows.telemetry_rows` written by
:class:`legswing.host.run.tickcsv.TickCsv`: tests/test_bulk_telemetry.py
compares the two byte for byte. A plain frame has nothing for
:func:`legswing.host.record.checks.invalid_reason` to check (the checks
look at command entries and decisions only), so skipping them for it is
exact.
"""

from __future__ import annotations

import binascii
import re
import struct

import numpy as np
from cobs import cobs as _cobs

from legswing import _native  # type: ignore[attr-defined]  # compiled extension
from legswing.host.run.columns import NAMES
from legswing.host.wire.codec import (
    CRC_SIZE,
    HEADER_SIZE,
    PROTOCOL_VERSION,
    STREAM_OF_TYPE,
    TICKS_PER_FRAME,
    FrameDecoder,
    Message,
    Telemetry,
    cobs_decode,
    decode_raw_frame,
)

_TICK = "IddBI"  # t_us, theta, omega, fresh, hw_faults: the CSV's own order
_SNAPSHOT = "dd3d3d3dddBIBdIIIIIIIIII"
# header | 5 ticks | n_cmds = 0 | n_decisions = 0 | snapshot | crc
_PLAIN = struct.Struct("<BBII" + _TICK * TICKS_PER_FRAME + "BB" + _SNAPSHOT + "H")
PLAIN_SIZE = _PLAIN.size
_N_CMDS_AT = HEADER_SIZE + struct.calcsize("<" + _TICK * TICKS_PER_FRAME)
_TELEMETRY_TYPE = Telemetry.TYPE
_TELEMETRY_STREAM = STREAM_OF_TYPE[Telemetry.TYPE]

_TICK_FIELDS = ("t_us", "theta", "omega", "fresh", "hw_faults")
_TICK_DTYPE = np.dtype(list(zip(_TICK_FIELDS, ("<u4", "<f8", "<f8", "u1", "<u4"), strict=True)))
_U4 = ("motor_cmds", "loop_max_us", "loop_max_total_us", "overruns", "imu_samples",
       "imu_errors", "rx_frames", "rx_errors", "tx_dropped", "rx_dropped")
# The same layout as _PLAIN, packed, for many frames at once.
PLAIN_DTYPE = np.dtype(
    [("version", "u1"), ("type", "u1"), ("seq", "<u4"), ("t_us", "<u4"),
     ("ticks", _TICK_DTYPE, (TICKS_PER_FRAME,)), ("n_cmds", "u1"), ("n_decisions", "u1"),
     ("theta_f", "<f8"), ("omega_f", "<f8"), ("a", "<f8", (3,)), ("b", "<f8", (3,)),
     ("c", "<f8", (3,)), ("u_cmd", "<f8"), ("u_applied", "<f8"), ("mode", "u1"),
     ("errors", "<u4"), ("app_flags", "u1"), ("motor_torque", "<f8")]
    + [(name, "<u4") for name in _U4] + [("crc", "<u2")])
assert PLAIN_DTYPE.itemsize == PLAIN_SIZE

# ticks.csv columns as the bulk path fills them: cells 1..7 of every row
# (seq, tick and the tick record) and cells 18..40 of a frame's last row
# (the snapshot); 8..17 are fixed for a plain frame (no op, no decision).
_ROW_FIRST = NAMES.index("seq")
_ROW_LAST = NAMES.index("hw_faults")
_SNAP_FIRST = NAMES.index("u_cmd")
_FIXED = {"event": "0", "acted": "0", "adapted": "0"}
_GAP = "".join("," + _FIXED.get(name, "") for name in NAMES[_ROW_LAST + 1:_SNAP_FIRST])
_TAIL = _GAP + "," * (len(NAMES) - _SNAP_FIRST)  # rest of a row without the snapshot
_ESTIMATE = re.compile(r"([abc])([123])")


def _snapshot_field(name: str) -> tuple[str, int | None]:
    est = _ESTIMATE.fullmatch(name)
    return (est.group(1), int(est.group(2)) - 1) if est else (name, None)


_SNAPSHOT_FIELDS = [_snapshot_field(name) for name in NAMES[_SNAP_FIRST:]]


def _snapshot_columns(frames: np.ndarray) -> list[np.ndarray]:
    # strided views: format_rows reads the record fields in place
    return [frames[name] if k is None else frames[name][:, k] for name, k in _SNAPSHOT_FIELDS]


class PlainTelemetry:
    """A good Telemetry frame without command entries or decisions: its bytes."""

    __slots__ = ("raw", "seq")
    TYPE = _TELEMETRY_TYPE

    def __init__(self, raw: bytes, seq: int) -> None:
        self.raw = raw
        self.seq = seq

    def fields(self) -> np.void:
        """The decoded frame: a record of :data:`PLAIN_DTYPE`."""
        rec: np.void = np.frombuffer(self.raw, dtype=PLAIN_DTYPE)[0]
        return rec


_TICK_INDEX = np.tile(np.arange(TICKS_PER_FRAME, dtype=np.uint8), 1024)


def _tick_index(n: int) -> np.ndarray:
    """0, 1, .., 4 repeated for n frames."""
    if n * TICKS_PER_FRAME <= len(_TICK_INDEX):
        return _TICK_INDEX[:n * TICKS_PER_FRAME]
    return np.tile(np.arange(TICKS_PER_FRAME, dtype=np.uint8), n)


def csv_text(frames: list[PlainTelemetry], host_s: float | None) -> bytes:
    """The frames' ticks.csv rows, five per frame, byte for byte as the row path writes them.

    Numbers are formatted by ``legswing._native.format_rows`` (floats exactly
    as ``repr``); the fixed cells are put around them here.
    """
    n = len(frames)
    if n == 0:
        return b""
    arr = np.frombuffer(b"".join([f.raw for f in frames]), dtype=PLAIN_DTYPE)
    ticks = arr["ticks"]
    row_cols = [np.repeat(arr["seq"], TICKS_PER_FRAME), _tick_index(n)]
    row_cols += [np.ascontiguousarray(ticks[name]).ravel() for name in _TICK_FIELDS]
    if host_s is not None:
        row_cols.insert(0, np.full(n * TICKS_PER_FRAME, float(host_s)))
        start = b""
    else:
        start = b","  # the empty host_s cell
    rows = _native.format_rows(row_cols).split(b"\n")
    snaps = _native.format_rows(_snapshot_columns(arr)).split(b"\n")
    per = 2 * TICKS_PER_FRAME + 1  # pieces per frame: rows, joints, the snapshot
    pieces: list[bytes] = [b""] * (per * n)
    joint = (_TAIL + "\n").encode() + start
    for k in range(TICKS_PER_FRAME):
        pieces[2 * k::per] = rows[k:TICKS_PER_FRAME * n:TICKS_PER_FRAME]
        pieces[2 * k + 1::per] = [joint if k < TICKS_PER_FRAME - 1 else _GAP.encode() + b","] * n
    pieces[per - 1::per] = [s + b"\n" + start for s in snaps[:n]]
    return start + b"".join(pieces)[:-len(start) or None]


class BulkFrameDecoder(FrameDecoder):
    """:class:`FrameDecoder` with COBS in C and a fast path returning :class:`PlainTelemetry`.

    COBS is undone by the ``cobs`` package (the same bytes as the
    hand-written decoder for every input it accepts; what it refuses goes
    to the hand-written one, which words the error). Only a frame with the
    plain telemetry's exact length, this protocol version, zero command
    entries and decisions and a good CRC takes the fast path; anything else
    is decoded, or rejected and counted, exactly as by FrameDecoder.
    """

    def _one(self, chunk: bytes, first: bool, out: list[Message]) -> None:
        try:
            raw = _cobs.decode(chunk)
        except _cobs.DecodeError:
            raw = b""
        if not _plain(raw):
            super()._one(chunk, first, out)  # counted, or decoded through _decode below
            return
        seq = int.from_bytes(raw[2:6], "little")
        self.stats.frames += 1
        self._sequence(_TELEMETRY_STREAM, seq)
        out.append(PlainTelemetry(raw, seq))  # type: ignore[arg-type]

    def _decode(self, chunk: bytes) -> Message:
        try:
            raw = _cobs.decode(chunk)
        except _cobs.DecodeError:
            raw = cobs_decode(chunk)  # CobsError, as the hand-written decoder words it
        return decode_raw_frame(raw)


def _plain(raw: bytes) -> bool:
    """A good plain telemetry frame: this layout, version and type, no entries, CRC right."""
    return (len(raw) == PLAIN_SIZE and raw[0] == PROTOCOL_VERSION and raw[1] == _TELEMETRY_TYPE
            and raw[_N_CMDS_AT] == 0 and raw[_N_CMDS_AT + 1] == 0
            and binascii.crc_hqx(raw[:-CRC_SIZE], 0xFFFF) == int.from_bytes(raw[-CRC_SIZE:], "little"))

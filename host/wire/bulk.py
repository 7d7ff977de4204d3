"""The common telemetry frame, decoded in bulk (its CSV text: legswing.host.run.bulk_rows).

Nearly every frame of the 200 Hz stream is *plain*: a Telemetry frame with
no command entries and no decisions (those come a few times a second, at
events and commands). Its payload then has one fixed layout, so a batch of
them is one NumPy structured array (:data:`PLAIN_DTYPE`) and its CSV text
two calls of ``legswing._native.format_rows`` (floats exactly as ``repr``,
in :mod:`legswing.host.run.bulk_rows`).
:class:`BulkFrameDecoder` returns such a frame as a :class:`PlainTelemetry`
(its bytes, no dataclasses); every other frame, and every frame that is not
plainly good, goes through :class:`FrameDecoder`'s own path, so errors are
counted by the same rules.

A plain frame has nothing for
:func:`legswing.host.record.checks.invalid_reason` to check (the checks
look at command entries and decisions only), so skipping them for it is
exact.
"""

from __future__ import annotations

import binascii
import struct

import numpy as np
from cobs import cobs as _cobs

from legswing import _native  # type: ignore[attr-defined]  # compiled extension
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
_SNAPSHOT = "dd3d3d3dddBIBBdddBIIIIIIIIII"
# header | 5 ticks | n_cmds = 0 | n_decisions = 0 | snapshot | crc
_PLAIN = struct.Struct("<BBII" + _TICK * TICKS_PER_FRAME + "BB" + _SNAPSHOT + "H")
PLAIN_SIZE = _PLAIN.size
_N_CMDS_AT = HEADER_SIZE + struct.calcsize("<" + _TICK * TICKS_PER_FRAME)
_TELEMETRY_TYPE = Telemetry.TYPE
_TELEMETRY_STREAM = STREAM_OF_TYPE[Telemetry.TYPE]

TICK_FIELDS = ("t_us", "theta", "omega", "fresh", "hw_faults")
_TICK_DTYPE = np.dtype(list(zip(TICK_FIELDS, ("<u4", "<f8", "<f8", "u1", "<u4"), strict=True)))
_U4 = ("motor_cmds", "loop_max_us", "loop_max_total_us", "overruns", "imu_samples",
       "imu_errors", "rx_frames", "rx_errors", "tx_dropped", "rx_dropped")
# The same layout as _PLAIN, packed, for many frames at once.
PLAIN_DTYPE = np.dtype(
    [("version", "u1"), ("type", "u1"), ("seq", "<u4"), ("t_us", "<u4"),
     ("ticks", _TICK_DTYPE, (TICKS_PER_FRAME,)), ("n_cmds", "u1"), ("n_decisions", "u1"),
     ("theta_f", "<f8"), ("omega_f", "<f8"), ("a", "<f8", (3,)), ("b", "<f8", (3,)),
     ("c", "<f8", (3,)), ("u_cmd", "<f8"), ("u_applied", "<f8"), ("mode", "u1"),
     ("errors", "<u4"), ("app_flags", "u1"), ("motor_state", "u1"),
     ("motor_torque", "<f8"), ("motor_asked", "<f8"), ("motor_cap", "<f8"),
     ("motor_reason", "u1")]
    + [(name, "<u4") for name in _U4] + [("crc", "<u2")])
assert PLAIN_DTYPE.itemsize == PLAIN_SIZE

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


def plain_of(msg: Telemetry) -> PlainTelemetry:
    """``msg``'s ticks and snapshot in the plain layout (no entries, CRC 0).

    For the CSV text of a frame with command entries or decisions: its rows
    are plain rows but for the ticks those write to
    (legswing.host.run.rows.marked_rows). Packing the decoded fields gives
    back the bytes they were read from (the same struct codes).
    """
    values: list[int | float] = [PROTOCOL_VERSION, _TELEMETRY_TYPE, msg.seq, msg.t_us]
    for t in msg.ticks:
        values += (t.t_us, t.theta, t.omega, t.fresh, t.hw_faults)
    values += (0, 0, msg.theta_f, msg.omega_f, *msg.a, *msg.b, *msg.c, msg.u_cmd, msg.u_applied,
               msg.mode, msg.errors, msg.app_flags, msg.motor_state, msg.motor_torque,
               msg.motor_asked, msg.motor_cap, msg.motor_reason, msg.motor_cmds, msg.loop_max_us, msg.loop_max_total_us, msg.overruns,
               msg.imu_samples, msg.imu_errors, msg.rx_frames, msg.rx_errors, msg.tx_dropped,
               msg.rx_dropped, 0)
    return PlainTelemetry(_PLAIN.pack(*values), msg.seq)


class BulkFrameDecoder(FrameDecoder):
    """:class:`FrameDecoder` with COBS in C and a fast path returning :class:`PlainTelemetry`.

    COBS is undone by the ``cobs`` package (the same bytes as the
    hand-written decoder for every input it accepts; what it refuses goes
    to the hand-written one, which words the error). Only a frame with the
    plain telemetry's exact length, this protocol version, zero command
    entries and decisions and a good CRC takes the fast path; anything else
    is decoded, or rejected and counted, exactly as by FrameDecoder.
    """

    def _frames(self, chunks: list[bytes], out: list[Message]) -> None:
        """FrameDecoder._frames, the plain-frame test done for all chunks in one native call.

        The first chunk goes through the general path (resync and overflow
        rules); every later one is an ordinary frame (see FrameDecoder._frames).
        ``_native.proto_plain_frames`` is the firmware's own COBS decoder and
        CRC with _plain's checks; what it does not return goes through
        FrameDecoder's path, so errors are counted as ever.
        """
        if not chunks:
            return
        super()._frames(chunks[:1], out)
        rest = chunks[1:]
        if not rest:
            return
        general = super()._one
        raws = _native.proto_plain_frames(rest, PLAIN_SIZE, PROTOCOL_VERSION, _TELEMETRY_TYPE,
                                          _N_CMDS_AT)
        # plain frames are counted a run at a time (one call of the tracker),
        # before any other frame, so the telemetry sequence is seen in order
        plain: list[PlainTelemetry] = []
        for chunk, raw in zip(rest, raws, strict=True):
            if raw is not None:
                plain.append(PlainTelemetry(raw, int.from_bytes(raw[2:6], "little")))
                continue
            if chunk:
                self._accept_plain(plain, out)
                plain = []
                general(chunk, False, out)  # FrameDecoder._one: counted, or decoded by _decode
        self._accept_plain(plain, out)

    def _accept_plain(self, plain: list[PlainTelemetry], out: list[Message]) -> None:
        """FrameDecoder._accept for a run of plain frames, in order."""
        if plain:
            self.stats.frames += len(plain)
            self.stats.stream(_TELEMETRY_STREAM).see_all([m.seq for m in plain])
            out += plain  # type: ignore[arg-type]

    def _one(self, chunk: bytes, first: bool, out: list[Message]) -> None:
        try:
            raw = _cobs.decode(chunk)
        except _cobs.DecodeError:
            raw = b""
        if not _plain(raw):
            super()._one(chunk, first, out)  # counted, or decoded through _decode below
            return
        seq = int.from_bytes(raw[2:6], "little")
        self._accept(PlainTelemetry(raw, seq), _TELEMETRY_STREAM, seq, out)  # type: ignore[arg-type]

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

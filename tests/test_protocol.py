"""The Python half of the wire protocol: CRC, COBS, frames, streaming decoder."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from legswing.host.wire import codec as p


def test_crc16_check_value():
    # CRC-16/CCITT-FALSE catalogue check value (reveng CRC catalogue): 0x29B1
    assert p.crc16(b"123456789") == 0x29B1
    assert p.CRC_NAME == "CRC-16/CCITT-FALSE"


@pytest.mark.parametrize(
    ("data", "encoded"),
    [
        # Examples 1-6 of the COBS article (Cheshire & Baker; Wikipedia "COBS")
        (b"\x00", b"\x01\x01"),
        (b"\x00\x00", b"\x01\x01\x01"),
        (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
        (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
        (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
        (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
        (b"", b"\x01"),
        # Examples 7-11: 254-byte block boundaries
        (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
        (bytes(range(0, 255)), b"\x01\xff" + bytes(range(1, 255))),
        (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
        (bytes(range(2, 256)) + b"\x00", b"\xff" + bytes(range(2, 256)) + b"\x01\x01"),
        (bytes(range(3, 256)) + b"\x00\x01", b"\xfe" + bytes(range(3, 256)) + b"\x02\x01"),
    ],
)
def test_cobs_vectors(data, encoded):
    assert p.cobs_encode(data) == encoded
    assert p.cobs_decode(encoded) == data


@given(st.binary(max_size=1200))
@settings(max_examples=300, deadline=None)
def test_cobs_roundtrip(data):
    enc = p.cobs_encode(data)
    assert 0 not in enc  # the property COBS exists for
    assert len(enc) <= len(data) + len(data) // 254 + 1  # worst-case overhead (COBS paper)
    assert p.cobs_decode(enc) == data


def test_cobs_rejects_malformed():
    with pytest.raises(p.CobsError):
        p.cobs_decode(b"\x05\x11\x22")  # block runs past the end
    with pytest.raises(p.CobsError):
        p.cobs_decode(b"\x02\x00")  # zero inside a frame


def _telemetry(seed: int) -> p.Telemetry:
    rnd = random.Random(seed)
    ticks = [
        p.TickRecord(t_us=1000 * i + 7, theta=rnd.uniform(-3, 3), omega=rnd.uniform(-9, 9),
                     fresh=i % 2, hw_faults=0)
        for i in range(p.TICKS_PER_FRAME)
    ]
    cmds = [p.AppliedCommand(tick=2, op=p.Op.SET_PARAM, param_id=3, value=0.25, status=0)]
    dec = [p.Decision(tick=4, event=-1, event_lag=1e-3, z=rnd.random(), acted=1, adapted=1,
                      pred_error=-0.5, u_cmd=1.5, u_applied=1.0, a=[1.0, 0.9, 0.8],
                      b=[0.1, 0.2, -0.2], c=[0.0, 0.0, 0.0])]
    return p.Telemetry(ticks=ticks, cmds=cmds, decisions=dec, theta_f=0.1, omega_f=-2.0,
                       a=[1.0, 1.0, 1.0], b=[0.15, 0.15, -0.15], c=[0.0, 0.1, 0.1],
                       u_cmd=2.0, u_applied=1.0, mode=1, errors=0, overruns=3)


def _examples() -> list[p.Message]:
    return [
        _telemetry(1),
        p.Identity(req_seq=3, firmware_version="legswing 0.1.0", build_flags="-O2",
                   protocol_version=p.PROTOCOL_VERSION, param_count=len(p.PARAM_NAMES),
                   ticks_per_frame=5, tick_us=1000, serial="T41-12345670-00ff",
                   boot_id="0123456789abcdef"),
        p.ParamValue(req_seq=1, id=4, value=float("nan"), status=p.ParamStatus.NON_FINITE),
        p.ParamAll(req_seq=2, values=[float(i) for i in range(len(p.PARAM_NAMES))]),
        p.Ack(req_seq=9, req_type=p.MsgType.START, status=p.CommandStatus.FAULTED),
        p.Nack(req_seq=9, req_type=0x7E, reason=p.NackReason.UNKNOWN_TYPE),
        p.Config(req_seq=1, theta_axis=2, theta_sign=-1, theta_offset=0.01, omega_axis=0,
                 omega_sign=1, gear_ratio=7.0, motor_sign=1, motor_min=0.0, motor_max=1.0,
                 motor_refresh_us=20000, config_ok=1),
        p.OdriveInfo(req_seq=3, complete=1, fw_version_major=0, fw_version_minor=5,
                     fw_version_revision=6, torque_constant=0.03063, current_lim=35.0,
                     control_mode=1, input_mode=1, enable_watchdog=1, watchdog_timeout=0.1,
                     enable_torque_mode_vel_limit=1, vel_limit=10.0, motor_max=1.0,
                     motor_cap=1.0, min_vel_limit=10.0, min_watchdog_timeout=0.04,
                     max_watchdog_timeout=0.5, reason=p.OdriveReason.OK),
        p.Identify(), p.GetParam(id=5), p.SetParam(id=5, value=-0.0), p.GetAllParams(),
        p.Start(), p.Stop(), p.Estop(), p.ClearFaults(), p.GetConfig(), p.Heartbeat(),
    ]


def test_every_message_type_roundtrips():
    examples = _examples()
    assert {type(m) for m in examples} == set(p.MESSAGE_CLASSES.values())  # all covered
    for i, msg in enumerate(examples):
        frame = p.encode_frame(msg, seq=1000 + i, t_us=2**32 - 1)
        assert frame.endswith(b"\x00") and 0 not in frame[:-1]
        back = p.decode_frame(frame[:-1])
        assert back.seq == 1000 + i and back.t_us == 2**32 - 1
        # bit-exact doubles: compare the encoded payloads (NaN != NaN as floats)
        assert p.encode_payload(back) == p.encode_payload(msg)
        assert type(back) is type(msg)


def test_doubles_cross_bit_for_bit():
    for value in (0.1, -0.0, 5e-324, 1.7976931348623157e308, float("inf")):
        back = p.decode_frame(p.encode_frame(p.SetParam(id=1, value=value))[:-1])
        assert back.value.hex() == value.hex()


def test_encoder_rejects_oversized_fields():
    with pytest.raises(ValueError):
        p.encode_frame(p.Identity(firmware_version="x" * 33))
    with pytest.raises(ValueError):
        p.encode_frame(p.Telemetry(ticks=[p.TickRecord()] * 4))


def test_payload_decoding_is_exact_length():
    raw = p.encode_payload(p.GetParam(id=1))
    with pytest.raises(p.DecodeError):
        p.decode_payload(p.MsgType.GET_PARAM, raw + b"\x00")
    with pytest.raises(p.DecodeError):
        p.decode_payload(p.MsgType.GET_PARAM, raw[:-1])
    with pytest.raises(p.UnknownTypeError):
        p.decode_payload(0x7E, b"")


def test_stream_decoder_counts_and_recovers():
    msgs = [_telemetry(i) for i in range(20)]
    frames = [p.encode_frame(m, seq=i) for i, m in enumerate(msgs)]
    stream = bytearray(b"".join(frames))
    # corrupt one byte inside frame 5 into another non-zero byte (a byte turned
    # into 0x00 would split the frame in two bad chunks)
    off = sum(len(f) for f in frames[:5]) + 30
    stream[off] ^= 0x40 if stream[off] != 0x40 else 0x01
    dec = p.FrameDecoder()
    got: list[p.Message] = []
    for i in range(0, len(stream), 37):  # arbitrary chunking
        got += dec.feed(bytes(stream[i:i + 37]))
    assert [m.seq for m in got] == [i for i in range(20) if i != 5]
    assert dec.stats.crc_errors + dec.stats.cobs_errors == 1
    assert dec.stats.resyncs == 1
    tel = dec.stats.streams[p.Stream.TELEMETRY]
    assert (tel.gaps, tel.lost, tel.frames) == (1, 1, 19)


def test_stream_decoder_mid_stream_start_and_overflow():
    frame = p.encode_frame(_telemetry(3), seq=1)
    dec = p.FrameDecoder()
    # opened mid-frame: the partial first chunk is one resync, not an error
    assert dec.feed(frame[40:] + frame) != []
    assert dec.stats.bad_frames == 0 and dec.stats.resyncs == 1
    # garbage with no delimiter longer than any frame: one overflow, then recovery
    dec.feed(b"\x55" * (p.MAX_ENCODED_FRAME + 10))
    dec.feed(b"\x55" * 100)
    assert dec.stats.overflows == 1
    [m] = dec.feed(b"\x00" + p.encode_frame(_telemetry(4), seq=2))
    assert m.seq == 2


def test_sequence_wrap_and_restart():
    dec = p.FrameDecoder()
    for seq in (2**32 - 2, 2**32 - 1, 0, 1, 5, 0):
        dec.feed(p.encode_frame(p.Ack(), seq=seq))
    s = dec.stats.streams[p.Stream.REPLY]
    # 2^32-1 -> 0 is no gap (wrap); 1 -> 5 loses 3; 5 -> 0 is a restart
    assert (s.gaps, s.lost, s.restarts) == (1, 3, 1)


def test_version_mismatch_counted():
    raw = bytearray(p.cobs_decode(p.encode_frame(p.Stop())[:-1]))
    raw[0] = p.PROTOCOL_VERSION + 1
    raw[-2:] = p.crc16(bytes(raw[:-2])).to_bytes(2, "little")
    dec = p.FrameDecoder()
    dec.feed(b"\x00" + p.cobs_encode(bytes(raw)) + b"\x00")
    assert dec.stats.version_errors == 1


@given(st.binary(max_size=3000))
@settings(max_examples=300, deadline=None)
def test_decoder_never_raises_on_garbage(data):
    dec = p.FrameDecoder()
    dec.feed(data)
    dec.feed(p.encode_frame(p.Start(), seq=1))
    assert dec.stats.bytes == len(data) + len(p.encode_frame(p.Start(), seq=1))


def test_param_helpers():
    assert p.PARAM_NAMES[p.param_id("variant")] == "variant"
    with pytest.raises(ValueError, match="unknown parameter"):
        p.param_id("lamda_a")
    msg = p.set_variant("2Mo-2Me-2Ad")
    assert (msg.id, msg.value) == (p.param_id("variant"), 2.0)
    assert p.error_names(p.ErrorBit.ESTOP | p.ErrorBit.MOTOR) == ["estop", "motor"]
    assert p.param_status_name(4) == "lambda"

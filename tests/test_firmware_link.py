"""The firmware's host-link watchdog and its identity, through the native binding of the real loop.

A trial the logger armed (a Heartbeat in the trial, or within host_timeout_s
before its Start) stops with zero torque and kErrLink latched once more than
host_timeout_s pass without a valid host frame; a trial nobody armed runs
on. The expected tick is exact: the loop's clock is the simulated one, one
tick per millisecond (firmware.cpp host_silent: silent for more than the
limit, checked at each tick).
"""

from __future__ import annotations

import struct

import pytest

from legswing.host.wire import codec as p
from legswing.sim.reference.params import default_params, validate
from tests.test_firmware import TWO_WAY, Rig, odrive_firmware

TIMEOUT_ID = p.param_id("host_timeout_s")
LINK = p.ErrorBit.LINK


def rig_with(serial: str = "bench-7", boot_id: int = 0x0123456789ABCDEF) -> Rig:
    rig = Rig(odrive_firmware(TWO_WAY, serial=serial, boot_id=boot_id))
    rig.theta = 0.3
    rig.connect()  # the driver has upstream's ODrive in closed loop
    return rig


def heartbeat(rig: Rig) -> None:
    rig.cmd_seq += 1
    rig.tick(rx=p.encode_frame(p.Heartbeat(), seq=rig.cmd_seq))


def last_frame_tick(rig: Rig) -> int:
    """t_us of the tick that read the last host frame (the one before now)."""
    return rig.t_us - 1000


def first_fault(rig: Rig) -> tuple[int, p.Telemetry]:
    for frame in rig.telemetry():
        for rec in frame.ticks:
            if rec.hw_faults & LINK:
                return rec.t_us, frame
    raise AssertionError("no link fault")


def test_silent_host_stops_an_armed_trial_at_the_timeout() -> None:
    rig = rig_with()
    assert rig.command(p.SetParam(id=TIMEOUT_ID, value=0.3)).status == p.ParamStatus.OK
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    heartbeat(rig)
    assert rig.fw.mode == p.Mode.RUNNING
    t_last = last_frame_tick(rig)
    rig.run(400)  # the logger died: nothing more arrives
    t_fault, frame = first_fault(rig)
    # the first tick more than 0.3 s after the last frame (1 ms ticks)
    assert t_fault == t_last + 301_000
    assert rig.fw.mode == p.Mode.FAULT and rig.fw.errors & LINK
    tel = rig.telemetry()
    after = [f for f in tel if f.ticks[0].t_us > t_fault]
    assert after and all(f.errors & LINK and f.u_applied == 0.0 and f.motor_torque == 0.0
                         for f in after)
    assert rig.torque == 0.0  # the ODrive itself


def test_any_host_frame_keeps_an_armed_trial_running() -> None:
    rig = rig_with()
    assert rig.command(p.SetParam(id=TIMEOUT_ID, value=0.25)).status == p.ParamStatus.OK
    heartbeat(rig)  # just before the Start: arms it too
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    for _ in range(10):  # 2 s: heartbeats every 0.2 s, a GetParam in between
        rig.run(100)
        rig.command(p.GetParam(id=0))
        rig.run(95)
        heartbeat(rig)
    assert rig.fw.mode == p.Mode.RUNNING and rig.fw.errors == 0


def test_an_echoed_device_frame_is_not_host_life() -> None:
    """A tty left echoing sends the device its own replies back: intact frames, not the logger.

    (Telemetry frames are longer than max_command_frame and rejected anyway;
    an Ack fits.)
    """
    rig = rig_with()
    assert rig.command(p.SetParam(id=TIMEOUT_ID, value=0.3)).status == p.ParamStatus.OK
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    heartbeat(rig)
    t_last = last_frame_tick(rig)
    echo = p.encode_frame(p.Ack(req_seq=1, req_type=p.Start.TYPE, status=0), seq=1)
    for _ in range(40):
        rig.run(9)
        rig.tick(rx=echo)
    t_fault, _ = first_fault(rig)
    assert t_fault == t_last + 301_000


def test_trial_without_a_logger_is_not_watched() -> None:
    rig = rig_with()
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    rig.run(3000)  # 3 s of silence, default timeout 1 s: nobody promised to stay
    assert rig.fw.mode == p.Mode.RUNNING and rig.fw.errors == 0


def test_stale_heartbeat_does_not_arm_a_later_trial() -> None:
    rig = rig_with()
    heartbeat(rig)
    rig.run(1500)  # a logger was there and left more than host_timeout_s (1 s) ago
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    rig.run(2000)
    assert rig.fw.mode == p.Mode.RUNNING and rig.fw.errors == 0


def test_timeout_zero_switches_the_watchdog_off() -> None:
    rig = rig_with()
    assert rig.command(p.SetParam(id=TIMEOUT_ID, value=0.0)).status == p.ParamStatus.OK
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    heartbeat(rig)
    rig.run(3000)
    assert rig.fw.mode == p.Mode.RUNNING and rig.fw.errors == 0


def test_heartbeat_has_no_reply_and_a_malformed_one_is_refused() -> None:
    rig = rig_with()
    start = len(rig.msgs)
    heartbeat(rig)
    rig.run(5)
    assert [m for m in rig.msgs[start:] if not isinstance(m, p.Telemetry)] == []
    assert rig.fw.counters()["rx_frames"] >= 1
    # a Heartbeat with a payload: a well-framed command of the wrong length
    rig.cmd_seq += 1
    raw = struct.pack("<BBII", p.PROTOCOL_VERSION, p.Heartbeat.TYPE, rig.cmd_seq, 0) + b"\x01\x00"
    bad = p.cobs_encode(raw + struct.pack("<H", p.crc16(raw))) + b"\x00"
    start = len(rig.msgs)
    rig.tick(rx=bad)
    rig.run(3)
    nacks = [m for m in rig.msgs[start:] if isinstance(m, p.Nack)]
    assert [(n.req_type, n.reason) for n in nacks] == [(p.Heartbeat.TYPE, p.NackReason.BAD_LENGTH)]


@pytest.mark.parametrize("value, ok", [(0.0, True), (0.25, True), (10.0, True), (0.2, False),
                                       (1e-300, False), (-1.0, False), (10.5, False)])
def test_timeout_values(value: float, ok: bool) -> None:
    rig = rig_with()
    status = rig.command(p.SetParam(id=TIMEOUT_ID, value=value)).status
    assert (status == p.ParamStatus.OK) == ok
    ref = default_params()
    ref.host_timeout_s = value
    assert int(validate(ref)) == int(status)  # the reference validator agrees


def test_identity_carries_serial_and_boot_id() -> None:
    rig = rig_with(serial="bench-7", boot_id=0x0123456789ABCDEF)
    r = rig.command(p.Identify())
    assert isinstance(r, p.Identity)
    assert (r.serial, r.boot_id) == ("bench-7", "0123456789abcdef")
    unknown = rig_with(serial="", boot_id=0).command(p.Identify())
    assert (unknown.serial, unknown.boot_id) == ("", "")

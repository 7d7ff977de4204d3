"""E-stop first, always: the real firmware loop through its native binding.

An Estop is taken in the tick its last byte reaches the device, however many
commands wait ahead of it; the commands that arrived before it are discarded
(so a queued clear_faults or start cannot undo it) and counted in the
telemetry's rx_dropped, as are commands beyond the bounded queue.
"""

from __future__ import annotations

from legswing.host.wire import codec as p
from tests.test_firmware import make_rig

RX_CAP = 4096  # bytes the device's USB link holds (SimHostLink::kRxCap)


def _flood(n: int) -> bytes:
    return b"".join(p.encode_frame(p.GetParam(id=i % 40), seq=1000 + i) for i in range(n))


def _trial_with_torque():
    rig = make_rig({"motor_min": -20.0, "motor_max": 20.0})
    assert isinstance(rig.command(p.Start()), p.Ack)
    for _ in range(20):
        if rig.torque != 0.0:
            return rig
        rig.tick()
    raise AssertionError("the trial never applied torque")


def test_estop_behind_3000_commands_latches_in_the_tick_it_arrives():
    rig = _trial_with_torque()
    data = _flood(3000) + p.encode_frame(p.Estop(), seq=7)
    rig.tick(rx=data)
    ticks = 1
    while not rig.fw.errors & p.ErrorBit.ESTOP and ticks < 100:
        rig.tick()
        ticks += 1
    assert rig.fw.errors & p.ErrorBit.ESTOP and rig.fw.mode == p.Mode.FAULT
    # The device holds 4 KiB (bindings/firmware.cpp, as the Teensy's USB
    # buffers); the tick that brought the Estop's last byte onto it latched it.
    assert ticks == -(-len(data) // RX_CAP)
    assert rig.fw.output()["u_applied"] == 0.0
    acks = [m for m in rig.msgs if isinstance(m, p.Ack) and m.req_type == p.Estop.TYPE]
    assert [(a.req_seq, a.status) for a in acks] == [(7, 0)]
    rig.run(5)
    assert rig.torque == 0.0
    # everything ahead of the Estop was discarded or dropped, and said so
    c = rig.fw.counters()
    assert c["rx_frames"] == 3000 + 1 + 1  # the flood, the Estop and the Start
    assert c["rx_dropped"] >= 3000 - ticks
    assert rig.telemetry()[-1].rx_dropped == c["rx_dropped"]


def test_clear_and_start_queued_before_an_estop_cannot_undo_it():
    rig = _trial_with_torque()
    queued = (p.encode_frame(p.ClearFaults(), seq=20) + p.encode_frame(p.Start(), seq=21)
              + p.encode_frame(p.Estop(), seq=22))
    rig.tick(rx=queued)
    rig.run(10)
    assert rig.fw.errors & p.ErrorBit.ESTOP and rig.fw.mode == p.Mode.FAULT
    assert rig.torque == 0.0
    replies = [m for m in rig.msgs if getattr(m, "req_seq", None) in (20, 21, 22)]
    assert [m.req_seq for m in replies] == [22]
    assert rig.fw.counters()["rx_dropped"] == 2


def test_commands_after_an_estop_run_later_in_order():
    rig = _trial_with_torque()
    rig.tick(rx=p.encode_frame(p.Estop(), seq=30) + p.encode_frame(p.ClearFaults(), seq=31)
             + p.encode_frame(p.GetParam(id=3), seq=32))
    assert rig.fw.errors & p.ErrorBit.ESTOP  # the e-stop tick runs nothing else
    rig.run(5)
    replies = [m.req_seq for m in rig.msgs if getattr(m, "req_seq", None) in (30, 31, 32)]
    assert replies == [30, 31, 32]
    assert rig.fw.errors == 0 and rig.fw.mode == p.Mode.IDLE


def test_queue_overflow_is_bounded_counted_and_reported():
    rig = make_rig()
    rig.tick(rx=_flood(100))  # 100 frames in one tick: 32 wait, the rest drop
    rig.run(40)
    replies = [m for m in rig.msgs if isinstance(m, p.ParamValue)]
    assert [r.req_seq for r in replies] == [1000 + i for i in range(32)]
    c = rig.fw.counters()
    assert c["rx_frames"] == 100 and c["rx_dropped"] == 68
    assert rig.telemetry()[-1].rx_dropped == 68

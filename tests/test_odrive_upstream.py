"""Upstream ODrive fw-v0.5.6 (built for the host) against the firmware's real driver.

The ODrive here is upstream's own code: its UART server and ASCII parser,
axis state machine, watchdog and torque clamps (host/target/odrive_build.py);
only the hardware is stood in for (firmware/odrive_upstream/: an ideal current
loop, an encoder at rest whose index is seen at power-up, a healthy gate
driver). The Teensy side is legswing's App + OdriveAscii
(legswing._native.Firmware with odrive=...).
"""

from __future__ import annotations

import numpy as np
import pytest

from legswing import _native
from legswing.host.twin import odrive_upstream as up
from legswing.host.wire import codec as p
from tests.odrive_upstream_fixture import require_upstream_odrive

KT = 8.27 / 270.0


@pytest.fixture(autouse=True)
def _library() -> None:
    require_upstream_odrive()


def _xor(text: str) -> int:
    x = 0
    for c in text.encode():
        x ^= c
    return x


def _send(od, text: str, ms: int = 5) -> bytes:
    od.rx(text.encode())
    od.step(ms * 1000)
    return bytes(od.tx())


def test_upstream_parses_replies_and_latches_its_watchdog_at_power_up():
    od = up.upstream_odrive()
    od.step(50_000)
    assert od.state()["error"] == 0
    od.step(100_000)  # 0.1 s after boot without a feed (axis.cpp:80, main.cpp:411-421)
    s = od.state()
    assert s["error"] == up.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    assert s["state"] == 0  # AXIS_STATE_UNDEFINED: booting, the DC calibration runs 1.5 s
    assert _send(od, "r axis0.error\n") == b"2048\r\n"
    # a checksummed line gets a checksummed reply
    assert _send(od, f"r axis0.error*{_xor('r axis0.error')}\n") == f"2048*{_xor('2048')}\r\n".encode()
    assert _send(od, "r axis0.motor.config.current_lim\n") == b"35.000000\r\n"


def test_closed_loop_request_with_the_latch_drops_back_to_idle():
    od = up.upstream_odrive()
    od.step(2_000_000)  # past the DC calibration: the axis threads run
    od.request_state(up.AXIS_STATE_CLOSED_LOOP_CONTROL)
    od.step(20_000)
    s = od.state()
    assert s["state"] == up.AXIS_STATE_IDLE and s["error"] & up.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    # fed, cleared, requested: closed loop
    _send(od, "u 0\n", 1)
    od.clear_errors()
    od.request_state(up.AXIS_STATE_CLOSED_LOOP_CONTROL)
    for _ in range(10):
        _send(od, "u 0\n", 5)
    s = od.state()
    assert s["state"] == up.AXIS_STATE_CLOSED_LOOP_CONTROL and s["error"] == 0 and s["armed"]


def _closed_loop(od) -> None:
    od.step(2_000_000)
    _send(od, "u 0\n", 1)
    od.clear_errors()
    od.request_state(up.AXIS_STATE_CLOSED_LOOP_CONTROL)
    for _ in range(10):
        _send(od, "u 0\n", 5)
    assert od.state()["state"] == up.AXIS_STATE_CLOSED_LOOP_CONTROL


def test_torque_clamped_to_current_lim_times_torque_constant():
    od = up.upstream_odrive({"current_lim": up.DEFAULT_CURRENT_LIM})
    _closed_loop(od)
    _send(od, "c 0 1.0\n", 2)
    s = od.state()
    assert s["input_torque"] == 1.0
    cap = 10.0 * KT  # default current_lim 10 A: 0.306 N*m
    assert s["torque_setpoint"] == pytest.approx(cap, rel=1e-6)
    assert s["torque"] == pytest.approx(cap, rel=1e-5)
    od2 = up.upstream_odrive()  # rig.md's current_lim: 35 A
    _closed_loop(od2)
    _send(od2, "c 0 1.0\n", 2)
    assert od2.state()["torque"] == pytest.approx(1.0, rel=1e-5)


def test_injected_motor_failure_disarms():
    od = up.upstream_odrive()
    _closed_loop(od)
    od.motor_fault(0x1000)  # MOTOR_ERROR_CURRENT_LIMIT_VIOLATION
    od.step(2000)
    s = od.state()
    assert not s["armed"] and s["state"] == up.AXIS_STATE_IDLE and s["error"] & 0x40  # MOTOR_FAILED


def _run(fw, ms: int, t0: int, rx: bytes = b"", out: list | None = None) -> int:
    for i in range(ms):
        tx, _, _ = fw.tick(t0 + 1000 * i, imu=(0.0, 0.0) if i % 10 == 0 else None,
                           rx=rx if i == 0 else b"")
        if out is not None:
            out.append(bytes(tx))
    return t0 + 1000 * ms


def _replies(chunks: list) -> list:
    dec = p.FrameDecoder()
    return [m for m in dec.feed(b"".join(chunks)) if not isinstance(m, p.Telemetry)]


def _booted(setup: dict | None = None, fmt: str = "0.5.6", config: dict | None = None):
    """The Teensy boots 0.71 s after the ODrive (issue 22), then 1.5 s pass: no odrivetool step."""
    od = up.upstream_odrive(setup, fmt)
    od.step(710_000)
    if (setup or {}).get("enable_watchdog", True):
        assert od.state()["error"] == up.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    fw = _native.Firmware(config or {}, odrive=od)
    out: list = []
    t = _run(fw, 1500, 1000, out=out)
    return od, fw, t, out


def _start(fw, t: int, seq: int, out: list) -> tuple[int, p.Ack]:
    """A Start, ticked until its Ack (it waits for the ODrive to arm)."""
    mark = len(out)
    t = _run(fw, 1, t, rx=p.encode_frame(p.Start(), seq=seq), out=out)
    for _ in range(1100):
        acks = [m for m in _replies(out[mark:]) if isinstance(m, p.Ack) and m.req_seq == seq]
        if acks:
            return t, acks[0]
        t = _run(fw, 1, t, out=out)
    raise AssertionError("no Ack to Start")


def test_real_driver_torque_lines_all_parsed_by_upstream():
    """The firmware's lines at the baud rate: each `c` sets input_torque to the text's float."""
    od, fw, t, out = _booted()
    fw.take_uart()
    t, ack = _start(fw, t, 2, out)
    assert ack.status == p.CommandStatus.OK
    t = _run(fw, 5, t)
    lines = fw.take_uart().decode().splitlines()
    sent = [float(ln.split()[2].split("*")[0]) for ln in lines if ln.startswith("c 0 ")]
    assert sent and sent[-1] != 0.0
    t = _run(fw, 3, t)  # the last line on the wire
    # sscanf("%f"): the float32 nearest the text
    assert od.state()["input_torque"] == float(np.float32(sent[-1]))


@pytest.mark.parametrize("fmt", ["0.5.3", "0.5.2"])
def test_older_firmware_is_read_and_refused_by_its_version(fmt):
    """0.5.1-0.5.3's 'd' suffix (and 0.5.2's missing line end) are read: refused as too old."""
    od = up.upstream_odrive(reply_format=fmt)
    reply = _send(od, f"r axis0.error*{_xor('r axis0.error')}\n", 50)
    want = f"0d*{_xor('0d')}" + ("" if fmt == "0.5.2" else "\r\n")
    assert reply == want.encode()
    od, fw, t, out = _booted(fmt=fmt)
    assert fw.odrive()["driver_reason"] == p.OdriveReason.FIRMWARE_VERSION
    info = [m for m in _replies(out) if isinstance(m, p.OdriveInfo)]
    assert info and info[-1].complete and info[-1].fw_version_revision == int(fmt[-1])
    assert info[-1].reason == p.OdriveReason.FIRMWARE_VERSION
    t, ack = _start(fw, t, 1, out)
    assert ack.status == p.CommandStatus.FAULTED and od.state()["state"] != 8


def test_firmware_clears_the_power_up_latch_and_arms_on_start_by_itself():
    """Teensy boots 0.71 s after the ODrive: latch cleared while idle, Start arms, Stop idles."""
    od, fw, t, out = _booted({"current_lim": 35.0}, config={"motor_min": 0.0, "motor_max": 1.0})
    s = od.state()
    assert s["state"] == up.AXIS_STATE_IDLE and s["error"] == 0 and fw.errors == 0
    assert fw.odrive()["driver_reason"] == p.OdriveReason.OK and not fw.odrive()["driver_ready"]
    lines = fw.take_uart().decode().splitlines()
    assert sum(ln.startswith("sc") for ln in lines) >= 1
    assert not any(ln.startswith("w axis0.requested_state") for ln in lines)
    t, ack = _start(fw, t, 1, out)  # no odrivetool step
    assert ack.status == p.CommandStatus.OK and fw.mode == p.Mode.RUNNING
    t = _run(fw, 5, t)
    s = od.state()
    assert s["state"] == up.AXIS_STATE_CLOSED_LOOP_CONTROL and s["torque"] != 0.0
    t = _run(fw, 50, t, rx=p.encode_frame(p.Stop(), seq=2))
    s = od.state()
    assert s["state"] == up.AXIS_STATE_IDLE and s["torque"] == 0.0 and s["input_torque"] == 0.0


@pytest.mark.parametrize(("setup", "reason"), [
    ({"current_lim": up.DEFAULT_CURRENT_LIM}, p.OdriveReason.CURRENT_LIM),
    ({"enable_watchdog": False}, p.OdriveReason.WATCHDOG_OFF),
    ({"enable_torque_mode_vel_limit": False}, p.OdriveReason.VEL_LIMIT),
])
def test_a_wrong_setting_refuses_start_with_its_reason(setup, reason):
    od, fw, t, out = _booted(setup)
    assert fw.odrive()["driver_reason"] == reason
    t, ack = _start(fw, t, 1, out)
    assert ack.status == p.CommandStatus.FAULTED and fw.mode == p.Mode.IDLE
    t = _run(fw, 20, t, out=out)
    tel = [m for m in p.FrameDecoder().feed(b"".join(out)) if isinstance(m, p.Telemetry)]
    assert tel[-1].motor_reason == reason and tel[-1].motor_torque == 0.0
    assert od.state()["state"] == up.AXIS_STATE_IDLE and od.state()["input_torque"] == 0.0


def test_torque_cap_known_to_the_firmware():
    """Telemetry reports the cap min(motor_max, current_lim x torque_constant) and what was asked."""
    od, fw, t, out = _booted({"current_lim": 35.0}, config={"motor_min": 0.0, "motor_max": 1.0})
    assert fw.odrive()["driver_cap"] == pytest.approx(35.0 * KT, abs=2e-4)
    t = _run(fw, 1, t, rx=p.encode_frame(p.GetConfig(), seq=9), out=out)
    t = _run(fw, 5, t, out=out)
    info = [m for m in _replies(out) if isinstance(m, p.OdriveInfo) and m.req_seq == 9]
    assert info and info[0].complete and info[0].current_lim == 35.0
    assert info[0].motor_cap == 1.0 and info[0].torque_constant == pytest.approx(KT, abs=1e-6)
    tel = [m for m in p.FrameDecoder().feed(b"".join(out)) if isinstance(m, p.Telemetry)]
    assert tel[-1].motor_cap == 1.0 and tel[-1].motor_reason == p.OdriveReason.OK


def test_session_start_stop_estop_motor_failure_recovery():
    """Boot after the ODrive, Start, Stop, e-stop, an injected motor failure, recovery: no odrivetool."""
    od, fw, t, out = _booted(config={"motor_min": 0.0, "motor_max": 1.0})
    t, ack = _start(fw, t, 1, out)
    assert ack.status == p.CommandStatus.OK and fw.mode == p.Mode.RUNNING
    t = _run(fw, 3, t)
    s = od.state()  # under rig.md's current_lim the cap (1.07 N*m) does not cut
    assert s["input_torque"] > 0.0 and s["torque"] == pytest.approx(s["input_torque"], rel=1e-6)
    t = _run(fw, 50, t, rx=p.encode_frame(p.Stop(), seq=2))
    assert fw.mode == p.Mode.IDLE and od.state()["torque"] == 0.0
    assert od.state()["state"] == up.AXIS_STATE_IDLE
    t, ack = _start(fw, t, 3, out)
    assert ack.status == p.CommandStatus.OK
    t = _run(fw, 50, t, rx=p.encode_frame(p.Estop(), seq=4))
    assert fw.errors & p.ErrorBit.ESTOP and od.state()["torque"] == 0.0
    assert od.state()["state"] == up.AXIS_STATE_IDLE
    t = _run(fw, 5, t, rx=p.encode_frame(p.ClearFaults(), seq=5))
    assert fw.errors == 0
    t, ack = _start(fw, t, 6, out)
    assert ack.status == p.CommandStatus.OK
    od.motor_fault(0x1000)  # CURRENT_LIMIT_VIOLATION: axis MOTOR_FAILED, the ODrive disarms
    t = _run(fw, 100, t)
    assert fw.errors & p.ErrorBit.MOTOR and od.state()["torque"] == 0.0
    assert fw.odrive()["driver_reason"] == p.OdriveReason.AXIS_ERROR
    # recovery from the host alone: ClearFaults clears the ODrive too, Start arms it
    t = _run(fw, 60, t, rx=p.encode_frame(p.ClearFaults(), seq=7))
    assert fw.errors == 0 and od.state()["error"] == 0
    t, ack = _start(fw, t, 8, out)
    assert ack.status == p.CommandStatus.OK and fw.mode == p.Mode.RUNNING
    t = _run(fw, 5, t)
    assert od.state()["state"] == up.AXIS_STATE_CLOSED_LOOP_CONTROL


def test_twin_session_through_upstream_odrive_applies_what_it_commands(tmp_path):
    """`legswing twin --target odrive`: Start with no manual step, every armed tick's applied
    torque the commanded one (the cap known to the firmware), the run verified bit for bit."""
    from legswing.host.twin.backends import OdriveSim, build_flags
    from legswing.host.twin.twin import TwinOptions, TwinSetup, run_twin

    ticks: list[tuple[float, float]] = []

    class Recording(OdriveSim):
        def _tick(self, rx: bytes) -> bytes:
            tx = super()._tick(rx)
            s = self.odrive.state()
            if s["armed"]:
                ticks.append((s["input_torque"], s["torque_setpoint"]))
            return tx

    def backend(setup: TwinSetup) -> Recording:
        return Recording(setup, build_flags())

    res = run_twin(TwinOptions(target="odrive", plant="rig", swings=3), tmp_path, backend=backend)
    assert res.swings == 3 and res.verify_ok and res.fault is None, res.verify_text
    assert res.dropped == 0 and res.damaged == 0
    assert len(ticks) > 1000 and max(t for t, _ in ticks) > 0.1
    assert all(asked == applied for asked, applied in ticks)  # no clamp cut a tick

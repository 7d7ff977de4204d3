"""Issue 22's findings, re-run against upstream ODrive fw-v0.5.6 built for the host.

The Teensy side is the firmware's real App + OdriveAscii (``_native.Firmware``)
and the ODrive is upstream's own parser, UART server, axis state machine,
watchdog and torque clamps (``_native.UpstreamOdrive``, host/target/odrive_build.py).
Prints ``name: value unit`` lines. Run: ``python bench/bench_odrive_upstream.py``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from legswing import _native  # noqa: E402
from legswing.host.twin import odrive_upstream as up  # noqa: E402
from legswing.host.wire import codec as P  # noqa: E402

TEENSY_BOOT_S = 0.71  # the Teensy's first line after its reset (issue 22)


class Session:
    """Firmware (rig config) + upstream ODrive + a pendulum, 1 kHz ticks."""

    def __init__(self, setup: dict | None = None, reply_format: str = "0.5.6",
                 config: dict | None = None) -> None:
        self.od = up.upstream_odrive(setup, reply_format)
        self.od.step(int(TEENSY_BOOT_S * 1e6))  # powered together: the Teensy boots later
        self.fw = _native.Firmware(config or {}, odrive=self.od)
        self.t_us = 1000
        self.k = 0
        self.theta = 0.3
        self.omega = 0.0
        cfg = self.fw.config()
        self.gear = cfg["gear_ratio"] * cfg["motor_sign"]
        self.cut = 0
        self.torque_ticks = 0
        self.asked_max = 0.0
        self.applied_max = 0.0
        self.inputs: set[float] = set()  # every input_torque the ODrive held at a tick

    def tick(self, rx: bytes = b"") -> None:
        imu = (self.theta, self.omega) if self.k % 10 == 0 else None
        _, torque, _ = self.fw.tick(self.t_us, imu=imu, rx=rx)
        st = self.od.state()
        asked = st["input_torque"]
        self.inputs.add(float(asked))
        if asked > 0.0 and st["armed"]:
            self.torque_ticks += 1
            self.asked_max = max(self.asked_max, asked)
            self.applied_max = max(self.applied_max, torque)
            if torque < asked * (1 - 1e-6):
                self.cut += 1
        self._plant(st)

    def run(self, ms: int, rx: bytes = b"") -> None:
        self.tick(rx)
        for _ in range(ms - 1):
            self.tick()

    def start(self, seq: int) -> int:
        """A Start, ticked until its Ack (the firmware arms the ODrive first); the Ack's status."""
        dec = P.FrameDecoder()
        rx = P.encode_frame(P.Start(), seq=seq)
        for _ in range(1100):
            imu = (self.theta, self.omega) if self.k % 10 == 0 else None
            tx, _, _ = self.fw.tick(self.t_us, imu=imu, rx=rx)
            rx = b""
            self._plant(self.od.state())
            for m in dec.feed(bytes(tx)):
                if isinstance(m, P.Ack) and m.req_seq == seq:
                    return int(m.status)
        return -1

    def _plant(self, st: dict) -> None:
        joint = max(0.0, self.gear * st["torque"])
        for _ in range(10):
            acc = -9.81 * math.sin(self.theta) - 0.05 * self.omega + joint
            self.omega += acc * 1e-4
            self.theta += self.omega * 1e-4
        self.t_us += 1000
        self.k += 1


def finding_watchdog_latch() -> None:
    s = Session()
    print(f"latch_axis_error_at_teensy_boot: {s.od.state()['error']:#x} hex")
    s.run(200)
    print(f"latch_firmware_errors_after_200ms: {s.fw.errors:#x} hex")
    s.run(1300)  # no odrivetool step: past the ODrive's DC calibration
    st = s.od.state()
    print(f"latch_state_after_1500ms: {st['state']} state (1 = idle until a Start)")
    print(f"latch_axis_error_after_1500ms: {st['error']:#x} hex")
    print(f"latch_driver_reason_after_1500ms: {s.fw.odrive()['driver_reason']} code (0 = can arm)")
    print(f"latch_start_status: {s.start(1)} status (0 = started)")
    print(f"latch_mode_after_start: {s.fw.mode} mode (1 = running)")
    print(f"latch_state_after_start: {s.od.state()['state']} state (8 = closed loop)")


def finding_torque_cap() -> None:
    for lim in (up.DEFAULT_CURRENT_LIM, up.RIG_SETUP["current_lim"]):
        s = Session({"current_lim": lim}, config={})  # rig config: motor_max 1 N*m
        s.run(1500)  # no odrivetool step
        tag = f"cap_{lim:g}A"
        print(f"{tag}_driver_cap: {s.fw.odrive()['driver_cap']:.4f} N*m")
        print(f"{tag}_driver_reason: {s.fw.odrive()['driver_reason']} code (9 = current_lim)")
        print(f"{tag}_start_status: {s.start(2)} status (1 = refused)")
        s.run(3000)
        print(f"{tag}_torque_ticks: {s.torque_ticks} ticks")
        print(f"{tag}_cut_ticks: {s.cut} ticks")
        print(f"{tag}_asked_max: {s.asked_max:.4f} N*m")
        print(f"{tag}_applied_max: {s.applied_max:.4f} N*m")


def finding_old_replies() -> None:
    for fmt in ("0.5.6", "0.5.3", "0.5.2"):
        s = Session(reply_format=fmt)
        s.run(1500)
        c = s.fw.counters()
        print(f"replies_{fmt}_missed: {c['odrive_missed_replies']} replies in 1.5 s")
        print(f"replies_{fmt}_driver_reason: {s.fw.odrive()['driver_reason']} code "
              "(0 = ok, 3 = firmware version)")
        print(f"replies_{fmt}_start_status: {s.start(1)} status (0 = started, 1 = refused)")


def _xor(text: str) -> int:
    x = 0
    for ch in text.encode():
        x ^= ch
    return x


def _damages(good: str) -> list[str]:
    """Each byte before the line end replaced by ';' or '!', or dropped."""
    out = []
    for i in range(len(good) - 1):
        out += [good[:i] + ";" + good[i + 1:], good[:i] + "!" + good[i + 1:], good[:i] + good[i + 1:]]
    return out


def _line(value: str, space: bool) -> str:
    body = f"c 0 {value}" + (" " if space else "")
    return f"{body}*{_xor(body)}\n"


def finding_damage() -> None:
    """Single-byte damages of one `c` line after a good one; then = 6d6c1be's format, now = ours.

    ran_other: the ODrive ran a torque that was neither the previous nor the
    asked one (a decimal prefix: same sign, smaller); larger: one of larger
    magnitude than both; zero_kept_old: a damaged stop (zero after 1 N*m) left
    the old torque in force until the next refresh (now the zero goes out twice).
    """
    od = up.upstream_odrive()
    for tag, space, twice in (("then", False, False), ("now", True, True)):
        ran_other = larger = kept = lines = 0
        for prev, asked in (("0.1000", "0.3000"), ("0.5000", "0.3000"), ("1.0000", "0.0000")):
            for bad in _damages(_line(asked, space)):
                od.rx(_line(prev, space).encode())
                od.step(3000)
                od.rx(bad.encode())
                od.step(3000)
                if twice and asked == "0.0000":
                    od.rx(_line(asked, space).encode())  # the firmware's second zero
                    od.step(3000)
                od.tx()
                got = od.state()["input_torque"]
                lines += 1
                p_, a_ = np.float32(float(prev)), np.float32(float(asked))
                ran_other += int(got not in (p_, a_))
                larger += int(abs(got) > max(abs(a_), abs(p_)))
                kept += int(asked == "0.0000" and got != 0.0)
        print(f"damage_{tag}_lines: {lines} lines")
        print(f"damage_{tag}_ran_other_torque: {ran_other} lines")
        print(f"damage_{tag}_larger_than_both: {larger} lines")
        print(f"damage_{tag}_zero_kept_old_torque: {kept} lines")


def session(swings: int) -> None:
    """Issue 22's session: boot after the ODrive, Start, swings, Stop, e-stop, motor failure, recovery."""
    s = Session(config={})  # the rig's config: motor_max 1 N*m, one-way cable
    s.run(1500)
    s.fw.take_uart()
    statuses = [s.start(1)]
    t_end = s.t_us + int(swings * 2.2e6)
    crossings = 0
    last_sign = 0
    while s.t_us < t_end and crossings < swings:
        s.run(1)
        sign = 1 if s.theta > 0 else -1
        if last_sign < 0 < sign:
            crossings += 1
        last_sign = sign
    print(f"session_swings: {crossings} swings")
    sent = {float(np.float32(float(ln.split()[2]))) for ln in s.fw.take_uart().decode().splitlines()
            if ln.startswith("c 0 ")}
    print(f"session_torque_values_sent: {len(sent)} values")
    print(f"session_torque_values_not_seen_at_odrive: {len(sent - s.inputs)} values")
    s.run(50, rx=P.encode_frame(P.Stop(), seq=2))
    idle_after_stop = s.od.state()["state"]
    statuses.append(s.start(3))
    s.run(200)
    s.run(50, rx=P.encode_frame(P.Estop(), seq=4))
    idle_after_estop = s.od.state()["state"]
    s.run(10, rx=P.encode_frame(P.ClearFaults(), seq=5))
    statuses.append(s.start(6))
    s.run(200)
    s.od.motor_fault(0x1000)
    s.run(100)
    faulted = int(bool(s.fw.errors & P.ErrorBit.MOTOR))
    s.run(60, rx=P.encode_frame(P.ClearFaults(), seq=7))
    statuses.append(s.start(8))
    s.run(500)
    c = s.fw.counters()
    print(f"session_start_statuses: {','.join(map(str, statuses))} status (0 = started)")
    print(f"session_state_after_stop: {idle_after_stop} state (1 = idle)")
    print(f"session_state_after_estop: {idle_after_estop} state (1 = idle)")
    print(f"session_motor_failure_latched: {faulted} bool")
    print(f"session_running_after_recovery: {int(s.fw.mode == P.Mode.RUNNING)} bool")
    print(f"session_missed_replies: {c['odrive_missed_replies']} replies")
    print(f"session_torque_ticks: {s.torque_ticks} ticks")
    print(f"session_cut_ticks: {s.cut} ticks")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="a 3-swing session (tests/test_benches.py)")
    args = ap.parse_args()
    finding_watchdog_latch()
    finding_torque_cap()
    finding_old_replies()
    finding_damage()
    session(3 if args.tiny else 20)


if __name__ == "__main__":
    main()

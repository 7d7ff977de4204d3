"""E-stop latency under a command flood, through the real firmware loop.

The firmware (the app loop compiled natively, ``_native.Firmware``) runs a
trial on a small pendulum; once the ODrive applies torque, the host writes a
flood of command frames and then one Estop, all at the same instant. The
figure is the time from that write to the first tick after which upstream
ODrive fw-v0.5.6 (built for the host, at 115200 baud behind the Teensy's
191-byte Serial1 buffer) applies zero torque with the e-stop latched. Prints ``name: value unit`` lines.
Run: ``python bench/bench_estop.py``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from legswing import _native  # noqa: E402
from legswing.host.twin import odrive_upstream as up  # noqa: E402
from legswing.host.wire import codec as P  # noqa: E402

TWO_WAY = {"motor_min": -20.0, "motor_max": 20.0}
GIVE_UP_TICKS = 20000
CONNECT_TICKS = 1000


class Bench:
    """Firmware + pendulum (I = 1 kg m^2, m g l = 9.81 N m), 1 kHz ticks."""

    def __init__(self) -> None:
        # Powered before the Teensy (its watchdog latched), a motor strong enough for TWO_WAY.
        self.fw = _native.Firmware(TWO_WAY, odrive=up.powered_odrive(up.STRONG_MOTOR_SETUP))
        self.t_us = 1000
        self.k = 0
        self.theta = 0.0
        self.omega = 0.0
        self.torque = 0.0
        self.gear = self.fw.config()["gear_ratio"] * self.fw.config()["motor_sign"]

    def tick(self, rx: bytes = b"") -> None:
        imu = (self.theta, self.omega) if self.k % 10 == 0 else None
        _, self.torque, _ = self.fw.tick(self.t_us, imu=imu, rx=rx)
        for _ in range(10):
            acc = -9.81 * math.sin(self.theta) - 0.05 * self.omega + self.torque * self.gear
            self.omega += acc * 1e-4
            self.theta += self.omega * 1e-4
        self.t_us += 1000
        self.k += 1


def flood_frames(kind: str, n: int) -> bytes:
    if kind == "get_param":
        return b"".join(P.encode_frame(P.GetParam(id=i % 40), seq=i) for i in range(n))
    if kind == "get_all_params":
        return b"".join(P.encode_frame(P.GetAllParams(), seq=i) for i in range(n))
    if kind == "set_param":  # refused while running (busy), each still answered
        return b"".join(P.encode_frame(P.SetParam(id=7, value=0.1), seq=i) for i in range(n))
    raise ValueError(kind)


def latency_ms(kind: str, n: int, phase: int) -> tuple[float, float]:
    """(host write -> ODrive at zero torque with the e-stop latched,
    Estop's last byte on the device -> e-stop latched in the core), in ms."""
    b = Bench()
    for _ in range(CONNECT_TICKS):  # the driver reads the drive's settings
        if b.fw.odrive()["driver_reason"] == P.OdriveReason.OK:
            break
        b.tick()
    b.tick(P.encode_frame(P.Start(), seq=1))
    for _ in range(CONNECT_TICKS):  # the Start arms the drive (closed loop), then the trial
        if b.torque != 0.0:
            break
        b.tick()
    if b.torque == 0.0:
        raise RuntimeError("the trial never applied torque")
    for _ in range(phase):  # where in the telemetry frame the write lands
        b.tick()
    flood = flood_frames(kind, n) + P.encode_frame(P.Estop(), seq=2)
    written = b.k
    arrived = latched = -1
    b.tick(flood)
    while b.k - written < GIVE_UP_TICKS:
        # the tick just run read everything on the device; did the Estop arrive?
        if arrived < 0 and b.fw.rx_waiting() == 0:
            arrived = b.k - 1
        if latched < 0 and b.fw.errors & P.ErrorBit.ESTOP:
            latched = b.k - 1
        if b.torque == 0.0 and latched >= 0:
            return float(b.k - written), float(latched - arrived + 1)  # ticks are 1 ms
        b.tick()
    return math.inf, math.inf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="0,100,1000,3000,10000",
                    help="flood sizes (frames ahead of the Estop), comma-separated")
    ap.add_argument("--tiny", action="store_true", help="a second or two of the same path (tests/test_benches.py runs it in CI)")
    args = ap.parse_args()
    sizes = [0, 100] if args.tiny else [int(s) for s in args.sizes.split(",")]
    worst = worst_device = 0.0
    for kind in ("get_param", "get_all_params", "set_param"):
        for n in sizes:
            runs = [latency_ms(kind, n, phase) for phase in range(5)]
            ms = max(r[0] for r in runs)
            device = max(r[1] for r in runs)
            worst, worst_device = max(worst, ms), max(worst_device, device)
            print(f"estop_write_to_zero_torque_{kind}_x{n}: {ms:.0f} ms", flush=True)
            print(f"estop_arrival_to_latch_{kind}_x{n}: {device:.0f} ms", flush=True)
    print(f"estop_write_to_zero_torque_worst: {worst:.0f} ms")
    print(f"estop_arrival_to_latch_worst: {worst_device:.0f} ms")


if __name__ == "__main__":
    main()

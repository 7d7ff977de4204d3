"""Fair polling: status polls and command latency with a torque that changes every tick.

The firmware's ODrive driver (``OdriveAscii``, ``_native.OdriveDriver``: the
call App::tick makes once per tick, with the Teensy's 191-byte Serial1
buffer) talks at the rig's 115200 baud to upstream ODrive fw-v0.5.6 built for
the host (``_native.UpstreamOdrive``, rig set-up, powered before the Teensy).
The App's laws hold a pulse constant, so the torque is given to the driver
directly: a new value every tick. Prints ``name: value unit`` lines:

- status polls (``r axis0.error`` / ``r axis0.current_state`` lines) per
  second and the smallest and largest gap between two;
- command latency: from the tick that decides a torque to the first tick
  after which upstream's ``input_torque_`` holds it (1 ms resolution, an
  upper bound), over the torques upstream took; and the age of the torque
  upstream holds, over every tick;
- then a stop (zero torque and disarm, as at an e-stop): the ticks until
  upstream applies no torque, after the run and then at STOP_PHASES points
  of the line pattern (re-armed in between): the largest.

Run: ``python bench/bench_odrive_poll.py [--seconds 10] [--tiny]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from legswing import _native  # noqa: E402
from legswing.host.target.odrive_build import OdriveBuildError  # noqa: E402
from legswing.host.twin import odrive_upstream as up  # noqa: E402

CONNECT_TICKS = 3000
STOP_TICKS = 1000
STOP_PHASES = 30  # stops after 5, 6, ... ticks of the sawtooth: each line of the pattern
STATUS_QUERIES = ("r axis0.error", "r axis0.current_state")  # not the settings read at connect
SAW_STEPS = 4000  # distinct torques: 0.1000 .. 0.4999 N*m, under the rig's 1.07 N*m cap


def torque_at(k: int) -> float:
    """A sawtooth, a new 1e-4 N*m step every tick (the driver's text quantum)."""
    return 0.1 + 1e-4 * (k % SAW_STEPS)


def arm(driver: object, t_us: int) -> int:
    """Ticks until the driver has upstream in closed loop (connect, clear the
    power-up latch, arm); the time after."""
    for _ in range(CONNECT_TICKS):
        driver.tick(t_us, 0.0)  # type: ignore[attr-defined]
        t_us += 1000
        if driver.ready:  # type: ignore[attr-defined]
            return t_us
    raise RuntimeError("the driver never connected to upstream's ODrive")


def run(seconds: float) -> dict[str, float]:
    odrive = up.powered_odrive()
    driver = _native.OdriveDriver(odrive)
    t_us = arm(driver, 1000)
    driver.take_uart()
    ticks = int(seconds * 1000)
    poll_ticks: list[int] = []
    decided: dict[float, int] = {}  # float32 of a torque -> the last tick that decided it
    latencies: list[int] = []
    ages: list[int] = []
    held = None
    for k in range(ticks):
        nm = torque_at(k)
        driver.tick(t_us, nm)
        t_us += 1000
        decided[float(np.float32(round(nm, 4)))] = k
        lines = driver.take_uart().decode(errors="replace").splitlines()
        poll_ticks += [k] * sum(ln.startswith(STATUS_QUERIES) for ln in lines)
        now = float(odrive.state()["input_torque"])  # after the wire up to this tick's start
        if now in decided:
            if now != held:
                latencies.append(k - decided[now])
                held = now
            ages.append(k - decided[now])
    zero_ms, t_us = stop_to_zero_ms(driver, odrive, t_us)
    phase_ms = []
    for phase in range(STOP_PHASES):
        for _ in range(100):  # idle, then armed again
            driver.tick(t_us, 0.0, False)
            t_us += 1000
        t_us = arm(driver, t_us)
        for k in range(5 + phase):
            driver.tick(t_us, torque_at(k))
            t_us += 1000
        ms, t_us = stop_to_zero_ms(driver, odrive, t_us)
        phase_ms.append(ms)
    gaps = np.diff(poll_ticks) if len(poll_ticks) > 1 else np.array([ticks])
    lat = np.array(latencies or [ticks])
    return {
        "polls_per_s": len(poll_ticks) / seconds,
        "poll_gap_min_ms": float(gaps.min()),
        "poll_gap_max_ms": float(gaps.max()),
        "torques_taken_per_s": len(latencies) / seconds,
        "latency_median_ms": float(np.median(lat)),
        "latency_p99_ms": float(np.percentile(lat, 99)),
        "latency_max_ms": float(lat.max()),
        "held_torque_age_max_ms": float(max(ages or [ticks])),
        "stop_to_zero_torque_ms": zero_ms,
        "stop_to_zero_torque_phases_max_ms": max(phase_ms),
        "missed_replies": float(driver.missed_replies),
        "driver_faulted": float(driver.faulted),
    }


def stop_to_zero_ms(driver: object, odrive: object, t_us: int) -> tuple[float, int]:
    """From the tick that stops (zero torque, disarm: what App::tick does at an
    e-stop) to the first tick after which upstream applies no torque, behind
    the lines the changing torque left in the buffer; and the time after."""
    for k in range(1, STOP_TICKS + 1):
        driver.tick(t_us, 0.0, False)  # type: ignore[attr-defined]
        t_us += 1000
        if odrive.state()["torque"] == 0.0:  # type: ignore[attr-defined]
            return float(k), t_us
    return float("inf"), t_us


UNITS = {"polls_per_s": "1/s", "torques_taken_per_s": "1/s", "missed_replies": "replies",
         "driver_faulted": "bool"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="measured time after connecting")
    ap.add_argument("--tiny", action="store_true", help="0.3 s (tests/test_benches.py runs it in CI)")
    args = ap.parse_args(argv)
    seconds = 0.3 if args.tiny else args.seconds
    if not 0.05 <= seconds <= 600:
        print("bench_odrive_poll: --seconds must be in [0.05, 600]", file=sys.stderr)
        return 2
    try:
        up.library()
    except OdriveBuildError as exc:
        print(f"bench_odrive_poll: {exc}", file=sys.stderr)
        return 2
    print(f"poll_seconds: {seconds:g} s")
    for name, value in run(seconds).items():
        unit = UNITS.get(name, "ms")
        text = f"{value:.0f}" if unit in ("bool", "replies") else f"{value:.1f}"
        key = name if name.startswith("poll") else f"poll_{name}"
        print(f"{key}: {text} {unit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

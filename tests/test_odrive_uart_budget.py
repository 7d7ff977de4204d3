"""The UART budget against upstream ODrive fw-v0.5.6 (built for the host).

The firmware's real driver (``_native.OdriveDriver``: OdriveAscii behind the
rig's 191-byte Serial1 buffer at 115200 baud) with a torque that changes
every tick: the torque upstream holds is never older than the bound of
docs/rig.md ("UART budget"), and a stop's zero reaches upstream's
``input_torque_`` within it (issue 22 item 4; before, both were ~17-20 ms
behind a full buffer of stale torques).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from legswing import _native
from legswing.host.twin import odrive_upstream as up
from tests.odrive_upstream_fixture import require_upstream_odrive

# docs/rig.md, "UART budget". A stop's zero: written at once, behind the rest
# of the line on the wire (at most 1.69 ms of the longest), then its own 16
# bytes (1.43 ms): 3.1 ms, seen at the 4 ms tick. The torque held: between two
# torque lines at most one poll (26 bytes): the next written within 5 ticks,
# there 1.43 ms later.
STOP_BOUND_MS = 4
AGE_BOUND_MS = 7


def _armed() -> tuple[Any, Any, int]:
    require_upstream_odrive()
    odrive = up.powered_odrive()
    driver = _native.OdriveDriver(odrive)
    t_us = 1000
    for _ in range(3000):  # connect, clear the power-up latch, closed loop
        driver.tick(t_us, 0.0)
        t_us += 1000
        if driver.ready:
            break
    assert driver.ready
    return odrive, driver, t_us


def _torque(k: int) -> float:
    return 0.1 + 1e-4 * k  # a new text quantum every tick


def test_torque_changing_every_tick_reaches_upstream_within_the_bound() -> None:
    odrive, driver, t_us = _armed()
    decided: dict[float, int] = {}
    ages = []
    for k in range(400):
        driver.tick(t_us, _torque(k))
        t_us += 1000
        decided[float(np.float32(round(_torque(k), 4)))] = k
        held = float(odrive.state()["input_torque"])
        if k >= 20:
            ages.append(k - decided[held])
    assert max(ages) <= AGE_BOUND_MS
    assert not driver.faulted and driver.missed_replies == 0


def _stop(driver: Any, odrive: Any, t_us: int) -> tuple[int, int]:
    """Zero and disarm (App::tick at an e-stop) until upstream's input_torque_
    is zero: (ms, time after)."""
    for ms in range(1, 40):
        driver.tick(t_us, 0.0, False)
        t_us += 1000
        if odrive.state()["input_torque"] == 0.0:
            return ms, t_us
    raise AssertionError("upstream never took the zero")


def test_stop_zero_reaches_upstream_within_the_bound_at_every_phase() -> None:
    odrive, driver, t_us = _armed()
    worst = 0
    for phase in range(60):  # the stop lands on every line of the pattern in turn
        for k in range(5 + phase):
            driver.tick(t_us, _torque(10 * phase + k))
            t_us += 1000
        assert odrive.state()["torque"] > 0.0
        ms, t_us = _stop(driver, odrive, t_us)
        worst = max(worst, ms)
        for _ in range(100):  # disarmed (idle), then armed again for the next phase
            driver.tick(t_us, 0.0, False)
            t_us += 1000
        for _ in range(1000):
            driver.tick(t_us, 0.0)
            t_us += 1000
            if driver.ready:
                break
        assert driver.ready
    assert worst <= STOP_BOUND_MS

"""Upstream ODrive fw-v0.5.6 as the twin's ODrive: built once, one copy per device.

:func:`upstream_odrive` builds the host library from the vendored tarball
(:mod:`legswing.host.target.odrive_build`, cached on disk; in a process the
path is looked up once) and boots one ``legswing._native.UpstreamOdrive``
with an odrivetool set-up (the keys of ``RIG_SETUP``). Give it to
``legswing._native.Firmware(..., odrive=...)`` and the firmware's real
``OdriveAscii`` driver talks to upstream's own UART server, ASCII parser,
axis state machine, watchdog and torque clamps at the baud rate.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from legswing.host.target.odrive_build import build_odrive

# docs/rig.md's odrivetool set-up. current_lim: the firmware's motor_max of
# 1 N*m needs 1 / (8.27 / 270) = 32.6 A; upstream's default 10 A caps the
# torque at 0.306 N*m (controller.cpp:289, motor.cpp:385-394).
DEFAULT_CURRENT_LIM = 10.0
RIG_SETUP: dict[str, Any] = {
    "current_lim": 35.0,
    "torque_constant": 8.27 / 270.0,
    "watchdog_timeout": 0.1,
    "enable_watchdog": True,
    "control_mode": 1,  # CONTROL_MODE_TORQUE_CONTROL
    "input_mode": 1,  # INPUT_MODE_PASSTHROUGH
    "enable_torque_mode_vel_limit": True,
    "vel_limit": 16.0,  # turn/s: vel_gain x (vel_limit - speed) keeps 1 N*m to 10 turn/s
    "baud": 115200,
}

# How long the twin's ODrive has been on when its Teensy resets: past the
# ODrive's 1.5 s DC calibration, so its axis thread runs (issue 22 measured
# the Teensy's first line 0.71 s after a common power-up).
ODRIVE_LEAD_S = 2.0

# A stronger motor for the tests' pendulum (I = 1 kg m^2, m g l = 9.81 N m),
# whose two-sided torques reach 20 N*m at the motor: with 1 N*m/A and 25 A
# upstream's torque-mode clamp (current_lim x torque_constant) is 25 N*m, and
# its torque-mode velocity limit (vel_gain 1/6 N*m per turn/s x vel_limit,
# controller.cpp:388-394) 33 N*m at rest.
STRONG_MOTOR_SETUP: dict[str, Any] = {"torque_constant": 1.0, "current_lim": 25.0,
                                      "vel_limit": 200.0}

AXIS_STATE_IDLE = 1
AXIS_STATE_CLOSED_LOOP_CONTROL = 8
AXIS_ERROR_WATCHDOG_TIMER_EXPIRED = 0x800


@functools.cache
def library() -> Path:
    """The host library's path (building it the first time; OdriveBuildError says why not)."""
    return build_odrive().library


def upstream_odrive(setup: dict[str, Any] | None = None, reply_format: str = "0.5.6") -> Any:
    """A freshly powered-up upstream ODrive with ``RIG_SETUP`` updated by ``setup``.

    ``reply_format`` "0.5.3" or "0.5.2" emulates those releases' replies on
    0.5.6's (bindings/odrive_upstream.hpp).
    """
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    return _native.UpstreamOdrive(str(library()), {**RIG_SETUP, **(setup or {})}, reply_format)


def powered_odrive(setup: dict[str, Any] | None = None, lead_s: float = ODRIVE_LEAD_S) -> Any:
    """An upstream ODrive that has been on for ``lead_s`` when its Teensy resets.

    Past its DC calibration and with its power-up watchdog latch set, as on
    the rig; the firmware's driver clears it and asks for closed loop.
    """
    odrive = upstream_odrive(setup)
    odrive.step(int(lead_s * 1e6))
    return odrive

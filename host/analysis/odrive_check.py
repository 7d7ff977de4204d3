"""The ODrive's settings as the firmware read them, the torque cap, and each mismatch with its fix.

The firmware's driver reads the ODrive's settings at connect and judges them
(firmware/lib/legswing_app/src/legswing/app/odrive_ascii.hpp); the OdriveInfo
reply carries what it read and the ranges it accepts, and every telemetry
frame its verdict (``motor_reason``). :func:`rows` turns an OdriveInfo into
one row per setting: the value read, what the firmware needs, and the
odrivetool line that fixes it. :func:`reason_line` says in one line why the
driver cannot arm, for a ``motor_reason`` code alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from legswing.host.wire import codec as P

SUPPORTED = ((0, 5, 4), (0, 5, 6))  # first and last supported release
RIG_TORQUE_CONSTANT = 8.27 / 270  # N*m/A: the D5065 at 270 KV (docs/rig.md)
SAVE = "; odrv0.save_configuration()"
RIG_MD = "docs/rig.md, ODrive set-up"


@dataclass(frozen=True)
class OdriveRow:
    name: str
    value: str  # as read
    wanted: str  # what the firmware accepts
    ok: bool
    fix: str = ""


def _onoff(v: Any) -> str:
    return "True" if int(v) == 1 else "False"


def current_lim_needed(motor_max: float, torque_constant: float) -> float:
    """The least current_lim (A, rounded up to 0.5 A) whose cap reaches motor_max."""
    if not torque_constant > 0:
        return math.nan
    # the firmware takes the %f text's rounding (5e-7) off both before multiplying
    need = motor_max / (torque_constant - 5e-7) + 5e-7
    return math.ceil(need * 2 + 1e-9) / 2


def rows(info: Mapping[str, Any]) -> list[OdriveRow]:
    """One row per setting the driver read (an OdriveInfo's fields), then the torque cap."""
    version = (int(info["fw_version_major"]), int(info["fw_version_minor"]),
               int(info["fw_version_revision"]))
    kt = float(info["torque_constant"])
    lim = float(info["current_lim"])
    motor_max = float(info["motor_max"])
    need_lim = current_lim_needed(motor_max, kt)
    wd = float(info["watchdog_timeout"])
    wd_lo, wd_hi = float(info["min_watchdog_timeout"]), float(info["max_watchdog_timeout"])
    vel, vel_min = float(info["vel_limit"]), float(info["min_vel_limit"])
    cap = float(info["motor_cap"])
    lo, hi = SUPPORTED
    out = [
        OdriveRow("firmware", ".".join(map(str, version)),
                  f"{'.'.join(map(str, lo))} .. {'.'.join(map(str, hi))}", lo <= version <= hi,
                  "upgrade the ODrive's firmware to 0.5.6 with odrivetool (`odrivetool dfu`), "
                  f"then set it up again ({RIG_MD})"),
        OdriveRow("axis0.motor.config.torque_constant", f"{kt:.6f} N*m/A",
                  f"> 0 (the rig's D5065: 8.27 / 270 = {RIG_TORQUE_CONSTANT:.6f})", kt > 5e-7,
                  f"odrv0.axis0.motor.config.torque_constant = 8.27 / 270{SAVE}"),
        OdriveRow("axis0.motor.config.current_lim", f"{lim:g} A",
                  f">= {need_lim:g} A (motor_max {motor_max:g} N*m / torque_constant)",
                  cap >= motor_max,
                  f"odrv0.axis0.motor.config.current_lim = {max(need_lim, 35.0):g}{SAVE} "
                  f"(upstream's default 10 A caps the torque at {10 * kt:.3f} N*m)"),
        OdriveRow("axis0.controller.config.control_mode", str(info["control_mode"]),
                  "1 (CONTROL_MODE_TORQUE_CONTROL)", int(info["control_mode"]) == 1,
                  f"odrv0.axis0.controller.config.control_mode = CONTROL_MODE_TORQUE_CONTROL{SAVE}"),
        OdriveRow("axis0.controller.config.input_mode", str(info["input_mode"]),
                  "1 (INPUT_MODE_PASSTHROUGH)", int(info["input_mode"]) == 1,
                  f"odrv0.axis0.controller.config.input_mode = INPUT_MODE_PASSTHROUGH{SAVE}"),
        OdriveRow("axis0.config.enable_watchdog", _onoff(info["enable_watchdog"]), "True",
                  int(info["enable_watchdog"]) == 1,
                  f"odrv0.axis0.config.enable_watchdog = True{SAVE} (a Teensy that dies must "
                  "leave the motor at zero torque)"),
        OdriveRow("axis0.config.watchdog_timeout", f"{wd:g} s", f"{wd_lo:g} .. {wd_hi:g} s",
                  wd_lo <= wd <= wd_hi, f"odrv0.axis0.config.watchdog_timeout = 0.1{SAVE}"),
        OdriveRow("axis0.controller.config.enable_torque_mode_vel_limit",
                  _onoff(info["enable_torque_mode_vel_limit"]), "True",
                  int(info["enable_torque_mode_vel_limit"]) == 1,
                  f"odrv0.axis0.controller.config.enable_torque_mode_vel_limit = True{SAVE}"),
        OdriveRow("axis0.controller.config.vel_limit", f"{vel:g} turn/s", f">= {vel_min:g} turn/s",
                  vel >= vel_min, f"odrv0.axis0.controller.config.vel_limit = {max(vel_min, 10):g}{SAVE}"),
    ]
    cap_row = OdriveRow("torque cap", f"{cap:.4f} N*m",
                        f"min(motor_max {motor_max:g}, current_lim x torque_constant "
                        f"{lim * kt:.4f}) = motor_max", cap >= motor_max,
                        "raise current_lim (the row above)")
    return [*out, cap_row]


_REASONS: dict[int, str] = {
    P.OdriveReason.OK: "the ODrive's settings are good; the firmware can arm it",
    P.OdriveReason.READING: "the firmware is still reading the ODrive's settings (wait a second)",
    P.OdriveReason.SILENT: "the ODrive does not answer: check the UART wiring (Teensy TX1 -> "
    "ODrive GPIO2, RX1 <- GPIO1, 115200 baud, common ground) and the ODrive's power",
    P.OdriveReason.FIRMWARE_VERSION: "ODrive firmware outside 0.5.4 .. 0.5.6: upgrade it to 0.5.6 "
    "with odrivetool (`odrivetool dfu`)",
    P.OdriveReason.CONTROL_MODE: "not in torque control: odrv0.axis0.controller.config.control_mode "
    "= CONTROL_MODE_TORQUE_CONTROL",
    P.OdriveReason.INPUT_MODE: "input mode not passthrough: odrv0.axis0.controller.config.input_mode "
    "= INPUT_MODE_PASSTHROUGH",
    P.OdriveReason.WATCHDOG_OFF: "the ODrive's watchdog is off: odrv0.axis0.config.enable_watchdog = True",
    P.OdriveReason.WATCHDOG_TIMEOUT: "watchdog_timeout out of range: "
    "odrv0.axis0.config.watchdog_timeout = 0.1",
    P.OdriveReason.TORQUE_CONSTANT: "torque_constant not set: "
    "odrv0.axis0.motor.config.torque_constant = 8.27 / 270",
    P.OdriveReason.CURRENT_LIM: "current_lim caps the torque below motor_max: "
    "odrv0.axis0.motor.config.current_lim = 35",
    P.OdriveReason.VEL_LIMIT: "torque-mode velocity limit off or too low: "
    "odrv0.axis0.controller.config.enable_torque_mode_vel_limit = True, vel_limit = 10",
    P.OdriveReason.AXIS_ERROR: "the ODrive reports an axis error: `legswing clear` clears it "
    "(read `odrv0.axis0.error` in odrivetool if it comes back)",
    P.OdriveReason.NOT_CLOSED_LOOP: "the ODrive did not enter or left closed loop: check its "
    "calibration (`odrv0.axis0.motor.config.pre_calibrated`, encoder) in odrivetool",
    P.OdriveReason.SIMULATED: "no ODrive: the motor is simulated",
}


def reason_line(code: int) -> str:
    """What the firmware's ``motor_reason`` code means, with its fix, in one line."""
    return _REASONS.get(int(code), f"unknown ODrive reason code {int(code)}: update legswing")


"""The guided rig check: a free swing by hand, recorded, then judged from its telemetry.

``legswing check --port PORT`` records a few seconds of the firmware's
telemetry while the user swings the disarmed pendulum by hand and lets it
go, then checks, each finding with its fix:

- the IMU delivers fresh samples at its 100 Hz without bus errors;
- every 1 ms tick fits its period (``loop_max_us`` < 1000, no overruns) and no
  telemetry frame was lost;
- the pendulum moved (otherwise nothing else can be judged);
- θ̇ has the sign of dθ/dt (the axis and sign of the gyro match the angle's);
- θ = 0 is the bottom: a free pendulum is fastest at its lowest point, so at
  every speed peak |θ| must be small, and the crossings go both ways;
- the ODrive answers and is in the expected state (``motor_state`` in the
  telemetry: idle or closed loop disarmed, closed loop armed; silent, an axis
  error or a calibration in progress fail).

The verdict is pass only if every check passes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from legswing.host.run.read import Run
from legswing.host.wire import codec as P

IMU_RATE_HZ = (90.0, 110.0)  # BNO055 fusion output: 100 Hz
TICK_US = 1000
MIN_RANGE_RAD = 0.1  # less motion than this: "swing it"
BOTTOM_TOL_RAD = 0.05  # |theta| at the speed peaks (about 3 degrees)
MIN_OMEGA = 0.3  # rad/s: slower samples say little about the sign
SIGN_AGREEMENT = 0.9
SPAN = 5  # fresh samples over which dθ/dt is taken (50 ms at 100 Hz)

CONFIG_FILE = "firmware/lib/legswing_app/src/legswing/app/config.cpp"


@dataclass(frozen=True)
class Finding:
    name: str
    ok: bool
    measured: str
    fix: str = ""  # what to do when not ok

    def line(self) -> str:
        head = f"{'PASS' if self.ok else 'FAIL'}  {self.name}: {self.measured}"
        return head if self.ok else f"{head}\n      fix: {self.fix}"


def _col(run: Run, name: str) -> npt.NDArray[np.float64]:
    return run.array(name)


def _last(values: npt.NDArray[np.float64]) -> float:
    finite = values[~np.isnan(values)]
    return float(finite[-1] - finite[0]) if finite.size else 0.0


def check_run(run: Run, *, armed: bool = False) -> list[Finding]:
    """The findings of a recorded free swing (see the module docstring)."""
    t_us = _col(run, "t_us")
    if t_us.size < 200:
        return [Finding("telemetry", False, f"only {t_us.size} ticks recorded",
                        "is the legswing firmware running on that port? record longer "
                        "(--duration)")]
    step = np.bitwise_and(np.diff(t_us.astype(np.int64)), 0xFFFFFFFF)
    t = np.concatenate(([0], np.cumsum(step))) * 1e-6
    seconds = float(t[-1]) + TICK_US * 1e-6
    findings = [_imu(run, seconds), _timing(run), *_motion(run, t, seconds), _odrive(run, armed)]
    return findings


def _imu(run: Run, seconds: float) -> Finding:
    fresh = _col(run, "fresh")
    rate = float(np.nansum(fresh)) / seconds
    bus_errors = _last(_col(run, "imu_errors"))
    ok = IMU_RATE_HZ[0] <= rate <= IMU_RATE_HZ[1] and bus_errors == 0
    return Finding("IMU rate", ok, f"{rate:.1f} fresh samples/s (expected 100), "
                   f"{bus_errors:.0f} bus errors",
                   "check the BNO055 wiring (SDA 18, SCL 19, RST 2, 3.3 V, pull-ups on long "
                   "leads) and that it is in NDOF mode; docs/rig.md, Wiring")


def _timing(run: Run) -> Finding:
    loop_max = _col(run, "loop_max_us")
    worst = float(np.nanmax(loop_max)) if np.any(~np.isnan(loop_max)) else float("nan")
    overruns = _last(_col(run, "overruns"))
    dropped = int(run.sidecar.get("counters", {}).get("dropped_frames", 0))
    ok = worst < TICK_US and overruns == 0 and dropped == 0
    return Finding("loop timing", ok, f"longest tick {worst:.0f} us (period {TICK_US} us), "
                   f"{overruns:.0f} overruns, {dropped} telemetry frames lost",
                   "a tick that overruns is usually a blocking I2C read (BNO055 held the bus: "
                   "power-cycle it) or a host that does not read the USB port fast enough")


def _motion(run: Run, t: npt.NDArray[np.float64], seconds: float) -> list[Finding]:
    theta = _col(run, "theta")
    omega = _col(run, "omega")
    fresh = _col(run, "fresh") == 1
    span = float(np.nanmax(theta) - np.nanmin(theta))
    if span < MIN_RANGE_RAD:
        return [Finding("motion", False, f"θ moved over {span:.3f} rad only",
                        "swing the pendulum by hand (about 30 degrees) and let it go while "
                        "the check records")]
    out = [Finding("motion", True, f"θ spans {span:.2f} rad over {seconds:.1f} s")]
    # dθ/dt over SPAN fresh samples (50 ms: well above the angle's noise), against the
    # mean θ̇ over the same samples.
    idx = np.flatnonzero(fresh)
    th, om, ts = theta[idx], omega[idx], t[idx]
    if th.size <= SPAN:
        return [*out, Finding("θ̇ sign", False, f"only {th.size} fresh IMU samples",
                              "record longer (--duration)")]
    dtheta = (th[SPAN:] - th[:-SPAN]) / (ts[SPAN:] - ts[:-SPAN])
    om_mid = np.convolve(om, np.ones(SPAN + 1) / (SPAN + 1), mode="valid")
    moving = np.abs(om_mid) > MIN_OMEGA
    agree = float(np.mean(np.sign(dtheta[moving]) == np.sign(om_mid[moving]))) if moving.any() else 0.0
    out.append(Finding(
        "θ̇ sign", agree >= SIGN_AGREEMENT,
        f"θ̇ has the sign of dθ/dt in {100 * agree:.0f} % of {int(moving.sum())} moving samples",
        f"θ̇ has the opposite sign: flip omega_sign (or pick the right omega_axis) in "
        f"rig_config(), {CONFIG_FILE}, and reflash"))
    out.append(_bottom(th, om))
    return out


def _bottom(theta: npt.NDArray[np.float64], omega: npt.NDArray[np.float64]) -> Finding:
    """|θ| at each speed peak between turning points (θ̇ = 0): a free pendulum's bottom."""
    turns = np.flatnonzero(np.sign(omega[1:]) != np.sign(omega[:-1]))
    peaks: list[float] = []
    for a, b in zip(turns[:-1], turns[1:]):
        if b - a < 5:
            continue
        k = a + int(np.argmax(np.abs(omega[a:b])))
        peaks.append(float(theta[k]))
    if len(peaks) < 2:
        return Finding("θ = 0 at the bottom", False, f"{len(peaks)} swing(s) through the bottom seen",
                       "let it swing freely through the bottom at least twice while recording")
    offset = float(np.median(peaks))
    both_ways = bool(np.any(np.diff(np.sign(omega[turns[0]:turns[-1]])) != 0))
    ok = abs(offset) < BOTTOM_TOL_RAD and both_ways
    return Finding("θ = 0 at the bottom", ok,
                   f"θ at the fastest point of {len(peaks)} half swings: median {offset:+.3f} rad "
                   f"(tolerance ±{BOTTOM_TOL_RAD})",
                   f"the bottom reads {offset:+.3f} rad: add {offset:+.3f} × theta_sign to "
                   f"theta_offset in rig_config(), {CONFIG_FILE} (`legswing config` shows the "
                   "value now), and reflash")


_WIRING = ("check the UART (Teensy TX1 -> ODrive GPIO2, RX1 <- GPIO1, 115200 baud, common "
           "ground) and that the ODrive is powered and on axis 0")


def _odrive(run: Run, armed: bool) -> Finding:
    """The ODrive's state as the firmware's driver last heard it (Telemetry.motor_state)."""
    states = _col(run, "motor_state")
    seen = states[~np.isnan(states)].astype(np.int64)
    if not seen.size:
        return Finding("ODrive", False, "no motor state in the telemetry",
                       "update the firmware: its protocol is older than this legswing")
    state = int(seen[-1])
    known = {int(m) for m in P.MotorState}
    name = P.MotorState(state).name.lower().replace("_", " ") if state in known else f"code {state}"
    if state == P.MotorState.SIMULATED:
        return Finding("ODrive", True, "SIH image: the motor is simulated, no ODrive is driven")
    if state == P.MotorState.SILENT:
        return Finding("ODrive", False, "does not answer the firmware's queries", _WIRING)
    if state == P.MotorState.AXIS_ERROR:
        return Finding("ODrive", False, "answers with an axis error",
                       "read `odrv0.axis0.error` in odrivetool, fix its cause, "
                       "`odrv0.clear_errors()`, then run the check again")
    if armed:
        ok = state == P.MotorState.CLOSED_LOOP
        return Finding("ODrive", ok, f"answers, {name}" + ("" if ok else " (armed: expected "
                       "closed loop)"), "" if ok else "enter closed loop: "
                       "`odrv0.axis0.requested_state = AXIS_STATE_CLOSED_LOOP_CONTROL`")
    if state == P.MotorState.OTHER:
        return Finding("ODrive", False, "answers, but is neither idle nor in closed loop "
                       "(calibrating?)", "wait for the ODrive to finish, then run the check again")
    return Finding("ODrive", True, f"answers, {name}"
                   + ("" if state == P.MotorState.IDLE else " (the motor was never commanded; "
                      "unhook the cable or idle the axis before swinging by hand)"))


def verdict(findings: list[Finding]) -> bool:
    return all(f.ok for f in findings)

"""The guided rig check: a free swing by hand, recorded, then judged from its telemetry.

``legswing check --port PORT`` records a few seconds of the firmware's
telemetry while the user swings the disarmed pendulum by hand and lets it
go, then checks, each finding with its fix:

- the IMU delivers fresh samples at its 100 Hz without bus errors;
- every 1 ms tick fits its period (``loop_max_us`` < 1000, no overruns) and no
  telemetry frame was lost;
- no trial ran while it recorded: a trial's torque moves the fastest point off
  the bottom, so nothing about the mounting is judged then (the ``mode``
  column; the check refuses and says to stop the trial);
- the pendulum moved (otherwise nothing else can be judged);
- θ̇ has the sign of dθ/dt (the axis and sign of the gyro match the angle's);
- θ = 0 is the bottom: a free pendulum is fastest at its lowest point, so at
  every speed peak |θ| must be small, and the crossings go both ways;
- the ODrive answers and is in the expected state (``motor_state`` in the
  telemetry: idle or closed loop disarmed, closed loop armed; silent, an axis
  error or a calibration in progress fail);
- each ODrive setting the firmware read at connect (the OdriveInfo reply in
  the sidecar: version, torque_constant, current_lim, modes, watchdog,
  torque-mode velocity limit) and the torque cap, each mismatch with its
  odrivetool fix (:mod:`legswing.host.analysis.odrive_check`); without that
  reply, the firmware's verdict (``motor_reason``) in one line.

The mounting checks are skipped on the SIH image (``motor_state``
simulated): its IMU model undoes rig_config() by construction, and until a
Start it holds its pendulum frozen at the initial state (the paper plant: θ
0 at 3.58 rad/s), which no hand can swing. A fix is printed only where the
data supports it: the θ offset only from a free swing whose fastest points
agree in both directions.

The verdict is pass only if every check passes (skipped ones count as passed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from legswing.host.analysis import odrive_check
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
    skipped: bool = False  # not judged (ok stays True): ``measured`` says why

    def line(self) -> str:
        label = "SKIP" if self.skipped else "PASS" if self.ok else "FAIL"
        head = f"{label}  {self.name}: {self.measured}"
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
    findings = [_imu(run, seconds), _timing(run)]
    trial = _trial(run)
    settings = odrive_settings(run)
    if trial is not None:  # a driven pendulum says nothing about the mounting
        return [*findings, trial, _odrive(run, True), *settings]
    if _simulated(run):
        return [*findings, _sih_mounting(run), _odrive(run, armed)]
    return [*findings, *_motion(run, t, seconds), _odrive(run, armed), *settings]


def odrive_settings(run: Run) -> list[Finding]:
    """The ODrive's settings as the firmware read them, one finding each (module docstring)."""
    info = run.sidecar.get("odrive")
    if info and int(info.get("complete", 0)) == 1:
        return [Finding(f"ODrive {r.name}", r.ok, f"{r.value} (wanted {r.wanted})", r.fix)
                for r in odrive_check.rows(info)]
    reasons = _col(run, "motor_reason") if "motor_reason" in run.columns else np.array([])
    seen = reasons[~np.isnan(reasons)]
    if not seen.size:
        return []
    code = int(seen[-1])
    ok = code in (P.OdriveReason.OK, P.OdriveReason.SIMULATED)
    return [Finding("ODrive settings", ok, odrive_check.reason_line(code),
                    "" if ok else "fix the setting named, then power-cycle the Teensy "
                    "(it reads the ODrive's settings at connect)")]


def _trial(run: Run) -> Finding | None:
    """A refusal when the core ran a trial in any recorded frame (the ``mode`` snapshot)."""
    mode = _col(run, "mode")
    seen = mode[~np.isnan(mode)]
    running = int(np.sum(seen == P.Mode.RUNNING))
    if not running:
        return None
    return Finding("no trial running", False,
                   f"a trial ran in {running} of {seen.size} telemetry frames: the controller "
                   "drove the pendulum, so θ̇ sign and θ = 0 at the bottom were not judged",
                   "stop the trial (`legswing stop --port PORT`), disarm the motor, swing the "
                   "pendulum by hand and run the check again")


def _simulated(run: Run) -> bool:
    states = _col(run, "motor_state")
    seen = states[~np.isnan(states)]
    return bool(seen.size) and bool(np.all(seen == P.MotorState.SIMULATED))


def _sih_mounting(run: Run) -> Finding:
    """On the SIH image the mounting checks have nothing to judge (module docstring)."""
    theta = _col(run, "theta")
    omega = _col(run, "omega")
    span = float(np.nanmax(theta) - np.nanmin(theta))
    speed = float(np.nanmedian(omega))
    held = ""
    if span < MIN_RANGE_RAD and abs(speed) > MIN_OMEGA:  # no free pendulum stays put at speed
        held = (f"; the pendulum is held until a Start (θ stays at "
                f"{float(np.nanmedian(theta)):+.3f} rad while θ̇ reads {speed:.2f} rad/s: the "
                "frozen initial state), so nothing can be swung by hand")
    elif span < MIN_RANGE_RAD:
        held = "; the simulated pendulum hangs still, and no hand can swing it"
    return Finding("mounting", True, "SIH image: its IMU is simulated and undoes rig_config(), "
                   "so θ̇ sign and θ = 0 at the bottom hold by construction" + held, skipped=True)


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
    out.append(_bottom(th, om, run.sidecar.get("config") or {}))
    return out


def _bottom(theta: npt.NDArray[np.float64], omega: npt.NDArray[np.float64],
            config: dict[str, float] | None = None) -> Finding:
    """θ at each speed peak between turning points (θ̇ = 0): a free pendulum's bottom.

    A mounting offset moves the peaks of both directions alike; a hand, the
    cable or a torque on the pendulum moves them apart or scatters them. The
    offset fix is given only when the two directions agree (within the
    tolerance) and the peaks do not scatter by more than it.
    """
    turns = np.flatnonzero(np.sign(omega[1:]) != np.sign(omega[:-1]))
    peaks: list[float] = []
    rising: list[bool] = []
    for a, b in zip(turns[:-1], turns[1:]):
        if b - a < 5:
            continue
        k = a + int(np.argmax(np.abs(omega[a:b])))
        peaks.append(float(theta[k]))
        rising.append(bool(omega[k] > 0))
    name = "θ = 0 at the bottom"
    if len(peaks) < 2 or all(rising) or not any(rising):
        return Finding(name, False, f"{len(peaks)} swing(s) through the bottom seen, "
                       f"{sum(rising)} of them one way",
                       "let it swing freely through the bottom, both ways, at least twice while "
                       "recording")
    values = np.array(peaks)
    way = np.array(rising)
    offset = float(np.median(values))
    up, down = float(np.median(values[way])), float(np.median(values[~way]))
    scatter = float(np.median(np.abs(values - offset)))
    measured = (f"θ at the fastest point of {len(peaks)} half swings: median {offset:+.3f} rad "
                f"(tolerance ±{BOTTOM_TOL_RAD}; {up:+.3f} swinging up, {down:+.3f} down)")
    if abs(up - down) > BOTTOM_TOL_RAD or scatter > BOTTOM_TOL_RAD:
        return Finding(name, False, measured + ": the directions disagree or the peaks scatter, "
                       "so the swing was not free",
                       "let go of the pendulum (hands off, cable unhooked, motor idle) and let it "
                       "swing by itself while the check records; no offset can be read from this "
                       "recording")
    if abs(offset) < BOTTOM_TOL_RAD:
        return Finding(name, True, measured)
    return Finding(name, False, measured, _offset_fix(offset, config or {}))


def _offset_fix(offset: float, config: dict[str, float]) -> str:
    """theta = theta_sign * (raw - theta_offset): the bottom reads 0 with offset += sign * offset."""
    where = f"rig_config(), {CONFIG_FILE}, and reflash"
    sign, now = config.get("theta_sign"), config.get("theta_offset")
    if sign in (1, -1) and now is not None:
        new = float(now) + float(sign) * offset
        return (f"the bottom reads {offset:+.3f} rad: set theta_offset to {new:.3f} "
                f"(now {float(now):.3f}, theta_sign {int(sign):+d}) in {where}")
    return (f"the bottom reads {offset:+.3f} rad: add {offset:+.3f} × theta_sign to theta_offset "
            f"in {where} (`legswing config` shows the value now)")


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
                       "closed loop)"), "" if ok else "the firmware arms the ODrive itself, "
                       "only while a trial runs (Start): run the check without --armed")
    if state == P.MotorState.OTHER:
        return Finding("ODrive", False, "answers, but is neither idle nor in closed loop "
                       "(calibrating?)", "wait for the ODrive to finish, then run the check again")
    return Finding("ODrive", True, f"answers, {name}"
                   + ("" if state == P.MotorState.IDLE else " (the motor was never commanded; "
                      "unhook the cable or idle the axis before swinging by hand)"))


def verdict(findings: list[Finding]) -> bool:
    return all(f.ok for f in findings)

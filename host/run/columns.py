"""The columns of a run's ``ticks.csv``: one row per 1 kHz control tick.

Names are valid MATLAB and pandas identifiers; units in legswing.host.run.units
(each run folder's units.json) and in the comments below. Which
cells a row fills (empty = not reported for this tick, NaN to pandas and
MATLAB):

- every tick: host and frame bookkeeping, the core Input exactly as the
  firmware passed it to ``core_step`` (t_us, theta, omega, fresh,
  hw_faults), and event / acted / adapted (the telemetry lists every tick
  where one of them is non-zero, so they are known for all ticks);
- a tick preceded by a core command: op, op_param, op_value, op_status;
- a decision tick (event, new pulse or adaptation): event_lag, z,
  pred_error, u_cmd, u_applied and every â, b̂, ĉ after the tick;
- the last tick of each frame: the state snapshot (theta_f, omega_f,
  u_cmd, u_applied, â, b̂, ĉ, mode, errors) and the firmware counters.
"""

from __future__ import annotations

# (name, kind): "i" integer, "f" float (written with repr: exact)
COLUMNS: tuple[tuple[str, str], ...] = (
    ("host_s", "f"),  # host monotonic time of reading the frame, s since the run started
    ("seq", "i"),  # telemetry sequence number of the frame
    ("tick", "i"),  # index of the tick within its frame, 0..4
    ("t_us", "i"),  # device tick time (us, wraps at 2^32)
    ("theta", "f"),  # core Input: rad
    ("omega", "f"),  # core Input: rad/s
    ("fresh", "i"),  # core Input: 1 = new IMU sample, 0 = repeat
    ("hw_faults", "i"),  # core Input: hardware error bits
    ("op", "i"),  # core command applied just before this tick (Op code)
    ("op_param", "i"),  # set_param: parameter id
    ("op_value", "f"),  # set_param: value asked for
    ("op_status", "i"),  # ParamStatus / CommandStatus of the op, 0 = applied
    ("event", "i"),  # 0, +1 rising, -1 falling bottom crossing
    ("acted", "i"),  # 1 = a new torque pulse was set on this tick
    ("adapted", "i"),  # model number 1..3 adapted on this tick, 0 none
    ("event_lag", "f"),  # s from the interpolated crossing to its detection
    ("z", "f"),  # performance variable at the event (J or rad/s)
    ("pred_error", "f"),  # e(k) of the adaptation (eq. 2)
    ("u_cmd", "f"),  # joint torque asked for (N*m)
    ("u_applied", "f"),  # joint torque applied after saturation (N*m)
    ("a1", "f"), ("b1", "f"), ("c1", "f"),
    ("a2", "f"), ("b2", "f"), ("c2", "f"),
    ("a3", "f"), ("b3", "f"), ("c3", "f"),
    ("theta_f", "f"),  # filtered theta after the tick (rad)
    ("omega_f", "f"),  # filtered omega (rad/s)
    ("mode", "i"),  # 0 idle, 1 running, 2 fault
    ("errors", "i"),  # latched core error bits
    ("app_flags", "i"),  # firmware status bits
    ("motor_state", "i"),  # MotorState: 0 silent, 1 idle, 2 closed loop, 3 axis error, 4 other, 5 simulated
    ("motor_torque", "f"),  # last ODrive torque command (N*m at the motor shaft)
    ("motor_cmds", "i"),  # ODrive torque commands since boot
    ("motor_asked", "f"),  # motor torque the firmware asked of the driver (N*m, motor shaft)
    ("motor_cap", "f"),  # the driver's cap: min(motor_max, current_lim x torque_constant); 0 unread
    ("motor_reason", "i"),  # OdriveReason: why the driver cannot arm (0 = it can)
    ("loop_max_us", "i"),  # longest tick since the previous frame (us)
    ("overruns", "i"),  # overrun or missed ticks since boot
    ("imu_samples", "i"),  # fresh IMU samples since boot
    ("imu_errors", "i"),  # IMU bus errors since boot
    ("tx_dropped", "i"),  # telemetry frames the firmware could not send, since boot
)
NAMES: tuple[str, ...] = tuple(n for n, _ in COLUMNS)
COLUMN_KINDS: dict[str, str] = dict(COLUMNS)
INDEX: dict[str, int] = {n: i for i, n in enumerate(NAMES)}

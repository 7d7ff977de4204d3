"""No accepted set_param sequence keeps torque on after the sensor dies.

The real firmware loop (``_native.Firmware``, on upstream ODrive fw-v0.5.6
built for the host) takes random set_param
sequences (values at the table's bounds, beyond them, 1e300, tiny, random),
keeps whatever it accepts, starts a trial on a small pendulum, and then the
IMU stops delivering. Whatever was accepted, the torque is zero from
stale_timeout's table maximum (0.5 s) plus the ODrive UART's few ms on, with a
fault latched. Before the bounds, t_s = stale_timeout = theta_max =
omega_max = 1e300 kept torque on for 29 000 ticks.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legswing import _native
from legswing.host.wire import codec as p
from legswing.sim.reference.params import PARAM_IDS, PARAM_TABLE
from tests.test_firmware import CONNECT_TICKS, odrive_firmware

TWO_WAY = {"motor_min": -20.0, "motor_max": 20.0}
STALE_MAX_TICKS = int(PARAM_TABLE[PARAM_IDS["stale_timeout"]].max * 1000)  # 500
UART_SLACK_TICKS = 5  # the zero-torque line crossing the 115200-baud UART
TRIED = {"examples": 0, "running_at_death": 0, "sets_accepted": 0}
SAFETY = ["t_s", "stale_timeout", "theta_max", "omega_max", "theta_arm", "torque_limit",
          "u_max", "u_min", "u0", "alpha_theta", "alpha_omega", "eps", "b1", "b1_lo", "b1_hi"]


@st.composite
def _value(draw: st.DrawFn, pid: int) -> float:
    info = PARAM_TABLE[pid]
    return draw(st.one_of(
        st.sampled_from([info.min, info.max, 1e300, -1e300, 1e-310, 0.0, info.default]),
        st.floats(info.min, info.max),
        st.floats(allow_nan=False, allow_infinity=False),
    ))


@st.composite
def _sets(draw: st.DrawFn) -> list[tuple[int, float]]:
    ids = st.one_of(st.sampled_from([PARAM_IDS[n] for n in SAFETY]),
                    st.integers(0, len(PARAM_TABLE) - 1))
    out = []
    for pid in draw(st.lists(ids, min_size=1, max_size=12)):
        out.append((pid, draw(_value(pid))))
    return out


class Pendulum:
    def __init__(self, fw: _native.Firmware) -> None:
        self.fw, self.t, self.k = fw, 1000, 0
        self.theta = self.omega = self.torque = 0.0
        self.gear = fw.config()["gear_ratio"] * fw.config()["motor_sign"]

    def tick(self, rx: bytes = b"", imu_alive: bool = True) -> None:
        imu = (self.theta, self.omega) if imu_alive and self.k % 10 == 0 else None
        _, self.torque, _ = self.fw.tick(self.t, imu=imu, rx=rx)
        for _ in range(10):
            acc = -9.81 * math.sin(self.theta) - 0.05 * self.omega + self.torque * self.gear
            self.omega += acc * 1e-4
            self.theta += self.omega * 1e-4
        self.t += 1000
        self.k += 1

    def connect(self) -> None:
        for _ in range(CONNECT_TICKS):  # the driver reads the drive's settings
            if self.fw.odrive()["driver_reason"] == p.OdriveReason.OK:
                return
            self.tick()
        raise AssertionError("the driver never connected")


@given(_sets(), st.integers(0, 300))
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_no_accepted_set_keeps_torque_on_after_the_imu_dies(sets, alive_ticks):
    fw = odrive_firmware(TWO_WAY)
    rig = Pendulum(fw)
    rig.connect()
    applied = fw.counters()["commands_applied"]
    for i, (pid, value) in enumerate(sets):
        rig.tick(p.encode_frame(p.SetParam(id=pid, value=value), seq=10 + i))
    TRIED["sets_accepted"] += fw.counters()["commands_applied"] - applied
    rig.tick(p.encode_frame(p.Start(), seq=99))
    for _ in range(alive_ticks):
        rig.tick()
    TRIED["examples"] += 1
    TRIED["running_at_death"] += fw.mode == p.Mode.RUNNING
    for k in range(STALE_MAX_TICKS + UART_SLACK_TICKS + 50):
        rig.tick(imu_alive=False)
        if k >= STALE_MAX_TICKS + UART_SLACK_TICKS:
            assert rig.torque == 0.0, (k, fw.params())
            assert fw.mode != p.Mode.RUNNING
    assert fw.errors != 0 or fw.mode == p.Mode.IDLE


def test_the_attacks_1e300_values_are_refused():
    fw = odrive_firmware(TWO_WAY)
    rig = Pendulum(fw)
    rig.connect()
    dec = p.FrameDecoder()
    for i, name in enumerate(["t_s", "stale_timeout", "theta_max", "omega_max"]):
        out, _, _ = fw.tick(rig.t, rx=p.encode_frame(p.SetParam(id=PARAM_IDS[name], value=1e300),
                                                     seq=i))
        rig.t += 1000
        replies = [m for m in dec.feed(out) if isinstance(m, p.ParamValue)]
        assert [r.status for r in replies] == [p.ParamStatus.RANGE], name


def test_safety_figures():
    # runs after the property test in file order: it must have tried real trials
    print(f"\nsafety property: {TRIED['examples']} examples, {TRIED['sets_accepted']} set_param "
          f"accepted, {TRIED['running_at_death']} running when the IMU died")
    if TRIED["examples"]:
        assert TRIED["running_at_death"] > TRIED["examples"] // 4

"""The portable firmware loop (legswing::app::App) through its native binding.

legswing._native.Firmware is the real App with simulated IMU, USB link and
clock (bindings/firmware.cpp), its OdriveAscii driver talking at the baud rate
to upstream ODrive fw-v0.5.6 itself (host/twin/odrive_upstream.py), powered
before the Teensy as on the rig; the tests of the host side alone run it with
no motor driver. These tests drive it tick by tick and read back only what a
host would see: telemetry, replies and the torque the ODrive applies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from legswing import _native
from legswing.host.twin import odrive_upstream as up
from legswing.host.wire import codec as p
from legswing.sim.reference import core as ref
from legswing.sim.reference.params import default_params, get_param
from tests.odrive_upstream_fixture import require_upstream_odrive

# A config whose motor can push both ways, so the test pendulum swings
# under the paper's default (two-sided) torque limits.
TWO_WAY = {"motor_min": -20.0, "motor_max": 20.0}
CONNECT_TICKS = 1000  # the driver reads the drive's settings well within
REPLY_TICKS = 1000  # a Start is answered once the drive is armed (closed loop confirmed)
TORQUE_TICKS = 30


def odrive_firmware(config: dict | None = None, **kw: object) -> _native.Firmware:
    """The firmware on upstream's ODrive, powered first (its watchdog latched), with a
    motor strong enough for TWO_WAY (STRONG_MOTOR_SETUP: the clamp is 25 N*m)."""
    require_upstream_odrive()
    return _native.Firmware(config or {}, odrive=up.powered_odrive(up.STRONG_MOTOR_SETUP), **kw)


@dataclass
class Rig:
    """Firmware + host decoder + a pendulum (I = 1 kg m^2, m g l = 9.81 N m)."""

    fw: _native.Firmware
    t_us: int = 1000
    theta: float = 0.0
    omega: float = 0.0
    torque: float = 0.0  # motor-shaft torque the ODrive applies
    dec: p.FrameDecoder = field(default_factory=p.FrameDecoder)
    msgs: list[p.Message] = field(default_factory=list)
    cmd_seq: int = 0
    ticks: int = 0

    def tick(self, rx: bytes = b"", **kw: object) -> None:
        # the BNO055 fuses at 100 Hz: a fresh sample every 10th tick
        imu = (self.theta, self.omega) if self.ticks % 10 == 0 else None
        kw.setdefault("imu", imu)
        out, self.torque, _ = self.fw.tick(self.t_us, rx=rx, **kw)
        self.msgs += self.dec.feed(out)
        # pendulum: theta'' = -9.81 sin(theta) - 0.05 omega + joint torque
        joint = self.torque * self.fw.config()["gear_ratio"] * self.fw.config()["motor_sign"]
        for _ in range(10):
            acc = -9.81 * math.sin(self.theta) - 0.05 * self.omega + joint
            self.omega += acc * 1e-4
            self.theta += self.omega * 1e-4
        self.t_us += 1000
        self.ticks += 1

    def run(self, n: int, **kw: object) -> None:
        for _ in range(n):
            self.tick(**kw)

    def connect(self) -> None:
        """Tick until the driver has read the drive's settings and could arm it (a Start
        then clears the power-up latch and gets closed loop: no odrivetool step)."""
        for _ in range(CONNECT_TICKS):
            if self.fw.odrive()["driver_reason"] == p.OdriveReason.OK:
                return
            self.tick()
        raise AssertionError(f"the driver never connected: {self.fw.odrive()}")

    def command(self, msg: p.Message) -> p.Message:
        """Send one command, tick until its reply arrives."""
        self.cmd_seq += 1
        seq = self.cmd_seq
        start = len(self.msgs)
        self.tick(rx=p.encode_frame(msg, seq=seq))
        for _ in range(REPLY_TICKS):
            for m in self.msgs[start:]:
                if not isinstance(m, p.Telemetry) and getattr(m, "req_seq", None) == seq:
                    return m
            self.tick()
        raise AssertionError(f"no reply to {msg}")

    def run_until_torque(self) -> None:
        """Tick until upstream applies a torque: the line waits its turn in the Teensy's
        191-byte Serial1 buffer (at most 17 ms at 115200 baud)."""
        for _ in range(TORQUE_TICKS):
            if self.torque != 0.0:
                return
            self.tick()
        raise AssertionError("no torque reached the ODrive")

    def telemetry(self) -> list[p.Telemetry]:
        return [m for m in self.msgs if isinstance(m, p.Telemetry)]


def make_rig(config: dict | None = None) -> Rig:
    rig = Rig(odrive_firmware(config))
    rig.connect()
    return rig


def host_rig(config: dict | None = None) -> Rig:
    """No motor driver: for what only the host side sees."""
    return Rig(_native.Firmware(config or {}, odrive=None))


def test_the_motor_side_is_chosen_explicitly():
    # no hand-written ODrive to fall back on: upstream's, or no motor driver at all
    with pytest.raises(TypeError):
        _native.Firmware(TWO_WAY)
    rig = host_rig()
    rig.run(10)
    assert rig.fw.odrive() is None and rig.fw.take_uart() == b""
    assert rig.telemetry()[-1].motor_state == p.MotorState.SIMULATED
    with pytest.raises(ValueError, match="needs an ODrive"):
        rig.tick(motor_error=0x40)
    rig = make_rig()  # upstream's own axis0: idle until a Start arms it
    assert rig.fw.odrive()["state"] == up.AXIS_STATE_IDLE
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    rig.run(5)
    assert rig.telemetry()[-1].motor_state == p.MotorState.CLOSED_LOOP
    assert rig.fw.odrive()["state"] == up.AXIS_STATE_CLOSED_LOOP_CONTROL


def test_identify_reports_versions():
    rig = host_rig()
    r = rig.command(p.Identify())
    assert isinstance(r, p.Identity)
    assert r.protocol_version == p.PROTOCOL_VERSION
    assert r.param_count == len(p.PARAM_NAMES) == _native.PARAM_COUNT
    assert (r.ticks_per_frame, r.tick_us) == (p.TICKS_PER_FRAME, p.TICK_US)
    assert r.firmware_version == "legswing twin"


def test_telemetry_at_200hz_with_every_tick():
    rig = host_rig()
    rig.run(1000)
    tel = rig.telemetry()
    # one frame per 5 ticks of the 1 kHz loop (schema ticks_per_frame)
    assert len(tel) == 200
    t = [rec.t_us for f in tel for rec in f.ticks]
    assert t == [1000 + 1000 * i for i in range(1000)]
    assert [f.seq for f in tel] == list(range(200))
    assert sum(rec.fresh for f in tel for rec in f.ticks) == 100  # 100 Hz IMU
    assert rig.dec.stats.bad_frames == 0


def test_set_param_validated_and_rejected_changes_nothing():
    rig = host_rig()
    lam = p.param_id("lambda_a")
    r = rig.command(p.SetParam(id=lam, value=0.2))
    assert (r.status, r.value) == (p.ParamStatus.OK, 0.2)
    before = rig.fw.params()
    r = rig.command(p.SetParam(id=lam, value=2.5))  # lambda outside (0, 2): paper eq. 9
    assert (r.status, r.value) == (p.ParamStatus.LAMBDA, 0.2)
    r = rig.command(p.SetParam(id=p.param_id("variant"), value=1.5))
    assert r.status == p.ParamStatus.NOT_INTEGER
    r = rig.command(p.SetParam(id=999, value=1.0))
    assert r.status == p.ParamStatus.UNKNOWN_ID
    assert rig.fw.params() == before
    r = rig.command(p.GetParam(id=lam))
    assert (r.status, r.value) == (p.ParamStatus.OK, 0.2)
    r = rig.command(p.GetAllParams())
    assert r.values == before
    # the log carries every set with its status, for replay
    cmds = [c for f in rig.telemetry() for c in f.cmds]
    assert [(c.op, c.status) for c in cmds] == [
        (p.Op.SET_PARAM, 0), (p.Op.SET_PARAM, p.ParamStatus.LAMBDA),
        (p.Op.SET_PARAM, p.ParamStatus.NOT_INTEGER), (p.Op.SET_PARAM, p.ParamStatus.UNKNOWN_ID),
    ]


def test_params_busy_while_running_and_variant_choice():
    rig = make_rig(TWO_WAY)
    r = rig.command(p.set_variant("2Mo-2Me-1Ad"))
    assert r.status == p.ParamStatus.OK and rig.fw.params()[p.param_id("variant")] == 1.0
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    assert rig.command(p.SetParam(id=p.param_id("u0"), value=1.0)).status == p.ParamStatus.BUSY
    assert rig.command(p.Start()).status == p.CommandStatus.RUNNING
    rig.command(p.Stop())
    assert rig.fw.mode == p.Mode.IDLE


def test_start_refused_until_odrive_confirms_closed_loop():
    rig = Rig(odrive_firmware(TWO_WAY))
    r = rig.command(p.Start())  # first tick: no ODrive status reply yet
    assert r.status == p.CommandStatus.FAULTED and rig.fw.mode == p.Mode.IDLE
    rig.connect()
    assert rig.command(p.Start()).status == p.CommandStatus.OK


def test_invalid_config_never_starts_and_never_drives():
    rig = make_rig({"motor_min": 0.5})  # zero torque unreachable: invalid (config.hpp)
    assert not rig.fw.config_ok
    assert rig.command(p.Start()).status == p.CommandStatus.INVALID_PARAMS
    rig.run(50)
    assert rig.torque == 0.0
    assert rig.telemetry()[-1].app_flags & p.AppFlag.CONFIG_INVALID
    cfg = rig.command(p.GetConfig())
    assert cfg.config_ok == 0 and cfg.motor_min == 0.5


def _kick(rig: Rig) -> None:
    assert rig.command(p.Start()).status == p.CommandStatus.OK
    rig.run(30)


def test_torque_goes_through_gear_ratio_sign_and_one_way_limit():
    # the start kick: dU = -(a/b) dz = (1/0.1546) * 4.9298 (defaults, paper Sec. 4.1)
    # = 31.888 N m at the joint; motor = joint / 7
    rig = make_rig(TWO_WAY)
    _kick(rig)
    u = rig.fw.output()["u_applied"]
    assert u == pytest.approx(4.9298 / 0.1546, rel=1e-12)
    assert rig.torque == pytest.approx(u / 7.0, abs=5e-5)  # 4-decimal ASCII quantisation
    # motor_sign -1 and the one-way cable: a positive joint torque cannot be applied
    rig = make_rig({"motor_sign": -1, "motor_min": 0.0, "motor_max": 1.0})
    _kick(rig)
    assert rig.fw.output()["u_applied"] > 0 and rig.torque == 0.0
    rig = make_rig({"motor_max": 1.0})  # rig limits: clamp at 1 N m motor
    _kick(rig)
    assert rig.torque == 1.0


def test_odrive_sent_on_change_plus_keepalive_not_every_tick():
    rig = make_rig(TWO_WAY)
    rig.fw.take_uart()
    rig.run(1000)  # idle, torque 0: only the 20 ms refresh (config motor_refresh_us)
    lines = rig.fw.take_uart().decode().splitlines()
    torque_lines = [ln for ln in lines if ln.startswith("c 0 ")]
    assert len(torque_lines) == 50
    assert set(torque_lines) == {"c 0 0.0000 *109"}  # XOR checksum of "c 0 0.0000 " = 109
    polls = [ln for ln in lines if ln.startswith(("r axis0.error", "r axis0.current_state"))]
    assert len(polls) in (40, 41)  # 25 ms poll (41: the 1000 ticks began on a poll)
    # a pulse: one command when it starts, one when it ends, refresh in between
    rig.command(p.Start())  # answered once the drive is armed: zero torque until then
    rig.run(200)
    sent = rig.fw.take_uart().decode().splitlines()
    values = [ln.split()[2].split("*")[0] for ln in sent if ln.startswith("c 0 ")]
    values = values[next(i for i, v in enumerate(values) if v != "0.0000"):]
    # 31.888 / 7 = 4.5554 (4 decimals) for t_s = 0.1 s, then 0: on change + 20 ms refresh
    first_zero = values.index("0.0000")
    assert set(values[:first_zero]) == {"4.5554"} and set(values[first_zero:]) == {"0.0000"}
    assert 8 <= len(values) <= 12  # 2 changes + refreshes over 200 ms, not 200 lines


def test_estop_latched_until_clear():
    rig = make_rig(TWO_WAY)
    rig.command(p.Start())
    rig.run_until_torque()
    assert rig.command(p.Estop()).status == 0
    rig.run(5)  # the UART needs ~2 ms to carry the zero command
    assert rig.torque == 0.0 and rig.fw.errors & p.ErrorBit.ESTOP
    rig.run(100)
    assert rig.fw.errors & p.ErrorBit.ESTOP  # still latched
    assert rig.command(p.Start()).status == p.CommandStatus.FAULTED
    rig.command(p.ClearFaults())
    assert rig.fw.errors == 0 and rig.fw.mode == p.Mode.IDLE


def test_stale_imu_zero_torque_and_latched():
    rig = make_rig(TWO_WAY)
    rig.command(p.Start())
    rig.run_until_torque()
    rig.run(60, imu=None)  # stale_timeout 0.05 s (params.hpp default)
    assert rig.fw.errors & p.ErrorBit.SENSOR_STALE and rig.torque == 0.0
    rig.run(20)
    assert rig.fw.errors & p.ErrorBit.SENSOR_STALE  # latched though samples are back


def test_imu_bus_error_and_motor_error_fault():
    rig = make_rig(TWO_WAY)
    rig.command(p.Start())
    rig.run(2)
    rig.tick(imu_error=True)
    rig.run(3)
    assert rig.fw.errors & p.ErrorBit.IMU_BUS and rig.torque == 0.0
    assert rig.telemetry()[-1].imu_errors == 1
    rig.command(p.ClearFaults())
    assert rig.command(p.Start()).status == p.CommandStatus.OK  # armed again
    rig.run(10, motor_error=0x40)  # a motor failure of the armed drive (motor.error bits)
    rig.run(60, motor_error=0x40)  # seen at the next 50 ms error poll
    assert rig.fw.errors & p.ErrorBit.MOTOR
    assert rig.telemetry()[-1].app_flags & p.AppFlag.MOTOR_FAULT


def test_odrive_watchdog_fed_by_the_refresh():
    rig = make_rig(TWO_WAY)
    rig.run(2000)  # 2 s idle: the 20 ms refresh keeps the 0.1 s watchdog fed
    assert rig.fw.odrive()["error"] == 0


def test_overruns_and_loop_time():
    rig = host_rig()
    rig.run(10, work_us=300)
    rig.tick(work_us=1500)  # a tick longer than the 1 ms period
    rig.tick(missed=2)  # two timer periods without a tick
    rig.run(10)
    last = rig.telemetry()[-1]
    assert last.overruns == 3
    assert last.loop_max_total_us == 1500


def test_nack_unknown_type_bad_length_bad_version_change_nothing():
    rig = host_rig()
    before = (rig.fw.params(), rig.fw.mode, rig.fw.errors)
    r = rig.command(p.Ack(req_seq=1))  # a reply type sent to the device
    assert isinstance(r, p.Nack) and r.reason == p.NackReason.UNKNOWN_TYPE
    # a GetParam with a byte too many: intact frame, wrong layout
    raw = bytearray(p.cobs_decode(p.encode_frame(p.GetParam(id=1), seq=77)[:-1]))
    raw[-2:] = b"\x05"  # replace the CRC by an extra payload byte, then re-CRC
    raw += p.crc16(bytes(raw)).to_bytes(2, "little")
    rig.tick(rx=p.cobs_encode(bytes(raw)) + b"\x00")
    rig.tick()
    nacks = [m for m in rig.msgs if isinstance(m, p.Nack)]
    assert nacks[-1].reason == p.NackReason.BAD_LENGTH and nacks[-1].req_seq == 77
    raw = bytearray(p.cobs_decode(p.encode_frame(p.Estop(), seq=78)[:-1]))
    raw[0] = 9
    raw[-2:] = p.crc16(bytes(raw[:-2])).to_bytes(2, "little")
    rig.tick(rx=p.cobs_encode(bytes(raw)) + b"\x00")
    rig.tick()
    nacks = [m for m in rig.msgs if isinstance(m, p.Nack)]
    assert nacks[-1].reason == p.NackReason.BAD_VERSION and nacks[-1].req_seq == 78
    assert (rig.fw.params(), rig.fw.mode, rig.fw.errors) == before


def test_one_command_per_tick_none_lost():
    rig = host_rig()
    frames = b"".join(p.encode_frame(p.GetParam(id=i), seq=100 + i) for i in range(20))
    rig.tick(rx=frames)
    rig.run(25)
    replies = [m for m in rig.msgs if isinstance(m, p.ParamValue)]
    assert [r.req_seq for r in replies] == [100 + i for i in range(20)]
    assert [r.value for r in replies] == [get_param(default_params(), i) for i in range(20)]


# ---------------------------------------------------------------- exact replay


def _replay_and_compare(tel: list[p.Telemetry]) -> tuple[int, int]:
    """Replay the logged ticks through the Python reference; compare bit for bit."""
    params = default_params()  # the firmware boots with the defaults, seq 0
    state = ref.new_state(params)
    ticks = decisions = 0
    for frame in tel:
        pending = list(frame.decisions)
        out = None
        for k, rec in enumerate(frame.ticks):
            for c in (c for c in frame.cmds if c.tick == k):
                if c.status != 0:
                    continue
                if c.op == p.Op.START:
                    ref.core_reset(state, params)
                    assert ref.core_start(state, params) == 0
                elif c.op == p.Op.STOP:
                    ref.core_stop(state)
                elif c.op == p.Op.ESTOP:
                    ref.core_estop(state)
                elif c.op == p.Op.CLEAR_FAULTS:
                    ref.core_clear_faults(state)
                elif c.op == p.Op.SET_PARAM:
                    params, st = ref.core_set_param(state, params, c.param_id, c.value)
                    assert st == 0
            out = ref.core_step(params, state, rec.t_us, rec.theta, rec.omega,
                                bool(rec.fresh), rec.hw_faults)
            ticks += 1
            if out.event or out.acted or out.adapted:
                d = pending.pop(0)
                assert d.tick == k
                got = (d.event, d.event_lag, d.z, d.acted, d.adapted, d.pred_error, d.u_cmd,
                       d.u_applied, *d.a, *d.b, *d.c)
                want = (out.event, out.event_lag, out.z, out.acted, out.adapted,
                        out.pred_error, out.u_cmd, out.u_applied, *out.a, *out.b, *out.c)
                assert [_bits(x) for x in got] == [_bits(x) for x in want], (frame.seq, k)
                decisions += 1
        assert not pending
        assert out is not None
        got = (frame.theta_f, frame.omega_f, *frame.a, *frame.b, *frame.c, frame.u_cmd,
               frame.u_applied, frame.mode, frame.errors)
        want = (out.theta_f, out.omega_f, *out.a, *out.b, *out.c, out.u_cmd, out.u_applied,
                out.mode, out.errors)
        assert [_bits(x) for x in got] == [_bits(x) for x in want], frame.seq
    return ticks, decisions


def _bits(x: float | int) -> int | str:
    return float(x).hex() if isinstance(x, float) else int(x)


@pytest.mark.parametrize("variant", ["1Mo-1Me-1Ad", "2Mo-2Me-1Ad", "2Mo-2Me-2Ad"])
def test_log_replays_through_the_reference_exactly(variant):
    rig = make_rig(TWO_WAY)
    assert rig.command(p.set_variant(variant)).status == 0
    assert rig.command(p.SetParam(id=p.param_id("alpha_theta"), value=0.5)).status == 0
    assert rig.command(p.Start()).status == 0
    rig.run(10000)  # 10 s = 5 periods of the 2 s pendulum: ~10 events, both crossings
    rig.command(p.Stop())
    rig.run(100)
    tel = rig.telemetry()
    assert rig.dec.stats.bad_frames == 0 and rig.dec.stats.streams[0].lost == 0
    ticks, decisions = _replay_and_compare(tel)
    assert ticks == 5 * len(tel)
    events = [d for f in tel for d in f.decisions if d.event]
    assert len(events) >= 8 and {d.event for d in events} == {1, -1}
    assert any(d.adapted for f in tel for d in f.decisions)
    assert decisions == sum(len(f.decisions) for f in tel)

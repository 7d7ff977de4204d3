"""`legswing sim rig` on the SIH stack: the twin's device driven without a logger.

The trial runs on what ``twin --target native`` runs: the firmware's own
App and core with legswing_sih's plant, IMU and motor
(``legswing._native.SihFirmware``), built from the same setup block
(sih_setup.pack_setup). The host's side is this module instead of a pty
and ``legswing log``: it sends the parameter changes and the Start as
frames on the device's link, one tick per frame, ticks the device for the
trial and decodes what it sent (host/wire) into the swings
(legswing.sim.rig.RigTrial). The same setup, parameters and Start tick
give the same telemetry as the twin's run (tests/test_sim_rig.py).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from legswing.host.device.param_plan import plan_changes
from legswing.host.twin.options import TwinError, TwinOptions, build_setup
from legswing.host.twin.sih_setup import pack_setup
from legswing.host.wire import codec as P
from legswing.host.wire.bulk import BulkFrameDecoder
from legswing.sim.imu import ImuConfig
from legswing.sim.motor import MotorConfig
from legswing.sim.plant_model import PlantParameters
from legswing.sim.reference.autogen.codes import Mode
from legswing.sim.reference.params import Params, params_from_values
from legswing.sim.rig import RigSetup, RigTrial, rig_plant, trial_from_events, trial_params

# The tick at which the Start reaches the device: after the parameters
# (one tick each, at most PARAM_COUNT) and a moment of idle boot, as the
# twin's 300 ticks before its Start.
START_TICK = 1000
# A trial's ticks stay below the device clock's wrap (2^32 us, 71 min), so
# every frame's t_us names one tick.
MAX_TRIAL_TICKS = 4_000_000


class RigSimError(ValueError):
    """The device refused the trial's set-up; one line saying what."""


@dataclass
class SihTrialRun:
    """What the device sent: every frame decoded, and the tick of the Start."""

    start_tick: int
    messages: list[P.Message]  # in order; plain telemetry as bulk.PlainTelemetry
    decisions: list[tuple[int, P.Decision]]  # (device tick, decision) from the Start on

    def telemetry(self) -> list[P.Telemetry]:
        """Every telemetry frame, decoded (the plain ones too)."""
        out = []
        for msg in self.messages:
            raw = getattr(msg, "raw", None)
            if raw is not None:
                decoded = P.decode_raw_frame(raw)
                assert isinstance(decoded, P.Telemetry)
                out.append(decoded)
            elif isinstance(msg, P.Telemetry):
                out.append(msg)
        return out


def frame_last_tick(t_us: int) -> int:
    """The device tick whose timestamp a frame carries (board.hpp: now_us = 1000 (tick + 1))."""
    return t_us // 1000 - 1


def drive_sih(block: bytes, params: Params, ticks: int, start_tick: int = START_TICK,
              build_flags: str = "sim rig",
              true_states: list[tuple[float, float]] | None = None) -> SihTrialRun:
    """Boot the SIH firmware from ``block``, set ``params``, Start at ``start_tick``, run ``ticks``.

    The host frames go one per tick, as the twin's lockstep sends them:
    GetAllParams at tick 0, then the changes (param_plan's order), and the
    Start alone at ``start_tick``. RigSimError if a reply refuses.
    ``true_states``, if given, gets the plant's (theta, omega) before each
    tick from the Start's on (what the IMU samples on that tick; the noise
    the core sees is not in it).
    """
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    if not 0 <= ticks <= MAX_TRIAL_TICKS:
        raise RigSimError(f"a trial is 0 .. {MAX_TRIAL_TICKS} ticks, not {ticks}")
    fw = _native.SihFirmware(block, build_flags=build_flags)
    decoder = BulkFrameDecoder()
    messages: list[P.Message] = []
    seq = 0

    def command(msg: P.Message) -> P.Message:
        nonlocal seq
        seq += 1
        replies = decoder.feed(bytes(fw.tick(P.encode_frame(msg, seq=seq))))
        messages.extend(replies)
        for reply in replies:
            if getattr(reply, "req_seq", None) == seq or isinstance(reply, P.ParamAll):
                return reply
        raise RigSimError(f"the firmware did not answer {type(msg).__name__} within its tick")

    current = command(P.GetAllParams())
    if not isinstance(current, P.ParamAll):
        raise RigSimError(f"the firmware did not send its parameters: {current}")
    changes = plan_changes(params_from_values(list(current.values)), params)
    if 1 + len(changes) > start_tick:
        raise RigSimError(f"the Start at tick {start_tick} leaves no tick for "
                          f"{len(changes)} parameter changes")
    for name, value in changes:
        reply = command(P.SetParam(id=P.param_id(name), value=value))
        if not isinstance(reply, P.ParamValue) or reply.status != P.ParamStatus.OK:
            raise RigSimError(f"the firmware rejected {name} = {value!r}: {reply}")
    idle = [fw.tick(b"") for _ in range(start_tick - 1 - len(changes))]
    messages.extend(decoder.feed(b"".join(bytes(x) for x in idle)))
    before_start = len(messages)
    if true_states is not None:
        true_states.append(_plant_state(fw))
    reply = command(P.Start())
    if not isinstance(reply, P.Ack) or reply.status != P.CommandStatus.OK:
        raise RigSimError(f"the firmware refused Start: {reply}")
    if true_states is None:
        tx = b"".join([bytes(fw.tick(b"")) for _ in range(ticks - 1)])  # the Start's tick is the first
    else:
        chunks = []
        for _ in range(ticks - 1):
            true_states.append(_plant_state(fw))
            chunks.append(bytes(fw.tick(b"")))
        tx = b"".join(chunks)
    messages.extend(decoder.feed(tx))
    decisions = []
    for msg in messages[before_start:]:
        if isinstance(msg, P.Telemetry):
            last = frame_last_tick(msg.t_us)
            for d in msg.decisions:
                tick = last - (len(msg.ticks) - 1) + d.tick
                if tick >= start_tick:
                    decisions.append((tick, d))
    return SihTrialRun(start_tick, messages, decisions)


def _plant_state(fw: object) -> tuple[float, float]:
    state = fw.state()  # type: ignore[attr-defined]  # legswing._native.SihFirmware
    return float(state["theta"]), float(state["omega"])


@dataclass
class SihLoop:
    """A closed loop on the SIH stack: the core's decisions and the plant's truth at each."""

    decisions: list[tuple[int, P.Decision]]  # (ticks since the Start, decision)
    true_states: list[tuple[float, float]]  # (theta, omega) of the plant on each decision's tick
    faulted: bool  # the core left RUNNING (the motor at zero torque)
    errors: int  # the core's error bits in the last telemetry


def _last_telemetry(messages: list[P.Message]) -> P.Telemetry | None:
    """The last telemetry frame, decoded (only it: decoding every frame costs more than the loop)."""
    for msg in reversed(messages):
        raw = getattr(msg, "raw", None)
        if raw is not None:
            decoded = P.decode_raw_frame(raw)
            assert isinstance(decoded, P.Telemetry)
            return decoded
        if isinstance(msg, P.Telemetry):
            return msg
    return None


def twin_drive(params: Params) -> tuple[dict[str, float], bool, float]:
    """The drive a set runs on in the twin: the rig's (7:1, 0.3 N*m, one-way cable) for a
    one-way set, else one that delivers exactly the set's two-way range (gear 1).
    (firmware config, one way, motor limit N*m)"""
    if params.u_min >= 0.0:
        motor = MotorConfig()
        return drive_config(motor), True, motor.motor_torque_limit
    limit = max(abs(params.u_min), abs(params.u_max))
    return {"gear_ratio": 1.0, "motor_min": params.u_min, "motor_max": params.u_max}, False, limit


def run_sih_loop(params: Params, plant: PlantParameters, initial: tuple[float, float], imu: ImuConfig,
                 ticks: int, eps: float, build_flags: str = "closed loop") -> SihLoop:
    """The firmware with ``params`` swinging ``plant`` from ``initial`` for ``ticks`` on the SIH
    stack (its IMU seeded by ``imu.seed``, the drive of :func:`twin_drive`)."""
    config, one_way, limit = twin_drive(params)
    try:
        block = pack_setup(plant, initial, imu, config, one_way, coulomb_smoothing=eps,
                           motor_limit=limit)
    except ValueError as exc:  # a torque delay beyond the simulated drive's
        raise RigSimError(str(exc)) from None
    states: list[tuple[float, float]] = []
    run = drive_sih(block, params, ticks, build_flags=build_flags, true_states=states)
    decisions = [(tick - run.start_tick, d) for tick, d in run.decisions]
    last = _last_telemetry(run.messages)
    faulted = last is not None and last.mode != Mode.RUNNING
    return SihLoop(decisions, [states[t] for t, _ in decisions], faulted,
                   int(last.errors) if last is not None else 0)


def fitted_plant(path: str) -> tuple[PlantParameters, tuple[float, float], float]:
    """A plant.json as `twin --plant PLANT.json` reads it, with the twin's checks:
    the plant, its rest state (theta at rest, 0) and its Coulomb smoothing.

    RigSimError (one line) when the twin would refuse it.
    """
    try:
        setup = build_setup(TwinOptions(plant=path))
    except TwinError as exc:
        raise RigSimError(str(exc)) from None
    return setup.plant, setup.initial, setup.coulomb_smoothing


def drive_config(motor: MotorConfig) -> dict[str, float]:
    """The firmware's drive for ``motor``: its gear and the motor's torque limit."""
    if motor.efficiency != 1.0 or motor.torque_quantum != 0.0:
        raise RigSimError("the SIH drive is lossless with the ODrive's own quantum: "
                          "efficiency 1 and torque_quantum 0 only")
    limit = motor.motor_torque_limit
    return {"gear_ratio": motor.gear_ratio, "motor_max": limit,
            "motor_min": 0.0 if motor.one_way else -limit}


def rig_block(setup: RigSetup, added_mass: float, seed: int) -> bytes:
    """The setup block of one trial: the rig (or setup.plant) at rest, the IMU seeded."""
    imu = dataclasses.replace(setup.imu, seed=seed)
    try:
        return pack_setup(rig_plant(setup, added_mass), setup.initial, imu, drive_config(setup.motor),
                          setup.motor.one_way, coulomb_smoothing=setup.coulomb_smoothing,
                          motor_limit=setup.motor.motor_torque_limit)
    except ValueError as exc:  # a torque delay beyond the simulated drive's
        raise RigSimError(str(exc)) from None


def run_sih_trial(setup: RigSetup, added_mass: float, seed: int, adaptive: bool) -> RigTrial:
    """One rig trial on the SIH stack (legswing.sim.rig.RigTrialRunner)."""
    params = trial_params(setup, adaptive)
    ticks = round(setup.duration_s * 1000.0)
    if not math.isfinite(setup.duration_s) or ticks < 1:
        raise RigSimError(f"the trial's duration must be at least 1 ms, got {setup.duration_s}")
    run = drive_sih(rig_block(setup, added_mass, seed), params, ticks)
    acted = [(tick, d) for tick, d in run.decisions if d.acted]
    if not acted:
        raise RigSimError(
            f"the core set no pulse in {setup.duration_s:g} s: the plant starts at theta = "
            f"{setup.initial[0]:.3g} rad and the start rule needs |theta| <= theta_arm = "
            f"{params.theta_arm:g} rad")
    return trial_from_events(
        setup, added_mass, seed, adaptive, params,
        z=[d.z for _, d in acted], torque=[d.u_applied for _, d in acted],
        t=[(tick - run.start_tick) * 1e-3 for tick, _ in acted],
        a=[d.a[0] for _, d in acted], b=[d.b[0] for _, d in acted], c=[d.c[0] for _, d in acted])

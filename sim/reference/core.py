"""Mirror of ``core.hpp``: one step per 1 kHz control tick.

Tick order, as in core.cpp:
  1. timestamp check, hardware fault flags, sample validation -> error bits
  2. fresh valid sample: filter, then crossing detection
  3. stale and plausibility checks; any error bit -> FAULT, pulse cut, torque 0
  4. RUNNING: start event (once) or crossing -> adaptive law -> new pulse;
     with ident = 1 the identification trial instead (ident.py)
  5. pulse output: U for t_s after the event tick, then 0
  6. any non-finite output -> NUMERIC, FAULT, torque 0
"""

from __future__ import annotations

from dataclasses import dataclass, field

from legswing.sim.reference.adaptive import (
    AdaptState,
    EventResult,
    adapt_invalidate,
    adapt_reset,
    on_event,
)
from legswing.sim.reference.autogen.codes import CommandStatus, Mode
from legswing.sim.reference.errors import HW_FAULT_MASK, ErrorBit
from legswing.sim.reference.event_detector import (
    Crossing,
    EventDetector,
    detector_reset,
    detector_update,
)
from legswing.sim.reference.filter import ExpFilter, filter_reset, filter_update
from legswing.sim.reference.ident import IdentState, ident_reset, ident_step
from legswing.sim.reference.numeric import abs_value, i32, is_finite, u32
from legswing.sim.reference.params import Params, ParamStatus, Perf, set_param, validate
from legswing.sim.reference.plausibility import (
    Plausibility,
    plaus_break,
    plaus_errors,
    plaus_rearm,
    plaus_reset,
    plaus_sample,
    plaus_tick,
)


@dataclass
class Pulse:
    active: bool = False
    start_us: int = 0
    u_cmd: float = 0.0
    u_applied: float = 0.0


@dataclass
class State:
    mode: int = Mode.IDLE
    errors: int = 0
    start_pending: bool = False
    have_tick: bool = False
    t_prev_us: int = 0
    last_fresh_us: int = 0
    have_sample: bool = False
    theta_sample: float = 0.0
    theta_f: ExpFilter = field(default_factory=ExpFilter)
    omega_f: ExpFilter = field(default_factory=ExpFilter)
    detector: EventDetector = field(default_factory=EventDetector)
    plaus: Plausibility = field(default_factory=Plausibility)
    adapt: AdaptState = field(default_factory=AdaptState)
    ident: IdentState = field(default_factory=IdentState)
    pulse: Pulse = field(default_factory=Pulse)


@dataclass
class Output:
    theta_f: float = 0.0
    omega_f: float = 0.0
    event: int = 0
    event_lag: float = 0.0
    z: float = 0.0
    acted: int = 0
    adapted: int = 0
    pred_error: float = 0.0
    u_cmd: float = 0.0
    u_applied: float = 0.0
    a: tuple[float, float, float] = (0.0, 0.0, 0.0)
    b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    c: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mode: int = 0
    errors: int = 0


def _elapsed_us(now_us: int, then_us: int) -> float:
    """Durations compare in microseconds: t_s * 1e6 is exact where n * 1e-6 is not."""
    return float(u32(now_us - then_us))


# Half a turn (rad): fresh samples further apart went over the top (core.cpp).
_HALF_TURN = 3.141592653589793


def _sample_errors(p: Params, s: State, theta: float, omega: float, fresh: bool) -> int:
    if not is_finite(theta) or not is_finite(omega):
        return ErrorBit.SENSOR_NON_FINITE
    if abs_value(theta) > p.theta_max or abs_value(omega) > p.omega_max:
        return ErrorBit.SENSOR_RANGE
    # A wrap through +-pi: past theta_max on the way, never a crossing.
    if fresh and s.have_sample and abs_value(theta - s.theta_sample) > _HALF_TURN:
        return ErrorBit.SENSOR_RANGE
    return 0


def _cut_pulse(s: State) -> None:
    if s.pulse.active:
        adapt_invalidate(s.adapt)
    s.pulse.active = False


def _fault_now(s: State, bit: int) -> None:
    s.errors |= bit
    if s.mode == Mode.RUNNING:
        _cut_pulse(s)
    s.mode = Mode.FAULT
    s.start_pending = False


def _output_finite(o: Output) -> bool:
    ok = (is_finite(o.theta_f) and is_finite(o.omega_f) and is_finite(o.event_lag)
          and is_finite(o.z) and is_finite(o.pred_error) and is_finite(o.u_cmd)
          and is_finite(o.u_applied))
    for i in range(3):
        ok = ok and is_finite(o.a[i]) and is_finite(o.b[i]) and is_finite(o.c[i])
    return ok


def _ident_tick(p: Params, s: State, t_us: int, sampled: bool, out: Output) -> None:
    """Step 4 of an identification trial: its pulses and its end (core.cpp ident_tick)."""
    r = ident_step(p, s.ident, t_us, sampled, s.theta_f.primed, s.theta_f.value,
                   s.omega_f.value, s.pulse.active)
    if r.done:
        s.pulse.active = False
        s.start_pending = False
        s.mode = Mode.IDLE
        return
    if r.fire:
        s.start_pending = False
        s.pulse = Pulse(True, t_us, p.ident_torque, p.ident_torque)
        out.acted = 1


def core_reset(s: State, p: Params) -> None:
    s.mode = Mode.IDLE
    s.errors = 0
    s.start_pending = False
    s.have_tick = False
    s.t_prev_us = 0
    s.last_fresh_us = 0
    s.have_sample = False
    s.theta_sample = 0.0
    filter_reset(s.theta_f)
    filter_reset(s.omega_f)
    detector_reset(s.detector)
    plaus_reset(s.plaus)
    adapt_reset(s.adapt, p)
    ident_reset(s.ident)
    s.pulse = Pulse()


def new_state(p: Params) -> State:
    s = State()
    core_reset(s, p)
    return s


def performance(p: Params, direction: int, omega: float) -> float:
    """z at an event: energy at theta = 0, or the speed direction * omega."""
    if p.perf == Perf.OMEGA:
        return float(direction) * omega
    k = 0.5 * p.m_hat * p.l_hat * p.l_hat
    return k * omega * omega


def core_step(
    p: Params,
    s: State,
    t_us: int,
    theta: float,
    omega: float,
    fresh: bool = True,
    hw_faults: int = 0,
) -> Output:
    out = Output()
    t_us = u32(t_us)
    # 1. Timestamp, hardware flags, sample.
    if not s.have_tick:
        s.have_tick = True
        s.last_fresh_us = t_us
    elif i32(t_us - s.t_prev_us) <= 0:
        s.errors |= ErrorBit.TIME_NON_MONOTONIC
    s.t_prev_us = t_us
    plaus_tick(s.plaus, t_us)
    s.errors |= u32(hw_faults) & HW_FAULT_MASK
    bad_sample = _sample_errors(p, s, theta, omega, fresh)
    s.errors |= bad_sample
    if fresh and is_finite(theta):  # the next fresh sample's neighbour, valid or not
        s.have_sample = True
        s.theta_sample = theta

    # 2. Filter and detect, on fresh valid samples only; never across a
    # rejected sample.
    crossing = Crossing()
    if fresh and bad_sample != 0:
        detector_reset(s.detector)
        plaus_break(s.plaus)
    sampled = fresh and bad_sample == 0
    if sampled:
        s.last_fresh_us = t_us
        plaus_sample(p, s.plaus, t_us, theta, omega)
        th = filter_update(s.theta_f, theta, p.alpha_theta)
        om = filter_update(s.omega_f, omega, p.alpha_omega)
        crossing = detector_update(s.detector, p.theta_arm, t_us, th, om, p.event_samples, p.event_curv)

    # 3. Stale or implausible sensor; any latched error stops the trial with
    # zero torque.
    if _elapsed_us(t_us, s.last_fresh_us) > p.stale_timeout * 1e6:
        s.errors |= ErrorBit.SENSOR_STALE
    s.errors |= plaus_errors(p, s.plaus, t_us, s.mode == Mode.RUNNING)
    if s.errors != 0:
        if s.mode == Mode.RUNNING:
            _cut_pulse(s)
        s.mode = Mode.FAULT
        s.start_pending = False

    out.event = crossing.direction
    out.event_lag = crossing.lag_s
    out.z = performance(p, crossing.direction, crossing.omega) if crossing.direction != 0 else 0.0

    # 4. Controller; a trial started at the bottom treats the start as a
    # rising crossing with the current speed (see core.cpp).
    if s.mode == Mode.RUNNING and p.ident != 0:
        _ident_tick(p, s, t_us, sampled, out)
    elif s.mode == Mode.RUNNING:
        r = EventResult()
        if crossing.direction != 0:
            s.start_pending = False
            r = on_event(p, s.adapt, crossing.direction, out.z)
        elif s.start_pending and s.theta_f.primed:
            s.start_pending = False
            if abs_value(s.theta_f.value) <= p.theta_arm:
                out.z = performance(p, 1, s.omega_f.value)
                r = on_event(p, s.adapt, 1, out.z)
        if r.numeric_fault:
            _fault_now(s, ErrorBit.NUMERIC)
        if r.acted:
            s.pulse = Pulse(True, t_us, r.u_cmd, r.u_applied)
            out.acted = 1
        out.adapted = r.adapted
        out.pred_error = r.pred_error

    # 5. Pulse: constant torque for t_s from the tick that set it.
    pulse_s = p.ident_pulse_s if p.ident != 0 else p.t_s
    if s.pulse.active and not (_elapsed_us(t_us, s.pulse.start_us) < pulse_s * 1e6):
        s.pulse.active = False
    on = s.mode == Mode.RUNNING and s.pulse.active
    out.u_cmd = s.pulse.u_cmd if on else 0.0
    out.u_applied = s.pulse.u_applied if on else 0.0

    out.theta_f = s.theta_f.value
    out.omega_f = s.omega_f.value
    out.a = (s.adapt.a[0], s.adapt.a[1], s.adapt.a[2])
    out.b = (s.adapt.b[0], s.adapt.b[1], s.adapt.b[2])
    out.c = (s.adapt.c[0], s.adapt.c[1], s.adapt.c[2])
    # 6. The core's own last check: anything non-finite faults, torque 0.
    if not _output_finite(out):
        _fault_now(s, ErrorBit.NUMERIC)
        out.u_cmd = 0.0
        out.u_applied = 0.0
    out.mode = s.mode
    out.errors = s.errors
    return out


def core_start(s: State, p: Params) -> CommandStatus:
    if s.errors != 0:
        return CommandStatus.FAULTED
    if s.mode == Mode.RUNNING:
        return CommandStatus.RUNNING
    if validate(p) != ParamStatus.OK:
        return CommandStatus.INVALID_PARAMS
    adapt_reset(s.adapt, p)
    ident_reset(s.ident)
    s.pulse.active = False
    s.start_pending = True
    s.mode = Mode.RUNNING
    plaus_rearm(s.plaus)  # a reading frozen before the trial counts from its first tick
    return CommandStatus.OK


def core_stop(s: State) -> None:
    _cut_pulse(s)
    s.start_pending = False
    if s.mode == Mode.RUNNING:
        s.mode = Mode.IDLE


def core_estop(s: State) -> None:
    _cut_pulse(s)
    s.start_pending = False
    s.errors |= ErrorBit.ESTOP
    s.mode = Mode.FAULT


def core_clear_faults(s: State) -> None:
    s.errors = 0
    s.have_sample = False
    plaus_break(s.plaus)
    if s.mode == Mode.FAULT:
        s.mode = Mode.IDLE


def core_set_param(s: State, p: Params, param_id: int, value: float) -> tuple[Params, ParamStatus]:
    if s.mode == Mode.RUNNING:
        return p, ParamStatus.BUSY
    return set_param(p, param_id, value)

"""Event-level closed loop: the paper's simulation (Sec. 4.1).

The continuous plant (legswing.sim.pendulum, solve_ivp) runs between bottom
crossings; at each crossing the reference controller itself
(``legswing.sim.reference.adaptive.on_event``, the Python mirror of the firmware's
adaptive.cpp) measures z, adapts and sets the next pulse, which starts at
the crossing and lasts t_s, exactly as the firmware would apply it except
for the detection lag the tick-level loop (legswing.sim.tick_loop) adds.

z is computed by the reference's ``performance()`` at theta = 0, the
firmware's own formula. With ``noise`` the controller sees omega + noise[k]
at event k (both directions counted), while the recorded error is that of
the true z: the native engine (legswing_plant's event_loop.cpp) does the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from legswing.sim.linearize import horizon_s, omega_of_z
from legswing.sim.pendulum import ATOL, RTOL, Pendulum, integrate
from legswing.sim.reference.adaptive import AdaptState, adapt_reset, on_event
from legswing.sim.reference.core import performance
from legswing.sim.reference.params import Params


@dataclass
class EventRecord:
    """One bottom crossing and what the controller did there."""

    t: float  # crossing time (s)
    direction: int  # +1 rising (instants i), -1 falling (i + 0.5)
    omega: float  # rad/s at the crossing
    z: float  # performance variable measured there
    acted: bool
    adapted: int  # model number 1..3 adapted, 0 none
    pred_error: float
    dz: float
    u_cmd: float
    u_applied: float
    a: tuple[float, float, float]  # estimates after this event
    b: tuple[float, float, float]
    c: tuple[float, float, float]
    z_true: float = float("nan")  # z of the true omega (equals z without noise)


@dataclass
class EventTrace:
    """All crossings of one closed-loop run."""

    params: Params
    events: list[EventRecord] = field(default_factory=list)
    stopped: bool = False  # the pendulum stopped swinging before the end
    nfev: int = 0  # right-hand-side evaluations, all segments

    def rising(self) -> list[EventRecord]:
        """The events at instants i (one per period), period 0 first."""
        return [e for e in self.events if e.direction > 0]

    def error_pct(self) -> list[float]:
        """Signed % error of z at each period: 100 (z - z0) / z0."""
        z0 = self.params.z0
        return [100.0 * (e.z_true - z0) / z0 for e in self.rising()]


def start_omega(params: Params, start_error: float) -> float:
    """Bottom speed of a rising crossing with z = (1 + start_error) z0."""
    return omega_of_z(params, 1, (1.0 + start_error) * params.z0)


def run_event_loop(
    plant: Pendulum,
    params: Params,
    periods: int,
    start_error: float = -0.3,
    rtol: float = RTOL,
    atol: float = ATOL,
    noise: Sequence[float] = (),
) -> EventTrace:
    """Run ``periods`` swing periods from a rising crossing with z = (1+e) z0.

    The start is period 0's event: on_event(+1, z) with no pending interval,
    so the first pulse is the deadbeat correction of the initial error.
    ``noise[k]`` (rad/s) is added to the omega the controller sees at event k.
    """
    state = AdaptState()
    adapt_reset(state, params)
    trace = EventTrace(params)
    t, theta, omega = 0.0, 0.0, start_omega(params, start_error)
    direction = 1
    torque, pulse_end = 0.0, 0.0
    horizon = horizon_s(plant)
    while True:
        k = len(trace.events)
        z = performance(params, direction, omega + noise[k] if k < len(noise) else omega)
        r = on_event(params, state, direction, z)
        trace.events.append(
            EventRecord(
                t, direction, omega, z, r.acted, r.adapted, r.pred_error, r.dz,
                r.u_cmd, r.u_applied,
                (state.a[0], state.a[1], state.a[2]),
                (state.b[0], state.b[1], state.b[2]),
                (state.c[0], state.c[1], state.c[2]),
                performance(params, direction, omega),
            )
        )
        if direction > 0 and len(trace.rising()) > periods:
            return trace
        if r.acted:
            # A new pulse replaces any pulse still running, as in core.cpp.
            torque, pulse_end = r.u_applied, t + params.t_s
        expect = -direction
        while True:
            pulse_on = t < pulse_end
            stop = pulse_end if pulse_on else t + horizon
            seg = integrate(plant, torque if pulse_on else 0.0, t, stop, theta, omega, expect, rtol, atol)
            trace.nfev += seg.nfev
            t, theta, omega = seg.t, seg.theta, seg.omega
            if seg.crossed:
                direction = expect
                break
            if not pulse_on:
                trace.stopped = True
                return trace

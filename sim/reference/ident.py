"""Mirror of ``ident.hpp``: the identification trial (param ident = 1).

The first pulse at the first filtered sample (at rest), each later one near
a turning point once the pendulum has been through the bottom since the last
and -ident_omega < omega_f < 0: before the negative turning point (the pull
turns the swing and follows it: pumps) while the last turning point was
below ident_amp, after the positive one (the pull holds the swing back:
brakes) at or above it. After the last pulse, torque off; the trial ends at the first
turning point below ident_end_amp, or ident_max_s after its first pulse.
Same operations in the same order as ident.cpp.
"""

from __future__ import annotations

from dataclasses import dataclass

from legswing.sim.reference.numeric import abs_value, u32
from legswing.sim.reference.params import Params


@dataclass
class IdentState:
    started: bool = False
    start_us: int = 0
    pulses_done: int = 0
    crossed: bool = False
    have_prev: bool = False
    prev_theta: float = 0.0
    prev_omega: float = 0.0
    last_peak: float = 0.0


@dataclass
class IdentStep:
    fire: bool = False
    done: bool = False


def _turned(prev: float, now: float) -> bool:
    return (prev > 0.0 and now <= 0.0) or (prev < 0.0 and now >= 0.0)


def _wants_pulse(p: Params, s: IdentState, theta_f: float, omega_f: float) -> bool:
    if not s.crossed or not (omega_f < 0.0) or not (abs_value(omega_f) < p.ident_omega):
        return False
    if s.last_peak < p.ident_amp:
        return theta_f < 0.0  # before the negative turning point
    return theta_f > 0.0  # after the positive one


def ident_reset(s: IdentState) -> None:
    s.started = False
    s.start_us = 0
    s.pulses_done = 0
    s.crossed = False
    s.have_prev = False
    s.prev_theta = 0.0
    s.prev_omega = 0.0
    s.last_peak = 0.0


def ident_step(p: Params, s: IdentState, t_us: int, sampled: bool, primed: bool,
               theta_f: float, omega_f: float, pulse_on: bool) -> IdentStep:
    r = IdentStep()
    if not s.started:
        if not primed:
            return r
        s.started = True
        s.start_us = t_us
        s.pulses_done = 1
        r.fire = True
        return r
    elapsed = float(u32(t_us - s.start_us))
    if elapsed > p.ident_max_s * 1e6:
        r.done = True
        return r
    if not sampled:
        return r
    turning = False
    if s.have_prev:
        turning = _turned(s.prev_omega, omega_f)
        if turning:
            s.last_peak = abs_value(theta_f)
        if not pulse_on and _turned(s.prev_theta, theta_f):
            s.crossed = True
    s.have_prev = True
    s.prev_theta = theta_f
    s.prev_omega = omega_f
    if pulse_on:
        return r
    if s.pulses_done < p.ident_pulses:
        if _wants_pulse(p, s, theta_f, omega_f):
            s.pulses_done = s.pulses_done + 1
            s.crossed = False
            r.fire = True
        return r
    if turning and s.last_peak < p.ident_end_amp:
        r.done = True
    return r

"""Mirror of ``event_detector.hpp``: bottom crossings with hysteresis.

After an event the detector is disarmed until |theta| exceeds theta_arm;
the crossing instant and omega there are interpolated linearly.
"""

from __future__ import annotations

from dataclasses import dataclass

from legswing.sim.reference.numeric import u32


@dataclass
class EventDetector:
    armed: int = 0
    have_prev: bool = False
    theta_prev: float = 0.0
    omega_prev: float = 0.0
    t_prev_us: int = 0


@dataclass
class Crossing:
    direction: int = 0  # 0 none, +1 rising (CCW), -1 falling
    omega: float = 0.0  # interpolated at theta = 0 (rad/s)
    lag_s: float = 0.0  # crossing to this sample (s)


def detector_reset(d: EventDetector) -> None:
    d.armed = 0
    d.have_prev = False
    d.theta_prev = 0.0
    d.omega_prev = 0.0
    d.t_prev_us = 0


def detector_update(
    d: EventDetector, theta_arm: float, t_us: int, theta: float, omega: float
) -> Crossing:
    c = Crossing()
    if d.have_prev:
        p = d.theta_prev
        rising = d.armed < 0 and p < 0.0 and theta >= 0.0
        falling = d.armed > 0 and p > 0.0 and theta <= 0.0
        if rising or falling:
            frac = p / (p - theta)
            dt_s = float(u32(t_us - d.t_prev_us)) * 1e-6
            c.direction = 1 if rising else -1
            c.omega = d.omega_prev + frac * (omega - d.omega_prev)
            c.lag_s = (1.0 - frac) * dt_s
            d.armed = 0
    if theta < -theta_arm:
        d.armed = -1
    if theta > theta_arm:
        d.armed = 1
    d.have_prev = True
    d.theta_prev = theta
    d.omega_prev = omega
    d.t_prev_us = t_us
    return c

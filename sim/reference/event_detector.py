"""Mirror of ``event_detector.hpp``: bottom crossings with hysteresis.

After an event the detector is disarmed until |theta| exceeds theta_arm;
the crossing instant is interpolated linearly, and so is omega there unless
``samples`` >= 3: then a least-squares line through the last ``samples``
samples, with the pendulum's curvature at the bottom (omega'' = -curv *
omega) taken out, gives it (event_detector.cpp, the same operations).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from legswing.sim.reference.numeric import u32

FIT_MAX_SAMPLES = 8  # event_detector.hpp kFitMaxSamples
FIT_MAX_SPAN_S = 0.1  # a longer span falls back to the interpolation
FIT_DEN_MIN = 1e-12  # the fit's divisor n Sxx - Sx^2 (s^2)


@dataclass
class EventDetector:
    armed: int = 0
    have_prev: bool = False
    theta_prev: float = 0.0
    omega_prev: float = 0.0
    t_prev_us: int = 0
    # The last samples before this one, a ring: oldest first from `head`.
    count: int = 0
    head: int = 0
    t_hist_us: list[int] = field(default_factory=lambda: [0] * FIT_MAX_SAMPLES)
    omega_hist: list[float] = field(default_factory=lambda: [0.0] * FIT_MAX_SAMPLES)


@dataclass
class Crossing:
    direction: int = 0  # 0 none, +1 rising (CCW), -1 falling
    omega: float = 0.0  # at theta = 0 (rad/s): interpolated or fitted
    lag_s: float = 0.0  # crossing to this sample (s)


def detector_reset(d: EventDetector) -> None:
    d.armed = 0
    d.have_prev = False
    d.theta_prev = 0.0
    d.omega_prev = 0.0
    d.t_prev_us = 0
    d.count = 0
    d.head = 0
    d.t_hist_us = [0] * FIT_MAX_SAMPLES
    d.omega_hist = [0.0] * FIT_MAX_SAMPLES


def _fit_omega(d: EventDetector, samples: int, curv: float, t_us: int, omega: float,
               lag_s: float, omega_lin: float) -> float | None:
    """omega at the crossing from the line fit; None keeps the interpolation."""
    if samples < 3 or samples > FIT_MAX_SAMPLES or d.count + 1 < samples:
        return None
    first = (d.head + d.count - (samples - 1)) % FIT_MAX_SAMPLES
    oldest_s = float(u32(t_us - d.t_hist_us[first])) * 1e-6
    if not (oldest_s <= FIT_MAX_SPAN_S):
        return None
    half_kappa = 0.5 * (-curv * omega_lin)
    sx = sxx = sy = sxy = 0.0
    for i in range(samples):
        if i < samples - 1:
            k = (first + i) % FIT_MAX_SAMPLES
            x = lag_s - float(u32(t_us - d.t_hist_us[k])) * 1e-6
            w = d.omega_hist[k]
        else:
            x = lag_s
            w = omega
        y = w - half_kappa * (x * x)
        sx = sx + x
        sxx = sxx + x * x
        sy = sy + y
        sxy = sxy + x * y
    n = float(samples)
    den = n * sxx - sx * sx
    if not (den > FIT_DEN_MIN):
        return None
    return (sy * sxx - sx * sxy) / den


def detector_update(
    d: EventDetector, theta_arm: float, t_us: int, theta: float, omega: float,
    samples: int = 2, curv: float = 0.0,
) -> Crossing:
    c = Crossing()
    if d.have_prev:
        slot = (d.head + d.count) % FIT_MAX_SAMPLES
        d.t_hist_us[slot] = d.t_prev_us
        d.omega_hist[slot] = d.omega_prev
        if d.count < FIT_MAX_SAMPLES:
            d.count += 1
        else:
            d.head = (d.head + 1) % FIT_MAX_SAMPLES
        p = d.theta_prev
        rising = d.armed < 0 and p < 0.0 and theta >= 0.0
        falling = d.armed > 0 and p > 0.0 and theta <= 0.0
        if rising or falling:
            frac = p / (p - theta)
            dt_s = float(u32(t_us - d.t_prev_us)) * 1e-6
            c.direction = 1 if rising else -1
            c.omega = d.omega_prev + frac * (omega - d.omega_prev)
            c.lag_s = (1.0 - frac) * dt_s
            fitted = _fit_omega(d, samples, curv, t_us, omega, c.lag_s, c.omega)
            if fitted is not None:
                c.omega = fitted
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

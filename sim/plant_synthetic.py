"""Recordings made with :mod:`legswing.sim.plant_model` itself: known parameters, noise.

For the fit's tests and bench: the data a perfect model would give, so a
fit that does not return the parameters is the fit's fault.
"""

from __future__ import annotations

import numpy as np

from legswing.sim.plant_fit import Recording
from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PlantParameters, simulate

# The bench rig of sim/plant.py (RigConfig defaults) with some Coulomb friction,
# an offset, a delay and springs: every term of the model matters.
RIG_LIKE = PlantParameters(inertia=0.18125, gravity_moment=3.4335, viscous=0.02, coulomb=0.03,
                           angle_offset=0.02, torque_delay=0.004, stiffness=0.1)


def random_pulses(n: int, dt: float, rng: np.random.Generator, peak: float = 1.5) -> np.ndarray:
    """Torque pulses of random height (0 .. peak, some off) and length (50 .. 400 ms)."""
    u = np.zeros(n)
    i = 0
    while i < n:
        length = int(rng.integers(int(0.05 / dt), int(0.4 / dt)))
        if rng.random() < 0.6:
            u[i : i + length] = rng.uniform(-0.6, 1.0) * peak
        i += length
    return u


def synthetic_recording(p: PlantParameters, seconds: float, dt: float = 1e-3, seed: int = 0,
                        theta_noise: float = 1e-3, omega_noise: float = 1e-2,
                        torque: np.ndarray | None = None, name: str = "synthetic",
                        eps: float = DEFAULT_COULOMB_SMOOTHING) -> Recording:
    """``seconds`` of ``p`` from theta = 0.5 rad at rest under random pulses (or ``torque``)."""
    rng = np.random.default_rng(seed)
    n = int(round(seconds / dt))
    u = random_pulses(n, dt, rng) if torque is None else np.asarray(torque, float)[:n]
    th, om = simulate(p, 0.5, 0.0, u, dt, eps)
    return Recording(name, dt, th[:-1] + rng.normal(0.0, theta_noise, n),
                     om[:-1] + rng.normal(0.0, omega_noise, n), u)


def bang_bang_recording(p: PlantParameters, seconds: float, dt: float = 1e-3, seed: int = 0,
                        level: float = 0.3, eps: float = DEFAULT_COULOMB_SMOOTHING) -> Recording:
    """Torque level * sign(theta') at every sample: it never varies apart from theta'.

    ``p``'s torque delay is not applied (the torque is decided sample by sample).
    """
    rng = np.random.default_rng(seed)
    n = int(round(seconds / dt))
    q = p.as_array()
    th, om = np.empty(n + 1), np.empty(n + 1)
    th[0], om[0] = 0.5, 0.0
    u = np.empty(n)
    for i in range(n):  # the torque is decided from the state sample by sample
        u[i] = level * np.tanh(om[i] / eps)
        a, b = simulate(PlantParameters.from_array(q), th[i], om[i], u[i : i + 1], dt, eps)
        th[i + 1], om[i + 1] = a[1], b[1]
    return Recording("bang-bang", dt, th[:-1] + rng.normal(0.0, 1e-3, n),
                     om[:-1] + rng.normal(0.0, 1e-2, n), u)


def balanced_recording(p: PlantParameters, seconds: float, dt: float = 1e-3, seed: int = 0,
                       eps: float = DEFAULT_COULOMB_SMOOTHING) -> Recording:
    """A closed loop holding ``p`` near the top (PD about theta = pi) under small random pulses.

    The recorded torque is all the plant got (law plus pulses): the model is
    right, but an open-loop replay from a noisy start cannot follow it.
    ``p``'s torque delay is not applied (the torque is decided sample by sample).
    """
    rng = np.random.default_rng(seed)
    n = int(round(seconds / dt))
    kp = 2.0 * p.gravity_moment  # > G: stable about the top
    kd = 2.0 * np.sqrt(kp * p.inertia)
    kicks = random_pulses(n, dt, rng, peak=0.1 * p.gravity_moment)
    th, om = np.empty(n + 1), np.empty(n + 1)
    th[0], om[0] = np.pi - 0.05, 0.0
    u = np.empty(n)
    for i in range(n):
        u[i] = -kp * (th[i] - np.pi) - kd * om[i] + kicks[i]
        a, b = simulate(p, th[i], om[i], u[i : i + 1], dt, eps)
        th[i + 1], om[i + 1] = a[1], b[1]
    return Recording("balanced", dt, th[:-1] + rng.normal(0.0, 1e-3, n),
                     om[:-1] + rng.normal(0.0, 1e-2, n), u)


def quantised(x: np.ndarray, step: float) -> np.ndarray:
    """``x`` rounded to multiples of ``step`` (an encoder's count, a driver's torque LSB)."""
    return np.asarray(np.round(x / step) * step)

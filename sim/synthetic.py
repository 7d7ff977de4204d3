"""Synthetic 1 kHz sensor streams for replay tests, examples and benchmarks.

Not a plant model (that is sim/plant.py): a swinging sinusoid with a slowly
varying amplitude, optional noise, the BNO055's 100 Hz sample-and-hold, and
optionally pathological values, so that both implementations of the core
can be driven through every branch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

PATHOLOGICAL: tuple[float, ...] = (
    float("nan"), float("inf"), float("-inf"), 1e300, -1e300, 5e-324, -0.0, 0.0, 1e-300,
)


@dataclass(frozen=True)
class Stream:
    t_us: npt.NDArray[np.uint32]
    theta: npt.NDArray[np.float64]
    omega: npt.NDArray[np.float64]
    fresh: npt.NDArray[np.uint8]


def swinging_stream(
    n_ticks: int,
    *,
    seed: int = 0,
    amplitude: float = 1.0,
    period_s: float = 2.0,
    noise: float = 0.0,
    imu_decimation: int = 10,
    t0_us: int = 0,
) -> Stream:
    """``n_ticks`` 1 kHz ticks of a pendulum-like swing, fresh every 10th tick."""
    rng = np.random.default_rng(seed)
    t_us = (t0_us + 1000 * np.arange(n_ticks, dtype=np.int64)) & 0xFFFFFFFF
    t = np.arange(n_ticks) * 1e-3
    w = 2.0 * np.pi / period_s
    amp = amplitude * (1.0 + 0.3 * np.sin(0.05 * w * t + rng.uniform(0, 2 * np.pi)))
    theta = amp * np.sin(w * t)
    omega = amp * w * np.cos(w * t)
    if noise > 0.0:
        theta = theta + rng.normal(0.0, noise, n_ticks)
        omega = omega + rng.normal(0.0, 10.0 * noise, n_ticks)
    fresh = (np.arange(n_ticks) % imu_decimation == 0).astype(np.uint8)
    # Sample-and-hold: a repeat tick carries the last fresh sample again.
    last = np.maximum.accumulate(np.where(fresh == 1, np.arange(n_ticks), 0))
    return Stream(t_us.astype(np.uint32), theta[last], omega[last], fresh)


def random_stream(n_ticks: int, *, seed: int = 0, p_bad: float = 0.01) -> Stream:
    """A swing with random timing glitches and pathological sensor values."""
    rng = np.random.default_rng(seed)
    s = swinging_stream(n_ticks, seed=seed, amplitude=rng.uniform(0.2, 2.0),
                        period_s=rng.uniform(0.8, 3.0), noise=rng.uniform(0.0, 0.02),
                        imu_decimation=int(rng.integers(1, 12)))
    theta, omega, t_us, fresh = s.theta.copy(), s.omega.copy(), s.t_us.astype(np.int64), s.fresh.copy()
    bad = rng.random(n_ticks) < p_bad
    theta[bad] = rng.choice(PATHOLOGICAL, bad.sum())
    bad = rng.random(n_ticks) < p_bad
    omega[bad] = rng.choice(PATHOLOGICAL, bad.sum())
    glitch = rng.random(n_ticks) < p_bad / 4
    t_us[glitch] -= rng.integers(-5000, 5000, glitch.sum())
    flip = rng.random(n_ticks) < p_bad
    fresh[flip] ^= 1
    return Stream((t_us & 0xFFFFFFFF).astype(np.uint32), theta, omega, fresh)

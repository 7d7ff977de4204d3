"""IMU model: the BNO055's fused output as the firmware sees it (Sec. 4.2).

The BNO055 fuses at 100 Hz while the control loop ticks at 1 kHz, so a new
sample arrives every tenth tick and the firmware holds it in between
(``fresh`` = False on the repeats, which the core's filter skips). Each
fresh sample is the true state ``latency_ticks`` ago plus seeded Gaussian
noise: the same seed gives the same stream.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from legswing.sim.plant import TICK_S


@dataclass(frozen=True)
class ImuConfig:
    rate_hz: float = 100.0  # fused output rate (BNO055 NDOF mode: 100 Hz)
    theta_noise_sd: float = 0.005  # rad, assumed (fused Euler angle jitter)
    omega_noise_sd: float = 0.05  # rad/s, assumed (gyro noise after fusion)
    theta_bias: float = 0.0  # rad, mounting offset left after calibration
    latency_ticks: int = 0  # ticks between the true state and its sample
    seed: int = 0  # noise seed


@dataclass(frozen=True)
class ImuSample:
    theta: float  # rad
    omega: float  # rad/s
    fresh: bool  # a new fused sample this tick (False: the held one again)


class ImuModel:
    """Sample-and-hold IMU with noise; call :meth:`read` once per tick, in order."""

    def __init__(self, config: ImuConfig | None = None, tick_s: float = TICK_S) -> None:
        self.config = config if config is not None else ImuConfig()
        ratio = 1.0 / (self.config.rate_hz * tick_s)
        self.period_ticks = max(1, round(ratio))
        if abs(ratio - self.period_ticks) > 1e-9:
            raise ValueError("the IMU rate must divide the tick rate (e.g. 100 Hz at 1 kHz)")
        if self.config.latency_ticks < 0:
            raise ValueError("latency_ticks must be >= 0")
        self._rng = np.random.default_rng(self.config.seed)
        self._history: deque[tuple[float, float]] = deque(maxlen=self.config.latency_ticks + 1)
        self._held = ImuSample(0.0, 0.0, False)

    def read(self, tick: int, theta: float, omega: float) -> ImuSample:
        """The sample the firmware reads at ``tick`` given the true state now."""
        self._history.append((theta, omega))
        if tick % self.period_ticks != 0:
            self._held = ImuSample(self._held.theta, self._held.omega, False)
            return self._held
        th, om = self._history[0]
        cfg = self.config
        noise_th = float(self._rng.standard_normal()) * cfg.theta_noise_sd
        noise_om = float(self._rng.standard_normal()) * cfg.omega_noise_sd
        self._held = ImuSample(th + cfg.theta_bias + noise_th, om + noise_om, True)
        return self._held


def ideal_imu(tick_s: float = TICK_S) -> ImuModel:
    """A noiseless sensor sampled every tick (the event-level loop's view)."""
    return ImuModel(ImuConfig(rate_hz=1.0 / tick_s, theta_noise_sd=0.0, omega_noise_sd=0.0), tick_s)

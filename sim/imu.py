"""IMU model: the BNO055's fused output as the firmware sees it (Sec. 4.2).

What the rig's BNO055 does, and this model with it (docs/bno055.md has the
datasheet evidence):

- it fuses at 100 Hz while the control loop ticks at 1 kHz, so a new sample
  arrives every tenth tick and the firmware holds it in between (``fresh`` =
  False on the repeats, which the core's filter skips);
- the firmware reads the registers in degrees and deg/s, 16 LSB per unit:
  every sample is quantised to 1/16 degree (``quantise``);
- theta comes from one Euler angle. Pitch (the rig's choice: rotation about
  the board's x axis, IMUPLUS mode, Windows format) runs -180..+180 degrees
  and wraps at +-180; roll runs only -90..+90 and folds back at +-90: beyond
  90 degrees of true rotation roll decreases again (``euler_axis``);
- the fused tilt leans on the accelerometer as its gravity reference, and on
  a swinging pendulum the accelerometer also feels the centripetal
  (r omega^2) and tangential (r alpha) acceleration. ``gravity_tau_s`` > 0
  models a complementary filter with that time constant: the gyro rate
  integrated, pulled towards the accelerometer's apparent tilt. Bosch does
  not publish the gain, so it is off by default (the gyro-exact fused angle);
  docs/bno055.md measures what a plausible gain does.

Each fresh sample is the sensor's output ``latency_ticks`` ago plus seeded
Gaussian noise: the same seed gives the same stream.

The reference of the SIH IMU model (firmware/lib/legswing_sih, imu_model.hpp),
which every twin target runs: the same steps in the same order with its own
noise stream (tests/test_sih.py holds them equal without noise). This one
stays for the Python tick loop, the golden traces' input streams and the
gravity-reference study (``gravity_tau_s``, docs/bno055.md), which the C++
model does not port.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from legswing.sim.plant import TICK_S


@dataclass(frozen=True)
class ImuConfig:
    rate_hz: float = 100.0  # fused output rate (BNO055 IMUPLUS and NDOF: 100 Hz)
    theta_noise_sd: float = 0.005  # rad, assumed (fused Euler angle jitter)
    omega_noise_sd: float = 0.05  # rad/s, assumed (gyro noise after fusion)
    theta_bias: float = 0.0  # rad, mounting offset left after calibration
    latency_ticks: int = 0  # ticks between the true state and its sample
    seed: int = 0  # noise seed
    euler_axis: str = "pitch"  # "pitch": wraps at +-180 deg; "roll": folds at +-90 deg
    quantise: bool = True  # 1/16 deg and 1/16 deg/s per LSB (UNIT_SEL: degrees, dps)
    gravity_tau_s: float = 0.0  # accelerometer correction time constant; 0: none
    sensor_radius_m: float = 0.3  # sensor distance from the pivot (centripetal term)


G = 9.81  # m/s^2
LSB_RAD = math.pi / 180.0 / 16.0  # one Euler or gyro LSB in rad (rad/s)


def euler_reading(theta: float, axis: str) -> float:
    """The Euler angle a rotation ``theta`` about the board axis shows (rad)."""
    wrapped = (theta + math.pi) % (2.0 * math.pi) - math.pi  # [-pi, pi)
    if axis == "pitch":
        return wrapped
    if axis == "roll":  # -90..+90: past the fold the angle comes back
        if wrapped > 0.5 * math.pi:
            return math.pi - wrapped
        if wrapped < -0.5 * math.pi:
            return -math.pi - wrapped
        return wrapped
    raise ValueError(f"euler_axis must be 'pitch' or 'roll', not {axis!r}")


def quantised(x: float) -> float:
    """A register value: round to 1/16 degree (or deg/s)."""
    return round(x / LSB_RAD) * LSB_RAD


def crossing_noise_factor(samples: int, phases: int = 1000) -> float:
    """sd of the core's omega at a crossing per sd of one sample's noise.

    samples = 2: the interpolation, (1 - w) n1 + w n2, sqrt(2/3) for a
    crossing at a uniform fraction w between the samples. samples >= 3: the
    intercept at the crossing of a least-squares line through that many
    equally spaced samples, the last just after the crossing, variance
    1/n + xbar^2 / Sxx (the curvature the fit removes adds nothing at
    first order); averaged over ``phases`` uniform positions of the crossing.
    """
    total = sum(crossing_noise_at(samples, (i + 0.5) / phases) ** 2 for i in range(phases))
    return math.sqrt(total / phases)


def crossing_noise_at(samples: int, frac: float) -> float:
    """crossing_noise_factor for a crossing at ``frac`` between the last two samples."""
    if samples < 2:
        raise ValueError("a crossing needs at least 2 samples")
    xs = [j - (samples - 2 + frac) for j in range(samples)]
    mean = sum(xs) / samples
    return math.sqrt(1.0 / samples + mean * mean / sum((x - mean) ** 2 for x in xs))


def apparent_tilt(theta: float, omega: float, alpha: float, r: float) -> float:
    """The tilt the accelerometer reports at radius ``r`` on a swinging pendulum:
    specific force tangential g sin(theta) + r alpha, radial g cos(theta) + r omega^2."""
    return math.atan2(G * math.sin(theta) + r * alpha, G * math.cos(theta) + r * omega * omega)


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
        if self.config.gravity_tau_s < 0.0:
            raise ValueError("gravity_tau_s must be >= 0")
        euler_reading(0.0, self.config.euler_axis)  # checks the axis name
        self._tick_s = tick_s
        self._fused: float | None = None  # complementary filter state (rad)
        self._omega_prev = 0.0
        self._rng = np.random.default_rng(self.config.seed)
        self._history: deque[tuple[float, float]] = deque(maxlen=self.config.latency_ticks + 1)
        self._held = ImuSample(0.0, 0.0, False)

    def _fuse(self, theta: float, omega: float) -> float:
        """The fused tilt: exact without a gravity model, else gyro + accelerometer."""
        cfg = self.config
        if cfg.gravity_tau_s == 0.0:
            return theta
        alpha = (omega - self._omega_prev) / self._tick_s
        self._omega_prev = omega
        if self._fused is None:
            self._fused = theta
        acc = apparent_tilt(theta, omega, alpha, cfg.sensor_radius_m)
        # The accelerometer's tilt relative to the fused one, the short way round.
        gap = (acc - self._fused + math.pi) % (2.0 * math.pi) - math.pi
        self._fused += omega * self._tick_s + gap * (self._tick_s / cfg.gravity_tau_s)
        return self._fused

    def read(self, tick: int, theta: float, omega: float) -> ImuSample:
        """The sample the firmware reads at ``tick`` given the true state now."""
        self._history.append((self._fuse(theta, omega), omega))
        if tick % self.period_ticks != 0:
            self._held = ImuSample(self._held.theta, self._held.omega, False)
            return self._held
        th, om = self._history[0]
        cfg = self.config
        noise_th = float(self._rng.standard_normal()) * cfg.theta_noise_sd
        noise_om = float(self._rng.standard_normal()) * cfg.omega_noise_sd
        angle = euler_reading(th + cfg.theta_bias + noise_th, cfg.euler_axis)
        rate = om + noise_om
        if cfg.quantise:
            angle, rate = quantised(angle), quantised(rate)
        self._held = ImuSample(angle, rate, True)
        return self._held


def ideal_imu(tick_s: float = TICK_S) -> ImuModel:
    """A noiseless sensor sampled every tick (the event-level loop's view)."""
    return ImuModel(ImuConfig(rate_hz=1.0 / tick_s, theta_noise_sd=0.0, omega_noise_sd=0.0,
                              quantise=False), tick_s)

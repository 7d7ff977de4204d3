"""The twin's BNO055 model shows what the real sensor does (docs/bno055.md):
100 Hz held samples, 1/16-degree registers, pitch wrapping at +-180 and roll
folding at +-90 degrees, and the accelerometer's view of gravity on a
swinging pendulum."""

from __future__ import annotations

import math

import pytest

from legswing.sim.imu import (
    LSB_RAD,
    ImuConfig,
    ImuModel,
    apparent_tilt,
    euler_reading,
    quantised,
)

QUIET = {"theta_noise_sd": 0.0, "omega_noise_sd": 0.0}


def test_new_sample_every_tenth_tick_held_in_between() -> None:
    imu = ImuModel(ImuConfig(**QUIET))
    samples = [imu.read(k, 0.01 * k, 1.0) for k in range(25)]
    assert [s.fresh for s in samples] == [k % 10 == 0 for k in range(25)]
    assert samples[13].theta == samples[10].theta == quantised(0.1)


def test_registers_are_sixteenth_degrees() -> None:
    imu = ImuModel(ImuConfig(**QUIET))
    s = imu.read(0, 0.123456, -2.345678)
    assert s.theta / LSB_RAD == round(s.theta / LSB_RAD) and abs(s.theta - 0.123456) <= LSB_RAD / 2
    assert s.omega / LSB_RAD == round(s.omega / LSB_RAD)


def test_pitch_wraps_at_180_degrees() -> None:
    assert euler_reading(math.radians(179.0), "pitch") == pytest.approx(math.radians(179.0))
    assert euler_reading(math.radians(181.0), "pitch") == pytest.approx(math.radians(-179.0))


def test_roll_folds_at_90_degrees() -> None:
    # Past 90 degrees the roll angle comes back: 100 degrees reads as 80.
    assert euler_reading(math.radians(80.0), "roll") == pytest.approx(math.radians(80.0))
    assert euler_reading(math.radians(100.0), "roll") == pytest.approx(math.radians(80.0))
    assert euler_reading(math.radians(-120.0), "roll") == pytest.approx(math.radians(-60.0))
    imu = ImuModel(ImuConfig(euler_axis="roll", quantise=False, **QUIET))
    assert imu.read(0, math.radians(135.0), 0.0).theta == pytest.approx(math.radians(45.0))
    with pytest.raises(ValueError):
        ImuModel(ImuConfig(euler_axis="heading"))


def test_accelerometer_tilt_at_rest_and_swinging() -> None:
    # At rest it is the tilt; at the bottom of a swing it still reads 0, so a
    # gravity-referenced fusion crosses zero where the pendulum does.
    assert apparent_tilt(0.4, 0.0, 0.0, 0.3) == pytest.approx(0.4)
    assert apparent_tilt(0.0, 3.0, 0.0, 0.3) == 0.0
    # A free point-mass pendulum with the sensor at its bob (r = l): the
    # tangential specific force vanishes, the accelerometer sees no tilt.
    theta, length = 0.8, 1.0
    assert apparent_tilt(theta, 2.0, -9.81 * math.sin(theta) / length, length) == pytest.approx(0.0)


def _swing(cfg: ImuConfig, amplitude: float = 1.0) -> tuple[float, list[float]]:
    """A free point-mass pendulum (l = 1 m) at 1 kHz through the model: the
    fused amplitude, and the true |theta| wherever the fused angle crosses 0."""
    imu = ImuModel(cfg)
    theta, omega, dt = amplitude, 0.0, 1e-3
    peak, crossings, prev = 0.0, [], None
    for k in range(20_000):
        s = imu.read(k, theta, omega)
        if s.fresh:
            if k > 10_000:
                peak = max(peak, abs(s.theta))
                if prev is not None and (prev > 0.0) != (s.theta > 0.0):
                    crossings.append(abs(theta))
            prev = s.theta
        omega += -9.81 * math.sin(theta) * dt
        theta += omega * dt
    return peak, crossings


def test_gravity_model_off_is_the_true_angle() -> None:
    peak, crossings = _swing(ImuConfig(quantise=False, **QUIET))
    assert peak == pytest.approx(1.0, abs=0.01)
    assert crossings and max(crossings) < 0.04  # one 10 ms sample from the bottom


def test_gravity_reference_far_from_the_pivot_leads_the_crossing() -> None:
    # Sensor at the bob: the accelerometer sees no tilt (k = 0), the fusion
    # is a high-pass of the true angle, phi/theta = j w tau / (1 + j w tau):
    # smaller, and ahead in phase, so it crosses zero before the bottom.
    tau, w = 0.5, 2.0 * math.pi / 2.07  # 1 rad swing of a 1 m pendulum: period 2.07 s
    lead = math.pi / 2 - math.atan(w * tau)
    peak, crossings = _swing(ImuConfig(quantise=False, gravity_tau_s=tau, sensor_radius_m=1.0,
                                       **QUIET))
    assert peak == pytest.approx(w * tau / math.hypot(1.0, w * tau), abs=0.03)
    assert sum(crossings) / len(crossings) == pytest.approx(math.sin(lead), abs=0.05)


def test_gravity_reference_near_the_pivot_keeps_the_crossing() -> None:
    peak, crossings = _swing(ImuConfig(quantise=False, gravity_tau_s=0.5, sensor_radius_m=0.02,
                                       **QUIET))
    assert peak == pytest.approx(1.0, abs=0.03)
    assert max(crossings) < 0.06

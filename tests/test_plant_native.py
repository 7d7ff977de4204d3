"""The portable plant (firmware/lib/legswing_plant) through the binding:
its libm-free sine and cosine, and its two integrators."""

from __future__ import annotations

import math

import numpy as np

from legswing import _native
from legswing.sim.pendulum import Pendulum


def _ulps(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.spacing(np.abs(b))))


def test_sine_and_cosine_within_one_ulp_of_libm() -> None:
    """1 ulp for every angle up to 1000 rad, 2 ulp to the domain's edge."""
    rng = np.random.default_rng(3)
    near = np.concatenate([
        np.linspace(-20.0, 20.0, 100_001),  # pendulum angles and beyond
        rng.uniform(-1e3, 1e3, 50_000),
        rng.uniform(-1e-6, 1e-6, 50_000),  # tiny angles: sin x ~ x
        np.array([0.0, math.pi / 4, math.pi / 2, math.pi, 2 * math.pi]),
    ])
    far = rng.uniform(-_native.TRIG_MAX_ARG, _native.TRIG_MAX_ARG, 50_000)
    for x, ulps in ((near, 1.0), (far, 2.0)):
        assert _ulps(_native.det_sin(x), np.sin(x)) <= ulps
        assert _ulps(_native.det_cos(x), np.cos(x)) <= ulps
    assert _native.det_sin(np.array([0.0]))[0] == 0.0
    assert _native.det_cos(np.array([0.0]))[0] == 1.0


def test_outside_the_domain_is_nan() -> None:
    edge = _native.TRIG_MAX_ARG
    bad = np.array([math.nan, math.inf, -math.inf, 2.0 * edge, -2.0 * edge])
    assert np.isnan(_native.det_sin(bad)).all()
    assert np.isnan(_native.det_cos(bad)).all()
    assert np.isfinite(_native.det_sin(np.array([edge, -edge]))).all()


def test_taylor_step_agrees_with_fine_rk4() -> None:
    """One 0.1 s step of the order-18 series against 1000 RK4 steps."""
    p = Pendulum.point_mass(1.889, 0.0889)
    args = (p.inertia, p.gravity_moment, p.damping, p.stiffness)
    for theta, omega, torque in ((0.0, 3.14, 0.6), (0.9, -1.0, 0.0), (-1.2, 0.2, -2.0)):
        th, om = theta, omega
        for _ in range(1000):
            th, om = _native.plant_rk4_step(*args, th, om, torque, 1e-4)
        ts, os_ = _native.plant_taylor_step(*args, theta, omega, torque, 0.1)
        assert abs(ts - th) < 1e-13 and abs(os_ - om) < 1e-12


def test_energy_is_conserved_without_damping_or_torque() -> None:
    p = Pendulum.point_mass(2.0, 0.0)
    args = (p.inertia, p.gravity_moment, 0.0, 0.0)
    th, om = 0.0, 3.14
    e0 = p.energy(th, om)
    for _ in range(600):  # 60 s
        th, om = _native.plant_taylor_step(*args, th, om, 0.0, 0.1)
    assert abs(p.energy(th, om) - e0) < 1e-12 * e0

"""The continuous plant (eq. 5), crossing detection and the tick-level plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from legswing.sim.pendulum import Pendulum, eq6_literal_rhs, integrate
from legswing.sim.plant import RigConfig, TickPlant


def exact_period(g: float, length: float, omega_bottom: float) -> float:
    """Undamped pendulum period 4 K(k^2) sqrt(l/g), k = sin(theta_max/2).

    Textbook closed form (complete elliptic integral of the first kind);
    theta_max from energy: 1 - cos(theta_max) = l omega^2 / (2 g).
    """
    cos_max = 1.0 - length * omega_bottom**2 / (2.0 * g)
    k = math.sin(math.acos(cos_max) / 2.0)
    return 4.0 * float(ellipk(k * k)) * math.sqrt(length / g)


def test_energy_conserved_without_damping_or_torque() -> None:
    plant = Pendulum.point_mass(1.889, 0.0, 1.0)
    e0 = plant.energy(0.0, 3.14)
    # Run until well past a period without stopping at crossings.
    seg = integrate(plant, 0.0, 0.0, 5.0, 0.0, 3.14, crossing=0)
    # solve_ivp DOP853, rtol 1e-10 / atol 1e-12: energy drift well below 1e-8 J.
    assert abs(plant.energy(seg.theta, seg.omega) - e0) < 1e-8


def test_damped_energy_loss_matches_the_dissipation_integral() -> None:
    # dE/dt = -c omega^2 (eq. 5 multiplied by omega): integrate both and compare.
    plant = Pendulum.point_mass(1.0, 0.1, 1.0)

    def f(_t: float, x: np.ndarray) -> list[float]:
        th, om, _ = x
        return [om, plant.accel(th, om, 0.0), -plant.damping * om * om]

    sol = solve_ivp(f, (0.0, 3.0), [0.0, 3.14, 0.0], method="DOP853", rtol=1e-11, atol=1e-13)
    th, om, loss = sol.y[:, -1]
    assert plant.energy(th, om) - plant.energy(0.0, 3.14) == pytest.approx(loss, abs=1e-8)


def test_crossings_at_the_exact_half_period() -> None:
    plant = Pendulum.point_mass(1.0, 0.0, 1.0, g=9.81)
    half = integrate(plant, 0.0, 0.0, 10.0, 0.0, 3.14, crossing=-1)
    assert half.crossed and half.omega < 0.0 and half.theta == 0.0
    full = integrate(plant, 0.0, half.t, 10.0, 0.0, half.omega, crossing=+1)
    assert full.crossed and full.omega > 0.0
    # exact elliptic-integral period (textbook), solve_ivp event root to ~1e-9 s
    assert half.t == pytest.approx(exact_period(9.81, 1.0, 3.14) / 2.0, abs=1e-8)
    assert full.t == pytest.approx(exact_period(9.81, 1.0, 3.14), abs=1e-8)
    assert full.omega == pytest.approx(3.14, abs=1e-8)  # energy conserved (c = 0)


def test_starting_on_the_crossing_does_not_fire_it_again() -> None:
    plant = Pendulum.point_mass(1.0, 0.0, 1.0)
    seg = integrate(plant, 0.0, 0.0, 0.1, 0.0, 3.14, crossing=-1)
    assert not seg.crossed and seg.t == pytest.approx(0.1)


def test_eq6_as_printed_is_an_inverted_pendulum() -> None:
    # Paper eq. (6) with +g/l sin(x1): a small tilt grows instead of oscillating.
    f = eq6_literal_rhs(1.0, 0.0, 1.0, 9.81, 0.0)
    sol = solve_ivp(f, (0.0, 1.0), [0.01, 0.0], rtol=1e-10, atol=1e-12)
    # linearised solution theta = 0.01 cosh(sqrt(g/l) t); sin(theta) < theta
    # at 0.11 rad slows it by < 0.1 %
    assert sol.y[0, -1] == pytest.approx(0.01 * math.cosh(math.sqrt(9.81)), rel=2e-3)
    correct = Pendulum.point_mass(1.0, 0.0, 1.0).rhs(0.0)
    sol = solve_ivp(correct, (0.0, 1.0), [0.01, 0.0], rtol=1e-10, atol=1e-12)
    assert abs(sol.y[0, -1]) <= 0.01 + 1e-9  # eq. (5): bounded oscillation


def test_tick_plant_matches_solve_ivp_and_is_deterministic() -> None:
    pend = Pendulum.point_mass(1.889, 0.0889, 1.0)
    a, b = TickPlant(pend, 0.0, 3.14), TickPlant(pend, 0.0, 3.14)
    for k in range(2000):
        torque = 2.0 if k < 100 else 0.0
        a.step(torque)
        b.step(torque)
    assert (a.theta, a.omega) == (b.theta, b.omega)  # same bits: no clock, no randomness
    ref = integrate(pend, 2.0, 0.0, 0.1, 0.0, 3.14)
    ref = integrate(pend, 0.0, 0.1, 2.0, ref.theta, ref.omega)
    # RK4, h = 0.1 ms: global error O(h^4) far below 1e-9 rad over 2 s
    assert a.theta == pytest.approx(ref.theta, abs=1e-9)
    assert a.omega == pytest.approx(ref.omega, abs=1e-9)
    assert a.t == pytest.approx(2.0, abs=1e-12)


def test_rig_inertia_is_the_distributed_bar_plus_point_mass() -> None:
    rig = RigConfig(bar_mass=0.25, bar_length=0.6, added_mass=0.5, added_mass_radius=0.55)
    # I = m L^2 / 3 (uniform bar about its end) + m r^2
    assert rig.inertia() == pytest.approx(0.25 * 0.36 / 3 + 0.5 * 0.55**2)
    assert rig.inertia() != pytest.approx((0.25 + 0.5) * 0.6**2)  # not m l^2
    assert rig.gravity_moment() == pytest.approx((0.25 * 0.3 + 0.5 * 0.55) * 9.81)
    assert RigConfig(springs=False).stiffness() == 0.0
    assert RigConfig(springs=True).stiffness() == pytest.approx(2 * 1.13 * 0.05**2)

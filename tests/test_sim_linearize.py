"""Linearisation of the event-to-event map (paper Sec. 3.4.2, 4.1)."""

from __future__ import annotations

import dataclasses

import pytest

from legswing.sim.linearize import (
    energy_params,
    interval_map,
    linearize_model,
    steady_torque,
    t_s_for_b,
)
from legswing.sim.pendulum import Pendulum, integrate
from legswing.sim.reference.params import default_params

NOMINAL = Pendulum.point_mass(1.0, 0.0, 1.0)  # paper Sec. 4.1: m_hat = 1, c_hat = 0, l_hat = 1
TRUE = Pendulum.point_mass(1.889, 0.0889, 1.0)  # paper Sec. 4.1: the true plant


def test_nominal_constants_that_follow_from_the_paper() -> None:
    p = default_params()
    lin = [linearize_model(NOMINAL, p, k) for k in range(3)]
    for m in lin:
        assert m.u0 == pytest.approx(0.0, abs=1e-8)  # paper: U0 = 0, the model has no damping
        assert m.a == pytest.approx(1.0, abs=1e-6)  # paper: a1 = a2 = a3 = 1
    assert lin[1].b == pytest.approx(-lin[2].b, rel=1e-9)  # paper: b2 = -b3 (symmetry)
    assert lin[2].b < 0.0  # second half swing: CCW torque brakes a CW swing


def test_b_equals_the_work_identity() -> None:
    # With c = 0, E(k+1) = E(k) + U * theta(t_s) exactly to first order in U
    # (work of a constant torque), so b = theta_nominal(t_s): an independent
    # solve_ivp of the free swing, not a finite difference.
    p = default_params()
    free = integrate(NOMINAL, 0.0, 0.0, p.t_s, 0.0, 3.14)
    lin = linearize_model(NOMINAL, p, 0)
    assert lin.b == pytest.approx(free.theta, rel=1e-6)
    # ... which is twice the published 0.1546 at t_s = 0.1 (paper Sec. 4.1)
    assert lin.b == pytest.approx(2 * 0.1546, rel=2e-3)


def test_finite_differences_do_not_depend_on_the_step() -> None:
    p = default_params()
    coarse = linearize_model(TRUE, p, 0, rel_step_z=1e-3, step_u=1e-3)
    fine = linearize_model(TRUE, p, 0, rel_step_z=1e-4, step_u=1e-4)
    # central differences: truncation O(h^2); solve_ivp noise ~1e-10 / h
    assert coarse.a == pytest.approx(fine.a, abs=1e-5)
    assert coarse.b == pytest.approx(fine.b, abs=1e-5)


def test_steady_torque_holds_the_oscillation() -> None:
    p = default_params()
    for model in range(3):
        u0 = steady_torque(TRUE, p, model)
        assert interval_map(TRUE, p, model, p.z0, u0) == pytest.approx(p.z0, abs=1e-9)
    assert steady_torque(TRUE, p, 1) > 0.0 > steady_torque(TRUE, p, 2)  # push with the motion


def test_published_b_needs_a_shorter_pulse() -> None:
    # The nominal model gives the published b = 0.1546 only for t_s ~ 0.049 s
    # (measured here; the paper states t_s = 0.1 s).
    t_s = t_s_for_b(NOMINAL, default_params(), 0.1546)
    assert 0.045 < t_s < 0.055
    p = dataclasses.replace(default_params(), t_s=t_s)
    assert linearize_model(NOMINAL, p, 0, u_ref=0.0).b == pytest.approx(0.1546, abs=1e-7)


def test_energy_mass_changes_b_by_the_mass_ratio() -> None:
    # E with m_hat: torque work goes into the plant (mass m) but z counts it
    # with m_hat, so b scales by m_hat/m relative to E with the plant's mass.
    p = default_params()
    frictionless = Pendulum.point_mass(1.889, 0.0, 1.0)
    b_model = linearize_model(frictionless, p, 0).b
    b_plant = linearize_model(frictionless, energy_params(p, "plant", 1.889), 0).b
    assert b_plant / b_model == pytest.approx(1.889, rel=1e-6)

"""Linearisation of the event-to-event map (paper Sec. 3.4.2, 4.1)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import pytest

from legswing import _native  # type: ignore[attr-defined]  # compiled extension
from legswing.sim.linearize import (
    box_bounds,
    energy_params,
    find_root,
    horizon_s,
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


def test_native_box_bounds_agree_with_the_scipy_reference() -> None:
    # The native engine (C++ plant, fixed 0.1 s Taylor steps, find_root) and
    # the reference (solve_ivp rtol 1e-10, Brent). Tolerance 1e-8: measured
    # max difference 1.95e-9 in the a, b, c bounds and 5.6e-9 N*m in U0, the
    # reference's own tolerance (see the next test).
    p = default_params()
    native = box_bounds(p, engine="native")
    ref = box_bounds(p, engine="scipy")
    for k in range(3):
        assert native.a_bounds[k] == pytest.approx(ref.a_bounds[k], abs=1e-8, rel=0)
        assert native.b_bounds[k] == pytest.approx(ref.b_bounds[k], abs=1e-8, rel=0)
        assert native.offset_bounds(p.c_scale)[k] == pytest.approx(ref.offset_bounds(p.c_scale)[k],
                                                                   abs=1e-8, rel=0)
    for (m, c, lin), (m_ref, c_ref, lin_ref) in zip(native.points, ref.points):
        assert (m, c) == (m_ref, c_ref)
        for a, b in zip(lin, lin_ref):
            assert a.u0 == pytest.approx(b.u0, abs=2e-8, rel=0)
    # the bounds the paper's Sec. 4.1 box gives (docs/simulation.md, table 1)
    assert native.a_bounds[0] == pytest.approx((0.7940, 1.0), abs=5e-5)
    assert native.b_bounds[0] == pytest.approx((0.0957, 0.3089), abs=5e-5)


@pytest.mark.parametrize("model", [0, 1, 2])
def test_native_interval_map_is_the_tight_reference(model: int) -> None:
    # Against solve_ivp at rtol 1e-13: measured max |dz| 4.9e-13 J over the
    # box corners and torques -0.5, 0, 0.5 N*m; at the default rtol 1e-10 the
    # reference itself is off by up to 7.5e-10.
    p = default_params()
    for m, c in ((1.0, 0.0), (3.0, 0.2), (1.889, 0.0889)):
        plant = Pendulum.point_mass(m, c)
        for u in (-0.5, 0.0, 0.5):
            native = interval_map(plant, p, model, p.z0, u, engine="native")
            ref = interval_map(plant, p, model, p.z0, u, rtol=1e-13, atol=1e-15, engine="scipy")
            assert native == pytest.approx(ref, abs=5e-12, rel=0)


def test_plant_interval_closes_on_the_right_crossing() -> None:
    # Free frictionless swing from omega0 = 3.14: back at the bottom with the
    # same speed, after half a period (falling) and a full one (rising);
    # start CW (omega0 < 0) mirrors it.
    w1, t1 = _native.plant_interval(1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 0.1, 60.0)
    w2, t2 = _native.plant_interval(1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 2, 0.1, 60.0)
    w3, t3 = _native.plant_interval(1.0, 9.81, 0.0, 0.0, -3.14, 0.0, 0.1, 1, 0.1, 60.0)
    period = t2
    assert w1 == pytest.approx(-3.14, abs=1e-12) and w2 == pytest.approx(3.14, abs=1e-12)
    assert w3 == pytest.approx(3.14, abs=1e-12) and t3 == pytest.approx(t1, abs=1e-12)
    assert t1 == pytest.approx(0.5 * period, abs=1e-12)
    # a pulse with the motion adds energy; against it removes
    push, _ = _native.plant_interval(1.0, 9.81, 0.0, 0.0, 3.14, 0.5, 0.1, 2, 0.1, 60.0)
    pull, _ = _native.plant_interval(1.0, 9.81, 0.0, 0.0, 3.14, -0.5, 0.1, 2, 0.1, 60.0)
    assert pull < 3.14 < push
    # the RK4 integrator of the same loop at 1 ms steps: measured 5.9e-13 rad/s, 1.2e-12 s apart
    rk4, t_rk4 = _native.plant_interval(1.0, 9.81, 0.0889, 0.0, 3.14, 0.5, 0.1, 2, 1e-3, 60.0, "rk4")
    taylor, t_taylor = _native.plant_interval(1.0, 9.81, 0.0889, 0.0, 3.14, 0.5, 0.1, 2, 0.1, 60.0)
    assert rk4 == pytest.approx(taylor, abs=1e-9) and t_rk4 == pytest.approx(t_taylor, abs=1e-9)


@pytest.mark.parametrize(
    "args",
    [
        (0.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 0.1, 60.0, "taylor"),  # inertia 0
        (1.0, 9.81, 0.0, 0.0, 0.0, 0.0, 0.1, 1, 0.1, 60.0, "taylor"),  # omega0 0
        (1.0, 9.81, 0.0, 0.0, math.nan, 0.0, 0.1, 1, 0.1, 60.0, "taylor"),
        (1.0, 9.81, 0.0, 0.0, 3.14, math.inf, 0.1, 1, 0.1, 60.0, "taylor"),
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, -0.1, 1, 0.1, 60.0, "taylor"),  # t_s < 0
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 0, 0.1, 60.0, "taylor"),  # no crossing asked
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 65, 0.1, 60.0, "taylor"),
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 0.0, 60.0, "taylor"),  # step 0
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 1e-9, 60.0, "taylor"),  # > 1e7 steps
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 0.1, math.inf, "taylor"),
        (1.0, 9.81, 0.0, 0.0, 3.14, 0.0, 0.1, 1, 0.1, 60.0, "euler"),
    ],
)
def test_plant_interval_rejects_bad_input(args: tuple) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError):
        _native.plant_interval(*args)


def test_plant_interval_reports_a_stopped_pendulum() -> None:
    # Overdamped (c = 100): the pendulum creeps back and never crosses.
    with pytest.raises(RuntimeError, match="stopped"):
        _native.plant_interval(1.0, 9.81, 100.0, 0.0, 3.14, 0.0, 0.1, 1, 0.1, 5.0)
    plant = Pendulum.point_mass(1.0, 100.0)
    with pytest.raises(RuntimeError, match="stopped"):
        interval_map(plant, default_params(), 0, default_params().z0, 0.0, engine="native")
    assert horizon_s(plant) > 0.0


def test_find_root() -> None:
    calls: list[float] = []

    def linear(x: float) -> float:
        calls.append(x)
        return 0.25 * x - 0.1

    assert find_root(linear, -1.0, 2.0, xtol=1e-14) == pytest.approx(0.4, abs=1e-14)
    assert len(calls) <= 5  # exact in one false-position step, then the stop test
    cubic = find_root(lambda x: x**3 - 2.0, 0.0, 2.0, xtol=1e-14)
    assert cubic == pytest.approx(2.0 ** (1.0 / 3.0), abs=1e-13)
    # deterministic: the same bits every time
    assert find_root(lambda x: x**3 - 2.0, 0.0, 2.0, xtol=1e-14) == cubic
    assert find_root(lambda x: x, 0.0, 1.0, xtol=1e-14) == 0.0
    with pytest.raises(ValueError, match="sign"):
        find_root(lambda x: x * x + 1.0, -1.0, 1.0, xtol=1e-14)


def test_native_steady_torque_and_t_s_match_the_reference() -> None:
    p = default_params()
    for model in range(3):
        assert steady_torque(TRUE, p, model) == pytest.approx(
            steady_torque(TRUE, p, model, engine="scipy"), abs=1e-8, rel=0)
    assert t_s_for_b(NOMINAL, p, 0.1546) == pytest.approx(
        t_s_for_b(NOMINAL, p, 0.1546, engine="scipy"), abs=1e-8)
    with pytest.raises(ValueError, match="engine"):
        interval_map(TRUE, p, 0, p.z0, 0.0, engine="euler")


def test_the_twin_setup_does_not_import_scipy() -> None:
    # The twin takes its box bounds from the native engine: no SciPy (~0.4 s
    # of imports) on its start-up path.
    code = ("import sys; from legswing.host.twin.twin import TwinOptions, build_setup; "
            "p = build_setup(TwinOptions()).params; "
            "print(round(p.a1_lo, 4), sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "0.794 []"  # the box's a1 lower bound, and no SciPy

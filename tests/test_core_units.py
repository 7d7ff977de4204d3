"""Each part of the core against the paper's equations.

These test the Python reference; test_equivalence.py proves the C++ is the
same function bit for bit. Expected values name their source.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from legswing.sim.reference import core
from legswing.sim.reference.adaptive import AdaptState, adapt_reset, on_event
from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.event_detector import EventDetector, detector_update
from legswing.sim.reference.filter import ExpFilter, filter_update
from legswing.sim.reference.params import Params


def delta(**kw: object) -> Params:
    """Paper-literal delta form (eq. 7) with the paper's Sec. 4.1 constants."""
    return dataclasses.replace(Params(formulation=0), **kw)  # type: ignore[arg-type]


# --- exponential filter (paper Sec. 4.2, ref. [39]) -------------------------

def test_filter_starts_at_first_sample_then_smooths() -> None:
    f = ExpFilter()
    assert filter_update(f, 2.0, 0.25) == 2.0  # y[0] = x[0]
    assert filter_update(f, 6.0, 0.25) == 3.0  # y = 2 + 0.25 (6 - 2)


def test_filter_ignores_repeat_ticks() -> None:
    """Only fresh 100 Hz samples update the filter; repeats leave it alone."""
    p = Params(alpha_theta=0.5, alpha_omega=0.5)
    s = core.new_state(p)
    core.core_step(p, s, 1000, 0.2, 1.0, True)
    o = core.core_step(p, s, 2000, 0.4, 2.0, True)
    assert (o.theta_f, o.omega_f) == (0.30000000000000004, 1.5)  # 0.2 + 0.5 (0.4 - 0.2)
    for t in range(3000, 10000, 1000):
        o = core.core_step(p, s, t, 0.4, 2.0, False)
    assert (o.theta_f, o.omega_f) == (0.30000000000000004, 1.5)


# --- event detection ----------------------------------------------------------

def test_crossing_is_interpolated() -> None:
    d = EventDetector()
    detector_update(d, 0.05, 0, -0.3, 1.0)  # arms on the negative side
    c = detector_update(d, 0.05, 10_000, 0.1, 3.0)
    # theta = 0 at frac = 0.3/0.4 = 0.75 of the 10 ms step
    assert c.direction == 1
    assert c.omega == 1.0 + 0.75 * (3.0 - 1.0)
    assert math.isclose(c.lag_s, 0.0025, rel_tol=1e-12)


def test_noise_at_the_bottom_fires_once() -> None:
    """Hysteresis: dithering inside [-theta_arm, theta_arm] cannot re-fire."""
    d = EventDetector()
    fired = []
    samples = [-0.2, -0.1, 0.01, -0.01, 0.02, -0.02, 0.01, -0.03, 0.04, 0.2, 0.1, -0.01, 0.01]
    for i, th in enumerate(samples):
        fired.append(detector_update(d, 0.05, 1000 * i, th, 1.0).direction)
    assert fired.count(1) == 1 and fired[2] == 1  # first rise only
    assert fired.count(-1) == 1 and fired[11] == -1  # the fall after arming at 0.2


# --- adaptive law (eqs. 2-4, 8-11) and deadbeat (Sec. 3.2) ----------------------

def test_deadbeat_control_delta_form() -> None:
    p = delta()
    s = AdaptState()
    adapt_reset(s, p)
    r = on_event(p, s, 1, p.z0 + 1.0)  # dz = 1 J
    assert r.acted and r.adapted == 0
    assert r.u_cmd == p.u0 + (-(1.0 / 0.1546) * (p.z0 + 1.0 - p.z0))  # dU = -(a/b) dz


def test_one_update_matches_eqs_8_to_11() -> None:
    p = delta(a1_lo=0.0, a1_hi=2.0, b1_lo=0.01, b1_hi=1.0)
    s = AdaptState()
    adapt_reset(s, p)
    r0 = on_event(p, s, 1, p.z0 - 1.0)
    dz0, du0 = -1.0 + (p.z0 - 1.0 - p.z0 + 1.0), r0.u_applied  # dz(k), dU(k)
    dz0 = (p.z0 - 1.0) - p.z0
    r1 = on_event(p, s, 1, p.z0 - 0.5)
    dz1 = (p.z0 - 0.5) - p.z0
    e = dz1 - 1.0 * dz0 - 0.1546 * du0  # eq. 2
    n2 = 0.1 + dz0 * dz0 + du0 * du0  # eq. 3, eps = 0.1
    assert r1.adapted == 1 and r1.pred_error == e
    assert s.a[0] == 1.0 + 0.25 * (e / n2) * dz0  # eq. 8
    assert s.b[0] == 0.1546 + 0.75 * (e / n2) * du0  # eq. 9


def test_projection_holds_the_bounds() -> None:
    """eqs. 10-11: estimates never leave [lo, hi], and land exactly on the bound."""
    p = delta()
    s = AdaptState()
    adapt_reset(s, p)
    on_event(p, s, 1, 0.7 * p.z0)
    for _ in range(20):
        on_event(p, s, 1, 0.7 * p.z0)  # persistent deficit pushes a up, b down
        assert p.a1_lo <= s.a[0] <= p.a1_hi and p.b1_lo <= s.b[0] <= p.b1_hi
    assert s.a[0] == p.a1_hi and s.b[0] == p.b1_lo


def test_adaptation_uses_the_applied_torque() -> None:
    p = delta(u_min=0.0, u_max=2.0, torque_limit=2.0)
    s = AdaptState()
    adapt_reset(s, p)
    r = on_event(p, s, 1, 0.0)  # dz = -z0 asks for 31.9 N m
    assert r.u_cmd > 30.0 and r.u_applied == 2.0
    assert s.pending.du == 2.0  # dU(k) = U_applied - U0


def test_one_model_ignores_falling_crossings() -> None:
    p = delta(variant=0)
    s = AdaptState()
    adapt_reset(s, p)
    assert not on_event(p, s, -1, 1.0).acted


def test_two_ad_mirrors_the_second_half() -> None:
    """eq. 14: a3 = a2 and b3 = -b2 throughout, and b3 adapts at falling events."""
    p = delta(variant=2)
    s = AdaptState()
    adapt_reset(s, p)
    seen_b = set()
    for k, z in enumerate([4.0, 4.4, 4.6, 4.8, 4.9, 5.0]):
        on_event(p, s, 1 if k % 2 == 0 else -1, z)
        assert s.a[2] == s.a[1] and s.b[2] == -s.b[1]
        seen_b.add(s.b[1])
    assert seen_b == {0.1397, 0.1546}  # adapted down to b2_lo and back to b2_hi


def test_two_models_one_adaptation_keep_separate_sets() -> None:
    p = delta(variant=1)
    s = AdaptState()
    adapt_reset(s, p)
    on_event(p, s, 1, 4.0)
    r = on_event(p, s, -1, 4.5)  # closes model 2
    assert r.adapted == 2 and s.b[2] == -0.1546
    r = on_event(p, s, 1, 4.7)  # closes model 3
    assert r.adapted == 3


def test_affine_form_reaches_a_fixed_point_with_a_constant_loss() -> None:
    """The affine model's offset absorbs a constant per-swing loss (docs/decisions.md)."""
    p = Params(formulation=1)
    s = AdaptState()
    adapt_reset(s, p)
    z = 0.7 * p.z0
    for _ in range(400):
        r = on_event(p, s, 1, z)
        z = z + 0.1546 * 0.9 * r.u_applied - 0.3  # a plant with b = 0.139 and a loss
    assert abs(z - p.z0) < 1e-3 * p.z0


# --- the tick-level core --------------------------------------------------------

def test_start_at_rest_kicks_with_the_deadbeat_pulse() -> None:
    p = delta()
    s = core.new_state(p)
    assert core.core_start(s, p) == core.CommandStatus.OK
    o = core.core_step(p, s, 0, 0.0, 0.0, True)
    assert o.acted == 1 and o.u_applied == -(1.0 / 0.1546) * (0.0 - p.z0)  # z = 0 at rest
    for t in range(1000, 100_000, 1000):
        fresh = t % 10_000 == 0  # the BNO055's 100 Hz
        assert core.core_step(p, s, t, 0.0, 0.0, fresh).u_applied == o.u_applied  # t < t_s
    assert core.core_step(p, s, 100_000, 0.0, 0.0, True).u_applied == 0.0  # t_s = 0.1 s


def test_nonfinite_sample_latches_and_zeroes_torque() -> None:
    p = delta()
    s = core.new_state(p)
    core.core_start(s, p)
    assert core.core_step(p, s, 0, 0.0, 0.0, True).u_applied != 0.0
    o = core.core_step(p, s, 1000, math.nan, 0.0, True)
    assert o.u_applied == 0.0 and o.errors & ErrorBit.SENSOR_NON_FINITE
    assert o.mode == core.Mode.FAULT
    o = core.core_step(p, s, 2000, 0.0, 0.0, True)  # latched: a good sample does not clear
    assert o.errors & ErrorBit.SENSOR_NON_FINITE and o.u_applied == 0.0
    assert core.core_start(s, p) == core.CommandStatus.FAULTED


def test_absurd_sample_and_stale_imu_are_faults() -> None:
    p = delta()
    s = core.new_state(p)
    assert core.core_step(p, s, 0, 0.0, 1e300, True).errors & ErrorBit.SENSOR_RANGE
    s = core.new_state(p)
    core.core_step(p, s, 0, 0.0, 0.0, True)
    o = core.core_step(p, s, 40_000, 0.0, 0.0, False)
    assert not o.errors
    o = core.core_step(p, s, 51_000, 0.0, 0.0, False)  # 51 ms > stale_timeout 50 ms
    assert o.errors & ErrorBit.SENSOR_STALE


def test_timestamps_must_increase_but_may_wrap() -> None:
    p = delta()
    s = core.new_state(p)
    core.core_step(p, s, 2**32 - 500, 0.0, 0.0, True)
    assert core.core_step(p, s, 500, 0.0, 0.0, True).errors == 0  # micros() wrap
    assert core.core_step(p, s, 500, 0.0, 0.0, True).errors & ErrorBit.TIME_NON_MONOTONIC


def test_estop_latches_until_cleared() -> None:
    p = delta()
    s = core.new_state(p)
    core.core_start(s, p)
    core.core_step(p, s, 0, 0.0, 0.0, True)
    core.core_estop(s)
    o = core.core_step(p, s, 1000, 0.0, 0.0, True)
    assert o.u_applied == 0.0 and o.errors & ErrorBit.ESTOP
    core.core_clear_faults(s)
    assert core.core_start(s, p) == core.CommandStatus.OK


def test_parameters_cannot_change_during_a_trial() -> None:
    p = delta()
    s = core.new_state(p)
    core.core_start(s, p)
    new, status = core.core_set_param(s, p, 0, 1.0)
    assert status == 1 and new is p  # BUSY, unchanged


def test_cut_pulse_is_not_used_for_adaptation() -> None:
    p = delta()
    s = core.new_state(p)
    core.core_start(s, p)
    core.core_step(p, s, 0, 0.0, 0.0, True)
    core.core_stop(s)  # the start pulse is cut after 1 ms
    assert not s.adapt.pending.valid


def test_swing_produces_events_in_both_directions() -> None:
    p = delta(variant=1)
    s = core.new_state(p)
    t = np.arange(0, 4000) * 1e-3
    theta = 0.8 * np.sin(2 * np.pi * t / 2.0 + 0.3)
    omega = 0.8 * 2 * np.pi / 2.0 * np.cos(2 * np.pi * t / 2.0 + 0.3)
    events = [core.core_step(p, s, 1000 * i, th, om, True).event
              for i, (th, om) in enumerate(zip(theta, omega))]
    assert events.count(1) == 2 and events.count(-1) == 2  # two periods of 2 s

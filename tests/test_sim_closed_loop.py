"""Event-level and tick-level closed loops drive the reference controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from legswing.sim.event_loop import run_event_loop, start_omega
from legswing.sim.imu import ImuConfig, ImuModel, ideal_imu
from legswing.sim.metrics import settle_period, variant_params
from legswing.sim.motor import ideal_motor
from legswing.sim.pendulum import Pendulum, integrate
from legswing.sim.plant import TickPlant
from legswing.sim.reference.adaptive import AdaptState, adapt_reset, on_event
from legswing.sim.reference.core import performance
from legswing.sim.reference.params import default_params

TRUE = Pendulum.point_mass(1.889, 0.0889, 1.0)  # paper Sec. 4.1


def manual_loop(plant: Pendulum, p: object, periods: int, start_error: float) -> list[tuple]:
    """The paper's loop written out by hand with the reference's on_event."""
    state = AdaptState()
    adapt_reset(state, p)  # type: ignore[arg-type]
    t, omega, direction, rising = 0.0, start_omega(p, start_error), 1, 0  # type: ignore[arg-type]
    records = []
    torque, t_end = 0.0, 0.0
    while True:
        r = on_event(p, state, direction, performance(p, direction, omega))  # type: ignore[arg-type]
        records.append((t, direction, r.u_applied, r.pred_error, tuple(state.a), tuple(state.b)))
        rising += direction > 0
        if direction > 0 and rising > periods:
            return records
        if r.acted:
            torque, t_end = r.u_applied, t + p.t_s  # type: ignore[attr-defined]
        theta = 0.0
        seg = integrate(plant, torque, t, t_end, theta, omega, -direction) if t < t_end else None
        if seg is None or not seg.crossed:
            if seg is not None:
                t, theta, omega = seg.t, seg.theta, seg.omega
            seg = integrate(plant, 0.0, t, t + 60.0, theta, omega, -direction)
        t, omega, direction = seg.t, seg.omega, -direction


@pytest.mark.parametrize("variant", ["1Mo-1Me-1Ad", "2Mo-2Me-2Ad"])
def test_event_loop_equals_a_hand_written_loop(variant: str) -> None:
    p = variant_params(default_params(), variant, True)
    trace = run_event_loop(TRUE, p, 6, 0.3)
    manual = manual_loop(TRUE, p, 6, 0.3)
    got = [(e.t, e.direction, e.u_applied, e.pred_error, e.a, e.b) for e in trace.events]
    assert got == manual  # same floats: the loop adds nothing of its own


def test_one_model_acts_only_at_rising_crossings() -> None:
    p = variant_params(default_params(), "1Mo-1Me-1Ad", True)
    trace = run_event_loop(TRUE, p, 4, 0.3)
    assert all(e.acted == (e.direction > 0) for e in trace.events)  # paper Sec. 3.5.1
    assert all(e.adapted in (0, 1) for e in trace.events)


def test_adaptive_beats_fixed_on_the_true_plant() -> None:
    # Paper Sec. 4.1: adaptive 1Mo reaches ~0 %, fixed 1Mo settles near 10 %.
    p = default_params()
    ad = run_event_loop(TRUE, variant_params(p, "1Mo-1Me-1Ad", True), 20, 0.3).error_pct()
    fx = run_event_loop(TRUE, variant_params(p, "1Mo-1Me-1Ad", False), 20, 0.3).error_pct()
    assert abs(ad[-1]) < 2.0
    assert 5.0 < abs(fx[-1]) < 15.0
    assert settle_period(fx, 2.0) is None


def test_delta_form_stalls_at_the_projection_bounds() -> None:
    # docs/simulation.md: with U0 = 0 the delta form cannot hold zero error
    # on a damped plant; a and b end on their bounds (a_hi, b_lo).
    p = dataclasses.replace(variant_params(default_params(), "1Mo-1Me-1Ad", True), formulation=0)
    trace = run_event_loop(TRUE, p, 15, 0.3)
    assert abs(trace.error_pct()[-1]) > 5.0
    last = trace.events[-1]
    assert last.a[0] == p.a1_hi and last.b[0] == p.b1_lo


def test_tick_loop_agrees_with_the_event_loop() -> None:
    # 1 kHz, noiseless: the firmware's detection lag (< 1 ms) and interpolation
    # change z by far less than the 0.5 % tolerance per period.
    from legswing.sim.tick_loop import run_ticks

    p = variant_params(default_params(), "2Mo-2Me-2Ad", True)
    events = run_event_loop(TRUE, p, 6, 0.3).error_pct()
    plant = TickPlant(TRUE, 0.0, start_omega(p, 0.3))
    log = run_ticks(p, plant, ideal_imu(), ideal_motor(), 14000)
    rows = log.event_rows()
    rising = rows[log.array("event")[rows] >= 0]  # the start counts as a rising event
    ticks = 100.0 * (log.array("z")[rising] - p.z0) / p.z0
    n = min(len(ticks), len(events))
    assert n >= 6
    np.testing.assert_allclose(ticks[:n], events[:n], atol=0.5)


def test_imu_sample_and_hold_and_seeded_noise() -> None:
    imu = ImuModel(ImuConfig(seed=3))
    again = ImuModel(ImuConfig(seed=3))
    samples = [imu.read(k, 0.1 * k, 1.0) for k in range(30)]
    assert [s.fresh for s in samples] == [k % 10 == 0 for k in range(30)]  # 100 Hz at 1 kHz
    assert samples[1].theta == samples[0].theta and samples[9].omega == samples[0].omega
    assert samples == [again.read(k, 0.1 * k, 1.0) for k in range(30)]  # same seed, same stream
    assert samples[10].theta != pytest.approx(1.0, abs=1e-6)  # noise present (sd 5 mrad)

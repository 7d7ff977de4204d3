"""Event-level and tick-level closed loops drive the reference controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from legswing import _native
from legswing.sim.event_loop import run_event_loop, start_omega
from legswing.sim.imu import ImuConfig, ImuModel, ideal_imu
from legswing.sim.metrics import settle_period, variant_params
from legswing.sim.motor import ideal_motor
from legswing.sim.pendulum import Pendulum
from legswing.sim.plant import TickPlant
from legswing.sim.reference.params import default_params, param_values

TRUE = Pendulum.point_mass(1.889, 0.0889, 1.0)  # paper Sec. 4.1


@pytest.mark.parametrize("variant", ["1Mo-1Me-1Ad", "2Mo-2Me-1Ad", "2Mo-2Me-2Ad"])
def test_event_loop_decisions_are_the_firmware_cores(variant: str) -> None:
    # The loop's controller is the real one: the C++ core's on_event (through
    # the binding), fed the z the loop measured at each crossing, decides the
    # same pulses and estimates, bit for bit.
    p = variant_params(default_params(), variant, True)
    trace = run_event_loop(TRUE, p, 8, 0.3)
    native = _native.event_sequence(param_values(p), [e.direction for e in trace.events],
                                    [e.z for e in trace.events])
    assert len(native) == len(trace.events) > 8
    for e, row in zip(trace.events, native, strict=True):
        (acted, adapted, pred_error, dz, u_cmd, u_applied, a1, b1, _c1, a2, b2, _c2, a3, b3, _c3,
         numeric_fault) = row
        assert not numeric_fault
        assert (e.acted, e.adapted, e.u_applied, e.u_cmd) == (acted, adapted, u_applied, u_cmd)
        assert _same(e.pred_error, pred_error) and _same(e.dz, dz)
        assert e.a == (a1, a2, a3) and e.b == (b1, b2, b3)


def _same(x: float, y: float) -> bool:
    return x == y or (math.isnan(x) and math.isnan(y))


def test_event_loop_conserves_energy_without_torque_or_damping() -> None:
    # An analytical invariant, independent of the loop's code: with c = 0 and
    # the torque clamped to 0, every crossing has the start's speed.
    plant = Pendulum.point_mass(1.889, 0.0, 1.0)
    p = dataclasses.replace(variant_params(default_params(), "2Mo-2Me-1Ad", False), u_max=0.0, u_min=0.0)
    trace = run_event_loop(plant, p, 5, 0.3)
    speeds = np.array([abs(e.omega) for e in trace.events])
    assert len(speeds) >= 10 and np.all(np.abs(speeds - start_omega(p, 0.3)) < 1e-8)
    assert all(e.u_applied == 0.0 for e in trace.events)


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

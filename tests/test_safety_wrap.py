"""A pendulum going over the top: never a bottom crossing, always a latched
fault with zero torque (issue 11).

map_imu hands the core theta wrapped into [-pi, pi). A swing through the
top therefore shows as theta ramping up to +pi and on from -pi: the sign
changes there exactly as at a bottom crossing, and a 2Mo variant would
fire its second-half pulse at the top. The core must (1) never count a
wrap through +-pi as an event and (2) latch a range fault, zero torque,
when |theta| passes theta_max, whose default lies well below pi.

Every stream runs through the firmware's own code: the native build (the
pybind11 binding), the Cortex-M7 build under QEMU and the Python
reference, bit for bit; the firmware loop (map_imu + core, through the
firmware binding) gets Euler angles through 180 degrees.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from legswing import _native
from legswing.host.analysis.replay import run
from legswing.sim.reference.core import Mode
from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.params import Params, Variant
from legswing.sim.synthetic import Stream
from tests.conftest import COMPARED_TICKS, first_column_mismatch
from tests.test_qemu_build import require_harness

TWO_PI = 2.0 * math.pi
# A 2Mo variant: the one that pulses at a falling (second-half) crossing.
PARAMS = Params(variant=Variant.V2MO_2ME_2AD)
IMPLS = ("python", "native", "qemu")


def _wrap(theta: np.ndarray) -> np.ndarray:
    """map_imu's wrap into [-pi, pi)."""
    return (theta + math.pi) % TWO_PI - math.pi


def _held(samples: np.ndarray, omega: np.ndarray, rest: int = 200) -> Stream:
    """One fresh sample per 10 ticks (the BNO055's 100 Hz), held in between
    as the firmware holds it; then ``rest`` samples at the last value."""
    samples = np.concatenate([samples, np.full(rest, samples[-1])])
    omega = np.concatenate([omega, np.zeros(rest)])
    n = 10 * len(samples)
    t_us = (1000 + 1000 * np.arange(n)).astype(np.uint32)
    fresh = (np.arange(n) % 10 == 0).astype(np.uint8)
    return Stream(t_us, np.repeat(samples, 10).astype(np.float64),
                  np.repeat(omega, 10).astype(np.float64), fresh)


def over_the_top(step_rad: float = 0.04, start: float = 0.0) -> Stream:
    """A swing that keeps going: theta ramps from ``start`` through +pi
    (delivered wrapped, so from -pi on the far side) back to the bottom,
    then rests there. ``step_rad`` per 10 ms sample (0.04: 4 rad/s)."""
    raw = start + np.arange(int((TWO_PI - start) / step_rad) + 1) * step_rad
    return _held(_wrap(raw), np.full(len(raw), step_rad * 100.0))


def one_wrap_jump() -> Stream:
    """A slow swing on the positive side whose theta jumps by exactly 2 pi
    (one wrap) for a while: 0.3 and 0.3 - 2 pi are the same angle, and the
    sign change is not a crossing."""
    k = np.arange(400)
    theta = 0.3 + 0.25 * np.sin(2.0 * math.pi * k / 150.0)
    theta[(k >= 200) & (k < 250)] -= TWO_PI
    return _held(theta, np.full(len(k), 0.5))


def _outputs(impl: str, params: Params, stream: Stream) -> dict[str, np.ndarray]:
    if impl == "qemu":
        require_harness()
    return run(impl, params, stream)


def _first(mask: np.ndarray) -> int:
    idx = np.flatnonzero(mask)
    assert len(idx), "never"
    return int(idx[0])


def test_default_theta_max_is_well_below_pi() -> None:
    # Past theta_max the fault must trip before the wrap can be reached: with
    # |omega| <= omega_max and one fresh IMU sample per 10 ms, theta moves at
    # most omega_max * 0.01 rad between samples.
    p = Params()
    assert p.theta_max + p.omega_max * 0.01 < math.pi
    assert p.theta_max > 1.43  # the largest amplitude of the golden streams


@pytest.mark.parametrize("impl", IMPLS)
def test_ramp_through_pi_latches_a_range_fault_and_no_event(impl: str) -> None:
    stream = over_the_top()
    out = _outputs(impl, PARAMS, stream)
    fresh = stream.fresh.astype(bool)
    past = _first(fresh & (np.abs(stream.theta) > PARAMS.theta_max))
    fault = _first((out["errors"] & ErrorBit.SENSOR_RANGE) != 0)
    assert fault == past  # the first sample beyond theta_max trips it
    assert np.all(out["mode"][fault:] == Mode.FAULT)  # latched, also back at the bottom
    assert np.all(out["u_applied"][fault:] == 0.0) and np.all(out["u_cmd"][fault:] == 0.0)
    wrap = _first(fresh & (stream.theta < 0.0))
    assert np.all(out["event"][fault:] == 0), f"event at tick {fault + _first(out['event'][fault:] != 0)}"
    assert out["event"][wrap] == 0


@pytest.mark.parametrize("impl", IMPLS)
def test_wrap_is_never_an_event_even_at_the_largest_theta_max(impl: str) -> None:
    # theta_max just under issue 12's upper bound (3.0 rad): a coarse sample
    # pair 2.95 -> -2.98 rad stays inside it, and is still the top, not the bottom.
    params = Params(variant=Variant.V2MO_2ME_2AD, theta_max=2.99)
    stream = over_the_top(step_rad=0.35, start=0.15)  # 35 rad/s: samples 2.95, then -2.98
    out = _outputs(impl, params, stream)
    fresh = stream.fresh.astype(bool)
    assert not np.any(np.abs(stream.theta) > 2.99)  # never out of range: only the wrap tells
    wrap = _first(fresh & (stream.theta < 0.0))
    assert abs(stream.theta[wrap]) <= 2.99
    assert out["event"][wrap] == 0
    assert out["errors"][wrap] & ErrorBit.SENSOR_RANGE
    assert np.all(out["event"][wrap:] == 0) and np.all(out["u_applied"][wrap:] == 0.0)
    assert np.all(out["mode"][wrap:] == Mode.FAULT)


@pytest.mark.parametrize("impl", IMPLS)
def test_jump_of_exactly_one_wrap_is_a_fault_not_an_event(impl: str) -> None:
    stream = one_wrap_jump()
    out = _outputs(impl, PARAMS, stream)
    fresh = stream.fresh.astype(bool)
    jump = _first(fresh & (stream.theta < 0.0))
    assert np.all(out["event"] == 0)
    assert out["errors"][jump] & ErrorBit.SENSOR_RANGE
    assert np.all(out["mode"][jump:] == Mode.FAULT) and np.all(out["u_applied"][jump:] == 0.0)


@pytest.mark.parametrize("stream_of", [over_the_top, one_wrap_jump])
def test_three_implementations_agree_bit_for_bit(stream_of) -> None:
    stream = stream_of()
    python = _outputs("python", PARAMS, stream)
    assert first_column_mismatch(python, _outputs("native", PARAMS, stream)) is None
    assert first_column_mismatch(python, _outputs("qemu", PARAMS, stream)) is None
    COMPARED_TICKS["qemu/native/python: over the top"] += len(stream.t_us)


def test_firmware_loop_euler_through_180_degrees() -> None:
    # The whole loop: Euler angles from the (simulated) BNO055 going over the
    # top, mapped by map_imu, into the core; read back as the host does.
    fw = _native.Firmware({}, odrive=None)  # the IMU mapping only: no motor driver
    axis = fw.config()["theta_axis"]
    t_us, ticks, errors, modes = 1000, 0, [], []
    for k in range(int(TWO_PI / 0.004) + 500):
        euler = [0.0, 0.0, 0.0]
        euler[axis] = min(k * 0.004, TWO_PI)  # raw: past 180 degrees, as a heading axis gives
        imu = (*euler, 0.0, 0.0, 0.0) if ticks % 10 == 0 else None
        fw.tick(t_us, imu=imu)
        s = fw.output()
        errors.append(s["errors"])
        modes.append(s["mode"])
        t_us += 1000
        ticks += 1
    errors_a = np.array(errors)
    past = int(math.ceil(Params().theta_max / 0.004))
    fault = _first((errors_a & ErrorBit.SENSOR_RANGE) != 0)
    assert past <= fault <= past + 10  # the next 100 Hz sample after theta_max
    assert np.all(np.array(modes[fault:]) == Mode.FAULT)

"""Sensor plausibility (issue 25 item 7): a frozen or meaningless IMU reading
faults the core with zero torque, bit for bit in the native core and the
Python reference; a healthy one never does.

Expected values: the reference implementation, exact (both cores compared
byte for byte through tests/core_drive.py); the fault times from the checks'
definitions in plausibility.hpp (frozen_timeout after the last change; the
running mean square's first crossing of its limit).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from pathlib import Path
from typing import Any

import pytest

from legswing import _native
from legswing.host.analysis.replay import param_values
from legswing.host.run.read import read_run
from legswing.host.twin.backends import sih_block
from legswing.host.twin.twin import TwinError, TwinOptions, build_setup, format_result, run_twin
from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.params import (
    PARAM_IDS,
    Params,
    ParamStatus,
    set_param,
    validate,
)
from legswing.sim.synthetic import Stream
from tests.conftest import COMPARED_TICKS
from tests.core_drive import ROW, run_native, run_reference
from tests.plausibility_streams import ONSET, bno055, frozen, noisy, replaced, rest, swing

IMPLAUSIBLE = int(ErrorBit.SENSOR_IMPLAUSIBLE)


def _script(stream: Stream, start: bool = True) -> list[tuple[Any, ...]]:
    script: list[tuple[Any, ...]] = [("start",)] if start else []
    for t, th, om, fr in zip(stream.t_us.tolist(), stream.theta.tolist(),
                             stream.omega.tolist(), stream.fresh.tolist()):
        script.append(("tick", t, th, om, bool(fr), 0))
    return script


def _rows(params: Params, script: list[tuple[Any, ...]], label: str) -> list[tuple[Any, ...]]:
    """Both cores over the script, compared byte for byte; the tick rows unpacked."""
    ref = run_reference(params, script)
    nat = run_native(params, script)
    assert ref == nat
    COMPARED_TICKS[f"plausibility: {label}"] += sum(1 for s in script if s[0] == "tick")
    return [ROW.unpack(r) for r in ref if len(r) == ROW.size]


def _first_fault(rows: list[tuple[Any, ...]]) -> int | None:
    for i, r in enumerate(rows):
        if r[-1] & IMPLAUSIBLE:
            return i
    return None


SWING = swing()


@pytest.mark.parametrize("seed", range(5))
def test_a_healthy_bno055_never_trips(seed: int) -> None:
    """The twin's noise model, 100 Hz, quantised: no fault in 6 s of swinging."""
    rows = _rows(Params(), _script(bno055(SWING, seed)), "healthy")
    assert _first_fault(rows) is None and rows[-1][-1] == 0


def test_a_frozen_reading_faults_after_frozen_timeout_with_zero_torque() -> None:
    onset = ONSET  # the sample of this tick is repeated, marked fresh, from then on
    p = Params()
    rows = _rows(p, _script(frozen(SWING, onset)), "frozen")
    first = _first_fault(rows)
    # frozen_timeout = 0.1 s after the last changed sample (tick ONSET), the
    # first tick whose elapsed time exceeds it
    assert first == onset + round(p.frozen_timeout * 1000) + 1
    assert all(r[10] == 0.0 and r[-2] == 2 for r in rows[first:])  # u_applied 0, FAULT


def test_a_frozen_swing_is_also_inconsistent() -> None:
    """Frozen mid-swing, omega says the leg moves while theta stands still: the
    consistency check sees it too, even where the frozen check does not judge."""
    rows = _rows(Params(z0=0.0), _script(frozen(SWING)), "frozen z0 = 0")
    first = _first_fault(rows)
    assert first is not None and ONSET < first < ONSET + 300  # 0.13 s here


def test_a_leg_at_rest_is_not_judged_frozen_without_a_trial_or_without_a_target() -> None:
    still = rest()
    assert _first_fault(_rows(Params(), _script(still, start=False), "rest idle")) is None
    assert _first_fault(_rows(Params(z0=0.0), _script(still), "rest z0 = 0")) is None
    # frozen_timeout (0.1 s) after the trial's first tick: the first tick past it
    assert _first_fault(_rows(Params(), _script(still), "rest in a trial")) == 101


def test_a_start_restarts_the_frozen_timer() -> None:
    """A leg at rest before the trial (a noiseless reading) is not frozen at its start."""
    n = 500
    t = [1000 * i for i in range(n)]
    script: list[tuple[Any, ...]] = [("tick", t[i], 0.0, 0.0, i % 10 == 0, 0) for i in range(300)]
    script.append(("start",))
    script += [("tick", t[i], 0.0, 0.0, i % 10 == 0, 0) for i in range(300, n)]
    rows = _rows(Params(), script, "start rearm")
    first = _first_fault(rows)
    assert first == 300 + 100 + 1  # frozen_timeout after the start's first tick


def test_a_repeated_bno055_output_is_no_fault() -> None:
    """Clock skew can make the driver read one fused output twice: a run of 2."""
    noisy = bno055(SWING, 7)
    th, om = noisy.theta.copy(), noisy.omega.copy()
    for k in range(1000, 6000, 500):  # every 0.5 s the sample of tick k repeats at k + 10
        th[k + 10:k + 20] = th[k]
        om[k + 10:k + 20] = om[k]
    rows = _rows(Params(), _script(Stream(noisy.t_us, th, om, noisy.fresh)), "repeats")
    assert _first_fault(rows) is None


@pytest.mark.parametrize(("label", "theta_sd", "omega_sd", "within"), [
    ("10x noise", 0.05, 0.5, 300),  # m reaches the limit in ~6 samples
    ("theta noise at theta_arm / 2", 0.025, 0.05, 1000),  # in ~27 samples, 2.4x over it
])
def test_a_noisy_reading_faults(label: str, theta_sd: float, omega_sd: float, within: int) -> None:
    onset = ONSET
    rows = _rows(Params(), _script(noisy(SWING, 11, theta_sd, omega_sd, onset)), label)
    first = _first_fault(rows)
    assert first is not None and onset <= first < onset + within, first
    assert all(r[10] == 0.0 for r in rows[first:])


@pytest.mark.parametrize(("label", "omega_of"), [
    ("omega sign flipped", lambda om: -om),
    ("omega three times too large", lambda om: 3.0 * om),
    ("omega from a still axis", lambda om: 0.0 * om),
])
def test_an_inconsistent_reading_faults(label: str, omega_of: Any) -> None:
    onset = ONSET
    healthy = bno055(SWING, 5)
    stream = replaced(healthy, onset, omega=omega_of(healthy.omega))
    rows = _rows(Params(), _script(stream), label)
    first = _first_fault(rows)
    assert first is not None and onset <= first < onset + 500, first  # within 0.5 s


def test_the_consistency_limit_is_the_documented_running_mean_square() -> None:
    """Constant disagreement e per sample: m_k = e^2 (1 - (1 - c)^k) crosses the
    floor^2 at the k the formula gives (g = 0: omega 0, theta steps)."""
    p = Params()
    step = 0.05  # rad per 10 ms sample, omega 0: e = 0.05 rad each pair
    n = 600
    script: list[tuple[Any, ...]] = [("start",)]
    for i in range(n):
        fresh = i % 10 == 0
        script.append(("tick", 1000 * i, step * ((i // 10) % 2), 0.0, fresh, 0))
    rows = _rows(p, script, "mean square")
    c, floor = p.consist_gain, p.consist_rms_max
    k = math.ceil(math.log(1.0 - floor**2 / step**2) / math.log(1.0 - c))  # pairs
    # pair k is complete at the fresh sample k (tick 10 k)
    assert _first_fault(rows) == 10 * k


@pytest.mark.parametrize("name", ["alpha_theta", "alpha_omega", "lambda_a", "lambda_b", "lambda_c"])
@pytest.mark.parametrize("value", [5e-324, 2.2e-308, 1e-300, 1e-6, 9.99e-4])
def test_subnormal_and_tiny_gains_are_refused(name: str, value: float) -> None:
    """Issue 25 item 11: a subnormal alpha froze the filter, a subnormal
    lambda switched adaptation off; both now refused, in both cores."""
    want = ParamStatus.FILTER if name.startswith("alpha") else ParamStatus.LAMBDA
    p = Params()
    new, status = set_param(p, PARAM_IDS[name], value)
    assert status == want and new == p
    native_status, values = _native.set_param(param_values(p), PARAM_IDS[name], value)
    assert native_status == want and values == param_values(p)
    ok = dataclasses.replace(p, **{name: 1e-3})  # kAlphaMin, kLambdaMin themselves pass
    assert validate(ok) == ParamStatus.OK
    assert _native.validate(param_values(ok)) == ParamStatus.OK


def _onset_to_fault(run: Path, after_s: float) -> tuple[float, bool]:
    """(s from the IMU fault's onset to the implausible bit, torque 0 from then on)."""
    c = read_run(run).columns
    start = next(i for i, (o, st) in enumerate(zip(c["op"], c["op_status"])) if o == 1 and st == 0)
    onset_us = int(c["t_us"][start]) + round(after_s * 1e6)  # type: ignore[arg-type]
    bit = next(i for i in range(start, len(c["t_us"]))
               if c["errors"][i] is not None and int(c["errors"][i]) & IMPLAUSIBLE)  # type: ignore[arg-type]
    torque_off = all(u in (None, 0.0) for u in c["u_applied"][bit:])
    return (int(c["t_us"][bit]) - onset_us) * 1e-6, torque_off  # type: ignore[arg-type]


@pytest.mark.parametrize(("fault", "plant", "within_s", "target"), [
    # frozen: frozen_timeout after the last changed sample, which is at most
    # one 10 ms sample before the onset, plus the tick that sees it
    ("frozen", "paper", Params().frozen_timeout + 0.011, "native"),
    # noisy (10x the BNO055 model): 10-220 ms over 20 stream seeds
    # (docs/plausibility.md); this seed's run is deterministic
    ("noisy", "rig", 0.3, "native"),
    # the rig firmware beside upstream's ODrive reads the same SIH IMU model
    ("frozen", "rig", Params().frozen_timeout + 0.011, "odrive"),
])
def test_the_twin_with_a_sick_imu_faults_in_time_with_zero_torque(
        fault: str, plant: str, within_s: float, target: str, tmp_path: Path) -> None:
    """The firmware's own SIH IMU model, injected fault (``legswing twin --imu-fault``)."""
    opts = TwinOptions(plant=plant, swings=20, seed=1, imu_fault=fault, target=target)
    res = run_twin(opts, tmp_path)
    assert res.fault is not None and res.fault[0] & IMPLAUSIBLE
    assert res.verify_ok, res.verify_text
    seconds, torque_off = _onset_to_fault(res.run, opts.imu_fault_after)
    assert 0.0 <= seconds <= within_s and torque_off, seconds
    assert "fault: sensor_implausible at t = " in format_result(res)


def test_an_imu_fault_is_refused_where_it_cannot_be_injected() -> None:
    with pytest.raises(TwinError, match="choose from none, frozen, noisy"):
        build_setup(TwinOptions(imu_fault="stuck"))
    block = bytearray(sih_block(build_setup(TwinOptions(imu_fault="noisy"))))
    _native.SihFirmware(bytes(block))  # accepted as packed
    struct.pack_into("<I", block, 156, 3)  # the fault field: no such fault
    with pytest.raises(ValueError, match="not valid"):
        _native.SihFirmware(bytes(block))

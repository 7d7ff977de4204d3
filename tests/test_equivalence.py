"""The compiled core and the Python reference agree bit for bit.

Hypothesis drives both with random valid parameter sets, random swinging
streams with pathological values, timestamp glitches and random commands
(start, stop, e-stop, clear, set_param with valid and invalid values), and
compares every output of every tick as raw bytes. Expected values:
reference implementation, exact.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.params import PARAM_TABLE, Params, ParamStatus, validate
from legswing.sim.synthetic import PATHOLOGICAL, Stream, swinging_stream
from tests.conftest import COMPARED_TICKS
from tests.core_drive import ROW, run_native, run_reference

EXAMPLES = 30
TICKS_PER_EXAMPLE = 4000  # 30 x 4000 = 1.2e5 ticks per run, plus the replay tests


@st.composite
def valid_params(draw: st.DrawFn) -> Params:
    """A random parameter set that validate() accepts."""
    p = Params(
        variant=draw(st.integers(0, 2)),
        adaptive=draw(st.sampled_from([0, 1, 1, 1])),
        perf=draw(st.integers(0, 1)),
        formulation=draw(st.integers(0, 1)),
    )
    lam = st.floats(0.01, 1.99)
    pos = st.floats(0.05, 0.4)
    updates: dict[str, Any] = {
        "lambda_a": draw(lam), "lambda_b": draw(lam), "lambda_c": draw(lam),
        "eps": draw(st.floats(1e-3, 1.0)),
        "t_s": draw(st.floats(0.005, 0.4)),
        "z0": draw(st.floats(0.5, 8.0)),
        "u0": draw(st.floats(-0.5, 0.5)),
        "alpha_theta": draw(st.floats(0.05, 1.0)),
        "alpha_omega": draw(st.floats(0.05, 1.0)),
        "theta_arm": draw(st.floats(0.005, 0.2)),
        "stale_timeout": draw(st.floats(0.02, 0.1)),
        "m_hat": draw(st.floats(0.3, 3.0)),
    }
    limit = draw(st.floats(0.5, 200.0))
    one_way = draw(st.booleans())
    updates.update(torque_limit=limit, u_max=limit * draw(st.floats(0.1, 1.0)),
                   u_min=0.0 if one_way else -limit * draw(st.floats(0.1, 1.0)))
    for i, sign in ((1, 1.0), (2, 1.0), (3, -1.0)):
        a_lo = draw(st.floats(0.3, 1.0))
        a_hi = a_lo + draw(st.floats(0.0, 0.5))
        b_lo = draw(pos)
        b_hi = b_lo + draw(st.floats(0.0, 0.3))
        c_lo = -draw(st.floats(0.0, 3.0))
        c_hi = draw(st.floats(0.0, 3.0))
        updates[f"a{i}_lo"], updates[f"a{i}_hi"] = a_lo, a_hi
        updates[f"b{i}_lo"], updates[f"b{i}_hi"] = (b_lo, b_hi) if sign > 0 else (-b_hi, -b_lo)
        updates[f"c{i}_lo"], updates[f"c{i}_hi"] = c_lo, c_hi
        updates[f"a{i}"] = draw(st.floats(a_lo, a_hi))
        updates[f"b{i}"] = sign * draw(st.floats(b_lo, b_hi))
        updates[f"c{i}"] = draw(st.floats(c_lo, c_hi))
    # Issue 15: the law and the event filter, with their scales.
    updates.update(
        law=draw(st.integers(0, 1)), meas_filter=draw(st.integers(0, 1)),
        rls_forget=draw(st.floats(0.5, 1.0)), rls_p0=draw(st.floats(0.01, 100.0)),
        kf_r_sd=draw(st.floats(1e-3, 1.0)), kf_q_sd=draw(st.floats(0.0, 0.5)),
        kf_gate=draw(st.floats(0.5, 10.0)), rls_proj=draw(st.integers(0, 1)),
        rls_p0_shape=draw(st.integers(0, 1)),
        event_samples=draw(st.integers(2, 8)), event_curv=draw(st.floats(0.0, 50.0)),
    )
    # Issue 25: the plausibility checks' thresholds, inside their table ranges.
    updates.update(
        frozen_timeout=draw(st.floats(0.02, 1.0)), consist_gain=draw(st.floats(0.01, 1.0)),
        consist_rms_max=draw(st.floats(0.001, 0.2)), consist_ratio=draw(st.floats(0.0, 1.5)),
    )
    updates["rls_p_max"] = updates["rls_p0"] * draw(st.floats(1.0, 100.0))
    # Issue 21: the identification trial in place of the law, now and then.
    if draw(st.sampled_from([0, 0, 0, 1])):
        amp = draw(st.floats(0.1, 1.9))
        updates.update(
            ident=1, ident_torque=min(100.0, max(0.01, updates["u_max"] * draw(st.floats(0.1, 1.0)))),
            ident_pulse_s=draw(st.floats(0.01, 0.5)), ident_pulses=draw(st.integers(1, 32)),
            ident_omega=draw(st.floats(0.05, 5.0)), ident_amp=amp,
            ident_end_amp=amp * draw(st.floats(0.0, 0.9)), ident_max_s=draw(st.floats(1.0, 5.0)),
        )
    p = dataclasses.replace(p, **updates)
    assert validate(p) == ParamStatus.OK, validate(p)
    return p


@st.composite
def scripts(draw: st.DrawFn) -> list[tuple[Any, ...]]:
    """Ticks of a swinging stream, corrupted here and there, with commands."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    stream = swinging_stream(
        TICKS_PER_EXAMPLE,
        seed=seed,
        amplitude=float(rng.uniform(0.3, 2.5)),
        period_s=float(rng.uniform(0.3, 1.5)),
        noise=float(rng.choice([0.0, 0.002, 0.02])),
        imu_decimation=int(rng.integers(1, 12)),
        t0_us=int(rng.choice([0, 2**32 - 700_000])),  # exercise micros() wrap
    )
    p_bad = float(rng.choice([0.0, 0.0, 1e-4, 1e-3, 3e-3]))
    stream = _sick_sensor(stream, rng)
    script: list[tuple[Any, ...]] = [("start",)]
    for t, th, om, fr in zip(stream.t_us.tolist(), stream.theta.tolist(),
                             stream.omega.tolist(), stream.fresh.tolist()):
        if rng.random() < p_bad:
            th = float(rng.choice(PATHOLOGICAL))
        if rng.random() < p_bad:
            om = float(rng.choice(PATHOLOGICAL))
        if rng.random() < p_bad / 4:
            t = (t - int(rng.integers(-3000, 3000))) & 0xFFFFFFFF
        hw = int(rng.choice([0, 1 << 5, 1 << 6, 1 << 7])) if rng.random() < p_bad / 4 else 0
        if rng.random() < 2e-3:
            script += _random_commands(rng)
        script.append(("tick", t, th, om, bool(fr), hw))
    return script


def _sick_sensor(stream: Stream, rng: np.random.Generator) -> Stream:
    """Issue 25: half the streams get a sick IMU from a random tick on: frozen
    (the last sample repeated as fresh), noisy, omega sign-flipped or scaled."""
    kind = str(rng.choice(["healthy", "healthy", "frozen", "noisy", "flipped", "scaled"]))
    if kind == "healthy":
        return stream
    n = len(stream.t_us)
    onset = int(rng.integers(0, n))
    th, om = stream.theta.copy(), stream.omega.copy()
    if kind == "frozen":
        th[onset:], om[onset:] = th[onset], om[onset]
    elif kind == "noisy":
        th[onset:] += rng.normal(0.0, float(rng.uniform(0.005, 0.1)), n - onset)
        om[onset:] += rng.normal(0.0, float(rng.uniform(0.05, 1.0)), n - onset)
    else:
        om[onset:] *= -1.0 if kind == "flipped" else float(rng.uniform(0.0, 3.0))
    return Stream(stream.t_us, th, om, stream.fresh)


def _random_commands(rng: np.random.Generator) -> list[tuple[Any, ...]]:
    kind = str(rng.choice(["start", "stop", "estop", "set", "set", "clear", "clear", "clear"]))
    if kind == "set":
        pid = int(rng.integers(0, len(PARAM_TABLE) + 2))  # includes unknown ids
        value = float(rng.choice([*PATHOLOGICAL, -1.0, 0.5, 1.0, 2.0, 3.0, 0.1546, 255.0, 1.5]))
        return [("stop",), ("set", pid, value), ("start",)]
    if kind == "clear":  # recover from a latched fault, as an operator would
        return [("clear",), ("start",)]
    return [(kind,)]


@settings(max_examples=EXAMPLES, deadline=None, derandomize=False,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(params=valid_params(), script=scripts())
def test_native_and_reference_agree_on_random_scripts(params: Params, script: list) -> None:
    ref = run_reference(params, script)
    nat = run_native(params, script)
    assert len(ref) == len(nat)
    for i, (a, b) in enumerate(zip(ref, nat)):
        assert a == b, f"record {i} differs: python {a.hex()} native {b.hex()}"
    COMPARED_TICKS["random scripts (hypothesis)"] += sum(1 for s in script if s[0] == "tick")


def test_pathological_values_alone_agree() -> None:
    """Every pathological value in every input slot, from every mode."""
    script: list[tuple[Any, ...]] = []
    t = 0
    for value in PATHOLOGICAL:
        for slot in range(2):
            script += [("clear",), ("start",)]
            for _ in range(3):
                t += 1000
                script.append(("tick", t, value if slot == 0 else 0.1,
                               value if slot == 1 else -0.2, True, 0))
    script.append(("tick", t, 0.0, 0.0, True, 0))  # repeated timestamp
    script.append(("tick", t - 5, 0.0, 0.0, True, 0))  # decreasing timestamp
    ref = run_reference(Params(), script)
    assert ref == run_native(Params(), script)
    # what the core must do with them (core.cpp step 1): a non-finite sample
    # latches SENSOR_NON_FINITE with zero torque; time going back latches
    # TIME_NON_MONOTONIC.
    ticks = [ROW.unpack(r) for r in ref if len(r) == ROW.size]
    fed = [s for s in script if s[0] == "tick"]
    assert len(ticks) == len(fed)
    for step, row in zip(fed, ticks, strict=True):
        if not (math.isfinite(step[2]) and math.isfinite(step[3])):
            assert row[-1] & ErrorBit.SENSOR_NON_FINITE and row[10] == 0.0, step
    assert ticks[-1][-1] & ErrorBit.TIME_NON_MONOTONIC
    COMPARED_TICKS["pathological values"] += sum(1 for s in script if s[0] == "tick")

"""The core cross-compiled for the Cortex-M7 and run under QEMU agrees with the
native build and the Python reference in every output bit.

Expected values: the Python reference implementation, exact (and the native
build, exact). Each case also checks that its stream exercised what it is
meant to, so that agreement is not agreement on nothing.
"""

from __future__ import annotations

import filecmp
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from legswing.host.analysis.replay import replay_file, run, write_stream
from legswing.host.target import qemu as qemu_impl
from legswing.host.target.build import LEGACY_PLATFORM_FLAGS, TargetError
from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.params import Params, ParamStatus, validate
from legswing.sim.reference.replay import Outputs
from legswing.sim.synthetic import Stream, random_stream, swinging_stream
from tests import plausibility_streams as PS
from tests.conftest import COMPARED_TICKS, first_column_mismatch
from tests.test_qemu_build import FUSED, disassembly, require_harness


def qemu_outputs(params: Params, stream: Stream, extra: tuple[str, ...] = ()) -> Outputs:
    require_harness(extra)
    return qemu_impl.replay_qemu(params, stream.t_us, stream.theta, stream.omega, stream.fresh,
                                 extra_flags=extra)


def mismatching_ticks(a: Outputs, b: Outputs) -> int:
    """Ticks on which any output column differs in any bit."""
    n = len(a["t_us"])
    differs = np.zeros(n, dtype=bool)
    for name in a:
        width = a[name].dtype.itemsize
        differs |= a[name].view(f"u{width}") != b[name].view(f"u{width}")
    return int(differs.sum())


def assert_three_agree(params: Params, stream: Stream, label: str) -> Outputs:
    python = run("python", params, stream)
    native = run("native", params, stream)
    qemu = run("qemu", params, stream)
    assert first_column_mismatch(python, native) is None
    mismatch = first_column_mismatch(python, qemu)
    assert mismatch is None, f"qemu vs python: {mismatch}"
    COMPARED_TICKS[f"qemu/native/python: {label}"] += len(stream.t_us)
    return python


COMBOS = list(itertools.product((0, 1, 2), (0, 1), (0, 1)))  # variant, formulation, perf


@pytest.mark.parametrize(("variant", "formulation", "perf"), COMBOS)
def test_long_swing_three_way(variant: int, formulation: int, perf: int) -> None:
    seed = 1000 + 100 * variant + 10 * formulation + perf
    stream = swinging_stream(12_000, seed=seed, amplitude=1.1, period_s=0.8, noise=0.004)
    params = Params(
        variant=variant, formulation=formulation, perf=perf,
        z0=3.14 if perf else 4.9298,
        alpha_theta=0.7, alpha_omega=0.5,
        u_min=0.0 if variant == 0 else -100.0,  # the rig's one-way cable
    )
    out = assert_three_agree(params, stream, "long clean swings")
    assert np.count_nonzero(out["adapted"]) >= 10


# Streams and parameter sets aimed at branches the clean swings miss.
@dataclass(frozen=True)
class Case:
    name: str
    params: Params
    stream: Callable[[], Stream]
    exercised: Callable[[Outputs], bool]


IMPLAUSIBLE = int(ErrorBit.SENSOR_IMPLAUSIBLE)


def _implausible_from(o: Outputs, onset: int) -> bool:
    """Faulted implausible after ``onset`` (not before), with zero torque from then on."""
    hit = np.flatnonzero(o["errors"] & IMPLAUSIBLE)
    return bool(hit.size) and hit[0] >= onset and not np.any(o["u_applied"][hit[0]:] != 0.0)


def _glitchy(seed: int, p_bad: float, n: int = 8000) -> Callable[[], Stream]:
    return lambda: random_stream(n, seed=seed, p_bad=p_bad)


CASES = [
    *(Case(f"random seed {s} p_bad {p}", Params(variant=s % 3), _glitchy(s, p),
           lambda o: bool(np.any(o["errors"] != 0)))
      for s, p in itertools.product(range(6), (0.02, 0.002, 0.0002))),
    Case("saturating limits", Params(u_min=-2.0, u_max=2.0, torque_limit=3.0),
         lambda: swinging_stream(10_000, seed=7, amplitude=0.4, period_s=1.0),
         lambda o: bool(np.any(np.abs(o["u_applied"]) == 2.0))),
    Case("non-adaptive", Params(adaptive=0, variant=1),
         lambda: swinging_stream(10_000, seed=8, amplitude=1.5, period_s=1.3, noise=0.01),
         lambda o: bool(np.any(o["acted"] != 0)) and not np.any(o["adapted"] != 0)),
    Case("pulse longer than half a swing", Params(t_s=0.9, variant=2),
         lambda: swinging_stream(10_000, seed=9, amplitude=1.0, period_s=1.0),
         lambda o: bool(np.any(o["acted"] != 0))),
    Case("stale IMU", Params(stale_timeout=0.02),
         lambda: swinging_stream(5_000, seed=10, imu_decimation=25),
         lambda o: bool(np.any(o["errors"] & 4))),
    # theta noise 0.05 rad is implausible at the default floor (issue 25):
    # the floor at its maximum keeps this case about the filter and hysteresis
    Case("wide hysteresis, slow filter",
         Params(theta_arm=0.3, alpha_theta=0.05, alpha_omega=0.05, consist_rms_max=0.2),
         lambda: swinging_stream(10_000, seed=11, amplitude=0.5, period_s=2.5, noise=0.05),
         lambda o: bool(np.any(o["event"] != 0)) and bool(np.any(o["acted"] != 0))
         and not np.any(o["errors"])),
    Case("identification trial (ident = 1)",
         Params(ident=1, ident_torque=1.0, ident_pulse_s=0.2, ident_pulses=5, ident_omega=1.5,
                ident_amp=0.9, ident_end_amp=0.3, ident_max_s=10.0),
         lambda: swinging_stream(12_000, seed=21, amplitude=1.1, period_s=0.8, noise=0.004),
         lambda o: int(np.count_nonzero(o["acted"])) == 5 and o["mode"][-1] == 0
         and int(o["mode"][9_000]) == 1 and int(o["mode"][10_100]) == 0),
    Case("micros() wrap-around", Params(),
         lambda: swinging_stream(10_000, seed=12, t0_us=2**32 - 4_000_000),
         lambda o: bool(np.any(np.diff(o["t_us"].astype(np.int64)) < 0)) and o["errors"][-1] == 0),
    # Sensor plausibility (issue 25): sick IMUs fault, healthy ones never.
    Case("plausibility: frozen IMU", Params(), lambda: PS.frozen(PS.bno055(PS.swing(), 1)),
         lambda o: _implausible_from(o, PS.ONSET)),
    Case("plausibility: noisy IMU", Params(), lambda: PS.noisy(PS.swing(), 2, 0.05, 0.5),
         lambda o: _implausible_from(o, PS.ONSET)),
    Case("plausibility: omega sign flipped", Params(), lambda: PS.sign_flipped(PS.swing(), 3),
         lambda o: _implausible_from(o, PS.ONSET)),
    Case("plausibility: healthy BNO055, 2Mo", Params(variant=1),
         lambda: PS.bno055(PS.swing(seed=4, n=12_000), 4),
         lambda o: not np.any(o["errors"] & IMPLAUSIBLE) and bool(np.any(o["adapted"] != 0))),
    Case("plausibility: a leg at rest, no target (z0 = 0)", Params(z0=0.0), PS.rest,
         lambda o: not np.any(o["errors"] & IMPLAUSIBLE)),
    Case("plausibility: a leg at rest in a trial", Params(), PS.rest,
         lambda o: int(np.flatnonzero(o["errors"] & IMPLAUSIBLE)[0]) == 101),
]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_case_three_way(case: Case) -> None:
    out = assert_three_agree(case.params, case.stream(), "glitches and edge settings")
    assert case.exercised(out), f"{case.name}: the stream did not exercise its branch"


def _stream(t_us: list[int], theta: list[float], omega: list[float], fresh: list[int]) -> Stream:
    return Stream(np.array(t_us, dtype=np.uint32), np.array(theta, dtype=np.float64),
                  np.array(omega, dtype=np.float64), np.array(fresh, dtype=np.uint8))


def _column(values: list[float], n: int = 64) -> Stream:
    k = len(values)
    return _stream([1000 * i for i in range(n)], [values[i % k] for i in range(n)],
                   [values[(i + 1) % k] for i in range(n)], [1] * n)


NAN, INF = float("nan"), float("inf")
PATHOLOGICAL = {
    "empty": _stream([], [], [], []),
    "one tick": _stream([0], [0.0], [0.0], [1]),
    "nan": _column([NAN]),
    "+-inf": _column([INF, -INF]),
    "1e300": _column([1e300, -1e300]),
    "subnormal and signed zero": _column([5e-324, -0.0, 0.0, 1e-300, -5e-324]),
    "mixed": _column([0.1, NAN, -0.2, INF, 1e300, 5e-324, -0.0, 0.3]),
    "repeated timestamps": _stream([5] * 50, [0.1 * (-1) ** i for i in range(50)], [1.0] * 50, [1] * 50),
    "decreasing timestamps": _stream(list(range(50_000, 0, -1000)), [0.2] * 50, [-1.0] * 50, [1] * 50),
    "never fresh": _stream([1000 * i for i in range(200)], [0.0] * 200, [3.0] * 200, [0] * 200),
    "start at rest": _stream([1000 * i for i in range(300)], [0.0] * 300, [0.0] * 300, [1] * 300),
}


@pytest.mark.parametrize("name", list(PATHOLOGICAL))
def test_pathological_three_way(name: str) -> None:
    assert_three_agree(Params(), PATHOLOGICAL[name], "pathological inputs")


NEGATIVE_FLAGS = ("-ffp-contract=fast", *LEGACY_PLATFORM_FLAGS)


def test_comparison_fails_for_a_contracting_or_single_constant_build() -> None:
    # Negative control: the comparison catches a target build that differs
    # from the reference. -ffp-contract=fast fuses a*b+c into vfma (one
    # rounding instead of two); -fsingle-precision-constant (old
    # platform-teensy) rounds the core's double constants to float. A fused
    # result differs from the unfused one only in some last bits, so the
    # control runs nine streams and needs a difference in at least one.
    totals = dict.fromkeys(NEGATIVE_FLAGS, 0)
    streams_differing = dict.fromkeys(NEGATIVE_FLAGS, 0)
    for variant, seed in itertools.product((0, 1, 2), (0, 1, 2)):
        params = Params(variant=variant)
        stream = swinging_stream(20_000, seed=seed, amplitude=1.1, period_s=0.8, noise=0.003)
        python = run("python", params, stream)
        assert mismatching_ticks(python, qemu_outputs(params, stream)) == 0
        COMPARED_TICKS["qemu/python: negative-control streams, normal build"] += len(stream.t_us)
        for flag in NEGATIVE_FLAGS:
            n = mismatching_ticks(python, qemu_outputs(params, stream, (flag,)))
            totals[flag] += n
            streams_differing[flag] += n > 0
    print(f"mismatching ticks of 180000: {totals}; streams differing of 9: {streams_differing}")
    for flag in NEGATIVE_FLAGS:
        assert totals[flag] > 0, f"{flag}: the comparison did not notice"
    assert FUSED.search(disassembly(require_harness(("-ffp-contract=fast",)).elf))


def test_csv_outputs_are_byte_identical(tmp_path: Path) -> None:
    # `legswing replay` for each implementation on a stream written for no
    # test in particular; filecmp with shallow=False is cmp.
    stream = random_stream(30_000, seed=20260515, p_bad=0.0003)
    src = tmp_path / "stream.csv"
    write_stream(src, stream)
    require_harness()
    outs = {impl: tmp_path / f"{impl}.csv" for impl in ("python", "native", "qemu")}
    for impl, path in outs.items():
        replay_file(src, path, impl)
    assert filecmp.cmp(outs["qemu"], outs["native"], shallow=False)
    assert filecmp.cmp(outs["qemu"], outs["python"], shallow=False)
    COMPARED_TICKS["qemu/native/python: CSV files (cmp)"] += len(stream.t_us)


def _selftest(command: int, timeout_s: float) -> qemu_impl.QemuRun:
    build = require_harness()
    payload = qemu_impl.encode_input(qemu_impl.param_values(Params()), np.zeros(0, np.uint32),
                                     np.zeros(0), np.zeros(0), np.zeros(0, np.uint8), command)
    return qemu_impl.run_harness(build, payload, timeout_s)


def test_fault_exits_with_an_error_instead_of_hanging() -> None:
    done = _selftest(qemu_impl.RUN_SELFTEST_FAULT, 20.0)
    assert done.returncode == 0x86  # 0x80 | UsageFault (exception 6), harness.hpp
    with pytest.raises(TargetError, match="UsageFault"):
        qemu_impl.decode_output(done, 0)


def test_hung_guest_is_stopped_by_the_timeout() -> None:
    with pytest.raises(TargetError, match="did not finish within"):
        _selftest(qemu_impl.RUN_SELFTEST_HANG, 1.5)


def test_malformed_input_file_is_rejected() -> None:
    build = require_harness()
    good = qemu_impl.encode_input(qemu_impl.param_values(Params()), np.zeros(3, np.uint32),
                                  np.zeros(3), np.zeros(3), np.ones(3, np.uint8))
    for payload in (b"XXXX" + good[4:], good[:-1]):  # wrong magic; truncated
        assert qemu_impl.run_harness(build, payload, 20.0).returncode == 3  # kExitBadInput


def test_invalid_parameter_set_is_rejected_like_native() -> None:
    require_harness()
    params = Params(lambda_a=2.5)
    assert validate(params) == ParamStatus.LAMBDA  # eq. 8 needs lambda in (0, 2)
    s = swinging_stream(10)
    with pytest.raises(ValueError, match=f"ParamStatus {int(ParamStatus.LAMBDA)}"):
        qemu_impl.replay_qemu(params, s.t_us, s.theta, s.omega, s.fresh)


def test_measured_stack_stays_inside_the_stack_region() -> None:
    build = require_harness()
    s = swinging_stream(3000, seed=3, amplitude=1.0, period_s=0.6)
    payload = qemu_impl.encode_input(qemu_impl.param_values(Params(variant=2)), s.t_us, s.theta,
                                     s.omega, s.fresh)
    _, used = qemu_impl.decode_output(qemu_impl.run_harness(build, payload, 60.0), 3000)
    assert 0 < used < 64 * 1024  # STACK_SIZE in firmware/qemu/mps2_an500.ld

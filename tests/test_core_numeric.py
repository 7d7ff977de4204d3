"""The core faults instead of computing with a non-finite value or a divisor near 0.

Two layers, both on the real code: the parameter table refuses a b interval
that comes near 0 (so no accepted set makes the deadbeat law divide by ~0),
and the law itself checks its divisors and results (the native law through
``event_sequence(checked=False)``, which skips validation, against the Python
reference bit for bit). The app's torque guard stays as a third.
"""

from __future__ import annotations

import dataclasses

import pytest

from legswing import _native
from legswing.sim.reference.params import (
    PARAM_IDS,
    Params,
    ParamStatus,
    param_values,
    set_param,
    validate,
)
from tests.conftest import bits
from tests.core_drive import reference_events


def _bits(rows: list[tuple]) -> list[tuple]:
    return [tuple(bits(x) if isinstance(x, float) else x for x in row) for row in rows]


@pytest.mark.parametrize(("name", "value"), [("b1_lo", 1e-4), ("b1_lo", 1e-310),
                                             ("b3_hi", -5e-324)])
def test_a_b_interval_near_zero_is_refused_by_both(name: str, value: float) -> None:
    p = Params()
    new, status = set_param(p, PARAM_IDS[name], value)
    assert status == ParamStatus.B_INCLUDES_ZERO and new == p
    assert _native.set_param(param_values(p), PARAM_IDS[name], value)[0] == status


def test_the_attacks_b_bounds_at_1e_310_do_not_validate() -> None:
    p = dataclasses.replace(Params(), b1_lo=1e-310, b1=1e-310, b1_hi=1e-310)
    assert validate(p) == ParamStatus.B_INCLUDES_ZERO
    assert _native.validate(param_values(p)) == ParamStatus.B_INCLUDES_ZERO


def test_law_faults_instead_of_dividing_by_a_subnormal_b() -> None:
    # the attack: b bounds at 1e-310 (today refused by validate; here forced in)
    p = dataclasses.replace(Params(), b1_lo=1e-310, b1=1e-310, b1_hi=1e-310)
    dirs, zs = [1, 1, 1, -1, 1], [4.0, 5.5, 4.9, 3.0, 6.0]
    native = _native.event_sequence(param_values(p), dirs, zs, checked=False)
    ref = reference_events(p, dirs, zs)
    assert _bits([tuple(r) for r in native]) == _bits(ref)
    for row in ref:
        if row[0] or row[-1]:  # every event that would act faults instead
            assert row[-1] and not row[0] and row[4] == 0.0 and row[5] == 0.0
    assert sum(row[-1] for row in ref) == 4  # the -1 event opens no 1Mo interval


def test_law_never_stores_a_non_finite_estimate() -> None:
    # a huge a and dz overflow the adaptive step: the estimates must stay as they were
    p = dataclasses.replace(Params(), a1_hi=1e300, a1=1e300, z0=0.0, lambda_a=1.9)
    dirs, zs = [1, 1, 1], [1e300, 1e300, 1e300]
    native = _native.event_sequence(param_values(p), dirs, zs, checked=False)
    ref = reference_events(p, dirs, zs)
    assert _bits([tuple(r) for r in native]) == _bits(ref)
    assert all(row[-1] for row in ref)
    for row in ref:
        assert all(x == x and abs(x) != float("inf") for x in row[6:15])


def test_valid_sets_never_reach_the_guard() -> None:
    # the paper's defaults through many events: no numeric fault, same bits
    p = Params()
    dirs = [1, -1] * 50
    zs = [4.9298 + 0.3 * ((i * 7919) % 13 - 6) / 6 for i in range(100)]
    native = _native.event_sequence(param_values(p), dirs, zs)
    ref = reference_events(p, dirs, zs)
    assert _bits([tuple(r) for r in native]) == _bits(ref)
    assert not any(row[-1] for row in ref)

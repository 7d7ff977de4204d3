"""The parameter table and validator agree between C++ and Python.

Expected values: the compiled table (firmware/lib/legswing_core params.hpp)
is authoritative; paper Sec. 4.1 for the defaults.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from legswing import _native
from legswing.host.analysis.replay import param_values
from legswing.sim.reference.params import (
    PARAM_IDS,
    PARAM_TABLE,
    Params,
    ParamStatus,
    set_param,
    validate,
)
from tests.conftest import bits


def test_tables_agree_in_names_kinds_units_default_and_bound_bits() -> None:
    native = _native.param_table()
    assert len(native) == len(PARAM_TABLE) == _native.PARAM_COUNT
    for (name, kind, default, unit, doc, lo, hi), info in zip(native, PARAM_TABLE):
        assert (name, kind, unit, doc) == (info.name, info.kind, info.unit, info.doc)
        assert bits(default) == bits(info.default), name
        assert (bits(lo), bits(hi)) == (bits(info.min), bits(info.max)), name
        assert lo <= default <= hi, name
    assert [float(v) for v in _native.default_params()] == param_values(Params())


def test_defaults_are_the_papers_simulation() -> None:
    p = Params()
    # paper Sec. 4.1: t_s = 0.1 s, eps = 0.1, lambda_a = 0.25, lambda_b = 0.75
    assert (p.t_s, p.eps, p.lambda_a, p.lambda_b) == (0.1, 0.1, 0.25, 0.75)
    # paper Sec. 4.1: a = 1, b1 = b2 = -b3 = 0.1546 and the published bounds
    assert (p.a1, p.b1, p.b2, p.b3) == (1.0, 0.1546, 0.1546, -0.1546)
    assert (p.a1_lo, p.b1_lo, p.a2_lo, p.b2_lo) == (0.8124, 0.1262, 0.9016, 0.1397)
    # E0 = 0.5 * m_hat * l_hat^2 * 3.14^2 with m_hat = l_hat = 1 (paper prints 4.928)
    assert math.isclose(p.z0, 0.5 * 3.14**2, rel_tol=1e-15)
    assert validate(p) == ParamStatus.OK


BAD_SETS = [
    ("lambda_a", 0.0, ParamStatus.LAMBDA),  # paper eq. 4: 0 < lambda < 2
    ("lambda_b", 2.0, ParamStatus.LAMBDA),
    ("lambda_c", -0.1, ParamStatus.LAMBDA),
    ("eps", 0.0, ParamStatus.EPS),  # paper eq. 3: eps > 0
    ("eps", -1.0, ParamStatus.EPS),
    ("c_scale", 0.0, ParamStatus.EPS),  # the offset regressor entry must be positive
    ("t_s", 0.0, ParamStatus.PULSE),
    ("a1_lo", 1.5, ParamStatus.UNORDERED),
    ("b2_hi", 0.1, ParamStatus.UNORDERED),
    ("b1_lo", -0.1, ParamStatus.B_INCLUDES_ZERO),
    ("b3_hi", 0.0, ParamStatus.B_INCLUDES_ZERO),
    ("a1_lo", math.nan, ParamStatus.NON_FINITE),
    ("b1_hi", math.inf, ParamStatus.NON_FINITE),
    ("z0", -math.inf, ParamStatus.NON_FINITE),
    ("a1", 1.2, ParamStatus.INIT_OUTSIDE),
    ("u_min", 200.0, ParamStatus.LIMITS),
    ("u_max", 150.0, ParamStatus.LIMITS),
    ("alpha_omega", 0.0, ParamStatus.FILTER),
    ("theta_arm", 0.0, ParamStatus.SAFETY),
    ("stale_timeout", -1.0, ParamStatus.SAFETY),
    ("m_hat", 0.0, ParamStatus.MODEL),
    ("variant", 3, ParamStatus.BAD_ENUM),
    ("variant", 1.5, ParamStatus.NOT_INTEGER),
    ("adaptive", math.nan, ParamStatus.NON_FINITE),
]


@pytest.mark.parametrize(("name", "value", "expected"), BAD_SETS)
def test_rejected_value_changes_nothing_in_both(name: str, value: float, expected: ParamStatus) -> None:
    p = Params()
    new, status = set_param(p, PARAM_IDS[name], value)
    assert status == expected
    assert new == p  # unchanged
    native_status, native_values = _native.set_param(param_values(p), PARAM_IDS[name], value)
    assert native_status == expected
    assert native_values == param_values(p)


def test_accepted_value_changes_only_that_parameter() -> None:
    p = Params()
    new, status = set_param(p, PARAM_IDS["lambda_a"], 0.5)
    assert status == ParamStatus.OK
    assert new == dataclasses.replace(p, lambda_a=0.5)
    native_status, values = _native.set_param(param_values(p), PARAM_IDS["lambda_a"], 0.5)
    assert native_status == ParamStatus.OK and values == param_values(new)


def test_unknown_id_is_rejected() -> None:
    assert set_param(Params(), len(PARAM_TABLE), 1.0)[1] == ParamStatus.UNKNOWN_ID
    assert _native.set_param(param_values(Params()), len(PARAM_TABLE), 1.0)[0] == ParamStatus.UNKNOWN_ID


def test_native_core_refuses_an_invalid_set_at_construction() -> None:
    values = param_values(dataclasses.replace(Params(), eps=-1.0))
    assert _native.validate(values) == ParamStatus.EPS
    with pytest.raises(ValueError, match="ParamStatus 5"):
        _native.Core(values)


def test_parameter_doc_table_is_current() -> None:
    import subprocess
    import sys
    from pathlib import Path

    tool = Path(__file__).resolve().parents[1] / "tools" / "gen_param_doc.py"
    r = subprocess.run([sys.executable, str(tool), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

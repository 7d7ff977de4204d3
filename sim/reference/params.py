"""Mirror of ``params.hpp``: the parameter set, its table and its validator.

The table (the ``Params`` fields in wire-id order, ``PARAM_TABLE``, the enum
parameters' codes) is generated from firmware/proto/params.toml into
``autogen/params_table.py``, like the C++ table; tests/test_params.py proves
names, kinds and default bits agree with the compiled one. Every real
parameter is a binary64 float, as in C++.
"""

from __future__ import annotations

import dataclasses
from typing import Any

# The codes and the table come from the schema (one source); re-exported here.
from legswing.sim.reference.autogen.codes import VARIANT_NAMES as VARIANT_NAMES
from legswing.sim.reference.autogen.codes import ParamStatus as ParamStatus
from legswing.sim.reference.autogen.codes import Variant as Variant
from legswing.sim.reference.autogen.params_table import PARAM_TABLE as PARAM_TABLE
from legswing.sim.reference.autogen.params_table import Formulation as Formulation
from legswing.sim.reference.autogen.params_table import Law as Law
from legswing.sim.reference.autogen.params_table import MeasFilter as MeasFilter
from legswing.sim.reference.autogen.params_table import ParamInfo as ParamInfo
from legswing.sim.reference.autogen.params_table import Params as Params
from legswing.sim.reference.autogen.params_table import Perf as Perf
from legswing.sim.reference.autogen.params_table import RlsP0Shape as RlsP0Shape
from legswing.sim.reference.autogen.params_table import RlsProj as RlsProj
from legswing.sim.reference.numeric import is_finite

# The b interval of every model keeps this far from 0 (params.hpp kBMinMagnitude).
B_MIN_MAGNITUDE = 1e-3
# The smallest filter gain and learning rate (params.hpp kAlphaMin, kLambdaMin):
# a subnormal alpha freezes the filter, a subnormal lambda stops adaptation.
ALPHA_MIN = 1e-3
LAMBDA_MIN = 1e-3
# host_timeout_s is 0 (off) or at least this (params.hpp kHostTimeoutMin).
HOST_TIMEOUT_MIN = 0.25


PARAM_IDS: dict[str, int] = {info.name: i for i, info in enumerate(PARAM_TABLE)}
# Parameters of integer kind (U8 in the C++ table): variant, adaptive, perf...
INTEGER_PARAMS: frozenset[str] = frozenset(info.name for info in PARAM_TABLE if info.kind == "U8")
# Parameters with named codes and their last code (params.cpp LEGSWING_PARAM_ENUMS).
ENUM_LAST: dict[str, int] = {info.name: int(info.max) for info in PARAM_TABLE if info.values}


def default_params() -> Params:
    return Params()


def _model_view(p: Params, i: int) -> tuple[float, ...]:
    if i == 0:
        return (p.a1, p.b1, p.c1, p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi, p.c1_lo, p.c1_hi)
    if i == 1:
        return (p.a2, p.b2, p.c2, p.a2_lo, p.a2_hi, p.b2_lo, p.b2_hi, p.c2_lo, p.c2_hi)
    return (p.a3, p.b3, p.c3, p.a3_lo, p.a3_hi, p.b3_lo, p.b3_hi, p.c3_lo, p.c3_hi)


def _inside(x: float, lo: float, hi: float) -> bool:
    return x >= lo and x <= hi


def _learning_rate_ok(lam: float) -> bool:
    return lam >= LAMBDA_MIN and lam < 2.0


def _filter_gain_ok(alpha: float) -> bool:
    return alpha >= ALPHA_MIN and alpha <= 1.0


def validate(p: Params) -> ParamStatus:
    """The first failing check, in the order of ``validate()`` in params.cpp."""
    if any(getattr(p, name) > last for name, last in ENUM_LAST.items()):
        return ParamStatus.BAD_ENUM
    if not all(is_finite(getattr(p, info.name)) for info in PARAM_TABLE if info.kind == "D"):
        return ParamStatus.NON_FINITE
    if not (
        _learning_rate_ok(p.lambda_a)
        and _learning_rate_ok(p.lambda_b)
        and _learning_rate_ok(p.lambda_c)
    ):
        return ParamStatus.LAMBDA
    if not (p.eps > 0.0) or not (p.c_scale > 0.0):
        return ParamStatus.EPS
    if not (p.rls_p_max >= p.rls_p0):
        return ParamStatus.RLS_TRACE
    if not (p.t_s > 0.0):
        return ParamStatus.PULSE
    for i in range(3):
        _, _, _, a_lo, a_hi, b_lo, b_hi, c_lo, c_hi = _model_view(p, i)
        if a_lo > a_hi or b_lo > b_hi or c_lo > c_hi:
            return ParamStatus.UNORDERED
    for i in range(3):
        b_lo, b_hi = _model_view(p, i)[5:7]
        if not (b_lo >= B_MIN_MAGNITUDE or b_hi <= -B_MIN_MAGNITUDE):
            return ParamStatus.B_INCLUDES_ZERO
    for i in range(3):
        a, b, c, a_lo, a_hi, b_lo, b_hi, c_lo, c_hi = _model_view(p, i)
        if not (_inside(a, a_lo, a_hi) and _inside(b, b_lo, b_hi) and _inside(c, c_lo, c_hi)):
            return ParamStatus.INIT_OUTSIDE
    if (
        p.u_min > p.u_max
        or not (p.torque_limit > 0.0)
        or p.u_max > p.torque_limit
        or p.u_min < -p.torque_limit
    ):
        return ParamStatus.LIMITS
    if p.ident != 0 and (p.ident_torque < p.u_min or p.ident_torque > p.u_max):
        return ParamStatus.LIMITS
    if not _filter_gain_ok(p.alpha_theta) or not _filter_gain_ok(p.alpha_omega):
        return ParamStatus.FILTER
    if (
        not (p.theta_arm > 0.0)
        or not (p.theta_max > p.theta_arm)
        or not (p.omega_max > 0.0)
        or not (p.stale_timeout > 0.0)
    ):
        return ParamStatus.SAFETY
    if not (p.host_timeout_s == 0.0 or p.host_timeout_s >= HOST_TIMEOUT_MIN):
        return ParamStatus.SAFETY
    if p.ident != 0 and not (p.ident_end_amp < p.ident_amp < p.theta_max):
        return ParamStatus.SAFETY
    if not (p.m_hat > 0.0) or not (p.l_hat > 0.0):
        return ParamStatus.MODEL
    if not all(info.min <= getattr(p, info.name) <= info.max for info in PARAM_TABLE):
        return ParamStatus.RANGE
    return ParamStatus.OK


def _code_name(name: str, code: int) -> str:
    names = {c: n for n, c in PARAM_TABLE[PARAM_IDS[name]].values}
    label = names.get(code, str(code))
    return label.replace("_", "-") if name == "variant" else label


def unread_params(p: Params) -> list[str]:
    """The parameters set away from their default that this set never reads, said why.

    A parameter of a feature that is off (``rls_*`` with law = gradient,
    ``kf_*`` with meas_filter = raw, ``event_curv`` with event_samples = 2:
    the table's ``when``) cannot change what the core does. The set is still
    valid (the core accepts it, as before); the host prints these as warnings.
    """
    defaults = Params()
    out: list[str] = []
    for info in PARAM_TABLE:
        value = getattr(p, info.name)
        if not info.when or value == getattr(defaults, info.name):
            continue
        for key, codes in info.when:
            now = getattr(p, key)
            if now not in codes:
                need = " or ".join(_code_name(key, c) for c in codes)
                out.append(f"{info.name} = {value!r} is not read: it needs {key} = {need} "
                           f"(now {_code_name(key, now)})")
                break
    return out


def get_param(p: Params, param_id: int) -> float:
    """Parameter ``param_id`` as a float; KeyError for an unknown id."""
    if not 0 <= param_id < len(PARAM_TABLE):
        raise KeyError(param_id)
    return float(getattr(p, PARAM_TABLE[param_id].name))


def set_param(p: Params, param_id: int, value: float) -> tuple[Params, ParamStatus]:
    """Mirror of ``set_param``: the new set if valid, else ``p`` unchanged."""
    if not 0 <= param_id < len(PARAM_TABLE):
        return p, ParamStatus.UNKNOWN_ID
    info = PARAM_TABLE[param_id]
    if info.kind == "U8":
        if not (value >= 0.0 and value <= 255.0) or float(int(value)) != value:
            return p, (ParamStatus.NOT_INTEGER if is_finite(value) else ParamStatus.NON_FINITE)
        update: dict[str, Any] = {info.name: int(value)}
    else:
        update = {info.name: float(value)}
    proposed = dataclasses.replace(p, **update)
    status = validate(proposed)
    return (proposed, status) if status == ParamStatus.OK else (p, status)


def params_from_mapping(values: dict[str, Any], base: Params | None = None) -> Params:
    """A Params from ``{name: value}``; ValueError names any unknown key or bad type."""
    base = base if base is not None else Params()
    unknown = sorted(set(values) - set(PARAM_IDS))
    if unknown:
        raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
    updates: dict[str, Any] = {}
    for name, value in values.items():
        kind = PARAM_TABLE[PARAM_IDS[name]].kind
        if kind == "U8":
            if isinstance(value, str) and name == "variant" and value in VARIANT_NAMES:
                value = VARIANT_NAMES[value]
            if isinstance(value, str) and name == "variant":
                raise ValueError(f"parameter variant must be one of {', '.join(VARIANT_NAMES)} "
                                 f"(or its code 0..2), got {value!r}")
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
                raise ValueError(f"parameter {name} must be an integer 0..255, got {value!r}")
            updates[name] = int(value)
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"parameter {name} must be a number, got {value!r}")
            updates[name] = float(value)
    return dataclasses.replace(base, **updates)


def params_to_mapping(p: Params) -> dict[str, float | int]:
    return {info.name: getattr(p, info.name) for info in PARAM_TABLE}


def param_values(p: Params) -> list[float]:
    """Parameters as doubles in table (wire id) order: how the C++ side takes a set."""
    return [float(getattr(p, info.name)) for info in PARAM_TABLE]


def param_mapping(values: list[float]) -> dict[str, float | int]:
    """Values in table (wire id) order as ``{name: value}``, integer kinds as int.

    Unlike :func:`params_from_values` it takes any values (a device's reply is
    shown as it came), so an integer kind that is not a whole number stays a float.
    """
    out: dict[str, float | int] = {}
    for info, v in zip(PARAM_TABLE, values):
        out[info.name] = int(v) if info.name in INTEGER_PARAMS and float(v).is_integer() else v
    return out


def params_from_values(values: list[float]) -> Params:
    """The inverse of :func:`param_values` (a firmware's ParamAll reply, say)."""
    if len(values) != len(PARAM_TABLE):
        raise ValueError(f"expected {len(PARAM_TABLE)} parameter values, got {len(values)}")
    fields: dict[str, Any] = {info.name: (int(v) if info.kind == "U8" else float(v))
                              for info, v in zip(PARAM_TABLE, values)}
    return Params(**fields)

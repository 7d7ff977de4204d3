"""Field checks on decoded device messages, before the recorder uses them.

The CRC proves a frame arrived as sent, not that the sender was sane: a
ParamAll may hold NaN for an integer parameter, a logged set_param an
infinite value, a command log an unknown parameter id. The recorder uses
those fields (the sidecar's parameter set, the variant, z0), so each message
is checked here first; a message that fails is counted and skipped, never
used. Telemetry's measured values (theta, omega, estimates) are recorded as
they are: a NaN there is the device's own report, and the core faults on it.
"""

from __future__ import annotations

import math

from legswing.host.wire import codec as P

_KINDS = [kind for _name, kind in P.PARAMS]
_OPS = {int(op) for op in P.Op}


def _param_value_ok(pid: int, value: float) -> bool:
    if not (0 <= pid < len(_KINDS)) or not math.isfinite(value):
        return False
    return _KINDS[pid] != "U8" or (value.is_integer() and 0 <= value <= 255)


def invalid_reason(msg: P.Message) -> str | None:
    """Why ``msg`` must not be used, or None if every field it feeds is sane."""
    if isinstance(msg, P.Telemetry):
        for c in msg.cmds:
            if c.tick >= P.TICKS_PER_FRAME or c.op not in _OPS:
                return "telemetry: a command entry with a bad tick or op"
            if c.op == P.Op.SET_PARAM and c.status == 0 and not _param_value_ok(c.param_id,
                                                                                c.value):
                return f"telemetry: accepted set_param #{c.param_id} = {c.value!r}"
        for d in msg.decisions:
            if d.tick >= P.TICKS_PER_FRAME:
                return "telemetry: a decision with a bad tick"
        return None
    if isinstance(msg, P.ParamAll):
        if len(msg.values) != len(_KINDS):
            return f"param_all: {len(msg.values)} values, expected {len(_KINDS)}"
        for pid, v in enumerate(msg.values):
            if not _param_value_ok(pid, v):
                return f"param_all: {P.param_name(pid)} = {v!r}"
        return None
    if isinstance(msg, P.ParamValue):
        if msg.status == 0 and not _param_value_ok(msg.id, msg.value):
            return f"param_value: {P.param_name(msg.id)} = {msg.value!r}"
    return None

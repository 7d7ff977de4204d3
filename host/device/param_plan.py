"""An order of ``set_param`` commands that reaches a target parameter set.

The firmware validates the whole set after every single change, so going
from the defaults to, say, the rig's bounds one value at a time can pass
through an invalid set (a new initial value outside the old bounds) and be
rejected. This finds an order in which every intermediate set is valid,
by simulating each step with the reference validator.
"""

from __future__ import annotations

import struct

from legswing.sim.reference.params import PARAM_IDS, PARAM_TABLE, Params, ParamStatus, set_param


class UnreachableParams(ValueError):
    """No order of single changes reaches the target through valid sets."""


def _bits(x: float | int) -> bytes:
    return struct.pack("<d", float(x))


def plan_changes(current: Params, target: Params) -> list[tuple[str, float]]:
    """(name, value) pairs to send, in an order the firmware accepts one by one."""
    remaining = [
        (info.name, float(getattr(target, info.name)))
        for info in PARAM_TABLE
        if _bits(getattr(current, info.name)) != _bits(getattr(target, info.name))
    ]
    plan: list[tuple[str, float]] = []
    p = current
    while remaining:  # each pass applies at least one change, or stops
        left = []
        for name, value in remaining:
            new, status = set_param(p, PARAM_IDS[name], value)
            if status == ParamStatus.OK:
                p = new
                plan.append((name, value))
            else:
                left.append((name, value))
        if len(left) == len(remaining):
            names = ", ".join(name for name, _ in left)
            raise UnreachableParams(f"cannot reach the parameter set one value at a time "
                                    f"through valid sets (stuck at: {names})")
        remaining = left
    return plan

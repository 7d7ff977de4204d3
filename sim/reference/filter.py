"""Mirror of ``filter.hpp``: exponential smoothing, updated on fresh samples.

    y[n] = y[n-1] + alpha * (x[n] - y[n-1]),   y[0] = x[0]
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ExpFilter:
    value: float = 0.0
    primed: bool = False


def filter_reset(f: ExpFilter) -> None:
    f.value = 0.0
    f.primed = False


def filter_update(f: ExpFilter, x: float, alpha: float) -> float:
    if not f.primed:
        f.value = x
        f.primed = True
    else:
        f.value = f.value + alpha * (x - f.value)
    return f.value

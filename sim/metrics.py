"""Per-period error and settling metrics of a closed-loop run."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from legswing.sim.reference.params import VARIANT_NAMES, Params

VARIANTS: tuple[str, ...] = tuple(VARIANT_NAMES)  # "1Mo-1Me-1Ad", "2Mo-2Me-1Ad", "2Mo-2Me-2Ad"


def variant_params(base: Params, variant: str, adaptive: bool) -> Params:
    """``base`` with the paper's variant name and adaptation on or off."""
    if variant not in VARIANT_NAMES:
        raise ValueError(f"unknown variant {variant!r}; choose from {', '.join(VARIANTS)}")
    return dataclasses.replace(base, variant=VARIANT_NAMES[variant], adaptive=int(adaptive))


def settle_period(error_pct: Sequence[float], threshold_pct: float) -> int | None:
    """First period k with |error| < threshold at k and at every later period.

    None if the last simulated period is not below the threshold.
    """
    k = len(error_pct)
    while k > 0 and abs(error_pct[k - 1]) < threshold_pct:
        k -= 1
    return k if k < len(error_pct) else None

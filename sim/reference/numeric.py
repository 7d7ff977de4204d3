"""Mirror of ``numeric.hpp``: finiteness and projection without libm."""

from __future__ import annotations


def is_finite(x: float) -> bool:
    """True for finite doubles; ``inf - inf`` and NaN compare unequal to 0."""
    return (x - x) == 0.0


def clamp(x: float, lo: float, hi: float) -> float:
    """Projection onto [lo, hi] (eqs. 10-11): the bound itself, not h + (bound - h)."""
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


def abs_value(x: float) -> float:
    return -x if x < 0.0 else x


def u32(x: int) -> int:
    """C++ ``static_cast<uint32_t>``: wrap modulo 2**32."""
    return x & 0xFFFFFFFF


def i32(x: int) -> int:
    """C++ ``static_cast<int32_t>`` of a uint32 (two's complement)."""
    x &= 0xFFFFFFFF
    return x - 0x100000000 if x >= 0x80000000 else x

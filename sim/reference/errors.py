"""Mirror of ``errors.hpp``: latched fault bits."""

from __future__ import annotations

from legswing.sim.reference.autogen.codes import ErrorBit

__all__ = ["HW_FAULT_MASK", "ErrorBit"]


HW_FAULT_MASK = int(ErrorBit.IMU_BUS | ErrorBit.MOTOR | ErrorBit.LINK)

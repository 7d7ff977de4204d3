"""Mirror of ``errors.hpp``: latched fault bits."""

from __future__ import annotations

from enum import IntFlag


class ErrorBit(IntFlag):
    SENSOR_NONFINITE = 1 << 0
    SENSOR_RANGE = 1 << 1
    SENSOR_STALE = 1 << 2
    TIME_NONMONOTONIC = 1 << 3
    ESTOP = 1 << 4
    IMU_BUS = 1 << 5
    MOTOR = 1 << 6
    LINK = 1 << 7


HW_FAULT_MASK = int(ErrorBit.IMU_BUS | ErrorBit.MOTOR | ErrorBit.LINK)

"""The twin's devices: what runs the firmware while the twin drives its clock.

Each backend ticks the firmware ``n`` times with host bytes arriving before
the first tick and returns the bytes it sent to the host:

- ``native``: the SIH firmware (firmware/lib/legswing_sih: the App with the
  C++ plant and IMU model) compiled into ``legswing._native``;
- ``qemu``: the same SIH firmware cross-compiled for the Cortex-M7 and run
  under QEMU (:mod:`legswing.host.twin.qemu_device`);
- ``odrive``: the rig firmware's App (``legswing._native.Firmware``) driving
  upstream ODrive fw-v0.5.6 built for the host
  (:mod:`legswing.host.twin.odrive_upstream`) over a UART at the baud rate,
  stepped against the SIH plant, drive and IMU model of the same setup block
  (``legswing._native.SihPlant``): the motor-driver path, which the SIH
  builds compile out. One simulator behind every target.

``native`` and ``qemu`` run the same code from the same setup block, so the
same options give the same bytes (docs/sih.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from legswing.host.target.build import TargetError
from legswing.host.target.odrive_build import OdriveBuildError
from legswing.host.twin.options import TARGETS, TwinError, TwinSetup
from legswing.host.twin.qemu_device import QemuSihError
from legswing.host.twin.sih_setup import new_boot_id, pack_setup

__all__ = ["TARGETS", "Backend", "BackendFactory", "NativeSih", "OdriveSim", "QemuSihBackend",
           "make_backend", "sih_block"]


# Bytes the device's host link holds (the Teensy's USB buffer; the SIH
# HostLink::kRxCap and bindings/firmware.cpp's SimHostLink::kRxCap).
DEVICE_RX_BYTES = 4096


class Backend(Protocol):
    """What the twin's driver needs of a device; a new target implements this and
    joins make_backend (or is passed to run_twin as a BackendFactory)."""

    batch: int  # ticks per run() while free-running
    rx_room: int  # host bytes the device's link takes when it is empty

    def run(self, rx: bytes, ticks: int) -> bytes:
        """``ticks`` 1 kHz ticks, ``rx`` arriving before the first; the bytes sent to the host."""
        ...

    def rx_waiting(self) -> int:
        """Host bytes the device has received and not yet consumed."""
        ...

    def release(self) -> None:
        """The trial has started: the plant swings from now on."""
        ...

    def close(self) -> None:
        """Free what the device holds (a QEMU process); called once, at the end."""
        ...


# Builds the device for a setup; run_twin's ``backend`` argument (tests, benches).
BackendFactory = Callable[[TwinSetup], Backend]


def make_backend(setup: TwinSetup, target: str) -> Backend:
    """The device of ``target`` (TARGETS) for ``setup``; TwinError if it cannot start."""
    if target == "native":
        return NativeSih(sih_block(setup), build_flags())
    if target == "qemu":
        try:
            return QemuSihBackend(sih_block(setup))
        except (TargetError, QemuSihError) as exc:
            raise TwinError(f"--target qemu: {exc}") from None
    if target == "odrive":
        try:
            return OdriveSim(setup, build_flags())
        except OdriveBuildError as exc:
            raise TwinError(f"--target odrive: {exc}") from None
    raise TwinError(f"unknown target {target!r}; choose from {', '.join(TARGETS)}")


def build_flags() -> str:
    """What the native devices report as their build flags."""
    from legswing.host.target.pio_config import resolve
    from legswing.host.target.source import source_root

    root = source_root()
    try:
        return "native twin: " + resolve(root / "platformio.ini", "legswing", "fp_flags")
    except Exception:  # an installed wheel has no platformio.ini
        return "native twin"


def sih_block(setup: TwinSetup) -> bytes:
    return pack_setup(setup.plant, setup.initial, setup.imu, setup.firmware_config,
                      setup.one_way, setup.imu_fault, setup.imu_fault_delay_ticks,
                      coulomb_smoothing=setup.coulomb_smoothing,
                      serial=setup.serial, boot_id=new_boot_id())


class NativeSih:
    """The SIH firmware in the binding."""

    def __init__(self, block: bytes, build_flags: str) -> None:
        from legswing import _native  # type: ignore[attr-defined]  # compiled extension

        self.fw = _native.SihFirmware(block, build_flags=build_flags)
        self.batch = 1
        self.rx_room = DEVICE_RX_BYTES

    def rx_waiting(self) -> int:
        return int(self.fw.rx_waiting())

    def run(self, rx: bytes, ticks: int) -> bytes:
        if ticks == 1:
            return bytes(self.fw.tick(rx))
        out = [self.fw.tick(rx)]
        out += [self.fw.tick(b"") for _ in range(ticks - 1)]
        return b"".join(out)

    def release(self) -> None:
        """The SIH board releases its pendulum itself when the trial starts."""

    def close(self) -> None:
        pass


class QemuSihBackend:
    """The SIH image under QEMU."""

    def __init__(self, block: bytes) -> None:
        from legswing.host.twin.qemu_device import QemuSih

        self.image = QemuSih(block)
        self.batch = 100  # one round trip through QEMU per batch
        self.rx_room = DEVICE_RX_BYTES

    def rx_waiting(self) -> int:
        return self.image.rx_waiting

    def run(self, rx: bytes, ticks: int) -> bytes:
        return self.image.run(rx, ticks)

    def release(self) -> None:
        """The image releases its pendulum itself when the trial starts."""

    def close(self) -> None:
        self.image.close()


class OdriveSim:
    """Rig firmware + upstream's ODrive + the SIH plant, drive and IMU model."""

    def __init__(self, setup: TwinSetup, build_flags: str) -> None:
        from legswing import _native  # type: ignore[attr-defined]  # compiled extension
        from legswing.host.twin.odrive_upstream import ODRIVE_LEAD_S, upstream_odrive

        # The ODrive has been powered for a while when the Teensy resets (its
        # watchdog has latched; the firmware clears it and asks for closed loop).
        self.odrive = upstream_odrive(setup.odrive_setup, setup.odrive_release)
        self.odrive.step(int(ODRIVE_LEAD_S * 1e6))
        self.fw = _native.Firmware(config=setup.firmware_config, firmware_version="legswing twin",
                                   build_flags=build_flags, serial=setup.serial,
                                   boot_id=new_boot_id(), odrive=self.odrive)
        self.odrive_error = setup.odrive_error
        # The SIH board's plant, drive (gear, motor sign, one-way cable, motor
        # limit) and IMU model from the same block; the firmware's gear and
        # sign are the block's (both start from rig_config + firmware_config).
        self.plant = _native.SihPlant(sih_block(setup))
        self.batch = 1
        self.rx_room = DEVICE_RX_BYTES

    def rx_waiting(self) -> int:
        return int(self.fw.rx_waiting())

    def _tick(self, rx: bytes) -> bytes:
        theta, omega, fresh = self.plant.read_imu()
        t_us = (1000 * (self.plant.tick + 1)) & 0xFFFFFFFF
        tx, motor_torque, _sent = self.fw.tick(t_us, imu=(theta, omega) if fresh else None, rx=rx,
                                               motor_error=self.odrive_error)
        self.plant.step(motor_torque)
        return bytes(tx)

    def run(self, rx: bytes, ticks: int) -> bytes:
        out = [self._tick(rx)]
        out += [self._tick(b"") for _ in range(ticks - 1)]
        return b"".join(out)

    def release(self) -> None:
        self.plant.release()

    def close(self) -> None:
        pass

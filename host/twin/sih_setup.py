"""The SIH setup block: what the SIH firmware simulates, as the 248 bytes it reads.

One packer for both targets: ``--target native`` hands the block to
``legswing._native.SihFirmware`` and ``--target qemu`` sends it to the image
over its clock UART; both decode it with the same C++
(firmware/lib/legswing_sih/src/legswing/sih/setup_block.hpp, whose field
order this format mirrors).
"""

from __future__ import annotations

import hashlib
import os
import struct

from legswing.sim.imu import ImuConfig
from legswing.sim.plant import TICK_S
from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PlantParameters

MAGIC = 0x5357534C  # "LSWS"
VERSION = 5
FORMAT = "<4I 6d 3d Q 4I 4d BbBbbBBx I I I I 32s 2I 5d"
SIZE = struct.calcsize(FORMAT)
EULER_AXES = ("pitch", "roll")  # setup_block.hpp: 0, 1
IMU_FAULTS = ("none", "frozen", "noisy")  # imu_model.hpp ImuFault: 0, 1, 2
SUBSTEPS = 10  # RK4 steps per tick, as sim/plant.py's TickPlant
MAX_DELAY_S = 100 * TICK_S  # tick_plant.hpp kMaxDelayTicks

# The firmware's rig_config() (firmware/lib/legswing_app/.../config.cpp): the
# SIH image starts from it and the twin's firmware_config overrides keys.
RIG_APP_CONFIG: dict[str, float] = {
    "theta_axis": 2, "theta_sign": 1, "theta_offset": 0.0, "omega_axis": 0, "omega_sign": 1,
    "gear_ratio": 7.0, "motor_sign": 1, "motor_min": 0.0, "motor_max": 1.0,
    "motor_refresh_us": 20000,
}


def twin_serial(link: str | None = None) -> str:
    """The twin's serial number: its ``--link`` path's, or its own at each start without one.

    The logger refuses a device with another serial after a reopen. A pty's
    number is reused by the next pty, and a logger left on ``/dev/pts/N``
    must not take the next twin that gets N for its own: without a link each
    start is another device (64 random bits). A link is a name the user
    chose, as a udev link is a board's: a restart of one's own twin on it is
    a reboot (a new boot id), another account's twin on it another device.
    """
    if link is None:
        tag = os.urandom(6).hex()
    else:
        tag = hashlib.sha256(os.path.abspath(link).encode()).hexdigest()[:12]
    return f"twin-uid{os.getuid()}-{tag}"  # <= 31 characters: the setup block holds 32


def new_boot_id() -> int:
    """64 random bits: the twin's boot id, new at every start (as the Teensy's TRNG draws one)."""
    return int.from_bytes(os.urandom(8), "little") or 1


def pack_setup(plant: PlantParameters, initial: tuple[float, float], imu: ImuConfig,
               firmware_config: dict[str, float], one_way: bool, imu_fault: str = "none",
               imu_fault_delay_ticks: int = 0, *,
               coulomb_smoothing: float = DEFAULT_COULOMB_SMOOTHING,
               motor_limit: float | None = None, serial: str = "", boot_id: int = 0) -> bytes:
    """The block for this plant (torque in N*m at the joint), initial state, IMU model and
    firmware configuration.

    ``motor_limit`` is the most torque the simulated motor delivers (N*m at the
    motor); None: the firmware's own motor range, so the motor never clips
    what the firmware commands. ``imu_fault`` (IMU_FAULTS) starts
    ``imu_fault_delay_ticks`` after the plant's release;
    ``serial`` and ``boot_id`` are what the firmware's Identity reply says it
    is ("" and 0: unknown).
    """
    raw_serial = serial.encode("ascii")
    if len(raw_serial) > 32 or not 0 <= boot_id < 1 << 64:
        raise ValueError("serial is at most 32 ASCII characters, boot_id 64 bits")
    unknown = set(firmware_config) - set(RIG_APP_CONFIG)
    if unknown:
        raise ValueError(f"unknown firmware config keys: {', '.join(sorted(unknown))}")
    app = {**RIG_APP_CONFIG, **firmware_config}
    if imu.gravity_tau_s != 0.0:
        raise ValueError("the SIH IMU model has no gravity-reference model (gravity_tau_s must be 0)")
    if imu.euler_axis not in EULER_AXES:
        raise ValueError(f"euler_axis must be one of {', '.join(EULER_AXES)}")
    if imu_fault not in IMU_FAULTS:
        raise ValueError(f"imu fault must be one of {', '.join(IMU_FAULTS)}")
    if not 0 <= imu_fault_delay_ticks <= 0xFFFFFFFF:
        raise ValueError("the imu fault delay must be 0 .. 2^32 - 1 ticks")
    if not 0.0 <= plant.torque_delay <= MAX_DELAY_S:
        raise ValueError(f"the torque delay must be 0 .. {MAX_DELAY_S:g} s, got {plant.torque_delay:g}")
    if motor_limit is None:
        motor_limit = max(abs(app["motor_min"]), abs(app["motor_max"]))
    ratio = 1.0 / (imu.rate_hz * TICK_S)
    period = max(1, round(ratio))
    if abs(ratio - period) > 1e-9:
        raise ValueError("the IMU rate must divide the tick rate (e.g. 100 Hz at 1 kHz)")
    block = struct.pack(
        FORMAT, MAGIC, VERSION, SIZE, 0,
        plant.inertia, plant.gravity_moment, plant.viscous, plant.stiffness,
        initial[0], initial[1],
        imu.theta_noise_sd, imu.omega_noise_sd, imu.theta_bias, imu.seed & 0xFFFFFFFFFFFFFFFF,
        SUBSTEPS, period, imu.latency_ticks, int(one_way),
        app["theta_offset"], app["gear_ratio"], app["motor_min"], app["motor_max"],
        int(app["theta_axis"]), int(app["theta_sign"]), int(app["omega_axis"]),
        int(app["omega_sign"]), int(app["motor_sign"]), EULER_AXES.index(imu.euler_axis),
        int(imu.quantise), int(app["motor_refresh_us"]), IMU_FAULTS.index(imu_fault),
        imu_fault_delay_ticks, 0, raw_serial, boot_id >> 32, boot_id & 0xFFFFFFFF,
        plant.coulomb, coulomb_smoothing, plant.angle_offset, plant.torque_delay, motor_limit)
    assert len(block) == SIZE == 248
    return block

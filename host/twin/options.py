"""The twin's options, checked, and the simulated world they describe (TwinSetup).

The law and its tuning come from one place, legswing.sim.law_preset: the
options name a law (or ``auto``), the preset says what that means on the
plant.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from legswing.host.twin.sih_setup import IMU_FAULTS, MAX_DELAY_S, twin_serial
from legswing.sim.imu import ImuConfig
from legswing.sim.law_preset import AUTO, TWIN_EVENT_SAMPLES, resolve_auto, twin_preset
from legswing.sim.motor import MotorConfig
from legswing.sim.pendulum import Pendulum
from legswing.sim.plant import RigConfig
from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PlantFileError,
    PlantParameters,
    read_plant_json,
)
from legswing.sim.reference.params import VARIANT_NAMES, Params, params_from_mapping, validate
from legswing.sim.rig import rig_params

PLANTS = ("paper", "rig")  # the named plants; --plant also takes a plant.json (legswing fit)
SPEEDS = ("max", "realtime")
TARGETS = ("native", "qemu", "odrive")  # the device backends (backends.py)
PAPER_MASS = 1.889  # kg, true plant of paper Sec. 4.1
PAPER_DAMPING = 0.0889  # N*m*s/rad, paper Sec. 4.1
PAPER_START_ERROR = 0.30  # the paper's simulations start at +30 % energy error
PAPER_NOISE = 0.2  # IMU noise of the paper plant, relative to the rig's BNO055 model
SETTLE_PCT = (2.0, 5.0)  # the paper's 2 % (simulation) and a band wider than IMU noise
BOOT_TICKS = 300  # the firmware waits for the ODrive's closed loop before a Start
STOP_TAIL_TICKS = 100
HOST_QUIET_S = 0.3  # serve_host: no host frame for this long ends the lockstep
HANDSHAKE_TIMEOUT_S = 15.0  # the logger's handshake is over well within this
LOGGER_HANDSHAKE_S = 10.0  # what the logger waits for the replies (its default: 3 s)
REPLY_TIMEOUT_S = 5.0
MAX_SIM_S_PER_SWING = 10.0
# An injected IMU fault (--imu-fault) begins this long after the release:
# the trial has settled into its swing (docs/plausibility.md).
IMU_FAULT_AFTER_S = 5.0
# At --speed max a run writes ticks.csv and raw.bin as fast as the twin
# ticks: a bound on --swings, and a free-space check before the start.
MAX_SWINGS = 10_000  # about 4 GB on the paper plant (run_bytes)
RUN_BYTES_PER_TICK = 200  # ticks.csv + raw.bin per 1 kHz tick, rounded up (docs/lab/2026-12-21-twin-disk.md)

DEFAULT_LAW = AUTO  # legswing.sim.law_preset.resolve_auto
EVENT_SAMPLES = TWIN_EVENT_SAMPLES  # the paper plant's line fit at a crossing (benches read it)


def default_law(variant: str, plant: str = "paper") -> str:
    """The law family ``--law auto`` picks for ``variant``."""
    return resolve_auto(variant, plant).family.name


class TwinError(RuntimeError):
    """The twin could not run; the message says why."""


@dataclass(frozen=True)
class TwinOptions:
    variant: str = "1Mo-1Me-1Ad"
    plant: str = "paper"  # paper | rig | the path of a plant.json (the rig's drive with that pendulum)
    mass: float | None = None  # paper: pendulum mass m (kg); rig: added mass (kg)
    damping: float | None = None  # N*m*s/rad
    swings: int = 20
    speed: str = "max"
    seed: int = 0
    adaptive: bool = True
    noise: float | None = None  # IMU noise scale (1 = the rig's BNO055 model)
    params: dict[str, Any] = field(default_factory=dict)  # overrides, by name
    law: str = DEFAULT_LAW  # auto or a law family (legswing.sim.law_preset)
    target: str = "native"  # native | qemu | odrive (backends.py)
    imu_fault: str = "none"  # none | frozen | noisy: the SIH IMU's injected fault (imu_model.hpp), every target
    imu_fault_after: float = IMU_FAULT_AFTER_S  # s after the release the fault begins


@dataclass(frozen=True)
class TwinSetup:
    """Everything the twin simulates, built from the options."""

    description: str
    params: Params
    plant: PlantParameters  # the pendulum (sim/plant_model.py MODEL), torque in N*m at the joint
    initial: tuple[float, float]  # theta (rad), omega (rad/s) until the trial starts
    imu: ImuConfig
    firmware_config: dict[str, float]
    one_way: bool  # the cable can only pull
    odrive_error: int = 0  # motor error bits injected into upstream's ODrive (odrive target; for tests)
    # odrive target: changes to the ODrive's odrivetool set-up (odrive_upstream.RIG_SETUP's keys)
    # and the release whose replies it gives ("0.5.6", or "0.5.3"/"0.5.2" emulated); for tests
    odrive_setup: dict[str, Any] = field(default_factory=dict)
    odrive_release: str = "0.5.6"
    imu_fault: str = "none"  # sih_setup.IMU_FAULTS
    imu_fault_delay_ticks: int = 0  # ticks after the release
    coulomb_smoothing: float = DEFAULT_COULOMB_SMOOTHING  # eps of tanh(theta'/eps) (rad/s)
    preset_plant: str = "paper"  # whose law presets and bounds (law_preset.TWIN_PRESETS)
    # the device's serial (sih_setup.twin_serial): a new one per setup unless serve() has a link
    serial: str = field(default_factory=twin_serial)

    @property
    def pendulum(self) -> Pendulum:
        """The viscous and spring part of the plant (all of it for paper and rig)."""
        return self.plant.pendulum()


@dataclass(frozen=True)
class _Plant:
    """What --plant names: the pendulum, where it starts, and whose drive and controller."""

    model: PlantParameters
    coulomb_smoothing: float
    initial: tuple[float, float]
    rig_drive: bool  # the rig firmware's config (7:1, one-way) and controller, else the paper's
    description: str


def build_setup(opts: TwinOptions) -> TwinSetup:
    if opts.variant not in VARIANT_NAMES:
        raise TwinError(f"unknown variant {opts.variant!r}; choose from {', '.join(VARIANT_NAMES)}")
    if opts.swings < 1:
        raise TwinError("--swings must be at least 1")
    if opts.swings > MAX_SWINGS:
        raise TwinError(f"--swings must be at most {MAX_SWINGS} (a run of {MAX_SWINGS} swings "
                        f"already writes about 4 GB); run several shorter trials instead")
    if opts.target not in TARGETS:
        raise TwinError(f"unknown target {opts.target!r}; choose from {', '.join(TARGETS)}")
    for name, value in (("--mass", opts.mass), ("--damping", opts.damping), ("--noise", opts.noise)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise TwinError(f"{name} must be a finite number >= 0, got {value}")
    if opts.imu_fault not in IMU_FAULTS:
        raise TwinError(f"unknown IMU fault {opts.imu_fault!r}; choose from {', '.join(IMU_FAULTS)}")
    if not (math.isfinite(opts.imu_fault_after) and 0.0 <= opts.imu_fault_after <= 3600.0):
        raise TwinError(f"--imu-fault-after must be 0 .. 3600 s, got {opts.imu_fault_after}")
    if opts.mass is not None and opts.mass == 0.0 and opts.plant == "paper":
        raise TwinError("--mass must be positive for the paper plant")
    noise = opts.noise if opts.noise is not None else (PAPER_NOISE if opts.plant == "paper" else 1.0)
    base_imu = ImuConfig()
    imu = dataclasses.replace(base_imu, seed=opts.seed,
                              theta_noise_sd=base_imu.theta_noise_sd * noise,
                              omega_noise_sd=base_imu.omega_noise_sd * noise)
    params = Params()
    plant = _resolve_plant(opts, params)
    if plant.rig_drive:
        params = rig_params(MotorConfig())
        firmware_config: dict[str, float] = {}  # the firmware's own rig_config(): 7:1, one-way cable
    else:
        firmware_config = {"gear_ratio": 1.0, "motor_min": -100.0, "motor_max": 100.0}
    preset_plant = "rig" if plant.rig_drive else "paper"
    try:
        preset = twin_preset(opts.law, opts.variant, preset_plant)
    except ValueError as exc:
        raise TwinError(str(exc)) from None
    params = preset.apply(params, omega_noise_sd=imu.omega_noise_sd)
    try:
        params = params_from_mapping(
            {"variant": VARIANT_NAMES[opts.variant], "adaptive": int(opts.adaptive), **opts.params},
            base=params)
    except ValueError as exc:
        raise TwinError(str(exc)) from None
    status = validate(params)
    if status != 0:
        raise TwinError(f"parameter set rejected: {status.name}")
    return TwinSetup(plant.description, params, plant.model, plant.initial, imu, firmware_config,
                     one_way=plant.rig_drive, imu_fault=opts.imu_fault,
                     imu_fault_delay_ticks=round(opts.imu_fault_after * 1000),
                     coulomb_smoothing=plant.coulomb_smoothing, preset_plant=preset_plant)


def _resolve_plant(opts: TwinOptions, params: Params) -> _Plant:
    if opts.plant == "paper":
        m = opts.mass if opts.mass is not None else PAPER_MASS
        c = opts.damping if opts.damping is not None else PAPER_DAMPING
        pendulum = Pendulum.point_mass(m, c, length=1.0)
        # z = 0.5 m_hat l_hat^2 omega^2 at the bottom: +30 % energy is sqrt(1.3) x speed.
        omega0 = math.sqrt(2.0 * params.z0 / (params.m_hat * params.l_hat * params.l_hat))
        return _Plant(PlantParameters.of_pendulum(pendulum), DEFAULT_COULOMB_SMOOTHING,
                      (0.0, omega0 * math.sqrt(1.0 + PAPER_START_ERROR)), False,
                      f"paper pendulum m={m:g} kg, c={c:g} N*m*s/rad, l=1 m, start +30 %")
    if opts.plant == "rig":
        rig = RigConfig()
        rig = dataclasses.replace(rig, added_mass=opts.mass if opts.mass is not None else rig.added_mass,
                                  damping=opts.damping if opts.damping is not None else rig.damping)
        return _Plant(PlantParameters.of_pendulum(rig.pendulum()), DEFAULT_COULOMB_SMOOTHING,
                      (0.0, 0.0), True,
                      f"bench rig: 0.6 m bar + {rig.added_mass:g} kg, "
                      f"damping {rig.damping:g} N*m*s/rad, start at rest")
    return _plant_file(opts)


def _plant_file(opts: TwinOptions) -> _Plant:
    """--plant PLANT.json: the rig's drive and controller with the fitted pendulum, at rest."""
    path = Path(opts.plant)
    where = f"--plant {opts.plant}"
    if not path.is_file():
        raise TwinError(f"unknown plant {opts.plant!r} (no such file): --plant takes "
                        f"{', '.join(PLANTS)} or the path of a plant.json (`legswing fit` writes one)")
    if opts.mass is not None or opts.damping is not None:
        raise TwinError(f"{where}: --mass and --damping change the paper and rig plants; "
                        "a plant.json gives its own numbers (edit a copy of it instead)")
    try:
        pf = read_plant_json(path)
        model = pf.parameters_or_error()
    except PlantFileError as exc:
        raise TwinError(f"{where}: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TwinError(f"{where}: cannot read it ({exc})") from None
    if pf.torque_unit != "N*m":
        raise TwinError(f"{where}: torque is in {pf.torque_unit!r}, not N*m: motion alone "
                        "cannot tell a torque gain from a common scale of I, G, c and tau_c, "
                        "so the twin's drive (N*m) cannot push this plant; fit a recording "
                        "with a calibrated torque")
    if model.coulomb < 0.0:
        raise TwinError(f"{where}: coulomb must be >= 0, got {model.coulomb:g}")
    if model.torque_delay > MAX_DELAY_S:
        raise TwinError(f"{where}: torque_delay {model.torque_delay:g} s is beyond the "
                        f"simulated drive's {MAX_DELAY_S:g} s")
    if not model.gravity_moment > 0.0:
        raise TwinError(f"{where}: gravity_moment must be > 0 (a pendulum that hangs), "
                        f"got {model.gravity_moment:g}")
    theta_rest = rest_angle(model)
    return _Plant(model, pf.coulomb_smoothing, (theta_rest, 0.0), True,
                  f"plant {path.name}: I={model.inertia:.4g}, G={model.gravity_moment:.4g}, "
                  f"c={model.viscous:.3g}, tau_c={model.coulomb:.3g}, "
                  f"theta0={model.angle_offset:.3g} rad, d={model.torque_delay * 1e3:.3g} ms, "
                  f"k={model.stiffness:.3g} (N*m units), the rig's drive, start at rest")


def rest_angle(model: PlantParameters) -> float:
    """Where the plant hangs at rest: G sin(theta - theta0) + k theta = 0 near theta0 (rad).

    Newton from theta0, at most 50 steps; the root is unique near theta0 while k > -G.
    """
    theta = model.angle_offset
    for _ in range(50):
        f = model.gravity_moment * math.sin(theta - model.angle_offset) + model.stiffness * theta
        df = model.gravity_moment * math.cos(theta - model.angle_offset) + model.stiffness
        if df <= 0.0:
            break
        step = f / df
        theta -= step
        if abs(step) < 1e-15:
            break
    return theta



def run_bytes(setup: TwinSetup, swings: int) -> int:
    """What a run of ``swings`` writes, about: its small-swing period times the bytes per tick."""
    p = setup.pendulum
    period = 2.0 * math.pi * math.sqrt(p.inertia / p.gravity_moment) if p.gravity_moment > 0 else \
        MAX_SIM_S_PER_SWING
    ticks = int(swings * period * 1000) + BOOT_TICKS + STOP_TAIL_TICKS
    return ticks * RUN_BYTES_PER_TICK


def check_free_space(out: Path, setup: TwinSetup, swings: int) -> None:
    """TwinError before anything starts if ``out``'s file system cannot hold the run."""
    need = run_bytes(setup, swings)
    try:
        free = shutil.disk_usage(out).free
    except OSError:
        return  # the logger reports what it cannot write
    if free < need:
        mb = 1024 * 1024
        raise TwinError(f"no space for the run in {out}: {swings} swings write about "
                        f"{need / mb:.0f} MB, {free / mb:.0f} MB free (No space left on device); "
                        "free some space, choose another --out or fewer --swings")

"""Motor and drive-train model: the torque the pendulum actually receives.

The core's ``u_applied`` is a joint torque (N*m at the pendulum). On the
bench (Sec. 4.2) an ODrive BLDC drives the pendulum through a 7:1 gear and a
Bowden cable that can only pull, so the motor is commanded u / gear, that
command is quantised and limited at the motor, and a cable cannot push.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MotorConfig:
    gear_ratio: float = 7.0  # joint torque / motor torque, paper Sec. 4.2
    motor_torque_limit: float = 0.3  # N*m at the motor shaft, assumed current limit
    torque_quantum: float = 0.0  # N*m at the motor; 0 = continuous command
    one_way: bool = True  # the cable pulls counter-clockwise only
    efficiency: float = 1.0  # gear and cable efficiency, 1 = lossless

    def joint_limit(self) -> float:
        """Largest joint torque the drive can deliver (N*m)."""
        return self.motor_torque_limit * self.gear_ratio * self.efficiency


def motor_command(config: MotorConfig, joint_torque: float) -> float:
    """Motor-shaft torque command for a joint torque (N*m), before limits."""
    return joint_torque / config.gear_ratio


def joint_torque(config: MotorConfig, u_joint_cmd: float) -> float:
    """Joint torque delivered for a commanded joint torque (N*m).

    Order: gear down to the motor, quantise, limit, one-way cable, gear up.
    """
    tau = motor_command(config, u_joint_cmd)
    if config.torque_quantum > 0.0:
        tau = round(tau / config.torque_quantum) * config.torque_quantum
    limit = config.motor_torque_limit
    tau = min(max(tau, -limit), limit)
    if config.one_way and tau < 0.0:
        tau = 0.0  # a cable cannot push
    return tau * config.gear_ratio * config.efficiency


class MotorModel:
    """Stateless wrapper for the reference tick loop: ``MotorModel(cfg).apply(u) -> joint N*m``.

    The rig's trials and the twin use the SIH drive (legswing_plant's tick plant) instead."""

    def __init__(self, config: MotorConfig | None = None) -> None:
        self.config = config if config is not None else MotorConfig()

    def apply(self, u_joint_cmd: float) -> float:
        return joint_torque(self.config, u_joint_cmd)


def ideal_motor() -> MotorModel:
    """Direct drive: no gear limits, two-way, no quantisation (the paper's simulation)."""
    return MotorModel(MotorConfig(gear_ratio=1.0, motor_torque_limit=1e9, one_way=False))

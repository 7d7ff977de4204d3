"""Tick-level closed loop in Python: the reference the golden traces are made with.

Not the rig's simulator: `legswing sim rig` and `sim laws` run the SIH
stack (legswing.host.twin.rig_sim: the firmware's App and core against
legswing_sih's plant, IMU and motor). This loop stays as the reference of
tests/golden (regenerate.py: the golden traces of the Python core), of
tests/test_sim_closed_loop.py (the tick loop against the event loop) and of
bench/bench_imu.py (the IMU's gravity-reference model, which the SIH IMU
does not have).

Each tick, in this order (what the Teensy loop does):
  1. the IMU model gives the sample the firmware reads now (held between
     100 Hz fused samples, noisy);
  2. the reference core (``legswing.sim.reference.core.core_step``, the Python mirror
     of core.cpp) filters, detects crossings, adapts and sets the pulse;
  3. the motor model turns the core's ``u_applied`` into the joint torque;
  4. the plant advances one tick under that torque (zero-order hold).
The trial is started with ``core_start`` before the first tick, as the host
does; a pendulum at rest at the bottom gets its first pulse from the core's
start rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from legswing.sim.imu import ImuModel
from legswing.sim.motor import MotorModel
from legswing.sim.plant import TickPlant
from legswing.sim.reference.core import CommandStatus, core_start, core_step, new_state
from legswing.sim.reference.params import Params

_SCALAR_FIELDS = (
    "t", "theta", "omega", "theta_meas", "omega_meas", "fresh", "theta_f", "omega_f",
    "event", "z", "acted", "adapted", "pred_error", "u_cmd", "u_applied", "torque",
    "mode", "errors",
)


@dataclass
class TickLog:
    """Per-tick arrays (one row per control tick) of a tick-level run."""

    params: Params
    columns: dict[str, list[float]] = field(
        default_factory=lambda: {name: [] for name in (*_SCALAR_FIELDS, "a", "b", "c")}
    )

    def array(self, name: str) -> np.ndarray:
        return np.asarray(self.columns[name], dtype=float)

    def event_rows(self) -> np.ndarray:
        """Indices of ticks where the controller set a pulse (start and crossings)."""
        return np.flatnonzero(self.array("acted") > 0)


def run_ticks(
    params: Params,
    plant: TickPlant,
    imu: ImuModel,
    motor: MotorModel,
    n_ticks: int,
) -> TickLog:
    """Run ``n_ticks`` control ticks from the plant's current state."""
    state = new_state(params)
    status = core_start(state, params)
    if status != CommandStatus.OK:
        raise ValueError(f"the core refused to start: {CommandStatus(status).name}")
    log = TickLog(params)
    col = log.columns
    tick_us = round(plant.dt * 1e6)
    for k in range(n_ticks):
        sample = imu.read(k, plant.theta, plant.omega)
        out = core_step(params, state, k * tick_us, sample.theta, sample.omega, sample.fresh)
        torque = motor.apply(out.u_applied)
        row = (
            plant.t, plant.theta, plant.omega, sample.theta, sample.omega, float(sample.fresh),
            out.theta_f, out.omega_f, out.event, out.z, out.acted, out.adapted, out.pred_error,
            out.u_cmd, out.u_applied, torque, out.mode, out.errors,
        )
        for name, value in zip(_SCALAR_FIELDS, row, strict=True):
            col[name].append(float(value))
        col["a"].append(out.a)  # type: ignore[arg-type]
        col["b"].append(out.b)  # type: ignore[arg-type]
        col["c"].append(out.c)  # type: ignore[arg-type]
        plant.step(torque)
    return log

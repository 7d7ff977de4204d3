"""The sweep's SIH engine: each plant of a block through the twin's own stack.

``sim sweep`` and ``sim laws`` run the event-level engines
(legswing.sim.sweep_engines) on the plants the paper's model covers. A plant
drawn from a fit with Coulomb friction, an angle offset or a torque delay
runs here instead: every (plant, start, seed, law) of the block is one
trial on ``legswing._native.SihFirmware`` (the firmware's App and core,
legswing_sih's plant, IMU and drive), driven as `sim rig` drives it
(:func:`legswing.host.twin.rig_sim.drive_sih`), and reported in the same
table (legswing.sim.sweep_grid.finish_table).

What each axis means on this stack:

- the plant is released at the sensor's zero with the speed of the start
  error, theta = 0 and omega = omega(z(0)) (as the event engines start it:
  at a rising crossing), and the Start is its release;
- the period's error is the core's own z at each rising crossing (the
  firmware measures it from the IMU's samples), period 0 the start's;
- the drive delivers what the parameters allow: gear 1, the motor's range
  [u_min, u_max], one-way if u_min >= 0;
- the noise is the SIH IMU's: ``noise_sd`` is its omega noise per 100 Hz
  sample (not per event, as the event engines add it), seeded by the
  sweep's seed; noise-free by default, so a sweep is reproducible.

A run that stops swinging (fewer rising crossings than periods in its tick
budget) is stopped, as in the event engines.
"""

from __future__ import annotations

import math

import numpy as np

from legswing.host.twin.rig_sim import drive_sih
from legswing.host.twin.sih_setup import pack_setup
from legswing.sim.event_loop import start_omega
from legswing.sim.imu import ImuConfig
from legswing.sim.linearize import energy_params
from legswing.sim.plant_model import PlantParameters
from legswing.sim.reference.params import Params
from legswing.sim.sweep_grid import SweepSpec, SweepTable, finish_table

ENGINE = "sih"
# Ticks a run may take per period: the small-swing period times this, plus
# SLACK_S. A swing of z0 on the paper's plant is 1.1 small-swing periods.
PERIOD_MARGIN = 1.6
SLACK_S = 2.0


def drive_for(params: Params) -> tuple[dict[str, float], bool]:
    """The SIH drive that delivers exactly the parameters' torque range (gear 1)."""
    return {"gear_ratio": 1.0, "motor_min": params.u_min, "motor_max": params.u_max}, params.u_min >= 0.0


def small_swing_period_s(p: PlantParameters) -> float:
    return 2.0 * math.pi * math.sqrt(p.inertia / max(p.gravity_moment + p.stiffness, 1e-12))


def run_ticks(p: PlantParameters, periods: int) -> int:
    """The tick budget of one run of ``periods`` periods."""
    return int(math.ceil(((periods + 1) * PERIOD_MARGIN * small_swing_period_s(p) + SLACK_S) * 1000.0))


def run_one(plant: PlantParameters, params: Params, start_error: float, periods: int,
            noise_sd: float, seed: int, eps: float) -> tuple[list[float], bool, float]:
    """One run: the error (%) at period 0..periods (fewer if it stopped), stopped, mean |U|."""
    config, one_way = drive_for(params)
    imu = ImuConfig(theta_noise_sd=0.0, omega_noise_sd=noise_sd, seed=seed)
    block = pack_setup(plant, (0.0, start_omega(params, start_error)), imu, config, one_way,
                       coulomb_smoothing=eps, motor_limit=max(abs(params.u_min), abs(params.u_max)))
    run = drive_sih(block, params, run_ticks(plant, periods), build_flags="sim sweep")
    decisions = [d for _, d in run.decisions]
    start = next((d for d in decisions if d.acted), None)
    rising = [d.z for d in decisions if d.event == 1]
    z = ([start.z] if start is not None else []) + rising
    z = z[: periods + 1]
    pulses = [abs(d.u_applied) for d in decisions if d.acted]
    error = [100.0 * (v - params.z0) / params.z0 for v in z]
    return error, len(z) < periods + 1, (sum(pulses) / len(pulses) if pulses else 0.0)


def run_block_sih(spec: SweepSpec) -> SweepTable:
    """One block of plants on the SIH stack (top-level: the process pool pickles it)."""
    width = spec.periods + 1
    n_runs = len(spec.plants) * spec.runs_per_plant
    error_pct = np.full((n_runs, width), math.nan)
    stopped = np.zeros(n_runs, dtype=bool)
    torque = np.zeros(n_runs)
    eps = spec.plants.coulomb_smoothing
    row = 0
    for m, plant in zip(spec.plants.m.tolist(), spec.plants.plant_parameters(spec.length)):
        base = energy_params(spec.params, spec.energy_mass, m)
        laws = [law.apply(base) for law in spec.laws]
        for start in spec.start_errors:
            for seed in spec.seeds:
                for p in laws:
                    err, stop, tau = run_one(plant, p, start, spec.periods, spec.noise_sd, seed, eps)
                    error_pct[row, : len(err)] = err
                    stopped[row] = stop
                    torque[row] = tau
                    row += 1
    return finish_table(spec, error_pct, stopped, mean_abs_torque=torque)

"""`legswing tune`'s check runs on the twin's own stack (the SIH firmware, plant, IMU and drive)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from legswing.host.plant.tune import CHECK_LAST, initial_state, tune
from legswing.host.twin.rig_sim import run_sih_loop
from legswing.sim.imu import ImuConfig
from legswing.sim.plant_events import z_of
from legswing.sim.plant_model import (
    PARAMETER_NAMES,
    PlantParameters,
    plant_document,
    write_plant_json,
)

# The rig with every term of the model (as tests/test_tune.py's RIG).
RIG = PlantParameters(inertia=0.18125, gravity_moment=3.4335, viscous=0.02, coulomb=0.01,
                      angle_offset=0.01, torque_delay=0.003, stiffness=0.0)


def _plant_json(tmp_path: Path) -> Path:
    values = {n: getattr(RIG, n) for n in PARAMETER_NAMES}
    sds = {n: (abs(v) * 0.005 if v else 1e-4) for n, v in values.items()}
    path = tmp_path / "plant.json"
    write_plant_json(path, plant_document(values, sds, 0.05, extra={"correlations": {}}))
    return path


def test_the_sih_loop_reports_the_plants_truth_on_each_decisions_tick() -> None:
    from legswing.sim.motor import MotorConfig
    from legswing.sim.rig import rig_params

    params = rig_params(MotorConfig())
    loop = run_sih_loop(params, RIG, (RIG.angle_offset, 0.0), ImuConfig(seed=3), 20_000, 0.05)
    assert not loop.faulted and len(loop.decisions) == len(loop.true_states)
    rising = [(d, s) for (_, d), s in zip(loop.decisions, loop.true_states) if d.event == 1]
    assert len(rising) >= 8
    for d, (theta, omega) in rising:
        # detected event_lag after the crossing the IMU saw, within a 100 Hz sample and its latency
        assert omega > 0.0 and omega * d.event_lag < theta < omega * (d.event_lag + 0.02)


def test_the_tune_check_is_the_twins_run(tmp_path: Path) -> None:
    """Each seed's line is what the SIH stack gives for that set, IMU seed and start."""
    result = tune(_plant_json(tmp_path), draws=4, check_swings=12)
    p = result.params
    for seed in range(len(result.check) - 1):
        imu = ImuConfig(seed=seed)
        loop = run_sih_loop(p, RIG, initial_state(p, RIG), imu, 60_000, 0.05)
        omegas = [s[1] for (_, d), s in zip(loop.decisions, loop.true_states) if d.event == 1][:12]
        errors = [100.0 * (float(z_of(p, 1, np.array(w))) - p.z0) / p.z0 for w in omegas]
        worst = max(abs(e) for e in errors[-CHECK_LAST:])
        line = result.check[1 + seed]
        assert re.search(rf"seed {seed}: 12 swings, last {CHECK_LAST} within {worst:.2f} %", line), line

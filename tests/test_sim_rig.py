"""The bench rig (Sec. 4.2-4.3): one-way cable, gearing, trials."""

from __future__ import annotations

import pytest

from legswing.sim.motor import MotorConfig, joint_torque
from legswing.sim.rig import RigSetup, rig_params, run_trial, summarize


def test_cable_only_pulls_and_the_gear_multiplies() -> None:
    cfg = MotorConfig(gear_ratio=7.0, motor_torque_limit=0.3, one_way=True)
    assert joint_torque(cfg, -1.0) == 0.0  # paper Sec. 4.2: one direction only
    assert joint_torque(cfg, 0.7) == pytest.approx(0.7)  # 0.1 N m at the motor, x 7
    assert joint_torque(cfg, 100.0) == pytest.approx(0.3 * 7.0)  # motor limit x gear
    two_way = MotorConfig(one_way=False)
    assert joint_torque(two_way, -1.0) == pytest.approx(-1.0)


def test_torque_quantisation_is_at_the_motor() -> None:
    cfg = MotorConfig(gear_ratio=7.0, torque_quantum=0.01, one_way=False)
    # 0.7 / 7 = 0.1 exactly representable steps; 0.72 / 7 = 0.1029 -> 0.10
    assert joint_torque(cfg, 0.72) == pytest.approx(0.70)
    assert joint_torque(cfg, 0.77) == pytest.approx(0.77)


def test_rig_params_are_the_papers_hardware_settings() -> None:
    p = rig_params(MotorConfig())
    # paper Sec. 4.3
    assert (p.a1, p.b1, p.lambda_a, p.lambda_b) == (0.7, 0.1546, 0.2, 0.8)
    assert (p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi) == (0.7, 1.0, 0.15, 0.3)
    assert p.z0 == 3.14 and p.perf == 1 and p.u_min == 0.0


def test_rig_trial_from_rest_never_pushes_and_keeps_bounds() -> None:
    setup = RigSetup(duration_s=12.0)
    trial = run_trial(setup, 0.5, seed=1, adaptive=True)
    assert trial.error_pct[0] == pytest.approx(-100.0, abs=5.0)  # start at rest: z ~ 0
    assert len(trial.error_pct) >= 6  # the start pulse got it swinging
    assert min(trial.torque) >= 0.0
    assert all(0.7 <= a <= 1.0 for a in trial.a) and all(0.15 <= b <= 0.3 for b in trial.b)
    again = run_trial(setup, 0.5, seed=1, adaptive=True)
    assert again == trial  # seeded noise: reproducible


def test_summary_has_mean_and_sd_per_case() -> None:
    setup = RigSetup(duration_s=6.0)
    trials = [run_trial(setup, 0.3, s, ad) for ad in (True, False) for s in (0, 1)]
    out = summarize(trials, tail=2)
    assert set(out) == {"0.3kg/adaptive", "0.3kg/fixed"}
    entry = out["0.3kg/fixed"]
    assert len(entry["error_pct_mean"]) == len(entry["error_pct_sd"]) > 2
    assert entry["b_final"] == [0.1546, 0.1546]  # fixed: b never adapts

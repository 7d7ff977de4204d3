"""Swing by swing: a recording cut at its turning points, measured against predicted.

A (half) swing runs from one turning point (theta' = 0) to the next. The
cut uses hysteresis: theta' must pass ``min_rate`` the other way before a new
swing starts, so noise around a turning point or a pendulum at rest does
not make swings. Energy is the model's own,
E = I theta'^2 / 2 + G (1 - cos(theta - theta0)) + k theta^2 / 2 (torque unit * rad),
so measured and predicted are compared in one scale.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from legswing.sim.plant_model import PlantParameters

MIN_SWING_RATE = 0.3  # rad/s: a swing's peak rate must pass this (and noise must not)


def turning_points(omega: np.ndarray, min_rate: float = MIN_SWING_RATE) -> list[int]:
    """Sample indices where theta' changed sign after passing ``min_rate`` (the last sign change)."""
    cuts: list[int] = []
    sign = 0  # the direction of the swing under way, once |theta'| passed min_rate
    last_zero = 0
    for i in range(1, len(omega)):
        if omega[i - 1] * omega[i] <= 0.0:
            last_zero = i
        if omega[i] > min_rate and sign <= 0:
            if sign < 0:
                cuts.append(last_zero)
            sign = 1
        elif omega[i] < -min_rate and sign >= 0:
            if sign > 0:
                cuts.append(last_zero)
            sign = -1
    return cuts


def energy(p: PlantParameters, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    return np.asarray(0.5 * p.inertia * omega**2 + p.gravity_moment * (1.0 - np.cos(theta - p.angle_offset))
                      + 0.5 * p.stiffness * theta**2)


def swing_table(p: PlantParameters, name: str, dt: float, theta: np.ndarray, omega: np.ndarray,
                pred_theta: np.ndarray, pred_omega: np.ndarray,
                min_rate: float = MIN_SWING_RATE) -> list[dict[str, Any]]:
    """Per swing with predictions: peak |theta'| and mean energy, measured and predicted, and RMS errors.

    Predictions are NaN where there is none (between the fit's steps, windows
    left out): each swing is compared on the samples that have one.
    """
    cuts = turning_points(omega, min_rate)
    rows: list[dict[str, Any]] = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        k = a + np.flatnonzero(np.isfinite(pred_theta[a:b]))
        if k.size < 3:
            continue
        e_meas = energy(p, theta[k], omega[k])
        e_pred = energy(p, pred_theta[k], pred_omega[k])
        rows.append({
            "recording": name,
            "t0_s": round(a * dt, 6),
            "t1_s": round(b * dt, 6),
            "peak_rate_measured_rad_s": float(np.max(np.abs(omega[k]))),
            "peak_rate_predicted_rad_s": float(np.max(np.abs(pred_omega[k]))),
            "energy_measured": float(np.mean(e_meas)),
            "energy_predicted": float(np.mean(e_pred)),
            "theta_rms_rad": float(np.sqrt(np.mean((pred_theta[k] - theta[k]) ** 2))),
            "omega_rms_rad_s": float(np.sqrt(np.mean((pred_omega[k] - omega[k]) ** 2))),
        })
    return rows

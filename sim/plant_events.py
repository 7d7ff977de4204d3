"""The paper's linearisation (Sec. 3.4.2, eq. 7) on a fitted plant, and its uncertainty.

:mod:`legswing.sim.linearize` linearises the event-to-event map F(z, U) of a
:class:`~legswing.sim.pendulum.Pendulum` (I, G, c, k). A fitted plant
(:data:`legswing.sim.plant_model.MODEL`) adds Coulomb friction, the sensor's
offset and a torque delay, so F is computed here with the fit's own
simulation (:func:`legswing.sim.plant_model.simulate_windows`, RK4 at 1 ms,
vectorised): start at a bottom crossing (theta = 0, the sensor's zero) with
the speed that gives z, the torque U for t_s from the crossing (reaching the
pendulum d later), coast to the event that closes the model's interval, z
there by linear interpolation at theta = 0. Every plant and every z, U of one
question is one call (one window each).

The nominal constants are those of the fitted values; the bounds are the
range over ``draws`` plants drawn from the fit's covariance (sd and
correlations of plant.json), each linearised at its own steady torque, as
:func:`legswing.sim.linearize.box_bounds` does over the paper's box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PARAMETER_NAMES,
    PlantFile,
    PlantParameters,
    delayed_torque,
    simulate_windows,
)
from legswing.sim.reference.params import Params, Perf

DT = 1e-3  # s: the fit's step
_START = {0: 1, 1: 1, 2: -1}  # direction of the event that opens each model (linearize.py)
_CROSSINGS = {0: 2, 1: 1, 2: 1}  # crossings until the event that closes it


def z_of(params: Params, direction: np.ndarray | int, omega: np.ndarray) -> np.ndarray:
    """The core's ``performance()`` over arrays: energy at theta = 0, or direction * omega."""
    if params.perf == Perf.OMEGA:
        return np.asarray(direction * omega, dtype=float)
    return 0.5 * params.m_hat * params.l_hat * params.l_hat * np.asarray(omega) ** 2


def omega_of(params: Params, direction: int, z: np.ndarray) -> np.ndarray:
    """The inverse of :func:`z_of`: the signed bottom speed (rad/s)."""
    if params.perf == Perf.OMEGA:
        return direction * np.asarray(z, dtype=float)
    k = 0.5 * params.m_hat * params.l_hat * params.l_hat
    return direction * np.sqrt(np.maximum(np.asarray(z, dtype=float), 0.0) / k)


def period_s(p: PlantParameters) -> float:
    """The small-swing period (s)."""
    return 2.0 * math.pi * math.sqrt(p.inertia / max(p.gravity_moment + p.stiffness, 1e-12))


def interval_map(plants: np.ndarray, params: Params, model: int, z: np.ndarray, u: np.ndarray,
                 eps: float = DEFAULT_COULOMB_SMOOTHING) -> np.ndarray:
    """F(z, U) of ``model`` (0..2) for W plants (rows of ``plants``, PARAMETER_NAMES order).

    ``z``, ``u``: shape (W,). NaN where the pendulum stopped before the event.
    """
    q = np.atleast_2d(np.asarray(plants, dtype=float))
    w = q.shape[0]
    direction = _START[model]
    longest = max(period_s(PlantParameters.from_array(row)) for row in q)
    n = int(math.ceil((1.5 if _CROSSINGS[model] == 2 else 1.0) * longest / DT)) + 10
    pulse = int(round(params.t_s / DT))
    torque = np.zeros((w, n))
    torque[:, :pulse] = np.asarray(u, dtype=float)[:, None]
    for i in range(w):  # the delay of each plant
        torque[i] = delayed_torque(torque[i], q[i, PARAMETER_NAMES.index("torque_delay")] / DT)
    omega0 = omega_of(params, direction, z)
    th, om = simulate_windows(q, np.zeros(w), omega0, torque, DT, eps)
    out = np.full(w, np.nan)
    for i in range(w):
        sign = np.sign(th[i, 1:])
        flips = np.flatnonzero(sign[1:] != sign[:-1]) + 1  # index j: between j and j + 1 of th[i, 1:]
        if flips.size < _CROSSINGS[model]:
            continue
        j = flips[_CROSSINGS[model] - 1]
        a, b = th[i, j], th[i, j + 1]  # th[i, 1:][j - 1], th[i, 1:][j]
        frac = a / (a - b)
        omega = om[i, j] + frac * (om[i, j + 1] - om[i, j])
        closing = direction if _CROSSINGS[model] % 2 == 0 else -direction
        out[i] = float(z_of(params, closing, np.array(omega)))
    return out


@dataclass(frozen=True)
class PlantLinear:
    """a, b of eq. (7) of one model, its steady torque and drift, for each plant."""

    model: int  # 0..2
    u0: np.ndarray  # steady torque per plant (N*m)
    a: np.ndarray
    b: np.ndarray
    drift: np.ndarray  # F(z0, U0 of the first plant) - z0: the affine offset's per-interval drift


def steady_torque(plants: np.ndarray, params: Params, model: int, u_max: float,
                  eps: float = DEFAULT_COULOMB_SMOOTHING, scan: int = 12,
                  iterations: int = 12) -> np.ndarray:
    """U0 with F(z0, U0) = z0 for every plant (N*m); NaN where none lies within |U| <= u_max.

    A scan of ``scan`` torques brackets the root (a stopped pendulum counts as too
    little energy), then Illinois false position (as linearize.find_root) closes
    each bracket; F is close to linear in U (Sec. 3.4.2), so a few steps suffice.
    """
    q = np.atleast_2d(np.asarray(plants, dtype=float))
    w = q.shape[0]
    sign = 1.0 if _START[model] > 0 else -1.0
    grid = sign * np.linspace(0.0, u_max, scan)
    z0 = np.full(w * scan, params.z0)
    f = interval_map(np.repeat(q, scan, axis=0), params, model, z0, np.tile(grid, w), eps)
    r = np.nan_to_num(f.reshape(w, scan) - params.z0, nan=-np.inf)
    lo, hi = np.full(w, np.nan), np.full(w, np.nan)
    r_lo, r_hi = np.full(w, np.nan), np.full(w, np.nan)
    for i in range(w):
        up = np.flatnonzero((r[i, :-1] < 0.0) & (r[i, 1:] >= 0.0))
        if up.size:
            j = int(up[0])
            lo[i], hi[i], r_lo[i], r_hi[i] = grid[j], grid[j + 1], r[i, j], r[i, j + 1]
    ok = np.isfinite(lo) & np.isfinite(r_lo)
    # a bracket whose low end stopped the pendulum: start false position from its middle
    stopped = np.isfinite(lo) & ~np.isfinite(r_lo)
    if np.any(stopped):
        mid = 0.5 * (lo + hi)
        r_mid = interval_map(q, params, model, np.full(w, params.z0), np.nan_to_num(mid), eps) \
            - params.z0
        use = stopped & np.isfinite(r_mid)
        hi = np.where(use & (r_mid >= 0.0), mid, hi)
        r_hi = np.where(use & (r_mid >= 0.0), r_mid, r_hi)
        lo = np.where(use & (r_mid < 0.0), mid, lo)
        r_lo = np.where(use & (r_mid < 0.0), r_mid, r_lo)
        ok = ok | (use & (r_mid >= 0.0))
    x = np.where(ok, hi, np.nan)
    if not np.any(ok):
        return x
    side = np.zeros(w)
    for _ in range(iterations):
        finite_lo = np.isfinite(r_lo)
        x = np.where(finite_lo, hi - r_hi * (hi - lo) / np.where(finite_lo, r_hi - r_lo, 1.0),
                     0.5 * (lo + hi))
        x = np.where(ok, x, 0.0)
        rx = interval_map(q, params, model, np.full(w, params.z0), x, eps) - params.z0
        rx = np.nan_to_num(rx, nan=-np.inf)
        high = rx >= 0.0
        hi, r_hi = np.where(high, x, hi), np.where(high, rx, r_hi)
        lo, r_lo = np.where(high, lo, x), np.where(high, r_lo, rx)
        r_lo = np.where(high & (side == 1), 0.5 * r_lo, r_lo)  # Illinois: halve the kept end
        r_hi = np.where(~high & (side == -1), 0.5 * r_hi, r_hi)
        side = np.where(high, 1, -1)
    return np.where(ok, x, np.nan)


def linearize(plants: np.ndarray, params: Params, model: int, u_max: float | None = None,
              eps: float = DEFAULT_COULOMB_SMOOTHING, rel_step_z: float = 1e-3,
              step_u: float = 1e-3) -> PlantLinear:
    """Central differences at (z0, U0) of every plant (eq. 7), as linearize.linearize_model.

    U0 is searched within ``u_max`` (default: twice the set's torque limit).
    """
    q = np.atleast_2d(np.asarray(plants, dtype=float))
    w = q.shape[0]
    u0 = steady_torque(q, params, model, 2.0 * params.torque_limit if u_max is None else u_max,
                       eps)
    z0 = params.z0
    hz = rel_step_z * z0
    u0_ok = np.nan_to_num(u0)
    zs = np.concatenate([np.full(w, z0 + hz), np.full(w, z0 - hz), np.full(w, z0), np.full(w, z0),
                         np.full(w, z0)])
    us = np.concatenate([u0_ok, u0_ok, u0_ok + step_u, u0_ok - step_u, np.full(w, u0_ok[0])])
    f = interval_map(np.tile(q, (5, 1)), params, model, zs, us, eps).reshape(5, w)
    a = (f[0] - f[1]) / (2.0 * hz)
    b = (f[2] - f[3]) / (2.0 * step_u)
    bad = ~np.isfinite(u0)
    return PlantLinear(model, u0, np.where(bad, np.nan, a), np.where(bad, np.nan, b), f[4] - z0)


def covariance(plant: PlantFile) -> tuple[np.ndarray, np.ndarray]:
    """The fitted values and their covariance (sd_i sd_j corr_ij; 0 where no sd), PARAMETER_NAMES order."""
    mean = plant.parameters_or_error().as_array()
    sd = np.array([plant.sds.get(n) or 0.0 for n in PARAMETER_NAMES])
    corr = np.eye(len(PARAMETER_NAMES))
    table = plant.extra.get("correlations")
    if isinstance(table, dict):
        for i, a in enumerate(PARAMETER_NAMES):
            row = table.get(a)
            if not isinstance(row, dict):
                continue
            for j, b in enumerate(PARAMETER_NAMES):
                value = row.get(b)
                if i != j and isinstance(value, (int, float)) and math.isfinite(value):
                    corr[i, j] = max(-1.0, min(1.0, float(value)))
    return mean, corr * np.outer(sd, sd)


def draw_plants(plant: PlantFile, draws: int, seed: int = 0, spread: float = 1.0) -> np.ndarray:
    """The fitted plant first, then ``draws`` plants from N(values, spread^2 covariance).

    A draw is kept physical: I and G > 0, d and the terms the fit found
    without effect (sd None) at their fitted value, friction >= 0.
    """
    mean, cov = covariance(plant)
    rng = np.random.default_rng(seed)
    # eigh, not cholesky: a correlation table rounded to 3 digits need not be positive definite
    vals, vecs = np.linalg.eigh(spread * spread * cov)
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    x = mean + rng.standard_normal((draws, len(mean))) @ root.T
    names = list(PARAMETER_NAMES)
    for n in ("inertia", "gravity_moment"):
        k = names.index(n)
        x[:, k] = np.maximum(x[:, k], 0.05 * mean[k])
    for n in ("viscous", "coulomb", "torque_delay"):
        k = names.index(n)
        x[:, k] = np.maximum(x[:, k], 0.0)
    return np.vstack([mean, x])

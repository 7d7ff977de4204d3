"""Per-swing series of a logged run: the numbers behind Fig. 7-8 (no matplotlib).

Swing numbering: the start kick is swing 0; the k-th rising bottom crossing
(event +1, the paper's instant i) is swing k; a falling crossing (event -1,
instant i + 0.5) after it is k + 0.5. The twin's summary uses these without
paying for matplotlib; host/analysis/plot.py draws them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from legswing.host.run.read import Run
from legswing.sim.reference.autogen.codes import VARIANT_LABELS

FloatArray = npt.NDArray[np.float64]


class PlotError(ValueError):
    """A run cannot be plotted; the message says which and why."""


@dataclass
class Swings:
    """Per-swing series of one run, rising and falling events apart."""

    label: str
    adaptive: bool
    error_up: FloatArray  # % at swing first_swing, first_swing + 1, ... (rising crossings)
    error_down: FloatArray  # % at the k-th falling crossing (2Mo variants)
    torque: FloatArray  # u_applied of the k-th pulse (index 0 = start kick)
    torque_x: FloatArray  # swing number of each pulse
    time_s: FloatArray  # device time of each estimate sample
    estimates: dict[str, FloatArray]  # a1, b1, ... over time_s
    initial: dict[str, float]
    first_swing: int = 1  # 0 when the trial's start event (the kick at the bottom) is logged


def _device_time_s(t_us: Sequence[int | float | None]) -> FloatArray:
    # t_us is micros() and wraps at 2^32 (71.6 min): unwrap before scaling.
    t = np.array([0 if v is None else int(v) for v in t_us], dtype=np.int64)
    if t.size == 0:
        return t.astype(np.float64)
    step = np.diff(t) & 0xFFFFFFFF
    return np.concatenate(([0], np.cumsum(step))).astype(np.float64) * 1e-6


def swings_of(run: Run) -> Swings:
    params = run.sidecar.get("params", {})
    try:
        z0 = float(params["z0"])
        variant = int(params.get("variant", 0))
        adaptive = bool(params.get("adaptive", 1))
    except (KeyError, TypeError, ValueError):
        raise PlotError(f"{run.path}: sidecar has no usable params (z0, variant)") from None
    if z0 == 0.0:
        raise PlotError(f"{run.path}: z0 is 0, the error in % is undefined")
    event = run.array("event")
    z = run.array("z")
    acted = run.array("acted")
    u = run.array("u_applied")
    up = (event == 1) & ~np.isnan(z)
    # A trial started at the bottom measures z at its start (a decision row
    # with a pulse but no crossing): that is the error of swing 0.
    start = np.flatnonzero((acted == 1) & (event == 0) & ~np.isnan(z))
    first_rise = np.flatnonzero(up)
    first_swing = 1
    if len(start) and (not len(first_rise) or start[0] < first_rise[0]):
        up[start[0]] = True
        first_swing = 0
    # 1Mo measures once per swing (instant i); its falling crossings are
    # detected but unused, so they are not its errors.
    down = (event == -1) & ~np.isnan(z) & (variant != 0)
    error = 100.0 * (z - z0) / z0
    pulses = np.flatnonzero(acted == 1)
    # swing number of each pulse: rising crossings so far, + 0.5 if falling
    rising_so_far = np.cumsum(event == 1)
    torque_x = rising_so_far[pulses] + np.where(event[pulses] == -1, 0.5, 0.0)
    t = _device_time_s(run.columns["t_us"])
    names = ["a1", "b1"] if variant == 0 else ["a2", "b2", "a3", "b3"]
    a_col = run.array(names[0])
    have = ~np.isnan(a_col)
    estimates = {n: run.array(n)[have] for n in names}
    initial = {n: float(params[n]) for n in names if n in params}
    label = f"{VARIANT_LABELS.get(variant, variant)}" + (
        "" if adaptive else " non-adaptive")
    return Swings(label, adaptive, error[up], error[down], u[pulses], torque_x.astype(float),
                  t[have], estimates, initial, first_swing)

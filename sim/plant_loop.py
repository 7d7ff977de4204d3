"""The firmware core against a fitted plant, tick by tick: a twin of any plant.json.

Each 1 kHz tick, as the Teensy loop and :mod:`legswing.sim.tick_loop` do it:

1. the sensor model (:class:`legswing.sim.imu.ImuModel`: 100 Hz sample and
   hold, Gaussian noise) gives the sample the firmware reads now;
2. the firmware core itself (``legswing._native.Core``, the C++ core.cpp)
   filters, detects crossings, adapts and sets the pulse;
3. the drive limits the joint torque (one-way cable: a cable cannot push);
4. the plant of :data:`legswing.sim.plant_model.MODEL` (Coulomb friction,
   offset, delay included) advances one tick: the one C++ plant's RK4 step
   (tick_plant.hpp ``model_rk4_step``, through
   ``legswing._native.plant_model_rk4_step``) under a torque held over the
   tick, delayed as tick_plant.hpp and
   :func:`legswing.sim.plant_model.delayed_torque` delay it, so the closed
   loop, the fit's open-loop replay and the twin are one model.

The decisions come back as ``(t_us, decision)`` with the ticks.csv decision
column names: the host numbers them as ``swings.csv`` does (its
``SwingTracker``), so a re-run and a recording join on the swing.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from legswing.sim.imu import ImuConfig, ImuModel
from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PlantParameters
from legswing.sim.reference.autogen.codes import Mode
from legswing.sim.reference.params import Params, param_values

TICK_S = 1e-3  # the firmware's control tick (s)
WARM_TICKS = 50  # the core sees the held pendulum this long before the Start (its filters settle)
# Core.step's output tuple (bindings/core.cpp output_tuple), by name.
ESTIMATES: tuple[str, ...] = tuple(f"{k}{m}" for m in (1, 2, 3) for k in "abc")
DECISION = ("event", "acted", "adapted", "z", "pred_error", "u_cmd", "u_applied", *ESTIMATES)
_OUT = ("t_us", "theta_f", "omega_f", "event", "event_lag", "z", "acted", "adapted",
        "pred_error", "u_cmd", "u_applied", *ESTIMATES, "mode", "errors")
_INDEX = {n: i for i, n in enumerate(_OUT)}


class PlantStepper:
    """The fitted plant, one tick at a time (the C++ plant's RK4 step, its delay and hold)."""

    def __init__(self, p: PlantParameters, theta: float, omega: float, dt: float = TICK_S,
                 eps: float = DEFAULT_COULOMB_SMOOTHING) -> None:
        if not p.inertia > 0.0:
            raise ValueError("the plant's inertia must be > 0")
        self.p, self.dt, self.eps = p, dt, eps
        self.theta, self.omega = theta, omega
        delay = p.torque_delay / dt  # d = (m + f) ticks
        self._m = int(math.floor(delay))
        self._f = delay - self._m
        self._past: deque[float] = deque([0.0] * (self._m + 2), maxlen=self._m + 2)

    def step(self, torque: float) -> None:
        """Advance one tick; ``torque`` is the joint torque commanded on this tick."""
        from legswing import _native  # type: ignore[attr-defined]  # compiled extension

        self._past.append(torque)  # [-1] this tick's, [-1 - m] m ticks ago
        u = (1.0 - self._f) * self._past[-1 - self._m] + self._f * self._past[-2 - self._m]
        p = self.p
        self.theta, self.omega = _native.plant_model_rk4_step(
            p.inertia, p.gravity_moment, p.viscous, p.coulomb, self.eps, p.angle_offset,
            p.stiffness, self.theta, self.omega, u, self.dt)


@dataclass(frozen=True)
class Drive:
    """What stands between the core's joint torque and the pendulum."""

    one_way: bool = False  # a cable: it pulls counter-clockwise only
    limit: float = math.inf  # joint torque the drive can deliver (N*m)

    def joint(self, u: float) -> float:
        u = min(max(u, -self.limit), self.limit)
        return max(u, 0.0) if self.one_way else u


@dataclass(frozen=True)
class LoopResult:
    """A closed-loop run: its decisions (tick time, ticks.csv names), and why it ended."""

    # t_us since the Start's tick, and the decision (ticks.csv names) with the plant's true
    # state on its tick (theta_true, omega_true): what the sensor's noise hid from the core
    decisions: list[tuple[int, dict[str, Any]]]
    ticks: int
    faulted: bool  # the core left RUNNING (a fault: zero torque)
    errors: int  # the core's error bits at the end
    t: list[float]  # tick times (s since the Start), every ``trace_every`` ticks
    theta: list[float]
    omega: list[float]


def run_closed_loop(params: Params, plant: PlantParameters, initial: tuple[float, float],
                    swings: int, imu: ImuConfig | None = None, drive: Drive | None = None,
                    eps: float = DEFAULT_COULOMB_SMOOTHING, max_s_per_swing: float = 10.0,
                    trace_every: int = 10) -> LoopResult:
    """The core with ``params`` swinging ``plant`` from ``initial`` (theta, omega) for
    ``swings`` rising crossings (or until it faults, or ``max_s_per_swing`` each)."""
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    core = _native.Core(param_values(params))
    sensor = ImuModel(imu if imu is not None else ImuConfig(theta_noise_sd=0.0, omega_noise_sd=0.0))
    drive = drive or Drive()
    stepper = PlantStepper(plant, *initial, eps=eps)
    tick = 0
    for _ in range(WARM_TICKS):  # held at its initial state, as the twin holds it before Start
        s = sensor.read(tick, stepper.theta, stepper.omega)
        core.step((tick * 1000) & 0xFFFFFFFF, s.theta, s.omega, s.fresh)
        tick += 1
    status = int(core.start())
    if status != 0:
        raise ValueError(f"the core refused to start (status {status})")
    decisions: list[tuple[int, dict[str, Any]]] = []
    t: list[float] = []
    th_trace: list[float] = []
    om_trace: list[float] = []
    limit = int(swings * max_s_per_swing / TICK_S)
    rising, out, start = 0, None, tick
    while rising < swings and tick - start < limit:
        s = sensor.read(tick, stepper.theta, stepper.omega)
        t_us = (tick * 1000) & 0xFFFFFFFF
        out = core.step(t_us, s.theta, s.omega, s.fresh)
        if out[_INDEX["event"]] or out[_INDEX["acted"]] or out[_INDEX["adapted"]]:
            decision = {n: out[_INDEX[n]] for n in DECISION}
            decision["theta_true"], decision["omega_true"] = stepper.theta, stepper.omega
            decisions.append(((tick - start) * 1000, decision))
            rising += int(out[_INDEX["event"]] == 1)
        if out[_INDEX["mode"]] != Mode.RUNNING:  # a fault: the torque is zero from now on
            break
        if (tick - start) % trace_every == 0:
            t.append((tick - start) * TICK_S)
            th_trace.append(stepper.theta)
            om_trace.append(stepper.omega)
        stepper.step(drive.joint(float(out[_INDEX["u_applied"]])))
        tick += 1
    faulted = out is not None and out[_INDEX["mode"]] != Mode.RUNNING
    errors = int(out[_INDEX["errors"]]) if out is not None else 0
    return LoopResult(decisions, tick - start, faulted, errors, t, th_trace, om_trace)

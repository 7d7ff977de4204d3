"""Run a block of a sweep: the native engine or the SciPy reference.

native: one call into ``legswing._native.run_event_batch``, which loops the
firmware's own ``on_event`` (adaptive.cpp) against the RK4 pendulum of
firmware/lib/legswing_plant with the GIL released.

scipy: legswing.sim.event_loop.run_event_loop (solve_ivp, DOP853, rtol 1e-10) with
the Python reference of the core, one run at a time; the reference the
native engine is checked against.

Both take the same plant (Plants.pendulums), parameters, start speed and
noise, and return the same table (legswing.sim.sweep_grid.finish_table).
"""

from __future__ import annotations

import math

import numpy as np

from legswing.sim.event_loop import EventTrace, run_event_loop, start_omega
from legswing.sim.linearize import energy_params, horizon_s
from legswing.sim.reference.params import Params, param_values
from legswing.sim.sweep_grid import SweepSpec, SweepTable, finish_table

ENGINES = ("native", "scipy")


def _run_params(spec: SweepSpec, m: float) -> list[Params]:
    """Per law, the parameters one plant runs with (energy mass applied)."""
    base = energy_params(spec.params, spec.energy_mass, m)
    return [law.apply(base) for law in spec.laws]


def run_block_scipy(spec: SweepSpec) -> SweepTable:
    noise = spec.noise()
    width = spec.periods + 1
    n_runs = len(spec.plants) * spec.runs_per_plant
    error_pct = np.full((n_runs, width), math.nan)
    stopped = np.zeros(n_runs, dtype=bool)
    torque = np.zeros(n_runs)
    row = 0
    for m, plant in zip(spec.plants.m.tolist(), spec.plants.pendulums(spec.length)):
        laws = _run_params(spec, m)
        for start in spec.start_errors:
            for k in range(len(spec.seeds)):
                for p in laws:
                    trace = run_event_loop(plant, p, spec.periods, start, noise=noise[k].tolist())
                    err = trace.error_pct()
                    error_pct[row, : len(err)] = err
                    stopped[row] = trace.stopped
                    torque[row] = _mean_abs_torque(trace)
                    row += 1
    return finish_table(spec, error_pct, stopped, mean_abs_torque=torque)


def _mean_abs_torque(trace: EventTrace) -> float:
    """Mean |U| over the pulses applied; the last event's is not (the run ends there)."""
    applied = trace.events if trace.stopped else trace.events[:-1]
    pulses = [abs(e.u_applied) for e in applied if e.acted]
    return sum(pulses) / len(pulses) if pulses else 0.0


def run_block_native(spec: SweepSpec) -> SweepTable:
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    ms = spec.plants.m.tolist()
    pendulums = spec.plants.pendulums(spec.length)
    plants = np.array([(p.inertia, p.gravity_moment, p.damping, p.stiffness) for p in pendulums])
    horizon = np.array([horizon_s(p) for p in pendulums])
    n_p, n_e, n_s, n_l = len(ms), len(spec.start_errors), len(spec.seeds), len(spec.laws)
    # Parameter rows: per law, or per (plant, law) when E uses the plant's mass.
    per_plant = spec.energy_mass == "plant"
    sets = [p for m in (ms if per_plant else ms[:1]) for p in _run_params(spec, m)]
    params = np.array([param_values(p) for p in sets])
    # omega0 of each (parameter row, start): the inverse of performance().
    omega_by_set = np.array([[start_omega(p, e) for e in spec.start_errors] for p in sets])
    plant_i, start_i, seed_i, law_i = (a.reshape(-1) for a in np.indices((n_p, n_e, n_s, n_l)))
    set_i = plant_i * n_l + law_i if per_plant else law_i
    out = _native.run_event_batch(
        plants, horizon, params,
        plant_i.astype(np.int32), set_i.astype(np.int32), omega_by_set[set_i, start_i],
        spec.noise(), seed_i.astype(np.int32), spec.periods, spec.step, spec.integrator,
    )
    pulses = np.maximum(out["pulses"], 1)
    return finish_table(spec, out["error_pct"], out["stopped"], out["steps"],
                        mean_abs_torque=out["abs_torque"] / pulses)


def run_block(spec: SweepSpec, engine: str) -> SweepTable:
    """One block of plants on one engine (a top-level function: picklable)."""
    if engine == "native":
        return run_block_native(spec)
    if engine == "scipy":
        return run_block_scipy(spec)
    raise ValueError(f"unknown engine {engine!r}; choose from {', '.join(ENGINES)}")

"""The native sweep engine against the SciPy reference, and the grid.

The native engine is the firmware's own on_event (adaptive.cpp, through the
binding) against the C++ pendulum; the reference is sim.event_loop with
solve_ivp and the Python reference of the core. The issue's agreement bar:
the same settling period for every run, final errors within 0.01 points.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from legswing.sim.metrics import settle_period
from legswing.sim.reference.params import default_params
from legswing.sim.sweep_grid import Law, Plants, SweepSpec, box_draws, box_grid, settle_periods
from legswing.sim.sweep_run import run_sweep_spec

TOLERANCE_PP = 0.01  # percentage points


def _agree(spec: SweepSpec) -> float:
    native = run_sweep_spec(spec, "native", workers=1)
    scipy = run_sweep_spec(spec, "scipy", workers=1)
    for key in ("settle_2", "settle_10", "stopped", "plant", "law", "seed"):
        assert np.array_equal(native.columns[key], scipy.columns[key]), key
    assert np.array_equal(np.isnan(native.error_pct), np.isnan(scipy.error_pct))
    diff = np.nanmax(np.abs(native.error_pct - scipy.error_pct))
    assert diff < TOLERANCE_PP
    return float(diff)


def test_native_agrees_with_scipy_on_a_grid_of_the_box() -> None:
    diff = _agree(SweepSpec(default_params(), box_grid(2), periods=20))
    assert diff < 1e-4  # in fact ~1e-6: the reference's own tolerance


def test_native_agrees_with_noise_starts_and_the_plant_energy_mass() -> None:
    plants = Plants(np.array([1.889, 2.6]), np.array([0.0889, 0.17]))
    spec = SweepSpec(default_params(), plants, start_errors=(0.3, -0.3), seeds=(0, 1),
                     noise_sd=0.03, periods=12, energy_mass="plant")
    _agree(spec)


def test_noise_changes_the_result_and_seeds_differ() -> None:
    plants = Plants(np.array([1.889]), np.array([0.0889]))
    spec = SweepSpec(default_params(), plants, seeds=(0, 1), noise_sd=0.05, periods=15)
    noisy = run_sweep_spec(spec, "native", workers=1)
    quiet = run_sweep_spec(dataclasses.replace(spec, noise_sd=0.0), "native", workers=1)
    e = noisy.error_pct.reshape(2, 6, -1)
    assert not np.array_equal(e[0], e[1])
    assert not np.array_equal(noisy.error_pct, quiet.error_pct)
    assert np.array_equal(quiet.error_pct[:6], quiet.error_pct[6:])


def test_rk4_engine_also_agrees() -> None:
    spec = SweepSpec(default_params(), Plants(np.array([2.2]), np.array([0.05])), periods=15,
                     integrator="rk4", step=0.005)
    _agree(spec)


def test_blocks_and_workers_do_not_change_the_table() -> None:
    spec = SweepSpec(default_params(), box_draws(30, seed=7), periods=10)
    one = run_sweep_spec(spec, "native", workers=1, block_plants=30)
    many = run_sweep_spec(spec, "native", workers=2, block_plants=7)
    for key, col in one.columns.items():
        assert np.array_equal(col, many.columns[key]), key
    assert np.array_equal(one.error_pct, many.error_pct, equal_nan=True)


def test_a_law_is_only_parameter_values() -> None:
    law = Law("2Ad, slow a", (("variant", 2.0), ("adaptive", 1.0), ("lambda_a", 0.1)))
    spec = SweepSpec(default_params(), Plants(np.array([1.5]), np.array([0.1])), laws=(law,),
                     periods=8)
    assert law.apply(default_params()).lambda_a == 0.1
    _agree(spec)
    with pytest.raises(ValueError, match="unknown parameter"):
        Law("typo", (("lamda_a", 0.1),)).apply(default_params())


def test_vectorised_settling_equals_the_metric() -> None:
    rng = np.random.default_rng(5)
    err = rng.uniform(-12, 12, (400, 9))
    err[::3, -4:] = 0.5  # some settle
    stopped = np.zeros(400, dtype=bool)
    stopped[::17] = True
    for thr in (2.0, 10.0):
        got = settle_periods(err, stopped, thr)
        for i in range(len(err)):
            series = list(err[i]) + ([-100.0] if stopped[i] else [])
            want = settle_period(series, thr)
            assert got[i] == (-1 if want is None else want)

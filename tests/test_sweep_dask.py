"""The sweep on a Dask LocalCluster of 2 workers on 127.0.0.1: the same
table as the local run. Dask is the optional extra legswing[dask]; CI
installs it, so there this test never skips."""

from __future__ import annotations

import numpy as np
import pytest

from legswing.sim.reference.params import default_params
from legswing.sim.sweep_grid import SweepSpec, box_draws
from legswing.sim.sweep_run import run_sweep_spec
from tests.conftest import IN_CI

if not IN_CI:
    pytest.importorskip("distributed", reason="pip install 'legswing[dask]'")


def test_local_cluster_gives_the_local_table() -> None:
    spec = SweepSpec(default_params(), box_draws(24, seed=11), seeds=(0, 1), noise_sd=0.02,
                     periods=8)
    local = run_sweep_spec(spec, "native", workers=1)
    dask = run_sweep_spec(spec, "native", workers=2, scheduler="local", block_plants=5)
    for key, col in local.columns.items():
        assert np.array_equal(col, dask.columns[key]), key
    assert np.array_equal(local.error_pct, dask.error_pct, equal_nan=True)

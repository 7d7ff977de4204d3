"""Native and Python replays of long clean swings agree in every bit.

The random scripts of test_equivalence.py exercise faults and commands;
these long, mostly clean swings exercise the adaptation itself (hundreds of
updates and projections) for every variant, formulation, performance
variable, and with a one-way actuator. Expected: reference implementation,
exact.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from legswing.host.analysis.replay import run
from legswing.sim.reference.params import Params
from legswing.sim.synthetic import swinging_stream
from tests.conftest import COMPARED_TICKS, first_column_mismatch

COMBOS = list(itertools.product((0, 1, 2), (0, 1), (0, 1)))  # variant, formulation, perf


@pytest.mark.parametrize(("variant", "formulation", "perf"), COMBOS)
def test_long_swing_agrees(variant: int, formulation: int, perf: int) -> None:
    seed = 100 * variant + 10 * formulation + perf
    stream = swinging_stream(9000, seed=seed, amplitude=1.2, period_s=0.7, noise=0.003)
    params = Params(
        variant=variant,
        formulation=formulation,
        perf=perf,
        z0=3.14 if perf else 4.9298,
        alpha_theta=0.6,
        alpha_omega=0.4,
        u_min=0.0 if variant == 0 else -100.0,  # the rig's one-way cable for 1Mo
    )
    python = run("python", params, stream)
    native = run("native", params, stream)
    assert first_column_mismatch(python, native) is None
    # The stream must actually exercise the law, or agreement proves little.
    assert np.count_nonzero(python["adapted"]) >= 10
    COMPARED_TICKS["long clean swings (replay)"] += len(stream.t_us)

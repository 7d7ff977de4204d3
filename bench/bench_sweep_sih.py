"""The sweep's SIH engine against the native one: time a plant, and their agreement.

Runs the paper's six laws on two plants both engines simulate (the paper's,
m 1.889 kg c 0.0889, and m 2.5 kg c 0.15; noise-free, +30 % start) in this
process, and prints the time per plant of each engine, the largest
difference of a period's error between them and both settling periods.
docs/lab/2026-12-21-sim-one-stack.md has the figures.

    python bench/bench_sweep_sih.py [--tiny]

``--tiny``: one plant, one law, 5 periods (CI).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from legswing.host.twin.sweep_sih import run_block_sih
from legswing.sim.reference.params import Params
from legswing.sim.sweep_grid import Plants, SweepSpec, paper_laws
from legswing.sim.sweep_run import run_sweep_spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="one plant, one law, 5 periods (CI)")
    args = ap.parse_args()
    if args.tiny:
        plants, laws, periods = Plants(np.array([1.889]), np.array([0.0889])), paper_laws()[:1], 5
    else:
        plants, laws, periods = Plants(np.array([1.889, 2.5]), np.array([0.0889, 0.15])), paper_laws(), 30
    spec = SweepSpec(Params(), plants, laws=laws, periods=periods)
    t0 = time.perf_counter()
    native = run_sweep_spec(spec, "native", workers=1)
    t1 = time.perf_counter()
    sih = run_sweep_spec(spec, "sih", workers=1, block_runner=run_block_sih)
    t2 = time.perf_counter()
    n = len(plants)
    print(f"runs_per_plant: {spec.runs_per_plant} runs")
    print(f"periods: {periods} periods")
    print(f"native_s_per_plant: {(t1 - t0) / n:.4f} s")
    print(f"sih_s_per_plant: {(t2 - t1) / n:.3f} s")
    diff = float(np.nanmax(np.abs(sih.error_pct - native.error_pct)))
    print(f"max_period_error_difference: {diff:.3f} percentage points of z0")
    same = bool((sih.columns["settle_2"] == native.columns["settle_2"]).all())
    print(f"settle_2_identical: {int(same)} -")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

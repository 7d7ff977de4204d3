"""Wall time of ``legswing sim sweep`` on a 5 x 5 grid, parallel vs serial.

Serial = one plant after another in this process (each plant's runs are
solve_ivp segment by segment, as the sweep does); parallel = the sweep's
process pool on every core. The two results are checked to be identical.
Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import os
import time

from legswing.sim.reference.params import default_params
from legswing.sim.sweep import SweepConfig, default_grid, run_sweep

GRID = 5
PERIODS = 30


def main() -> None:
    config = SweepConfig(default_params(), periods=PERIODS, start_error=0.3)
    ms, cs = default_grid(GRID)
    t0 = time.perf_counter()
    serial = run_sweep(config, ms, cs, workers=1)
    t_serial = time.perf_counter() - t0
    workers = os.cpu_count() or 1
    t0 = time.perf_counter()
    parallel = run_sweep(config, ms, cs, workers=workers)
    t_parallel = time.perf_counter() - t0
    if parallel.points != serial.points:
        raise SystemExit("sweep: parallel and serial results differ")
    runs = len(serial.points)
    print(f"sweep_grid: {GRID}x{GRID} plants")
    print(f"sweep_runs: {runs} closed-loop runs of {PERIODS} periods")
    print(f"sweep_workers: {workers} processes")
    print(f"sweep_serial_wall: {t_serial:.2f} s")
    print(f"sweep_parallel_wall: {t_parallel:.2f} s")
    print(f"sweep_speedup: {t_serial / t_parallel:.2f} x")
    print(f"sweep_serial_per_run: {1e3 * t_serial / runs:.1f} ms")
    print("sweep_results_identical: 1 bool")


if __name__ == "__main__":
    main()

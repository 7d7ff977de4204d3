"""What one `legswing sim rig` trial costs on the SIH stack, and the trial's result.

One trial (0.5 kg, seed 0, adaptive, the rig's controller) run by
legswing.host.twin.rig_sim.run_sih_trial (the firmware's App and core
against legswing_sih's plant, IMU and motor), timed on one core; prints the
simulated seconds per wall second and the tail error:

    python bench/bench_sim_rig.py [--seconds 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from legswing.host.twin.rig_sim import run_sih_trial
from legswing.sim.rig import RigSetup


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per trial")
    ap.add_argument("--repeat", type=int, default=3, help="trials timed (the fastest is reported)")
    ap.add_argument("--tiny", action="store_true", help="1 s, once (CI)")
    args = ap.parse_args()
    seconds, repeat = (1.0, 1) if args.tiny else (args.seconds, args.repeat)
    setup = RigSetup(duration_s=seconds)
    best = float("inf")
    trial = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        trial = run_sih_trial(setup, 0.5, 0, True)
        best = min(best, time.perf_counter() - t0)
    assert trial is not None
    print(f"sih_trial_wall: {best:.3f} s")
    print(f"sih_trial_speed: {seconds / best:.1f} x_realtime")
    print(f"sih_trial_us_per_tick: {1e6 * best / (seconds * 1000.0):.2f} us")
    print(f"sih_trial_swings: {len(trial.error_pct)} swings")
    tail = trial.error_pct[-10:]
    print(f"sih_trial_tail_abs_error: {float(np.mean(np.abs(tail))):.2f} %")


if __name__ == "__main__":
    main()

"""The twin's results: the run's numbers, twin.json, and the summary it prints."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from legswing.host.twin.device import Device
from legswing.host.twin.options import SETTLE_PCT, TwinOptions, TwinSetup
from legswing.host.twin.plotter import Plotter
from legswing.host.wire import codec as P


@dataclass
class TwinResult:
    run: Path
    swings: int
    settle_swing: dict[float, int | None]  # per band: first swing after which |error| stays inside
    final_error_pct: float | None
    mean_abs_error_last5_pct: float | None
    mean_abs_error_last10_pct: float | None
    frames_sent: int  # telemetry frames the firmware emitted
    frames: int  # telemetry frames the logger recorded
    dropped: int
    damaged: int
    verify_ok: bool
    verify_text: str
    figures: list[Path]
    sim_seconds: float
    wall_seconds: float  # the whole run: process start (set-up included) to the figures written
    loop_seconds: float = 0.0  # the tick loop alone (IMU, firmware, plant, pty writes)
    fault: tuple[int, float] | None = None  # (error bits, simulated s) if the core faulted
    interrupted: bool = False  # Ctrl-C ended the trial before its swings

    @property
    def real_time_factor(self) -> float:
        """Simulated per wall second over the whole run."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else math.inf

    @property
    def loop_real_time_factor(self) -> float:
        """Simulated per second of the tick loop's own time."""
        return self.sim_seconds / self.loop_seconds if self.loop_seconds > 0 else math.inf


def summarise(run: Path, dev: Device, plotter: Plotter, full: bool = True) -> TwinResult:
    """The run's numbers; ``full=False`` (after Ctrl-C) skips verify and the figures."""
    from legswing.host.analysis.swings import swings_of
    from legswing.host.analysis.verify import verify_run
    from legswing.host.run.read import read_run

    figures_done: Callable[[], list[Path]] = plotter.draw(run) if full else (lambda: [])  # in its own process
    r = read_run(run)  # read once here: the summary and verify share it
    sw = swings_of(r)
    errors = sw.error_up[1 - sw.first_swing:]  # swing 1, 2, ...: without the start (swing 0)
    settle = {pct: settle_index(errors, pct) for pct in SETTLE_PCT}
    counters = r.sidecar.get("counters", {})
    v = verify_run(run, r) if full else None
    figures = figures_done()
    return TwinResult(
        run=run,
        swings=len(errors),
        settle_swing=settle,
        final_error_pct=float(errors[-1]) if len(errors) else None,
        mean_abs_error_last5_pct=float(np.mean(np.abs(errors[-5:]))) if len(errors) else None,
        mean_abs_error_last10_pct=float(np.mean(np.abs(errors[-10:]))) if len(errors) else None,
        frames_sent=dev.frames_sent,
        frames=int(counters.get("telemetry_frames", 0)),
        dropped=int(counters.get("dropped_frames", 0)),
        damaged=int(counters.get("bad_frames", 0)),
        verify_ok=v.ok if v is not None else False,
        verify_text=("skipped after Ctrl-C: `legswing verify RUN` checks it" if v is None else
                     f"{v.verified_ticks} ticks, {v.decisions} decisions bit for bit"
                     if v.ok else (v.mismatch.describe() if v.mismatch else "; ".join(v.notes))),
        figures=figures,
        sim_seconds=dev.sim_seconds,
        wall_seconds=0.0,  # set by run_twin once everything is done
    )


def settle_index(errors: np.ndarray, pct: float) -> int | None:
    """1-based swing after which |error| stays below ``pct``, or None."""
    inside = np.abs(errors) < pct
    for i in range(len(errors)):
        if inside[i:].all():
            return i + 1
    return None


def write_twin_json(run: Path, opts: TwinOptions, setup: TwinSetup, res: TwinResult | None) -> None:
    """What was simulated and what came out: simulated quantities only, so it is reproducible.

    Written twice: before the summary (what was simulated: the figures' titles
    read it) and with the results.
    """
    data: dict[str, Any] = {
        "options": dataclasses.asdict(opts),
        "plant": setup.description,
        # the simulated pendulum in plant.json's names (sim/plant_model.py MODEL, N*m)
        "plant_model": {**dataclasses.asdict(setup.plant),
                        "coulomb_smoothing": setup.coulomb_smoothing},
        "initial_state": {"theta": setup.initial[0], "omega": setup.initial[1]},
        "imu": dataclasses.asdict(setup.imu),
        "firmware_config": setup.firmware_config,
    }
    if res is not None:
        data.update(_result_json(res))
    tmp = run / "twin.json.tmp"
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, run / "twin.json")


def _result_json(res: TwinResult) -> dict[str, Any]:
    return {
        "simulated_seconds": res.sim_seconds,
        "swings": res.swings,
        "settle_swing": {f"{pct:g}%": swing for pct, swing in res.settle_swing.items()},
        "final_error_pct": res.final_error_pct,
        "mean_abs_error_last5_pct": res.mean_abs_error_last5_pct,
        "mean_abs_error_last10_pct": res.mean_abs_error_last10_pct,
        "frames_sent": res.frames_sent,
        "frames": res.frames,
        "dropped_frames": res.dropped,
        "verify_ok": res.verify_ok,
        "interrupted": res.interrupted,
        "fault": None if res.fault is None else {"errors": P.error_names(res.fault[0]),
                                                  "t_s": res.fault[1]},
    }


def fault_names(errors: int) -> str:
    """The error word as its bit names, e.g. sensor_implausible."""
    return ", ".join(P.error_names(errors)) or "none"


def format_result(res: TwinResult) -> str:
    def band(pct: float, n: int | None) -> str:
        return f"{pct:g} % from swing {n}" if n is not None else f"{pct:g} % not within the run"

    final = f"{res.final_error_pct:+.2f} %" if res.final_error_pct is not None else "n/a"
    lines = [
        f"run: {res.run}",
        f"swings: {res.swings}" + (" (interrupted by Ctrl-C)" if res.interrupted else ""),
        *([f"fault: {fault_names(res.fault[0])} at t = {res.fault[1]:.2f} s; the core "
           "stopped the trial with zero torque"] if res.fault is not None else []),
        "settled (|error| stays below): "
        + ", ".join(band(pct, n) for pct, n in res.settle_swing.items()),
        f"final error: {final}"
        + (f" (mean |error| of the last 5 swings {res.mean_abs_error_last5_pct:.2f} %, "
           f"last 10 {res.mean_abs_error_last10_pct:.2f} %)"
           if res.mean_abs_error_last5_pct is not None
           and res.mean_abs_error_last10_pct is not None else ""),
        f"frames sent: {res.frames_sent}, recorded: {res.frames}, dropped: {res.dropped}, "
        f"damaged: {res.damaged}",
        (f"verify: skipped after Ctrl-C (`legswing verify {res.run}` checks it)"
         if res.interrupted else
         f"verify: {'passed' if res.verify_ok else 'FAILED'} ({res.verify_text})"),
        f"simulated {res.sim_seconds:.1f} s in {res.wall_seconds:.1f} s wall "
        f"(real-time factor {res.real_time_factor:.1f} over the whole run; "
        f"the tick loop alone {res.loop_real_time_factor:.1f})",
        "figures: " + (", ".join(str(p) for p in res.figures) or
                       "none after Ctrl-C: `legswing plot RUN` draws them"),
    ]
    return "\n".join(lines)

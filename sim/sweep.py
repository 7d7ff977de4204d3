"""Robustness sweep over the paper's uncertainty box (Sec. 4.1).

Every plant of an m x c grid (1 <= m <= 3, 0 <= c <= 0.2 by default) runs
every variant, adaptive and fixed, in the event-level loop; the result is
the settling period of each. Plants are independent, so they are spread over
worker processes; each worker runs exactly what a serial loop would, so the
results do not depend on the number of workers (bench/bench_sweep.py checks).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

from legswing.sim.event_loop import run_event_loop
from legswing.sim.linearize import PAPER_BOX, energy_params
from legswing.sim.metrics import VARIANTS, settle_period, variant_params
from legswing.sim.pendulum import Pendulum
from legswing.sim.pool import process_pool
from legswing.sim.reference.params import Params


@dataclass(frozen=True)
class SweepPoint:
    """One plant, one variant, adaptive or fixed."""

    m: float  # plant mass (kg)
    c: float  # plant damping (N*m*s/rad)
    variant: str
    adaptive: bool
    settle_2: int | None  # first period after which |error| < 2 % stays, or None
    settle_10: int | None
    final_error_pct: float  # signed % error at the last period
    stopped: bool  # the pendulum stopped swinging


@dataclass(frozen=True)
class SweepConfig:
    """What to run at each grid point."""

    params: Params
    periods: int = 30
    start_error: float = 0.3
    length: float = 1.0
    energy_mass: str = "model"


def grid(lo: float, hi: float, n: int) -> list[float]:
    """n evenly spaced values from lo to hi inclusive (n >= 1)."""
    if n < 1:
        raise ValueError("grid size must be at least 1")
    if n == 1:
        return [lo]
    return [lo + (hi - lo) * i / (n - 1) for i in range(n)]


def run_plant(config: SweepConfig, m: float, c: float) -> list[SweepPoint]:
    """Every variant, adaptive then fixed, on the plant (m, c)."""
    plant = Pendulum.point_mass(m, c, config.length)
    base = energy_params(config.params, config.energy_mass, m)
    points = []
    for variant in VARIANTS:
        for adaptive in (True, False):
            p = variant_params(base, variant, adaptive)
            trace = run_event_loop(plant, p, config.periods, config.start_error)
            err = trace.error_pct()
            if trace.stopped:
                err = err + [-100.0]
            points.append(
                SweepPoint(
                    m, c, variant, adaptive,
                    settle_period(err, 2.0), settle_period(err, 10.0),
                    err[-1], trace.stopped,
                )
            )
    return points


def _run_plant_job(job: tuple[int, SweepConfig, float, float]) -> tuple[int, list[SweepPoint]]:
    index, config, m, c = job
    return index, run_plant(config, m, c)


@dataclass(frozen=True)
class SweepResult:
    config: SweepConfig
    m_values: tuple[float, ...]
    c_values: tuple[float, ...]
    points: tuple[SweepPoint, ...]  # plant-major (m outer, c inner), then variant, adaptive

    def select(self, variant: str, adaptive: bool) -> list[SweepPoint]:
        return [p for p in self.points if p.variant == variant and p.adaptive == adaptive]


def run_sweep(
    config: SweepConfig,
    m_values: Iterable[float],
    c_values: Iterable[float],
    workers: int | None = None,
    progress: bool = False,
) -> SweepResult:
    """Run the grid on ``workers`` processes (None: all cores; 1: in this process)."""
    ms, cs = tuple(m_values), tuple(c_values)
    jobs = [(i * len(cs) + j, config, m, c) for i, m in enumerate(ms) for j, c in enumerate(cs)]
    n_workers = os.cpu_count() or 1 if workers is None else workers
    results: dict[int, list[SweepPoint]] = {}
    bar = _progress_bar(len(jobs), progress)
    try:
        if n_workers <= 1:
            for job in jobs:
                index, pts = _run_plant_job(job)
                results[index] = pts
                bar.update(1)
        else:
            with process_pool(n_workers) as pool:
                futures = [pool.submit(_run_plant_job, job) for job in jobs]
                for fut in as_completed(futures):
                    index, pts = fut.result()
                    results[index] = pts
                    bar.update(1)
    finally:
        bar.close()
    points = tuple(pt for i in range(len(jobs)) for pt in results[i])
    return SweepResult(config, ms, cs, points)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, enabled: bool) -> _NoBar:
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="plant", desc="sweep")  # type: ignore[return-value]


def default_grid(n: int) -> tuple[list[float], list[float]]:
    """The paper's box, n x n."""
    return grid(*PAPER_BOX["m"], n), grid(*PAPER_BOX["c"], n)


def _cell(value: int | None) -> str:
    return "-" if value is None else str(value)


def format_table(result: SweepResult, threshold: str = "settle_2") -> str:
    """One block per variant and mode: rows m, columns c, cells settling period."""
    lines = []
    header = "m \\ c  " + " ".join(f"{c:6.3f}" for c in result.c_values)
    for variant in VARIANTS:
        for adaptive in (True, False):
            pts = result.select(variant, adaptive)
            mode = "adaptive" if adaptive else "fixed"
            lines.append(f"{variant} {mode}: {threshold} (period; '-' = never within the run)")
            lines.append(header)
            for i, m in enumerate(result.m_values):
                row = pts[i * len(result.c_values) : (i + 1) * len(result.c_values)]
                lines.append(
                    f"{m:6.3f} " + " ".join(f"{_cell(getattr(p, threshold)):>6}" for p in row)
                )
            worst = [getattr(p, threshold) for p in pts]
            never = sum(v is None for v in worst)
            finite = [v for v in worst if v is not None]
            lines.append(
                f"  worst {max(finite) if finite else '-'}, never {never}/{len(pts)}, "
                f"max |final error| {max(abs(p.final_error_pct) for p in pts):.3f} %"
            )
            lines.append("")
    return "\n".join(lines)


def heatmap(result: SweepResult, path: Path, threshold: str = "settle_2") -> Path:
    """A PNG: one panel per variant x {adaptive, fixed}, colour = settling period."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    periods = result.config.periods
    fig, axes = plt.subplots(2, 3, figsize=(12, 7), sharex=True, sharey=True, constrained_layout=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="#d62728")
    dm = _half_step(result.m_values)
    dc = _half_step(result.c_values)
    extent = (
        result.c_values[0] - dc, result.c_values[-1] + dc,
        result.m_values[0] - dm, result.m_values[-1] + dm,
    )
    image = None
    for row, adaptive in enumerate((True, False)):
        for col, variant in enumerate(VARIANTS):
            ax = axes[row][col]
            pts = result.select(variant, adaptive)
            vals = np.array(
                [math.nan if getattr(p, threshold) is None else getattr(p, threshold) for p in pts],
                dtype=float,
            ).reshape(len(result.m_values), len(result.c_values))
            image = ax.imshow(
                np.ma.masked_invalid(vals), origin="lower", aspect="auto", extent=extent,
                cmap=cmap, vmin=0, vmax=periods,
            )
            ax.set_title(f"{variant} {'adaptive' if adaptive else 'fixed'}", fontsize=10)
            if row == 1:
                ax.set_xlabel("plant damping c (N m s/rad)")
            if col == 0:
                ax.set_ylabel("plant mass m (kg)")
            ax.plot([0.0889], [1.889], marker="x", color="white", ms=8, mew=2)
    assert image is not None
    label = threshold.replace("settle_", "") + " %"
    fig.colorbar(image, ax=axes, shrink=0.8, label=f"settling period (|error| < {label}); red = never")
    fig.suptitle(
        f"Settling period over the uncertainty box ({periods} periods, start error "
        f"{100 * result.config.start_error:+.0f} %; x = paper's true plant)"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _half_step(values: tuple[float, ...]) -> float:
    return 0.5 * (values[1] - values[0]) if len(values) > 1 else 0.5

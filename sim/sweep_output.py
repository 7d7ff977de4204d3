"""A sweep table on disk and on screen: CSV or Parquet, text table, figures.

The file has one row per run, columns plant, m, c (and for plants drawn
from a fit inertia, gravity_moment, stiffness, coulomb, angle_offset,
torque_delay), start_error, seed, law (its name), settle_2, settle_10 (-1 =
never within the run), final_error_pct, stopped, overshoot_pct,
mean_abs_torque (when the engine reports it), engine (what simulated the
run: native, scipy or sih; never mix them up), and optionally err_0 ..
err_N, the error of every period. Floats are written with ``repr``, so reading the CSV back gives the
same doubles. Parquet needs pyarrow (``pip install 'legswing[parquet]'``).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from legswing.sim.sweep_grid import SweepTable

FORMATS = ("csv", "parquet")
_COLUMNS = ("plant", "m", "c", "inertia", "gravity_moment", "stiffness", "coulomb", "angle_offset",
            "torque_delay", "start_error", "seed", "law", "settle_2", "settle_10",
            "final_error_pct", "stopped", "overshoot_pct", "mean_abs_torque")
# How each engine simulates, for the summaries' first line.
ENGINE_NOTES = {
    "native": "event level, the core's on_event against the C++ pendulum (I, G, c, k)",
    "scipy": "event level, the Python reference against solve_ivp (I, G, c, k)",
    "sih": "tick level, the SIH stack: the firmware's App and core, the C++ plant, IMU and drive",
}


def engine_line(table: SweepTable) -> str:
    """Which engine ran the table, and what that means."""
    return f"engine: {table.engine} ({ENGINE_NOTES.get(table.engine, 'unknown')})"


class ParquetMissing(RuntimeError):
    """Parquet asked for without pyarrow."""


def table_columns(table: SweepTable, per_period: bool = False) -> dict[str, np.ndarray]:
    """The file's columns, law as its name, in file order."""
    cols = {k: table.columns[k] for k in _COLUMNS if k in table.columns}
    cols["law"] = np.asarray(table.law_names, dtype=object)[table.columns["law"]]
    if table.engine:
        cols["engine"] = np.full(len(cols["law"]), table.engine, dtype=object)
    if per_period:
        for k in range(table.error_pct.shape[1]):
            cols[f"err_{k}"] = table.error_pct[:, k]
    return cols


def write_table(table: SweepTable, path: Path, fmt: str = "csv", per_period: bool = False) -> Path:
    cols = table_columns(table, per_period)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ParquetMissing("Parquet needs pyarrow: pip install 'legswing[parquet]'") from None
        pq.write_table(pa.table({k: list(v) if v.dtype == object else v for k, v in cols.items()}), path)
        return path
    if fmt != "csv":
        raise ValueError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    text = [_text_column(v) for v in cols.values()]
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(cols)
        writer.writerows(zip(*text))
    return path


def _text_column(v: np.ndarray) -> list[str]:
    if v.dtype == bool:
        return ["1" if x else "0" for x in v.tolist()]
    if v.dtype.kind == "f":
        return [repr(x) for x in v.tolist()]  # repr: the double round-trips
    return [str(x) for x in v.tolist()]


def _cell(v: int) -> str:
    return "-" if v < 0 else str(v)


def format_grid_table(table: SweepTable, threshold: str = "settle_2") -> str:
    """One block per law (first start, first seed): rows m, columns c."""
    shape = table.spec.plants.grid_shape
    if shape is None:
        return format_summary(table)
    n_m, n_c = shape
    ms = table.spec.plants.m.reshape(shape)[:, 0]
    cs = table.spec.plants.c.reshape(shape)[0, :]
    lines = [engine_line(table)] if table.engine else []
    header = "m \\ c  " + " ".join(f"{c:6.3f}" for c in cs)
    for law, name in enumerate(table.law_names):
        rows = table.select(law)
        vals = table.columns[threshold][rows].reshape(shape)
        final = table.columns["final_error_pct"][rows]
        lines.append(f"{name}: {threshold} (period; '-' = never within the run)")
        lines.append(header)
        for i in range(n_m):
            lines.append(f"{ms[i]:6.3f} " + " ".join(f"{_cell(int(v)):>6}" for v in vals[i]))
        finite = vals[vals >= 0]
        lines.append(
            f"  worst {int(finite.max()) if finite.size else '-'}, never {int((vals < 0).sum())}/{vals.size}, "
            f"max |final error| {np.abs(final).max():.3f} %"
        )
        lines.append("")
    return "\n".join(lines)


def format_summary(table: SweepTable) -> str:
    """Per law over every plant, start and seed: how often it never settles."""
    lines = [engine_line(table)] if table.engine else []
    lines += [f"{'law':24} {'runs':>8} {'never <2 %':>11} {'never <10 %':>12} "
             f"{'median settle_2':>16} {'max |final| %':>14}"]
    law = table.columns["law"]
    for k, name in enumerate(table.law_names):
        sel = law == k
        s2 = table.columns["settle_2"][sel]
        s10 = table.columns["settle_10"][sel]
        ok = s2[s2 >= 0]
        median = f"{np.median(ok):.0f}" if ok.size else "-"
        final = np.abs(table.columns["final_error_pct"][sel]).max()
        lines.append(f"{name:24} {sel.sum():>8} {100 * (s2 < 0).mean():>10.2f}% "
                     f"{100 * (s10 < 0).mean():>11.2f}% {median:>16} {final:>14.3f}")
    return "\n".join(lines)


def _figure_grid(n: int) -> tuple[int, int]:
    cols = min(n, 3)
    return math.ceil(n / cols), cols


def grid_heatmap(table: SweepTable, path: Path, threshold: str = "settle_2") -> Path:
    """A PNG per grid sweep: one panel per law, colour = settling period."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shape = table.spec.plants.grid_shape
    if shape is None:
        raise ValueError("a heat map needs a grid of plants")
    ms = table.spec.plants.m.reshape(shape)[:, 0]
    cs = table.spec.plants.c.reshape(shape)[0, :]
    periods = table.spec.periods
    rows, cols = _figure_grid(len(table.law_names))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.5 * rows), sharex=True, sharey=True,
                             constrained_layout=True, squeeze=False)
    cmap = plt.get_cmap("viridis").with_extremes(bad="#d62728")
    dm = 0.5 * (ms[1] - ms[0]) if len(ms) > 1 else 0.5
    dc = 0.5 * (cs[1] - cs[0]) if len(cs) > 1 else 0.5
    extent = (cs[0] - dc, cs[-1] + dc, ms[0] - dm, ms[-1] + dm)
    image = None
    for k, name in enumerate(table.law_names):
        ax = axes[k // cols][k % cols]
        vals = table.columns[threshold][table.select(k)].reshape(shape).astype(float)
        vals[vals < 0] = math.nan
        image = ax.imshow(np.ma.masked_invalid(vals), origin="lower", aspect="auto", extent=extent,
                          cmap=cmap, vmin=0, vmax=periods)
        ax.set_title(name, fontsize=10)
        ax.plot([0.0889], [1.889], marker="x", color="white", ms=8, mew=2)
        if k // cols == rows - 1:
            ax.set_xlabel("plant damping c (N m s/rad)")
        if k % cols == 0:
            ax.set_ylabel("plant mass m (kg)")
    for k in range(len(table.law_names), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    assert image is not None
    label = threshold.replace("settle_", "") + " %"
    fig.colorbar(image, ax=axes, shrink=0.8, label=f"settling period (|error| < {label}); red = never")
    fig.suptitle(f"Settling period over the uncertainty box ({periods} periods, start error "
                 f"{100 * table.spec.start_errors[0]:+.0f} %; x = paper's true plant)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _edges(x: np.ndarray, bins: int) -> np.ndarray:
    """Bin edges over x; a span around the value when every x is the same (a term the fit held)."""
    lo, hi = float(x.min()), float(x.max())
    if hi == lo:
        half = 0.5 * max(abs(lo), 1e-3)
        lo, hi = lo - half, hi + half
    return np.linspace(lo, hi, bins + 1)


def monte_carlo_figure(table: SweepTable, path: Path, threshold: str = "settle_2",
                       bins: int = 40) -> Path:
    """Per law: the share of runs that never settle, binned over the box,
    and the settling period's distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_laws = len(table.law_names)
    fig, axes = plt.subplots(2, n_laws, figsize=(4.2 * n_laws, 7.5), constrained_layout=True,
                             squeeze=False)
    m, c = table.columns["m"], table.columns["c"]
    law = table.columns["law"]
    settle = table.columns[threshold]
    periods = table.spec.periods
    m_edges = _edges(m, bins)
    c_edges = _edges(c, bins)
    image = None
    for k, name in enumerate(table.law_names):
        sel = law == k
        total, _, _ = np.histogram2d(m[sel], c[sel], bins=(m_edges, c_edges))
        never, _, _ = np.histogram2d(m[sel & (settle < 0)], c[sel & (settle < 0)],
                                     bins=(m_edges, c_edges))
        share = np.divide(never, total, out=np.full_like(total, math.nan), where=total > 0)
        ax = axes[0][k]
        image = ax.imshow(100 * share, origin="lower", aspect="auto", cmap="magma_r", vmin=0, vmax=100,
                          extent=(c_edges[0], c_edges[-1], m_edges[0], m_edges[-1]))
        ax.plot([0.0889], [1.889], marker="x", color="tab:cyan", ms=8, mew=2)
        ax.set_title(f"{name}\nnever < {threshold[7:]} %: {100 * (settle[sel] < 0).mean():.2f} % "
                     f"of {sel.sum()}", fontsize=9)
        ax.set_xticks([0.0, 0.05, 0.1, 0.15, 0.2])
        ax.set_xlabel("plant damping c (N m s/rad)")
        if k == 0:
            ax.set_ylabel("plant mass m (kg)")
        hist = axes[1][k]
        ok = settle[sel][settle[sel] >= 0]
        hist.hist(ok, bins=np.arange(-0.5, periods + 1.5), color="tab:blue")
        hist.set_xlabel(f"settling period (|error| < {threshold[7:]} %)")
        if k == 0:
            hist.set_ylabel("runs")
    assert image is not None
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="runs that never settle (%)")
    spec = table.spec
    fig.suptitle(f"Monte Carlo: {len(spec.plants)} plants ({spec.plants.source}), engine {table.engine}, "
                 f"{len(spec.seeds)} noise seed(s), noise sd {spec.noise_sd:g} rad/s, "
                 f"start {100 * spec.start_errors[0]:+.0f} %, {periods} periods")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

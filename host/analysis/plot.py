"""The paper's Fig. 7-8 for logged runs, as PNG files.

Fig. 7: error (z - z0)/z0 in % and the pulse torque, per swing, with the
±2 % and ±5 % bands. One run is drawn as its own line; several runs are
grouped by plant and controller (variant, adaptive or not) and drawn as the
mean with a band of one standard deviation (the paper's Fig. 7 caption).
Runs of different plants are never averaged together: they are drawn as
separate groups and a warning says so. Each variant has its colour;
non-adaptive is dashed; the half-swing series (instant i + 0.5, 2Mo
variants) has open markers and a dotted line.
Fig. 8: â, b̂ and ĉ per swing, one line per run, with the projection bounds
(orange bands) that hold them and the initial (non-adaptive) values (black,
dashed).

Titles name the plant, the variant, the seed and the IMU noise (from a twin
run's ``twin.json``; a logged run says "logged" and its source).

Swing numbering: the start kick is swing 0; the k-th rising bottom crossing
(event +1, the paper's instant i) is swing k; a falling crossing (event -1,
instant i + 0.5) after it is k + 0.5.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display needed, same output everywhere
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from legswing.host.analysis.swings import (  # noqa: E402
    FloatArray,
    PlotError,
    Swings,
    swings_of,
)
from legswing.host.run.read import Run, read_run  # noqa: E402

__all__ = ["FIG7_NAME", "FIG8_NAME", "PlotError", "Swings", "plot_runs", "swings_of"]

FIG7_NAME = "fig7_error_torque.png"
FIG8_NAME = "fig8_estimates.png"


def _mean_sd(series: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Mean and sd at each index over the runs that reached it."""
    n = max((len(s) for s in series), default=0)
    stack = np.full((len(series), n), np.nan)
    for i, s in enumerate(series):
        stack[i, : len(s)] = s
    count = np.sum(~np.isnan(stack), axis=0)
    mean = np.nanmean(stack, axis=0) if n else np.zeros(0)
    sd = np.nanstd(stack, axis=0, ddof=1) if len(series) > 1 else np.zeros(n)
    return mean, np.where(count > 1, sd, 0.0), count.astype(float)


# One colour per variant (codes of VARIANT_LABELS), one line style per controller kind.
_VARIANT_COLOURS = {0: "tab:red", 1: "tab:green", 2: "tab:purple"}
_PLANT_SHADES = ("", "dark", "light")  # a second or third plant in one figure: same hue family


def _style(variant: int, adaptive: bool, half: bool = False, plant_index: int = 0) -> dict[str, Any]:
    colour = _VARIANT_COLOURS.get(variant, "tab:gray") if adaptive else "tab:blue"
    if plant_index:
        colour = {"tab:red": "darkred", "tab:green": "darkgreen", "tab:purple": "indigo",
                  "tab:blue": "navy"}.get(colour, colour)
    style: dict[str, Any] = {"color": colour,
                             "linestyle": ":" if half else ("-" if adaptive else "--"),
                             "marker": "o" if not half else "v",
                             "markersize": 4}
    if half:
        style["markerfacecolor"] = "none"
    if plant_index:
        style["marker"] = "s" if not half else "D"
    return style


def _draw_band(ax: plt.Axes, x: FloatArray, series: Sequence[FloatArray], label: str,
               style: dict[str, Any], several: bool) -> None:
    if not several or len(series) == 1:
        n = len(series[0])
        ax.plot(x[:n], series[0], label=label, **style)
        return
    mean, sd, _ = _mean_sd(series)
    xs = x[: len(mean)]
    ax.plot(xs, mean, label=f"{label} (mean of {len(series)})", **style)
    ax.fill_between(xs, mean - sd, mean + sd, color=style["color"], alpha=0.2, linewidth=0)


def _bands(ax: plt.Axes) -> None:
    """The ±2 % (paper's settling band) and ±5 % bands around zero error."""
    ax.axhspan(-5.0, 5.0, color="0.85", alpha=0.5, linewidth=0, label="±5 %")
    ax.axhspan(-2.0, 2.0, color="0.65", alpha=0.5, linewidth=0, label="±2 %")
    ax.axhline(0.0, color="black", linewidth=0.8)


def _title(groups: dict[tuple[str, str, bool], list[Swings]]) -> str:
    """One line per plant (P1, P2 ... when there are several), then variants, seeds, noise."""
    plants = sorted({k[0] for k in groups})
    variants = sorted({k[1] for k in groups})
    details = sorted({m.details for ms in groups.values() for m in ms})
    lines = ([f"plant: {plants[0]}"] if len(plants) == 1 else
             [f"P{i + 1}: {p}" for i, p in enumerate(plants)])
    return "\n".join([*lines, "variant: " + ", ".join(variants), "; ".join(details)])


def _warn(text: str) -> None:
    print(f"legswing plot: warning: {text}", file=sys.stderr)


def plot_runs(runs: Sequence[Path], out: Path | None = None,
              read: Sequence[Run] | None = None) -> list[Path]:
    """Write Fig. 7 and Fig. 8 for ``runs``; returns the PNG paths.

    ``read``: the runs already read, one per path (so a caller that has them
    does not read them again).
    """
    if not runs:
        raise PlotError("no run given")
    loaded = [swings_of(r) for r in (read if read is not None else
                                     [read_run(p) for p in _progress(runs, "reading runs")])]
    several = len(loaded) > 1
    if out is None:
        out = runs[0] if not several else runs[0].parent
    out.mkdir(parents=True, exist_ok=True)
    prefix = f"{len(loaded)}runs_" if several else ""
    groups: dict[tuple[str, str, bool], list[Swings]] = {}
    for s in loaded:
        groups.setdefault((s.plant, s.label, s.adaptive), []).append(s)
    plants = sorted({s.plant for s in loaded})
    if len(plants) > 1:
        _warn(f"{len(plants)} different plants ({'; '.join(plants)}): each is drawn as its own "
              "group, never averaged with another")
    plant_index = {p: i for i, p in enumerate(plants)}

    fig, (ax_e, ax_u) = plt.subplots(2, 1, figsize=(10.5, 7.5), sharex=True)
    _bands(ax_e)
    for (plant, label, adaptive), members in groups.items():
        variant = members[0].variant
        pi = plant_index[plant]
        name = label + (f" [P{pi + 1}]" if len(plants) > 1 else "")
        n_up = max(len(m.error_up) for m in members)
        first = min(m.first_swing for m in members)
        _draw_band(ax_e, np.arange(first, first + n_up, dtype=float), [m.error_up for m in members],
                   name + " (i)", _style(variant, adaptive, False, pi), several)
        if any(len(m.error_down) for m in members):
            n_dn = max(len(m.error_down) for m in members)
            _draw_band(ax_e, np.arange(1, n_dn + 1, dtype=float) + 0.5,
                       [m.error_down for m in members], name + " (i+0.5)",
                       _style(variant, adaptive, True, pi), several)
        for half in (False, True):  # pulses at instant i, and at i + 0.5 (2Mo)
            picks = [(m.torque_x % 1 != 0) == half for m in members]
            if not any(p.any() for p in picks):
                continue
            series = [m.torque[p] for m, p in zip(members, picks)]
            longest = max(range(len(members)), key=lambda j: len(series[j]))
            _draw_band(ax_u, members[longest].torque_x[picks[longest]], series,
                       name + (" (i+0.5)" if half else " (i)"),
                       _style(variant, adaptive, half, pi), several)
    ax_e.set_ylabel("error (z - z0)/z0 [%]")
    averaged = any(len(m) > 1 for m in groups.values())
    ax_e.set_title("error per swing" + (" (mean ± 1 sd)" if averaged else ""))
    ax_u.set_ylabel("pulse torque applied [N·m]")
    ax_u.set_xlabel("swing")
    ax_u.set_title("torque per swing" + (" (mean ± 1 sd)" if averaged else ""))
    for ax in (ax_e, ax_u):  # beside the axes: a legend never hides a line
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (ax_e, ax_u):
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.suptitle(_title(groups), fontsize=9)
    fig.tight_layout()
    fig7 = _new_name(out / (prefix + FIG7_NAME))
    fig.savefig(fig7, dpi=110)
    plt.close(fig)

    fig8 = _new_name(out / (prefix + FIG8_NAME))
    _fig8(loaded, groups, plant_index, several, fig8)
    return [fig7, fig8]


def _fig8(loaded: list[Swings], groups: dict[tuple[str, str, bool], list[Swings]],
          plant_index: dict[str, int], several: bool, path: Path) -> None:
    models = sorted({n[1:] for s in loaded for n in s.estimates}, key=int)
    fig, axes = plt.subplots(3, len(models), figsize=(5.5 * len(models), 7.5), sharex=True,
                             squeeze=False)
    symbols = {"a": "â", "b": "b̂", "c": "ĉ"}
    for col, m in enumerate(models):
        for row, k in enumerate("abc"):
            ax = axes[row][col]
            name = f"{k}{m}"
            drawn_bounds: set[tuple[float, float]] = set()
            drawn_initial: set[float] = set()
            for i, s in enumerate(loaded):
                if name not in s.estimates:
                    continue
                style = _style(s.variant, s.adaptive, False, plant_index[s.plant])
                style.update(marker=None)
                where = f" [P{plant_index[s.plant] + 1}]" if len(plant_index) > 1 else ""
                ax.plot(s.swing_x, s.estimates[name], drawstyle="steps-post",
                        label=f"run {i + 1}: {s.label}{where}" if several else s.label, **style)
                if name in s.bounds and s.bounds[name] not in drawn_bounds:
                    drawn_bounds.add(s.bounds[name])
                    for v in s.bounds[name]:
                        ax.axhline(v, color="tab:orange", linestyle="-", linewidth=2.5, alpha=0.45,
                                   label="projection bounds" if len(drawn_bounds) == 1
                                   and v == s.bounds[name][0] else None)
                if name in s.initial and s.initial[name] not in drawn_initial:
                    drawn_initial.add(s.initial[name])
                    ax.axhline(s.initial[name], color="black", linestyle="--", linewidth=1,
                               label="initial (non-adaptive)" if len(drawn_initial) == 1 else None)
            ax.set_ylabel(f"{symbols[k]}{m}")
            ax.grid(alpha=0.3)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            if row == 0:
                ax.legend(fontsize="x-small")
        axes[2][col].set_xlabel("swing")
    fig.suptitle("adapted model parameters per swing\n" + _title(groups), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _new_name(path: Path) -> Path:
    """``path``, or ``stem-2.png``, ``stem-3.png``...: an earlier figure is never overwritten."""
    n = 1
    candidate = path
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return candidate


def _progress(items: Sequence[Path], desc: str) -> Any:
    """A progress bar when there are enough runs for reading them to take a while."""
    if len(items) < 5:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="run", file=sys.stderr)

"""The paper's Fig. 7-8 for logged runs, as PNG files.

Fig. 7: error (z - z0)/z0 in % and the pulse torque, per swing. One run is
drawn as its own line; several runs are grouped by controller (variant,
adaptive or not) and drawn as the mean with a band of one standard
deviation (the paper's Fig. 7 caption), adaptive red solid, non-adaptive
blue dashed as in the paper.
Fig. 8: â and b̂ over time, one line per run, with the initial
(non-adaptive) values dashed black.

Swing numbering: the start kick is swing 0; the k-th rising bottom crossing
(event +1, the paper's instant i) is swing k; a falling crossing (event -1,
instant i + 0.5) after it is k + 0.5.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display needed, same output everywhere
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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


def _style(adaptive: bool) -> dict[str, Any]:
    return {"color": "tab:red", "linestyle": "-"} if adaptive else {
        "color": "tab:blue", "linestyle": "--"}


def _draw_band(ax: plt.Axes, x: FloatArray, series: Sequence[FloatArray], label: str,
               adaptive: bool, several: bool) -> None:
    style = _style(adaptive)
    if not several:
        ax.plot(x[: len(series[0])], series[0], marker=".", label=label, **style)
        return
    mean, sd, _ = _mean_sd(series)
    xs = x[: len(mean)]
    ax.plot(xs, mean, label=f"{label} (mean of {len(series)})", **style)
    ax.fill_between(xs, mean - sd, mean + sd, color=style["color"], alpha=0.2, linewidth=0)


def plot_runs(runs: Sequence[Path], out: Path | None = None,
              read: Sequence[Run] | None = None) -> list[Path]:
    """Write Fig. 7 and Fig. 8 for ``runs``; returns the PNG paths.

    ``read``: the runs already read, one per path (so a caller that has them
    does not read them again).
    """
    if not runs:
        raise PlotError("no run given")
    loaded = [swings_of(r) for r in (read if read is not None else [read_run(p) for p in runs])]
    several = len(loaded) > 1
    if out is None:
        out = runs[0] if not several else runs[0].parent
    out.mkdir(parents=True, exist_ok=True)
    prefix = f"{len(loaded)}runs_" if several else ""
    groups: dict[tuple[str, bool], list[Swings]] = {}
    for s in loaded:
        groups.setdefault((s.label, s.adaptive), []).append(s)

    fig, (ax_e, ax_u) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for (label, adaptive), members in groups.items():
        n_up = max(len(m.error_up) for m in members)
        first = min(m.first_swing for m in members)
        _draw_band(ax_e, np.arange(first, first + n_up, dtype=float), [m.error_up for m in members],
                   label, adaptive, several)
        if any(len(m.error_down) for m in members):
            n_dn = max(len(m.error_down) for m in members)
            _draw_band(ax_e, np.arange(1, n_dn + 1, dtype=float) + 0.5,
                       [m.error_down for m in members], label + " (i+0.5)", adaptive, several)
        longest = max(members, key=lambda m: len(m.torque))
        _draw_band(ax_u, longest.torque_x, [m.torque for m in members], label, adaptive, several)
    ax_e.axhline(0.0, color="black", linewidth=0.8)
    ax_e.set_ylabel("error (z - z0)/z0 [%]")
    ax_e.set_title("error per swing" + (" (mean ± 1 sd)" if several else ""))
    ax_e.legend(fontsize="small")
    ax_u.set_ylabel("pulse torque applied [N·m]")
    ax_u.set_xlabel("swing")
    ax_u.set_title("torque per swing" + (" (mean ± 1 sd)" if several else ""))
    ax_e.grid(alpha=0.3)
    ax_u.grid(alpha=0.3)
    fig.tight_layout()
    fig7 = out / (prefix + FIG7_NAME)
    fig.savefig(fig7, dpi=110)
    plt.close(fig)

    names = list(loaded[0].estimates)
    pairs = [n for n in names if n.startswith("a")]
    fig, axes = plt.subplots(2, len(pairs), figsize=(6 * len(pairs), 6), sharex=True,
                             squeeze=False)
    for col, a_name in enumerate(pairs):
        b_name = "b" + a_name[1:]
        for row, name in enumerate((a_name, b_name)):
            ax = axes[row][col]
            for i, s in enumerate(loaded):
                if name in s.estimates:
                    ax.plot(s.time_s, s.estimates[name], drawstyle="steps-post",
                            label=f"run {i + 1}" if several else s.label,
                            color=_style(s.adaptive)["color"] if not several else None)
            if name in loaded[0].initial:
                ax.axhline(loaded[0].initial[name], color="black", linestyle="--",
                           linewidth=1, label="initial (non-adaptive)")
            ax.set_ylabel(("â" if row == 0 else "b̂") + a_name[1:])
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
        axes[1][col].set_xlabel("device time [s]")
    fig.suptitle("adapted model parameters")
    fig.tight_layout()
    fig8 = out / (prefix + FIG8_NAME)
    fig.savefig(fig8, dpi=110)
    plt.close(fig)
    return [fig7, fig8]

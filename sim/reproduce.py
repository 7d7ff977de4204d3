"""Figures 4(a-d) and 5(a-b) of the paper and their summary.json.

Paper Sec. 4.1: controller designed for m_hat = 1 kg, c_hat = 0, l_hat = 1 m;
true plant m = 1.889 kg, c = 0.0889, l = 1 m; every run starts with the
energy 30 % off its target; each variant adaptive and fixed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from legswing.sim.event_loop import EventTrace, run_event_loop
from legswing.sim.linearize import PAPER_TRUE, energy_params
from legswing.sim.metrics import VARIANTS, settle_period, variant_params
from legswing.sim.pendulum import Pendulum
from legswing.sim.reference.params import Params, default_params, params_to_mapping

COLORS = {"1Mo-1Me-1Ad": "tab:blue", "2Mo-2Me-1Ad": "tab:green", "2Mo-2Me-2Ad": "tab:red"}


@dataclass(frozen=True)
class ReproduceConfig:
    params: Params
    m: float = PAPER_TRUE["m"]
    c: float = PAPER_TRUE["c"]
    length: float = PAPER_TRUE["length"]
    periods: int = 20
    start_error: float = 0.3  # z(0) = (1 + start_error) z0
    energy_mass: str = "model"


def default_config() -> ReproduceConfig:
    return ReproduceConfig(default_params())


def run_all(config: ReproduceConfig) -> dict[str, dict[str, EventTrace]]:
    """{variant: {"adaptive": trace, "fixed": trace}} on the configured plant."""
    plant = Pendulum.point_mass(config.m, config.c, config.length)
    base = energy_params(config.params, config.energy_mass, config.m)
    runs: dict[str, dict[str, EventTrace]] = {}
    for variant in VARIANTS:
        runs[variant] = {
            mode: run_event_loop(
                plant, variant_params(base, variant, mode == "adaptive"), config.periods,
                config.start_error,
            )
            for mode in ("adaptive", "fixed")
        }
    return runs


def summary(runs: dict[str, dict[str, EventTrace]]) -> dict[str, Any]:
    """The summary.json content: per variant and mode, error per period and settling."""
    out: dict[str, Any] = {}
    for variant, modes in runs.items():
        out[variant] = {}
        for mode, trace in modes.items():
            err = trace.error_pct()
            rising = trace.rising()
            out[variant][mode] = {
                "error_pct": [round(e, 6) for e in err],
                "settle_2": settle_period(err, 2.0),
                "settle_10": settle_period(err, 10.0),
                "a": [list(e.a) for e in rising],
                "b": [list(e.b) for e in rising],
                "c": [list(e.c) for e in rising],
                "u_applied": [e.u_applied for e in rising],
                "stopped": trace.stopped,
            }
    return out


def _estimates(variant: str, trace: EventTrace, sym: str) -> list[tuple[str, list[float], str]]:
    """The curves of Fig. 5 for one variant: (label, values per period, line style)."""
    rising = trace.rising()
    idx = 0 if variant == "1Mo-1Me-1Ad" else 1
    main = [getattr(e, sym)[idx] for e in rising]
    hat = {"a": r"\hat a", "b": r"\hat b", "c": r"\hat c"}[sym]
    curves = [(f"{variant} ${hat}_{idx + 1}$", main, "-")]
    if variant == "2Mo-2Me-1Ad":
        third = [getattr(e, sym)[2] for e in rising]
        if sym == "b":
            curves.append((f"{variant} $-{hat}_3$", [-v for v in third], ":"))
        else:
            curves.append((f"{variant} ${hat}_3$", third, ":"))
    return curves


def plot_figures(runs: dict[str, dict[str, EventTrace]], out_dir: Path, config: ReproduceConfig) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    start = f"start {100 * config.start_error:+.0f} %"
    about = (f"plant: point mass m = {config.m:g} kg, c = {config.c:g} N m s/rad, l = 1 m; "
             "no IMU noise (seed n/a)")

    def finish(fig: Any, ax: Any, name: str, title: str, ylabel: str) -> None:
        from matplotlib.ticker import MaxNLocator

        if "error" in ylabel:  # the ±2 % (paper) and ±5 % bands
            ax.axhspan(-5.0, 5.0, color="0.85", alpha=0.5, lw=0, label="±5 %")
            ax.axhspan(-2.0, 2.0, color="0.65", alpha=0.5, lw=0, label="±2 %")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(title + "\n" + about, fontsize=9)
        ax.set_xlabel("swing period")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=9)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)

    for letter, variant in zip("abc", VARIANTS, strict=True):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for mode, style, label in (("fixed", "--", "non-adaptive"), ("adaptive", "-", "adaptive")):
            err = runs[variant][mode].error_pct()
            ax.plot(range(len(err)), err, style, marker="o", ms=3.5, color=COLORS[variant] if mode == "adaptive" else "k", label=label)
        ax.axhline(0.0, color="0.5", lw=0.7)
        finish(fig, ax, f"fig4{letter}.png", f"Fig. 4({letter}) {variant}: adaptive vs non-adaptive ({start})", "energy error (%)")

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for variant in VARIANTS:
        err = runs[variant]["adaptive"].error_pct()
        ax.plot(range(len(err)), err, marker="o", ms=3.5, color=COLORS[variant], label=variant)
    ax.axhline(0.0, color="0.5", lw=0.7)
    finish(fig, ax, "fig4d.png", f"Fig. 4(d) all adaptive controllers ({start})", "energy error (%)")

    for letter, sym, ylabel in (("a", "a", r"$\hat a$"), ("b", "b", r"$\hat b$  (second half: $-\hat b_3$)"), ("c", "c", r"$\hat c$ (affine offset, J)")):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        drawn: set[int] = set()
        for variant in VARIANTS:
            for label, values, style in _estimates(variant, runs[variant]["adaptive"], sym):
                ax.plot(range(len(values)), values, style, marker=".", color=COLORS[variant], label=label)
            model = 1 if variant == "1Mo-1Me-1Ad" else 2  # the projection bounds that hold it
            if model not in drawn:
                drawn.add(model)
                for i, side in enumerate(("lo", "hi")):
                    ax.axhline(float(getattr(config.params, f"{sym}{model}_{side}")),
                               color=COLORS[variant], lw=2.5, alpha=0.35,
                               label=f"bounds of model {model}" if i == 0 else None)
        what = {"a": "Fig. 5(a)", "b": "Fig. 5(b)", "c": "Extra: the affine offset"}[letter]
        finish(fig, ax, f"fig5{letter}.png", f"{what} adaptation of {ylabel.split('  ')[0]} per swing", ylabel)
    return paths


def reproduce(out_dir: Path, config: ReproduceConfig | None = None) -> dict[str, Any]:
    """Run everything, write the PNGs, summary.json and run.json; return the summary."""
    config = config if config is not None else default_config()
    runs = run_all(config)
    result = summary(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    plot_figures(runs, out_dir, config)
    (out_dir / "summary.json").write_text(json.dumps(result, indent=1) + "\n")
    run_info = {
        "plant": {"m": config.m, "c": config.c, "length": config.length},
        "periods": config.periods,
        "start_error": config.start_error,
        "energy_mass": config.energy_mass,
        "params": params_to_mapping(config.params),
    }
    (out_dir / "run.json").write_text(json.dumps(run_info, indent=1) + "\n")
    return result

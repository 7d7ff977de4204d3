"""The bench rig of Sec. 4.2-4.3: its trials, their summary and Fig. 7-8.

Trials as in Sec. 4.3: 1Mo-1Me-1Ad with z = theta' (z0 = 3.14 rad/s),
a = 0.7, b = 0.1546, lambda_a = 0.2, lambda_b = 0.8, a in [0.7, 1],
b in [0.15, 0.3], starting at rest at theta = 0, one-way cable (u >= 0),
BNO055 at 100 Hz with noise, exponential filter. Five noise seeds per added
mass, adaptive and non-adaptive; the figures show mean +- 1 sd per swing.
With ``RigSetup.plant`` (a fitted plant.json) the trials run that plant
instead of the bar and its added masses.

What a trial is lives here; what runs it is injected (a RigTrialRunner):
`legswing sim rig` and `sim laws` pass the SIH stack's
(legswing.host.twin.rig_sim.run_sih_trial: the firmware's App and core
against legswing_sih's plant, IMU and motor, as `twin --target native`).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from legswing.sim.imu import ImuConfig
from legswing.sim.motor import MotorConfig
from legswing.sim.plant import RigConfig
from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PlantParameters
from legswing.sim.pool import process_pool
from legswing.sim.reference.params import Params, Perf, Variant, default_params, validate

RIG_MASSES = (0.3, 0.5)  # kg, paper Sec. 4.3
RIG_SEEDS = (0, 1, 2, 3, 4)  # five trials per mass, paper Sec. 4.3
FILTER_ALPHA = 0.5  # exponential filter gain at 100 Hz, assumed (paper ref. [39] gives none)
# Learning rate of the affine offset on the rig. The paper re-tuned lambda_a,
# lambda_b for hardware; likewise the simulation's offset step is too eager
# for a noisy rig whose b is above its bounds (docs/simulation.md measures
# 0.2, 0.5, 1.5): 0.5 is the rig's value.
RIG_LAMBDA_C = 0.5
RIG_C_SCALE = 1.0  # the rig's tuning (docs/simulation.md) uses the unscaled offset
# Upper b bound that holds the rig's own b (0.49-0.71 rad/s per N*m, above the
# paper's 0.3): the new laws run with it (docs/laws.md, tick level).
RIG_B_HI = 1.0


def rig_params(motor: MotorConfig, base: Params | None = None) -> Params:
    """The controller of Sec. 4.3 on top of ``base`` (default: the firmware defaults)."""
    base = base if base is not None else default_params()
    limit = motor.joint_limit()
    p = dataclasses.replace(
        base,
        variant=Variant.V1MO_1ME_1AD,
        perf=Perf.OMEGA,
        z0=3.14,
        a1=0.7, b1=0.1546, a1_lo=0.7, a1_hi=1.0, b1_lo=0.15, b1_hi=0.3,
        lambda_a=0.2, lambda_b=0.8, lambda_c=RIG_LAMBDA_C, c_scale=RIG_C_SCALE,
        u_min=0.0, u_max=limit, torque_limit=limit,  # the cable only pulls
        alpha_theta=FILTER_ALPHA, alpha_omega=FILTER_ALPHA,
    )
    status = validate(p)
    if status != 0:
        raise ValueError(f"rig parameters do not validate: {status.name}")
    return p


@dataclass(frozen=True)
class RigTrial:
    """Per-swing results of one trial."""

    added_mass: float
    seed: int
    adaptive: bool
    error_pct: list[float]  # signed % error of z at each swing (0 = the start)
    torque: list[float]  # pulse torque applied at each swing (N*m)
    t: list[float]  # time of each swing's event (s)
    a: list[float]  # a-hat after each swing
    b: list[float]  # b-hat after each swing
    c: list[float] = dataclasses.field(default_factory=list)  # c-hat after each swing
    # projection bounds of model 1: name -> (lo, hi), for the figures
    bounds: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    noise: str = ""  # the IMU model, for the figures' titles
    case: str = ""  # the plant: "0.5kg" (the bar + added mass) or the fitted plant's label

    @property
    def label(self) -> str:
        return self.case or f"{self.added_mass:g}kg"


@dataclass(frozen=True)
class RigSetup:
    rig: RigConfig = RigConfig()
    motor: MotorConfig = MotorConfig()
    imu: ImuConfig = ImuConfig()
    base: Params | None = None
    duration_s: float = 30.0
    overrides: tuple[tuple[str, float], ...] = ()  # applied over rig_params (a law's values)
    plant: PlantParameters | None = None  # a fitted plant instead of rig + added mass
    plant_label: str = "fitted plant"  # its name in the tables and figures
    initial: tuple[float, float] = (0.0, 0.0)  # theta (rad), omega (rad/s): at rest
    coulomb_smoothing: float = DEFAULT_COULOMB_SMOOTHING  # eps of the plant's tanh(theta'/eps) (rad/s)


# Runs one trial: (setup, added mass, seed, adaptive) -> RigTrial. A
# top-level function, so that it reaches the worker processes.
RigTrialRunner = Callable[[RigSetup, float, int, bool], RigTrial]


def rig_plant(setup: RigSetup, added_mass: float) -> PlantParameters:
    """The plant of a trial: ``setup.plant``, else the bar with ``added_mass``."""
    if setup.plant is not None:
        return setup.plant
    return PlantParameters.of_pendulum(dataclasses.replace(setup.rig, added_mass=added_mass).pendulum())


def trial_params(setup: RigSetup, adaptive: bool) -> Params:
    """The controller of one trial: rig_params, adaptive or not, the overrides applied."""
    p = dataclasses.replace(rig_params(setup.motor, setup.base), adaptive=int(adaptive))
    if setup.overrides:
        p = dataclasses.replace(p, **{k: type(getattr(p, k))(v) for k, v in setup.overrides})
        status = validate(p)
        if status != 0:
            raise ValueError(f"rig parameters with overrides do not validate: {status.name}")
    return p


def trial_from_events(setup: RigSetup, added_mass: float, seed: int, adaptive: bool, p: Params, *,
                      z: list[float], torque: list[float], t: list[float], a: list[float],
                      b: list[float], c: list[float]) -> RigTrial:
    """The RigTrial of the controller's pulses (start and crossings): z, torque, time and estimates."""
    bounds = {k: (float(getattr(p, f"{k}1_lo")), float(getattr(p, f"{k}1_hi"))) for k in "abc"}
    imu = setup.imu
    return RigTrial(
        added_mass, seed, adaptive,
        [float(100.0 * (v - p.z0) / p.z0) for v in z],
        [float(v) for v in torque], [float(v) for v in t],
        [float(v) for v in a], [float(v) for v in b], [float(v) for v in c], bounds,
        f"IMU noise sd {imu.theta_noise_sd:.2g} rad, {imu.omega_noise_sd:.2g} rad/s",
        setup.plant_label if setup.plant is not None else "",
    )


def _job(args: tuple[RigTrialRunner, RigSetup, float, int, bool]) -> RigTrial:
    runner, *rest = args
    return runner(*rest)  # type: ignore[arg-type]


def run_rig(
    setup: RigSetup,
    runner: RigTrialRunner,
    masses: tuple[float, ...] = RIG_MASSES,
    seeds: tuple[int, ...] = RIG_SEEDS,
    workers: int | None = None,
    progress: bool = True,
) -> list[RigTrial]:
    """Every (mass, seed, adaptive) trial; deterministic whatever ``workers``.

    With ``setup.plant`` the masses are not used: one plant, every seed.
    """
    if setup.plant is not None:
        masses = (0.0,)
    jobs = [(runner, setup, m, s, ad) for m in masses for ad in (True, False) for s in seeds]
    n = (os.cpu_count() or 1) if workers is None else workers
    from tqdm import tqdm  # the trials take seconds: show their progress

    bar = tqdm(total=len(jobs), desc="rig trials", unit="trial", file=sys.stderr,
               disable=not progress)
    try:
        if n <= 1:
            out = []
            for j in jobs:
                out.append(_job(j))
                bar.update(1)
            return out
        with process_pool(n) as pool:
            results = []
            for trial in pool.map(_job, jobs):  # in order: deterministic whatever n
                results.append(trial)
                bar.update(1)
            return results
    finally:
        bar.close()


def _stack(series: list[list[float]]) -> np.ndarray:
    n = min(len(s) for s in series)
    return np.array([s[:n] for s in series], dtype=float)


def cases(trials: list[RigTrial]) -> list[str]:
    """The trials' plants, by added mass (a fitted plant has one)."""
    first: dict[str, RigTrial] = {}
    for t in sorted(trials, key=lambda t: t.added_mass):
        first.setdefault(t.label, t)
    return list(first)


def summarize(trials: list[RigTrial], tail: int = 10) -> dict[str, Any]:
    """Mean and sd per swing, and the mean |error| of the last ``tail`` swings."""
    out: dict[str, Any] = {}
    for case in cases(trials):
        for adaptive in (True, False):
            sel = [t for t in trials if t.label == case and t.adaptive == adaptive]
            err = _stack([t.error_pct for t in sel])
            tq = _stack([t.torque for t in sel])
            key = f"{case}/{'adaptive' if adaptive else 'fixed'}"
            out[key] = {
                "error_pct_mean": err.mean(axis=0).round(4).tolist(),
                "error_pct_sd": err.std(axis=0, ddof=1).round(4).tolist(),
                "torque_mean": tq.mean(axis=0).round(4).tolist(),
                "torque_sd": tq.std(axis=0, ddof=1).round(4).tolist(),
                "tail_abs_error_pct": float(np.abs(err[:, -tail:]).mean().round(3)),
                "tail_torque_sd": float(tq[:, -tail:].std(axis=1, ddof=1).mean().round(4)),
                "a_final": [round(t.a[-1], 4) for t in sel],
                "b_final": [round(t.b[-1], 4) for t in sel],
                "gain_final": [round(t.a[-1] / t.b[-1], 4) for t in sel],
            }
    return out


def plot_rig(trials: list[RigTrial], out_dir: Path) -> list[Path]:
    """fig7_error_torque.png and fig8_parameters.png, laid out as the paper's.

    Fig. 7: error and torque per swing, mean ± 1 sd over the seeds, over the ±2 %
    and ±5 % bands; Fig. 8: â, b̂ and ĉ per swing, one line per trial, with
    their projection bounds (orange) and the non-adaptive values (dashed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    masses = cases(trials)
    seeds = sorted({t.seed for t in trials})
    noise = "; ".join(sorted({t.noise for t in trials if t.noise})) or "IMU noise: default model"
    fitted = any(t.case for t in trials)
    plant = masses[0] if fitted else "bench rig (0.6 m bar + added mass)"
    about = (f"plant: {plant}; SIH stack; variant 1Mo-1Me-1Ad; seeds "
             f"{seeds[0]}..{seeds[-1]}; {noise}")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, axes = plt.subplots(2, len(masses), figsize=(11, 7.4), sharex=True, squeeze=False)
    panel = iter("abcd")
    for row, (field, label) in enumerate((("error_pct", "error (%)"), ("torque", "torque (N m)"))):
        for col, mass in enumerate(masses):
            ax = axes[row][col]
            if row == 0:
                ax.axhspan(-5.0, 5.0, color="0.85", alpha=0.5, lw=0, label="±5 %")
                ax.axhspan(-2.0, 2.0, color="0.65", alpha=0.5, lw=0, label="±2 %")
            for adaptive, color, style, marker, name in (
                    (False, "tab:blue", "--", "s", "non-adaptive"),
                    (True, "tab:red", "-", "o", "adaptive (1Mo-1Me-1Ad)")):
                sel = [t for t in trials if t.label == mass and t.adaptive == adaptive]
                data = _stack([getattr(t, field) for t in sel])
                k = np.arange(data.shape[1])
                mean, sd = data.mean(axis=0), data.std(axis=0, ddof=1)
                ax.plot(k, mean, style, color=color, marker=marker, ms=3, label=name, lw=1.6)
                ax.fill_between(k, mean - sd, mean + sd, color=color, alpha=0.2, lw=0)
            if row == 0:
                ax.axhline(0.0, color="k", lw=0.6)
                ax.set_ylim(-40, 40)
                ax.annotate("iteration 0: -100 % (at rest)", (0.02, 0.04), xycoords="axes fraction", fontsize=8)
            ax.set_title(f"({next(panel)}) {_case_title(mass)}", fontsize=10)
            ax.set_ylabel(label)
            if row == 1:
                ax.set_xlabel("iteration (swing)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Rig: error and torque per swing, mean $\\pm$ 1 sd over the seeds (cf. paper Fig. 7)\n"
                 + about, fontsize=10)
    paths.append(_save(fig, out_dir / "fig7_error_torque.png"))

    fig, axes = plt.subplots(3, len(masses), figsize=(11, 9), sharex=True, squeeze=False)
    panel = iter("abcdef")
    fixed = {"a": 0.7, "b": 0.1546, "c": 0.0}  # rig_params(): a1, b1 (default), c starts at 0
    for row, (field, label) in enumerate((("a", r"$\hat a$"), ("b", r"$\hat b$"), ("c", r"$\hat c$"))):
        for col, mass in enumerate(masses):
            ax = axes[row][col]
            learned = [t for t in trials if t.label == mass and t.adaptive]
            for t in learned:
                values = getattr(t, field)
                ax.step(np.arange(len(values)), values, where="post", lw=1.3, label=f"seed {t.seed}")
            lo_hi = learned[0].bounds.get(field) if learned and learned[0].bounds else None
            if lo_hi is not None:
                for i, v in enumerate(lo_hi):
                    ax.axhline(v, color="tab:orange", lw=2.5, alpha=0.45,
                               label="projection bounds" if i == 0 else None)
            ax.axhline(fixed[field], color="k", ls="--", lw=1.0, label="non-adaptive / initial")
            ax.set_title(f"({next(panel)}) {_case_title(mass)}", fontsize=10)
            ax.set_ylabel(label)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            if row == 2:
                ax.set_xlabel("iteration (swing)")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, ncol=2)
    fig.suptitle("Rig: adapted parameters per swing, one line per trial (cf. paper Fig. 8)\n" + about,
                 fontsize=10)
    paths.append(_save(fig, out_dir / "fig8_parameters.png"))
    return paths


def _case_title(case: str) -> str:
    return f"added mass {case.removesuffix('kg')} kg" if case.endswith("kg") else case


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

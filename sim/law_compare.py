"""Compare the core's control laws over the box, at event level (issue 15).

Every preset of legswing.sim.law_preset.COMPARE_PRESETS runs every variant
on the m x c grid of the paper's box, from +30 % and -30 % starts without
noise, and from +30 % with omega noise of each stated sd over five seeds,
on the native engine. Per law and noise level the table gives:

- within 2 % by period 10: the share of runs with |error| < 2 % at every
  period from 10 on (noise-free: the convergence goal; with noise: the
  share that stays in the band);
- worst settling period to 2 % (noise-free; '-' if some run never settles);
- worst overshoot: the largest error past the target after the start (%);
- torque used: the mean over runs of the mean |U| per pulse (N*m);
- RMS and mean |error| from period 10 on (%), beside the deadbeat floor
  a * 2 sigma / omega0 of the true plant.

The baseline is the paper's law with the paper's bounds; every other row
runs with bounds from the box (a, b and the offset c: linearize.with_bounds);
the RLS families run again with their initial covariance shaped by that box
("box P0": rls_p0_shape = 1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legswing.sim.imu import crossing_noise_factor
from legswing.sim.law_preset import COMPARE_PRESETS, FAMILIES, SENSOR_KF, LawFamily, LawPreset
from legswing.sim.reference.params import Params
from legswing.sim.rig import (  # b <= 1 holds the rig's b
    RIG_B_HI,
    RigSetup,
    RigTrial,
    RigTrialRunner,
)
from legswing.sim.sweep_grid import Plants, SweepSpec, SweepTable, box_grid, family_laws
from legswing.sim.sweep_run import BlockRunner, run_sweep_spec

NOISES = (0.02, 0.05)  # rad/s on the measured omega at the event
SEEDS = (0, 1, 2, 3, 4)
TAIL_FROM = 10  # "from period 10 on"
BAND_PCT = 2.0
OMEGA0 = 3.14  # rad/s: the target speed (z0 = 0.5 m_hat l_hat^2 omega0^2)
# Rows with noise fit the filter to it (law_preset.SENSOR_KF); noise-free
# rows keep the core's defaults (r 0.1, gate 1.5), whose resets speed the start.
TRUE_A = {"1Mo-1Me-1Ad": 0.9485, "2Mo-2Me-1Ad": 0.9740, "2Mo-2Me-2Ad": 0.9740}  # simulation.md


@dataclass(frozen=True)
class Setting:
    """One row family of the comparison: a preset applied over the base parameters."""

    label: str
    family: LawFamily
    params: Params


@dataclass(frozen=True)
class LawRow:
    label: str
    variant: str
    noise: float
    runs: int
    within_share: float  # runs with |error| < 2 % at every period >= 10
    worst_settle: int | None  # None: some run never settles (noise-free rows)
    worst_overshoot_pct: float
    torque: float  # mean of mean |U| per pulse (N*m)
    rms_pct: float  # from period 10 on
    mean_abs_pct: float
    floor_pct: float  # a * 2 sigma / omega0 (0 without noise)


def kf_r_for(noise: float, params: Params) -> float:
    """The Kalman filter's measurement sd in z units: dz = m_hat l_hat^2 omega0 d(omega)."""
    return params.m_hat * params.l_hat * params.l_hat * OMEGA0 * noise


def settings(base: Params | None = None,
             presets: tuple[LawPreset, ...] = COMPARE_PRESETS) -> list[Setting]:
    """The presets over ``base``: by default the baseline (paper's law and bounds),
    every family with bounds from the box, RLS with a box-shaped covariance."""
    base = base if base is not None else Params()
    return [Setting(p.label, p.family, p.apply(base)) for p in presets]


def run_setting(setting: Setting, noise: float, grid: int, periods: int,
                workers: int | None, plants: Plants | None = None, engine: str = "native",
                block_runner: BlockRunner | None = None) -> SweepTable:
    """One setting over the box's grid, or over ``plants`` (drawn from a fit).

    ``engine`` "sih" (plants with Coulomb friction, offset or delay) runs
    each on the SIH stack through ``block_runner`` (sweep_run.run_sweep_spec).
    """
    params = setting.params
    if noise > 0.0:
        r_sd = kf_r_for(noise, params)
        params = dataclasses.replace(params, kf_r_sd=r_sd, kf_q_sd=SENSOR_KF.q_over_r * r_sd,
                                     kf_gate=SENSOR_KF.gate)
    spec = SweepSpec(
        params, plants if plants is not None else box_grid(grid), laws=family_laws(setting.family),
        start_errors=(0.3, -0.3) if noise == 0.0 else (0.3,),
        seeds=(0,) if noise == 0.0 else SEEDS, noise_sd=noise, periods=periods,
    )
    return run_sweep_spec(spec, engine, workers=workers, block_runner=block_runner)


def _law_rows(table: SweepTable, law: int) -> np.ndarray:
    spec = table.spec
    return np.concatenate([table.select(law, e, s) for e in range(len(spec.start_errors))
                           for s in range(len(spec.seeds))])


def summarize(setting: Setting, noise: float, table: SweepTable) -> list[LawRow]:
    rows = []
    for law, spec_law in enumerate(table.spec.laws):
        variant = spec_law.variant
        idx = _law_rows(table, law)
        err = table.error_pct[idx]
        tail = err[:, TAIL_FROM:]
        within = np.all(np.abs(tail) < BAND_PCT, axis=1)  # NaN (stopped) is outside
        settle = table.columns["settle_2"][idx]
        rows.append(LawRow(
            setting.label, variant, noise, len(idx), float(within.mean()),
            int(settle.max()) if (settle >= 0).all() else None,
            float(table.columns["overshoot_pct"][idx].max()),
            float(table.columns["mean_abs_torque"][idx].mean()),
            float(np.sqrt(np.nanmean(tail * tail))), float(np.nanmean(np.abs(tail))),
            100.0 * TRUE_A[variant] * 2.0 * noise / OMEGA0,
        ))
    return rows


def format_rows(rows: list[LawRow]) -> str:
    """A markdown table, one line per (setting, variant, noise)."""
    head = ("| law | variant | noise (rad/s) | runs | within 2 % from 10 | worst settle | "
            "worst overshoot % | torque N m | RMS % from 10 | floor % |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        settle = "-" if r.worst_settle is None else str(r.worst_settle)
        floor = "-" if r.noise == 0.0 else f"{r.floor_pct:.2f}"
        lines.append(
            f"| {r.label} | {r.variant} | {r.noise:g} | {r.runs} | {100 * r.within_share:.1f} % | "
            f"{settle if r.noise == 0.0 else ''} | {r.worst_overshoot_pct:.1f} | {r.torque:.3f} | "
            f"{r.rms_pct:.2f} | {floor} |"
        )
    return "\n".join(lines)


def heatmaps(tables: dict[str, SweepTable], out_dir: Path, noise: float) -> list[Path]:
    """Per metric a PNG: rows = settings, columns = variants, over m x c.

    Noise-free: settling period to 2 % (worst of the two starts; red =
    never), worst overshoot, mean |U|. With noise: RMS error from period 10
    over the seeds.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = (("settle_2", "settling period to 2 % (red: never)"),
               ("overshoot_pct", "worst overshoot (%)"),
               ("mean_abs_torque", "mean |U| per pulse (N m)")) if noise == 0.0 else \
        (("rms", f"RMS error from period {TAIL_FROM}, noise {noise:g} rad/s (%)"),)
    paths = []
    labels = list(tables)
    first = tables[labels[0]]
    shape = first.spec.plants.grid_shape
    assert shape is not None
    ms = first.spec.plants.m.reshape(shape)[:, 0]
    cs = first.spec.plants.c.reshape(shape)[0, :]
    dm, dc = 0.5 * (ms[1] - ms[0]), 0.5 * (cs[1] - cs[0])
    extent = (cs[0] - dc, cs[-1] + dc, ms[0] - dm, ms[-1] + dm)
    for key, title in metrics:
        grids = {label: [_plant_metric(tables[label], law, key) for law in range(3)] for label in labels}
        finite = np.concatenate([g[np.isfinite(g)] for gs in grids.values() for g in gs])
        vmax = float(tables[labels[0]].spec.periods) if key == "settle_2" else float(finite.max())
        fig, axes = plt.subplots(len(labels), 3, figsize=(11, 2.6 * len(labels)), sharex=True,
                                 sharey=True, constrained_layout=True, squeeze=False)
        cmap = plt.get_cmap("viridis").with_extremes(bad="#d62728")
        image = None
        for i, label in enumerate(labels):
            for j in range(3):
                ax = axes[i][j]
                image = ax.imshow(np.ma.masked_invalid(grids[label][j].reshape(shape)), origin="lower",
                                  aspect="auto", extent=extent, cmap=cmap, vmin=0.0, vmax=vmax)
                ax.set_title(f"{tables[label].law_names[j]}\n{label}", fontsize=8)
                ax.plot([0.0889], [1.889], marker="x", color="white", ms=6, mew=2)
                if i == len(labels) - 1:
                    ax.set_xlabel("plant damping c (N m s/rad)")
                if j == 0:
                    ax.set_ylabel("plant mass m (kg)")
        assert image is not None
        fig.colorbar(image, ax=axes, shrink=0.6, label=title)
        suffix = "" if noise == 0.0 else f"_noise{noise:g}"
        path = out_dir / f"laws_{key}{suffix}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def _plant_metric(table: SweepTable, law: int, key: str) -> np.ndarray:
    """Per plant, over starts and seeds: worst settle / overshoot, mean torque, RMS."""
    spec = table.spec
    sel = [table.select(law, e, s) for e in range(len(spec.start_errors)) for s in range(len(spec.seeds))]
    if key == "rms":
        tails = np.stack([table.error_pct[r, TAIL_FROM:] for r in sel])  # (runs, plants, periods)
        return np.sqrt(np.nanmean(tails * tails, axis=(0, 2)))
    vals = np.stack([table.columns[key][r] for r in sel]).astype(float)
    if key == "settle_2":
        out = vals.max(axis=0)
        out[(vals < 0).any(axis=0)] = math.nan
        return out
    return vals.mean(axis=0) if key == "mean_abs_torque" else vals.max(axis=0)


def compare(out_dir: Path, grid: int = 11, periods: int = 30, noises: tuple[float, ...] = NOISES,
            workers: int | None = None, plants: Plants | None = None, engine: str = "native",
            block_runner: BlockRunner | None = None) -> tuple[str, list[Path]]:
    """Run everything; return the markdown table and the figure paths.

    ``plants`` (drawn from a fitted plant) replace the box's grid; they have
    no m x c grid, so no heat maps. With noise on the sih engine the noise
    is the SIH IMU's per sample (legswing.host.twin.sweep_sih), not per event.
    """
    rows: list[LawRow] = []
    figures: list[Path] = []
    for noise in (0.0, *noises):
        tables = {}
        for setting in settings():
            table = run_setting(setting, noise, grid, periods, workers, plants, engine,
                                block_runner)
            tables[setting.label] = table
            rows += summarize(setting, noise, table)
        if plants is None:
            figures += heatmaps(tables, out_dir, noise)
    return format_rows(rows), figures


# --- tick level: the bench rig (sim/rig.py: 100 Hz IMU with noise, 7:1 drive, one-way cable) ----



@dataclass(frozen=True)
class RigRow:
    label: str
    mass: float
    trials: int
    settle_worst: int | None  # swing after which |error| < 2 % stays; None: some trial never
    within_share: float  # trials with |error| < 2 % at every swing from 10 on
    worst_overshoot_pct: float  # above the target after the start from rest (-100 %)
    torque: float  # mean |U| per pulse (N*m)
    mean_abs_tail_pct: float  # last 10 swings
    saturated_share: float  # pulses at the drive's limit or at the cable's zero
    case: str = ""  # a fitted plant's label ("": the bar with ``mass`` added)


def rig_settings() -> list[tuple[str, dict[str, float]]]:
    """The paper's rig controller, and the new laws with b bounds that hold the rig's b."""
    wide = {"b1_hi": RIG_B_HI}
    r_sd = crossing_noise_factor(2) * 0.05  # z = omega: the rig IMU's 0.05 rad/s, interpolated
    rls = {"law": float(FAMILIES["rls"].law)}
    kf = {"meas_filter": float(FAMILIES["rls-kf"].meas_filter), "kf_r_sd": r_sd,
          "kf_q_sd": SENSOR_KF.q_over_r * r_sd, "kf_gate": SENSOR_KF.gate}
    return [
        ("gradient (paper rig)", {}),
        ("gradient, b <= 1", wide),
        ("rls, paper rig bounds", rls),
        ("rls, b <= 1", {**rls, **wide}),
        ("rls-kf, b <= 1", {**rls, **wide, **kf}),
        ("rls-kf, b <= 1, box P0", {**rls, **wide, **kf, "rls_p0_shape": 1.0}),
    ]


def _rig_trial(job: tuple[RigTrialRunner, str, dict[str, float], float, int, float,
                          RigSetup]) -> tuple[str, float, RigTrial]:
    runner, label, values, mass, seed, duration, base = job
    setup = dataclasses.replace(base, duration_s=duration, overrides=tuple(values.items()))
    return label, mass, runner(setup, mass, seed, True)


def compare_rig(runner: RigTrialRunner, masses: tuple[float, ...] = (0.3, 0.5),
                seeds: tuple[int, ...] = SEEDS, duration: float = 30.0, workers: int | None = None,
                base: RigSetup | None = None) -> list[RigRow]:
    """Every rig setting on the rig's added masses, or on ``base.plant`` (a fitted plant).

    ``runner`` runs a trial (legswing.host.twin.rig_sim.run_sih_trial: the SIH stack);
    each setting's values go over ``base`` (default: RigSetup()).
    """
    from concurrent.futures import ProcessPoolExecutor

    from legswing.sim.motor import MotorConfig

    base = base if base is not None else RigSetup()
    limit = MotorConfig().joint_limit()
    if base.plant is not None:
        masses = (0.0,)
    jobs = [(runner, label, values, m, s, duration, base) for label, values in rig_settings()
            for m in masses for s in seeds]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        trials = list(pool.map(_rig_trial, jobs))
    rows = []
    for label, _ in rig_settings():
        for m in masses:
            sel = [t for lab, mass, t in trials if lab == label and mass == m]
            settles, within, over, torque, tail, sat = [], [], [], [], [], []
            for t in sel:
                err = np.asarray(t.error_pct[1:])  # swings 1.. (0 is the start from rest)
                inside = np.abs(err) < BAND_PCT
                k = len(err)
                while k > 0 and inside[k - 1]:
                    k -= 1
                settles.append(k + 1 if k < len(err) else None)
                within.append(bool(inside[TAIL_FROM - 1:].all()))
                over.append(float(max(0.0, err.max())))
                u = np.abs(np.asarray(t.torque[1:]))
                torque.append(float(u.mean()))
                tail.append(float(np.abs(err[-10:]).mean()))
                sat.append(float(((u >= limit * (1 - 1e-9)) | (u <= 0.0)).mean()))
            rows.append(RigRow(
                label, m, len(sel),
                None if any(s is None for s in settles) else max(s for s in settles if s is not None),
                float(np.mean(within)), max(over), float(np.mean(torque)), float(np.mean(tail)),
                float(np.mean(sat)), sel[0].case if sel else "",
            ))
    return rows


def format_rig_rows(rows: list[RigRow]) -> str:
    head = ("| law | added mass kg (or plant) | trials | worst settle (swing) | within 2 % from swing 10 | "
            "worst overshoot % | torque N m | mean abs error last 10 % | pulses saturated |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        settle = "-" if r.settle_worst is None else str(r.settle_worst)
        lines.append(f"| {r.label} | {r.case or f'{r.mass:g}'} | {r.trials} | {settle} | {100 * r.within_share:.0f} % | "
                     f"{r.worst_overshoot_pct:.1f} | {r.torque:.3f} | {r.mean_abs_tail_pct:.2f} | "
                     f"{100 * r.saturated_share:.0f} % |")
    return "\n".join(lines)

"""``legswing fit``: recordings in, ``fit-<stamp>/plant.json`` and a figure out.

The fitting itself is :mod:`legswing.sim.plant_fit`; this module reads the
inputs onto one uniform time grid and writes the results.

Inputs:

- a legswing run folder (logged, decoded or twin): ``ticks.csv``'s t_us,
  theta (rad), omega (rad/s) and u_applied (the joint torque the core applied,
  N*m), the torque held until its next report; rows with fresh = 0 repeat an
  old IMU sample and are not compared against;
- any CSV, with ``CsvColumns`` naming the time (s), angle (rad, zero at the
  bottom, counter-clockwise positive, multi-turn allowed), rate (rad/s) and
  torque columns, in SI units; the torque's unit is the recording's. Rows
  that repeat a stale sample are not compared against (:func:`stale_samples`).

Irregular steps are resampled to the median step: angle and rate
interpolated linearly, torque held (it is a command).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from legswing.host.errors import UserError
from legswing.host.run.outputs import output_dir
from legswing.sim.plant_fit import FitOptions, FitResult, Recording, fit_plant, fit_predictions
from legswing.sim.plant_model import PARAMETER_NAMES, plant_document, write_plant_json
from legswing.sim.plant_swings import swing_table

TICKS_CSV = "ticks.csv"
RUN_COLUMNS = ("t_us", "theta", "omega", "fresh", "u_applied", "acted")
TICK_S = 1e-3  # the firmware's control tick (s)
MIN_SECONDS = 2.0  # shorter recordings cannot hold a fit window


@dataclass(frozen=True)
class CsvColumns:
    time: str
    angle: str
    rate: str
    torque: str


def read_recording(path: Path, columns: CsvColumns | None = None) -> Recording:
    """A run folder or (with ``columns``) a CSV as a :class:`Recording`; UserError if neither."""
    import pandas as pd

    if path.is_dir():
        csv = path / TICKS_CSV
        if not csv.is_file():
            raise UserError(f"{path}: a folder without {TICKS_CSV}: give a legswing run folder")
        frame = _read_csv(csv, usecols=lambda c: c in RUN_COLUMNS)
        missing = [c for c in RUN_COLUMNS if c not in frame.columns]
        if missing:
            raise UserError(f"{csv}: no column {missing[0]!r}: not a legswing ticks.csv")
        t_us = frame["t_us"].to_numpy(dtype=np.int64)
        t = np.concatenate(([0], np.cumsum(np.diff(t_us) & 0xFFFFFFFF))) / 1e6
        torque = held_torque(frame["u_applied"].to_numpy(dtype=float),
                             frame["acted"].fillna(0).to_numpy() == 1, _pulse_ticks(path))
        valid = frame["fresh"].fillna(0).to_numpy() == 1
        return _on_grid(str(path), t, frame["theta"].to_numpy(float), frame["omega"].to_numpy(float),
                        torque, valid)
    if columns is None:
        raise UserError(f"{path}: a CSV needs --time, --angle, --rate and --torque naming its columns")
    frame = _read_csv(path)
    names = (columns.time, columns.angle, columns.rate, columns.torque)
    for name in names:
        if name not in frame.columns:
            raise UserError(f"{path}: no column {name!r}; it has {', '.join(map(str, frame.columns[:12]))}")
    data = frame[list(names)].apply(pd.to_numeric, errors="coerce").dropna()
    if len(data) < 10:
        raise UserError(f"{path}: fewer than 10 rows with numbers in {', '.join(names)}")
    arr = data.to_numpy(float)
    return _on_grid(str(path), arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3],
                    ~stale_samples(arr[:, 0], arr[:, 1], arr[:, 2]))


def stale_samples(t: np.ndarray, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Rows that repeat the previous angle and rate while the rate says the angle moved.

    A recorder that logs faster than its sensor repeats the last sample; a
    quantised angle also repeats, legitimately, while the pendulum moves less
    than one count per step. The angle's count is its smallest nonzero step
    in the file; a repeat is stale only when |rate| * step exceeds two of
    them (one would let the angle's own noise make a fresh sample look stale).
    """
    stale = np.zeros(len(t), bool)
    if len(t) < 3:
        return stale
    d_theta = np.abs(np.diff(theta))
    moved = d_theta[d_theta > 0]
    count = float(moved.min()) if moved.size else 0.0
    same = (np.diff(theta) == 0) & (np.diff(omega) == 0)
    stale[1:] = same & (np.abs(omega[1:]) * np.abs(np.diff(t)) > 2.0 * count)
    return stale


def _read_csv(path: Path, **kwargs: Any) -> Any:
    """pandas.read_csv with its parse errors as one-line UserErrors."""
    import pandas as pd

    try:
        return pd.read_csv(path, **kwargs)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"{path}: not a readable CSV ({first})") from None


def held_torque(reported: np.ndarray, acted: np.ndarray, pulse_ticks: int | None = None) -> np.ndarray:
    """The torque of every tick from the ticks that report it (NaN elsewhere).

    A new pulse is reported on its tick (acted); its end is seen only at the
    next frame's snapshot, up to 4 ticks later. Holding the old value until
    then adds up to 4 ms to every 100 ms pulse (+4 % of I and G on the twin's
    rig runs). The end is put where the pulse's duration (``pulse_ticks``,
    the run's t_s) says, when the reports agree; else midway between the last
    tick that showed the old value and the first that shows the new one.
    """
    rows = np.flatnonzero(np.isfinite(reported))
    out = np.zeros(len(reported))
    if rows.size == 0:
        return out
    starts = np.flatnonzero(acted)
    for i, j in zip(rows[:-1], rows[1:]):
        old, new = reported[i], reported[j]
        change = j if (acted[j] or old == new) else i + 1 + (j - i) // 2
        if not acted[j] and old != new and pulse_ticks is not None:
            before = starts[starts <= i]
            if before.size and i < before[-1] + pulse_ticks <= j:
                change = int(before[-1] + pulse_ticks)
        out[i:change] = old
        out[change:j] = new
    out[rows[-1]:] = reported[rows[-1]]
    return out


def _pulse_ticks(run: Path) -> int | None:
    """The run's pulse duration in 1 kHz ticks, from run.json; None if it does not say.

    t_s, or ident_pulse_s in an identification trial (ident = 1).
    """
    import json

    try:
        params = json.loads((run / "run.json").read_text(encoding="utf-8"))["params"]
        t_s = params["ident_pulse_s"] if params.get("ident", 0) == 1 else params["t_s"]
        return int(round(float(t_s) / TICK_S)) if float(t_s) > 0 else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _on_grid(name: str, t: np.ndarray, theta: np.ndarray, omega: np.ndarray, torque: np.ndarray,
             valid: np.ndarray | None) -> Recording:
    order = np.argsort(t, kind="stable")
    t, theta, omega, torque = t[order], theta[order], omega[order], torque[order]
    keep = np.concatenate(([True], np.diff(t) > 0))  # repeated time stamps: the first
    t, theta, omega, torque = t[keep], theta[keep], omega[keep], torque[keep]
    valid = None if valid is None else valid[order][keep]
    ok = np.isfinite(theta) & np.isfinite(omega) & np.isfinite(torque)
    if valid is not None:
        ok &= valid
    if ok.sum() < 10:
        raise UserError(f"{name}: fewer than 10 samples with angle, rate and torque")
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise UserError(f"{name}: the time column does not increase")
    if t[-1] - t[0] < MIN_SECONDS:
        raise UserError(f"{name}: {t[-1] - t[0]:.2f} s recorded; the fit needs at least {MIN_SECONDS:g} s")
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1)
    th = np.interp(grid, t[ok], theta[ok])
    om = np.interp(grid, t[ok], omega[ok])
    tq = np.nan_to_num(torque, nan=0.0)[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)]
    # Compared: grid points within a usual sample spacing of a fresh sample (a 100 Hz
    # IMU in a 1 kHz log: interpolated between its samples, 2e-4 rad off at 3 rad/s),
    # not the stretches where the sensor went stale.
    t_ok = t[ok]
    spacing = float(np.median(np.diff(t_ok)))
    nearest = np.clip(np.searchsorted(t_ok, grid), 1, len(t_ok) - 1)
    gap = np.minimum(np.abs(t_ok[nearest] - grid), np.abs(t_ok[nearest - 1] - grid))
    return Recording(name, dt, th, om, tq, gap <= max(0.5 * dt, spacing) + 1e-12)


def common_step(recs: Sequence[Recording]) -> list[Recording]:
    """Every recording on the first one's step (angle and rate interpolated, torque held)."""
    dt = recs[0].dt
    out = [recs[0]]
    for r in recs[1:]:
        if abs(r.dt - dt) <= 1e-9 * dt:
            out.append(r)
            continue
        t = r.dt * np.arange(len(r.theta))
        grid = dt * np.arange(int(t[-1] / dt) + 1)
        idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
        out.append(Recording(r.name, dt, np.interp(grid, t, r.theta), np.interp(grid, t, r.omega),
                             r.torque[idx], r.mask()[idx]))
    return out


def swings_of_fit(result: FitResult, recs: Sequence[Recording], opts: FitOptions) -> list[dict[str, Any]]:
    """Per swing of every recording: measured against predicted (plant_swings.swing_table)."""
    rows: list[dict[str, Any]] = []
    for rec, (name, _, pth, pom) in zip(recs, fit_predictions(result, recs, opts)):
        rows += swing_table(result.parameters, name, rec.dt, rec.theta, rec.omega, pth, pom)
    return rows


def result_document(result: FitResult, opts: FitOptions, sources: Sequence[str],
                    torque_unit: str, swings: Sequence[dict[str, Any]] = ()) -> dict[str, Any]:
    notes = ["torque is in the recording's unit: a torque gain scales inertia, gravity_moment, "
             "viscous and coulomb together and is not identifiable from motion alone",
             "sd from the Jacobian of the window simulation error, the variance times the "
             "residuals' correlation time along a window (fit.sd_inflation); approximate"]
    if not result.inertia_identified:
        notes.append("the torque never varied independently of the state: inertia is not "
                     "identified, only the ratios to it (ratios_to_inertia)")
    if not result.residuals_white:
        notes.append(f"the residuals are not white in {result.windows_not_white} windows "
                     "(Ljung-Box at 20 ms steps, p < 0.005): the model misses something these "
                     "recordings show")
    if result.windows_unstable:
        notes.append(f"{len(result.windows_unstable)} windows left out that an open-loop replay "
                     "cannot follow (a start-state error grows > "
                     f"{opts.unstable_gain:g}x: balanced near the top)")
    unstable = set(result.windows_unstable)
    extra = {
        "sources": list(sources),
        "not_identified": result.not_identified,
        "terms_without_effect": result.terms_without_effect,
        "residuals_white": result.residuals_white,
        "windows_not_white": result.windows_not_white,
        "torque_retimed_s": result.torque_retimed_s,
        "torque_clipped_samples": result.torque_clipped_samples,
        "windows_left_out": [{"recording": r, "start_sample": s,
                              "reason": "unstable" if (r, s) in unstable else "outlier"}
                             for r, s in result.windows_left_out],
        "ratios_to_inertia": result.ratios,
        "correlations": result.correlations,
        "start_equation_error": {n: getattr(result.start, n) for n in PARAMETER_NAMES},
        "residuals": {"theta_rms_rad": result.rms_theta, "omega_rms_rad_s": result.rms_omega,
                      "per_window": result.window_rms, "per_swing": list(swings)},
        "fit": {"window_s": opts.window_s, "step_s": opts.step_s, "max_delay_s": opts.max_delay_s,
                "torque_limit": opts.torque_limit,
                "evaluations": result.nfev, "sd_inflation": result.sd_inflation,
                "removal_tested": result.removal_tested},
        "notes": notes,
    }
    return plant_document(result.values(), result.sd, opts.coulomb_smoothing, torque_unit, extra)


def plot_fit(path: Path, result: FitResult, recs: Sequence[Recording], opts: FitOptions,
             seconds: float = 10.0) -> None:
    """Measured against predicted theta and theta', the first ``seconds`` of each recording."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    preds = fit_predictions(result, recs, opts)
    fig, axes = plt.subplots(2 * len(recs), 1, figsize=(9, 3.2 * len(recs)), sharex=True,
                             squeeze=False)
    for k, (rec, (name, t, pth, pom)) in enumerate(zip(recs, preds)):
        show = t <= t[0] + seconds
        ok = show & np.isfinite(pth)
        for ax, meas, pred, label in ((axes[2 * k, 0], rec.theta, pth, "theta (rad)"),
                                      (axes[2 * k + 1, 0], rec.omega, pom, "theta' (rad/s)")):
            ax.plot(t[show], meas[show], color="0.55", lw=1.0, label="measured")
            ax.plot(t[ok], pred[ok], "-", lw=0.9, color="C1", label="predicted")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[2 * k, 0].set_title(f"{Path(name).name}: {opts.window_s:g} s windows from the measured state",
                                 fontsize=9)
        axes[2 * k, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_energy(path: Path, swings: Sequence[dict[str, Any]], torque_unit: str) -> None:
    """Energy and peak speed per swing, measured against predicted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_w) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    k = np.arange(len(swings))
    for ax, key, label in ((ax_e, "energy", f"energy ({torque_unit}*rad)"),
                           (ax_w, "peak_rate", "peak |theta'| (rad/s)")):
        unit = "" if key == "energy" else "_rad_s"
        ax.plot(k, [s[f"{key}_measured{unit}"] for s in swings], "o", ms=3.5, color="0.4",
                label="measured")
        ax.plot(k, [s[f"{key}_predicted{unit}"] for s in swings], "x", ms=4.5, color="C1",
                label="predicted")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax_e.set_title("per swing (turning point to turning point), every recording in order", fontsize=9)
    ax_e.legend(fontsize=8)
    ax_w.set_xlabel("swing")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_fit(paths: Sequence[Path], out: Path, columns: CsvColumns | None = None,
            opts: FitOptions | None = None, torque_unit: str = "N*m") -> tuple[Path, FitResult]:
    """Read, fit, write DIR/fit-<stamp>/plant.json, fit.png and fit_energy.png; the folder and the fit."""
    opts = opts or FitOptions()
    recs = common_step([read_recording(p, columns) for p in paths])
    try:
        result = fit_plant(recs, opts)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    swings = swings_of_fit(result, recs, opts)
    folder = output_dir(out, "fit")  # DIR/fit-<stamp>-N, never an existing one
    write_plant_json(folder / "plant.json",
                     result_document(result, opts, [str(p) for p in paths], torque_unit, swings))
    plot_fit(folder / "fit.png", result, recs, opts)
    plot_energy(folder / "fit_energy.png", swings, torque_unit)
    return folder, result


def summary(result: FitResult, torque_unit: str = "N*m") -> list[str]:
    """The fit as printed lines: value +- sd unit, or why there is none."""
    from legswing.sim.plant_model import unit_of

    lines = []
    for n in PARAMETER_NAMES:
        v, sd = getattr(result.parameters, n), result.sd[n]
        unit = unit_of(n, torque_unit)
        if n in result.not_identified:
            lines.append(f"{n}: not identified by this data")
        elif sd is None:
            why = "given"
            if n in result.terms_without_effect:
                why = ("no effect: a refit without it fits as well"
                       if n in result.removal_tested else "no effect in a first fit")
            lines.append(f"{n}: held at {v:.6g} {unit} ({why})")
        else:
            tag = "  (no effect: within 2 sd of 0)" if n in result.terms_without_effect else ""
            lines.append(f"{n}: {v:.6g} +- {sd:.2g} {unit}{tag}")
    for name, r in result.ratios.items():
        lines.append(f"{name}: {r['value']:.6g} +- {r['sd'] or 0.0:.2g}")
    lines.append(f"residual RMS: theta {result.rms_theta:.3g} rad, theta' {result.rms_omega:.3g} rad/s")
    if not result.residuals_white:
        lines.append(f"model flagged: residuals not white in {result.windows_not_white} of "
                     f"{len(result.window_rms)} windows")
    if result.windows_unstable:
        lines.append(f"left out: {len(result.windows_unstable)} windows an open-loop replay "
                     "cannot follow (near the top)")
    others = len(result.windows_left_out) - len(result.windows_unstable)
    if others > 0:
        lines.append(f"left out: {others} windows far above the median residual "
                     "(an external torque, a start the replay cannot follow)")
    if result.torque_retimed_s > 0:
        lines.append(f"torque re-timed {1e3 * result.torque_retimed_s:.3g} ms earlier (logged late)")
    if result.torque_clipped_samples:
        lines.append(f"torque clipped to the limit on {result.torque_clipped_samples} samples")
    return lines

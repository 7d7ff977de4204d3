"""``legswing compare RUN --plant PLANT.json``: a run against the twin of its fitted plant.

Two predictions of every decision of one trial of the run, each against
what the run measured:

- **open loop** (the plant alone): from the measured state at the previous
  decision (a local quadratic fit of the fresh IMU samples within
  ``STATE_FIT_S``), the run's recorded torque (held per tick, delayed as the
  plant says) drives the plant to the next event; the firmware core
  (``legswing._native.replay``) measures z on that predicted stream, sampled
  at the run's own fresh ticks, after seeing the measured stream for
  ``WARM_S`` (its filters carry the same history). Error: z measured - z
  predicted.
- **closed loop** (plant and controller): the twin of the fitted plant
  (:func:`legswing.host.twin.rig_sim.run_sih_loop`: the firmware's App and
  core with the parameters in force at the trial's Start, the SIH plant,
  drive and IMU, a noise-free sensor at the run's rate) swings it from the
  measured state at the Start; per swing z, pulse torque and estimates
  against the run's.

The run's own measurement noise, per decision: the IMU's noise is estimated
from the run (:func:`sensor_noise`: third differences of the fresh samples,
robust to the swing); ``draws`` copies of the run with that much noise added
are compared as above (open loop: the core re-measures z and the start
state from the noisier stream; closed loop: the re-run's sensor draws that
noise). The sd over the copies of each decision's error is what noise of the
run's size alone moves it by. The band is ``k`` of those sd, with k chosen
so that noise alone keeps *every* decision compared (after swing
``AFTER_SWING``) inside with probability ``CONFIDENCE``: shared out over the
N decisions (Bonferroni), from Student's t with draws - 1 degrees of
freedom since the sd is estimated from the copies (:func:`band_factor`:
4.2 for 44 decisions and 32 draws); a fixed 3 sd would fail a perfect model
on one of 88 decisions about one trial in five. An error within the band is
"within the run's own measurement noise".
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from legswing.host.analysis.fit import held_torque
from legswing.host.analysis.params_export import params_at_trial
from legswing.host.errors import UserError
from legswing.host.run.load import LoadedRun, load_run
from legswing.host.run.outputs import output_dir
from legswing.host.run.swings import SwingTracker, models_of
from legswing.host.twin.rig_sim import RigSimError, SihLoop, run_sih_loop
from legswing.host.wire.codec import Op
from legswing.sim.imu import ImuConfig
from legswing.sim.plant import TICK_S
from legswing.sim.plant_model import (
    PlantFileError,
    PlantParameters,
    delayed_torque,
    read_plant_json,
    simulate_windows,
)
from legswing.sim.reference.params import (
    Params,
    param_values,
    params_from_mapping,
    params_to_mapping,
)

CONFIDENCE = 0.99  # noise alone keeps every decision of a trial inside the band this often
AFTER_SWING = 3.0  # the decisions judged: after the third swing (the start's transient is over)
STATE_FIT_S = 0.05  # s either side of a window's start: the fresh samples its state is fitted to
WARM_S = 0.3  # s of measured stream the core sees before a window's predicted one
TAIL_S = 0.5  # s simulated past the measured event: the predicted one may come later
MATCH_TICKS = 40  # a predicted event this close (ticks) to the measured one is the same event
DRAWS = 16  # noisy copies of the run for the noise band
CSV_NAME = "compare.csv"
FIGURE_NAME = "compare.png"
COLUMNS = ("swing", "event", "t_s", "z_meas", "z_open", "err_open", "sd_open", "within_open",
           "z_closed", "err_closed", "sd_closed", "within_closed", "u_meas", "u_closed",
           "a_meas", "a_closed", "b_meas", "b_closed", "c_meas", "c_closed")


@dataclass(frozen=True)
class SensorNoise:
    theta_sd: float  # rad, one fresh sample's
    omega_sd: float  # rad/s
    rate_hz: float  # fresh samples per second


@dataclass
class Comparison:
    """Per decision of the trial: measured, open-loop and closed-loop z and the noise bands."""

    run: Path
    trial: int
    noise: SensorNoise
    model: int  # the first model the variant adapts (1 or 2): its a, b, c per swing
    rows: list[dict[str, Any]] = field(default_factory=list)
    closed_faulted: bool = False
    band: dict[str, float] = field(default_factory=dict)  # k per kind (open, closed)

    def judged(self, kind: str, after: float = AFTER_SWING) -> list[dict[str, Any]]:
        """The events after swing ``after`` that the run measured: each must be predicted
        (a prediction without the event, or without a noise sd, is outside the band)."""
        return [r for r in self.rows if r["swing"] > after and r["event"] != 0
                and r["z_meas"] is not None]

    def errors(self, kind: str, after: float = AFTER_SWING) -> np.ndarray:
        return np.array([r[f"err_{kind}"] for r in self.rows if r["swing"] > after
                         and r[f"err_{kind}"] is not None], dtype=float)

    def within(self, kind: str, after: float = AFTER_SWING) -> tuple[int, int]:
        """(decisions within the band, decisions compared) after swing ``after``."""
        flags = [r[f"within_{kind}"] for r in self.judged(kind, after)]
        return sum(int(f) for f in flags), len(flags)

    def worst_sd(self, kind: str) -> float:
        """The largest |error| / sd of the decisions judged (nan if none)."""
        return max((abs(r[f"err_{kind}"]) / r[f"sd_{kind}"] if r[f"err_{kind}"] is not None
                    and r[f"sd_{kind}"] else math.inf for r in self.judged(kind)),
                   default=math.nan)


def band_factor(decisions: int, draws: int, confidence: float = CONFIDENCE) -> float:
    """k such that N Gaussian errors all lie within k of their sd estimated from ``draws``
    copies with probability ``confidence``: each within k with probability
    1 - (1 - confidence) / N (Bonferroni), k from Student's t with draws - 1 degrees of
    freedom (the sd is itself an estimate)."""
    from scipy.stats import t as student

    p = 1.0 - (1.0 - confidence) / (2.0 * max(decisions, 1))
    return float(student.ppf(p, df=max(draws - 1, 1)))


def sensor_noise(theta: np.ndarray, omega: np.ndarray, fresh: np.ndarray) -> SensorNoise:
    """The IMU's noise from the run itself: the robust sd of third differences of the fresh
    samples, divided by sqrt(20) (a third difference of white noise has variance 20 sd^2; the
    swing's own third difference at 100 Hz is ~1e-4 of it)."""
    idx = np.flatnonzero(fresh)
    if idx.size < 20:
        raise UserError("fewer than 20 fresh IMU samples: not enough to tell the sensor's noise")

    def sd(x: np.ndarray) -> float:
        d3 = np.diff(x[idx], 3)
        return float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / math.sqrt(20.0))

    spacing = max(1, int(round(float(np.median(np.diff(idx))))))  # ticks between fresh samples
    return SensorNoise(sd(theta), sd(omega), 1.0 / (spacing * TICK_S))


def _state_at(t_idx: int, theta: np.ndarray, omega: np.ndarray, fresh_idx: np.ndarray) -> tuple[float, float]:
    """theta, omega at tick ``t_idx`` from a quadratic through the fresh samples near it."""
    half = int(round(STATE_FIT_S / TICK_S))
    near = fresh_idx[(fresh_idx >= t_idx - half) & (fresh_idx <= t_idx + half)]
    if near.size < 4:
        return float(theta[t_idx]), float(omega[t_idx])
    x = (near - t_idx) * TICK_S
    th = np.polyfit(x, theta[near], 2)
    om = np.polyfit(x, omega[near], 2)
    return float(th[-1]), float(om[-1])


def _held(values: np.ndarray, fresh: np.ndarray) -> np.ndarray:
    """``values`` at the fresh ticks, held over the ticks between (the sensor's hold)."""
    idx = np.where(fresh, np.arange(len(values)), 0)
    np.maximum.accumulate(idx, out=idx)
    return values[idx]


@dataclass(frozen=True)
class _Trial:
    run: LoadedRun
    lo: int  # first tick row of the trial
    hi: int  # one past its last
    params: Params
    decisions: list[int]  # tick rows of the trial's decisions, in order
    swings: list[dict[str, Any]]  # the matching swings.csv rows


def _trial(run: LoadedRun, trial: int | None) -> _Trial:
    ticks = run.ticks
    trials = [int(t) for t in sorted(set(run.swings["trial"].dropna().astype(int))) if t > 0]
    if not trials:
        raise UserError(f"{run.path}: no trial in this run (no accepted Start): nothing to compare")
    chosen = trials[0] if trial is None else trial
    if chosen not in trials:
        raise UserError(f"{run.path}: no trial {chosen}; it has {', '.join(map(str, trials))}")
    rows = np.flatnonzero(ticks["trial"].to_numpy() == chosen)
    lo, hi = int(rows[0]), int(rows[-1]) + 1
    try:
        params = params_from_mapping(dict(params_at_trial(run.path, chosen).values))
    except ValueError as exc:
        raise UserError(f"{run.path}: the parameters in force at trial {chosen}: {exc}") from None
    dec = (ticks["event"].fillna(0).to_numpy() != 0) | (ticks["acted"].fillna(0).to_numpy() == 1) \
        | (ticks["adapted"].fillna(0).to_numpy() != 0)
    decisions = [int(i) for i in np.flatnonzero(dec[lo:hi]) + lo]
    swings = [dict(r) for r in run.swings[run.swings["trial"] == chosen].to_dict("records")]
    if len(swings) != len(decisions):
        raise UserError(f"{run.path}: swings.csv has {len(swings)} decisions of trial {chosen}, "
                        f"ticks.csv {len(decisions)}: re-decode the run")
    if len([s for s in swings if s["event"] == 1]) < 2:
        raise UserError(f"{run.path}: trial {chosen} has fewer than 2 swings: nothing to compare")
    return _Trial(run, lo, hi, params, decisions, swings)


class _Stream:
    """The trial's sensor stream, recorded or with noise added, and the recorded torque."""

    def __init__(self, t_us: np.ndarray, theta: np.ndarray, omega: np.ndarray, fresh: np.ndarray,
                 torque: np.ndarray) -> None:
        self.t_us, self.theta, self.omega, self.fresh, self.torque = t_us, theta, omega, fresh, torque
        self.fresh_idx = np.flatnonzero(fresh)

    def noisy(self, noise: SensorNoise, rng: np.random.Generator) -> _Stream:
        n = len(self.theta)
        th = self.theta + _held(rng.normal(0.0, noise.theta_sd, n), self.fresh)
        om = self.omega + _held(rng.normal(0.0, noise.omega_sd, n), self.fresh)
        return _Stream(self.t_us, th, om, self.fresh, self.torque)


def _replay(params: Params, s: _Stream, theta: np.ndarray, omega: np.ndarray, lo: int,
            hi: int) -> dict[str, np.ndarray]:
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    out: dict[str, np.ndarray] = _native.replay(
        param_values(params), np.ascontiguousarray(s.t_us[lo:hi], dtype=np.uint32),
        np.ascontiguousarray(theta), np.ascontiguousarray(omega),
        np.ascontiguousarray(s.fresh[lo:hi], dtype=np.uint8))
    return out


def _event_near(out: Mapping[str, np.ndarray], offset: int, tick: int, direction: int,
                after: int) -> float | None:
    """z of the event of ``direction`` in a replay starting at ``offset`` nearest ``tick``."""
    ev = np.flatnonzero(np.asarray(out["event"]) == direction) + offset
    ev = ev[(ev > after) & (np.abs(ev - tick) <= MATCH_TICKS)]
    if ev.size == 0:
        return None
    best = int(ev[np.argmin(np.abs(ev - tick))])
    return float(out["z"][best - offset])


def _open_loop(trial: _Trial, plant: PlantParameters, eps: float, s: _Stream) -> list[float | None]:
    """z predicted at each decision with an event, from the previous decision (None: first)."""
    p = trial.params
    warm = int(round(WARM_S / TICK_S))
    tail = int(round(TAIL_S / TICK_S))
    n_all = len(s.theta)
    delayed = delayed_torque(s.torque, plant.torque_delay / TICK_S)
    starts, ends, states = [], [], []
    for j in range(1, len(trial.decisions)):
        if trial.swings[j]["event"] == 0:
            continue
        s0, e = trial.decisions[j - 1], trial.decisions[j]
        starts.append((j, s0))
        ends.append(min(e + tail, n_all - 1))
        states.append(_state_at(s0, s.theta, s.omega, s.fresh_idx))
    out: list[float | None] = [None] * len(trial.decisions)
    if not starts:
        return out
    length = max(end - s0 for (_, s0), end in zip(starts, ends))
    torque = np.zeros((len(starts), length))
    for w, ((_, s0), end) in enumerate(zip(starts, ends)):
        torque[w, : end - s0] = delayed[s0:end]
    th, om = simulate_windows(plant.as_array(), np.array([x[0] for x in states]),
                              np.array([x[1] for x in states]), torque, TICK_S, eps)
    for w, ((j, s0), end) in enumerate(zip(starts, ends)):
        lo = max(trial.lo - warm, s0 - warm, 0)
        pred_th = np.concatenate([s.theta[lo : s0 + 1], th[w, 1 : end - s0 + 1]])
        pred_om = np.concatenate([s.omega[lo : s0 + 1], om[w, 1 : end - s0 + 1]])
        fresh = s.fresh[lo : end + 1]
        pred_th, pred_om = _held(pred_th, fresh), _held(pred_om, fresh)
        replay = _replay(p, s, pred_th, pred_om, lo, end + 1)
        direction = int(trial.swings[j]["event"])
        out[j] = _first_event(replay, lo, direction, s0)
    return out


def _first_event(out: Mapping[str, np.ndarray], offset: int, direction: int,
                 after: int) -> float | None:
    """z of the first event of ``direction`` after tick ``after`` in a replay from ``offset``
    (None: the prediction has none within its tail, TAIL_S past the measured one)."""
    ev = np.flatnonzero(np.asarray(out["event"]) == direction) + offset
    ev = ev[ev > after]
    return float(out["z"][int(ev[0]) - offset]) if ev.size else None


def _measured_z(trial: _Trial, s: _Stream) -> list[float | None]:
    """z the core measures at each decision on stream ``s`` (a noisy copy of the run's)."""
    warm = int(round(WARM_S / TICK_S))
    lo = max(trial.lo - warm, 0)
    out = _replay(trial.params, s, s.theta[lo : trial.hi], s.omega[lo : trial.hi], lo, trial.hi)
    zs: list[float | None] = []
    for j, tick in enumerate(trial.decisions):
        direction = int(trial.swings[j]["event"])
        zs.append(None if direction == 0 else _event_near(out, lo, tick, direction, lo))
    return zs


# The closed loop's ticks: the trial's own length times this, plus SLACK_S (a re-run
# whose swings come later still has them all).
LENGTH_MARGIN = 1.25
SLACK_S = 2.0
# A decision's ticks.csv columns (host/run/swings.py's SwingTracker reads them by name).
_ESTIMATES = tuple((f"{k}{m}", k, m - 1) for m in (1, 2, 3) for k in "abc")


def _closed_loop_rows(trial: _Trial, plant: PlantParameters, eps: float,
                      imu: ImuConfig, swings: int, initial: tuple[float, float]) -> tuple[
                          dict[float, dict[str, Any]], SihLoop]:
    """The twin's re-run of the trial up to its ``swings``-th rising crossing, per swing."""
    ticks = int(LENGTH_MARGIN * (trial.hi - trial.lo) + SLACK_S / TICK_S)
    try:
        result = run_sih_loop(trial.params, plant, initial, imu, ticks, eps, "compare")
    except RigSimError as exc:
        raise UserError(f"the twin of the fitted plant cannot re-run the trial: {exc}") from None
    tracker = SwingTracker(params_to_mapping(trial.params))
    tracker.command(int(Op.START), 0, 0.0, 0)
    rows = {}
    rising = 0
    for tick, d in result.decisions:
        if rising >= swings:
            break
        decision: dict[str, Any] = {
            "event": d.event, "acted": d.acted, "adapted": d.adapted, "z": d.z,
            "pred_error": d.pred_error, "u_cmd": d.u_cmd, "u_applied": d.u_applied,
            **{name: getattr(d, k)[i] for name, k, i in _ESTIMATES}}
        row = tracker.row(tick * 1000, decision)
        rows[float(row["swing"])] = row
        rising += int(d.event == 1)
    return rows, result


def _f(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _spread(values: Sequence[float | None]) -> float | None:
    """The sd of the values there are (None with fewer than 3)."""
    ok = [v for v in values if v is not None]
    return float(np.std(ok, ddof=1)) if len(ok) >= 3 else None


def compare_run(run_path: Path, plant_path: Path, trial: int | None = None, draws: int = DRAWS,
                seed: int = 0) -> Comparison:
    """The comparison of one trial of ``run_path`` with the plant of ``plant_path``."""
    try:
        plant_file = read_plant_json(plant_path)
        plant = plant_file.parameters_or_error()
    except PlantFileError as exc:
        raise UserError(str(exc)) from None
    if not (run_path / "ticks.csv").is_file():
        raise UserError(f"{run_path}: not a run folder (no ticks.csv): give a folder that "
                        "`legswing log` or `legswing twin` wrote")
    run = load_run(run_path)
    tr = _trial(run, trial)
    ticks = run.ticks
    fresh = ticks["fresh"].fillna(0).to_numpy() == 1
    theta = ticks["theta"].ffill().fillna(0.0).to_numpy(dtype=float)
    omega = ticks["omega"].ffill().fillna(0.0).to_numpy(dtype=float)
    t_s = tr.params.t_s
    torque = held_torque(ticks["u_applied"].to_numpy(dtype=float),
                         ticks["acted"].fillna(0).to_numpy() == 1, int(round(t_s / TICK_S)))
    t_us = ticks["t_us"].fillna(0).to_numpy(dtype=np.int64) & 0xFFFFFFFF
    stream = _Stream(t_us, theta, omega, fresh, torque)
    noise = sensor_noise(theta[tr.lo : tr.hi], omega[tr.lo : tr.hi], fresh[tr.lo : tr.hi])
    eps = plant_file.coulomb_smoothing
    z_meas = [_f(s["z"]) for s in tr.swings]
    z_open = _open_loop(tr, plant, eps, stream)
    rng = np.random.default_rng(seed)
    open_draws = []
    for _ in range(draws):
        noisy = stream.noisy(noise, rng)
        open_draws.append([None if a is None or b is None else a - b for a, b in
                           zip(_measured_z(tr, noisy), _open_loop(tr, plant, eps, noisy))])
    # closed loop: from the state at the Start, as many swings as the trial has
    rising = sum(1 for s in tr.swings if s["event"] == 1)
    initial = _state_at(tr.lo, theta, omega, stream.fresh_idx)
    quiet = ImuConfig(rate_hz=noise.rate_hz, theta_noise_sd=0.0, omega_noise_sd=0.0)
    closed, result = _closed_loop_rows(tr, plant, eps, quiet, rising, initial)
    closed_draws = [
        _closed_loop_rows(tr, plant, eps, ImuConfig(rate_hz=noise.rate_hz,
                                                    theta_noise_sd=noise.theta_sd,
                                                    omega_noise_sd=noise.omega_sd,
                                                    seed=seed + 1 + k), rising, initial)[0]
        for k in range(draws)]
    model = models_of(tr.params.variant)[0]
    cmp = Comparison(run_path, int(tr.swings[0]["trial"]), noise, model,
                     closed_faulted=result.faulted)
    for j, sw in enumerate(tr.swings):
        swing = float(sw["swing"])
        zm = z_meas[j]
        zo = z_open[j]
        err_o = None if zm is None or zo is None else zm - zo
        sd_o = _spread([d[j] for d in open_draws])
        c = closed.get(swing)
        zc = _f(c["z"]) if c else None
        err_c = None if zm is None or zc is None or sw["event"] == 0 else zm - zc
        sd_c = _spread([_f(d[swing]["z"]) for d in closed_draws if swing in d])
        cmp.rows.append({
            "swing": swing, "event": int(sw["event"]), "t_s": _f(sw["t_s"]) or 0.0,
            "z_meas": zm, "z_open": zo, "err_open": err_o, "sd_open": sd_o,
            "within_open": None,
            "z_closed": zc, "err_closed": err_c, "sd_closed": sd_c,
            "within_closed": None,
            "u_meas": _f(sw["u_applied"]) if int(sw["acted"] or 0) else None,
            "u_closed": (_f(c["u_applied"]) if c and int(c["acted"] or 0) else None),
            **{f"{k}_meas": _f(sw[f"{k}{model}"]) for k in "abc"},
            **{f"{k}_closed": (_f(c[f"{k}{model}"]) if c else None) for k in "abc"},
        })
    for kind in ("open", "closed"):
        k = cmp.band[kind] = band_factor(len(cmp.judged(kind)), draws)
        for r in cmp.rows:
            err, sd = r[f"err_{kind}"], r[f"sd_{kind}"]
            if r["event"] != 0 and r["z_meas"] is not None:
                r[f"within_{kind}"] = err is not None and sd is not None and abs(err) <= k * sd
    return cmp


def write_comparison(cmp: Comparison, out: Path) -> Path:
    """DIR/compare-<stamp>/compare.csv and compare.png; the folder."""
    folder = output_dir(out, "compare")
    with open(folder / CSV_NAME, "x", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        for r in cmp.rows:
            writer.writerow(["" if r[c] is None else (int(r[c]) if isinstance(r[c], bool) else r[c])
                             for c in COLUMNS])
    plot_comparison(cmp, folder / FIGURE_NAME)
    return folder


def plot_comparison(cmp: Comparison, path: Path) -> None:
    """z, pulse torque and the estimate per swing: measured, open and closed loop, noise bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in cmp.rows if r["event"] != 0 or r["swing"] == 0]
    sw = np.array([r["swing"] for r in rows])

    def col(name: str) -> np.ndarray:
        return np.array([np.nan if r[name] is None else float(r[name]) for r in rows])

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax = axes[0]
    ax.plot(sw, col("z_meas"), "o", color="0.3", ms=4, label="measured")
    zo, so = col("z_open"), col("sd_open")
    ko, kc = cmp.band.get("open", 3.0), cmp.band.get("closed", 3.0)
    ax.errorbar(sw + 0.05, zo, yerr=ko * so, fmt="s", ms=3, color="C1", lw=0.8,
                label=f"open loop, +-{ko:.2g} sd of the noise")
    zc, sc = col("z_closed"), col("sd_closed")
    ax.errorbar(sw - 0.05, zc, yerr=kc * sc, fmt="^", ms=3, color="C0", lw=0.8,
                label=f"closed loop, +-{kc:.2g} sd of the noise")
    ax.set_ylabel("z")
    ax.legend(fontsize=8)
    ax.set_title(f"{cmp.run.name}, trial {cmp.trial}: measured against the twin of the fitted plant",
                 fontsize=9)
    axes[1].plot(sw, col("u_meas"), "o", color="0.3", ms=4, label="measured")
    axes[1].plot(sw - 0.05, col("u_closed"), "^", color="C0", ms=3, label="closed loop")
    axes[1].set_ylabel("pulse torque (N*m)")
    axes[1].legend(fontsize=8)
    axes[2].plot(sw, col("b_meas"), "o-", color="0.3", ms=3, label="measured")
    axes[2].plot(sw, col("b_closed"), "^-", color="C0", ms=3, label="closed loop")
    axes[2].set_ylabel(f"b{cmp.model} estimate")
    axes[2].set_xlabel("swing")
    axes[2].legend(fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(cmp: Comparison) -> list[str]:
    """The table and the prediction errors as printed lines."""

    def fmt(x: Any, spec: str = ".4g") -> str:
        return "-" if x is None else (("yes" if x else "NO") if isinstance(x, bool) else format(x, spec))

    ko, kc = cmp.band.get("open", 3.0), cmp.band.get("closed", 3.0)
    lines = [f"{'swing':>6} {'z meas':>9} {'z open':>9} {'err':>9} {'band':>8} {'ok':>3} "
             f"{'z closed':>9} {'err':>9} {'band':>8} {'ok':>3} {'u meas':>7} {'u closed':>8} "
             f"{'a' + str(cmp.model) + ' meas':>8} {'closed':>7} {'b' + str(cmp.model) + ' meas':>8} "
             f"{'closed':>7}"]
    for r in cmp.rows:
        if r["event"] == 0 and r["swing"] != 0:
            continue
        three_o = None if r["sd_open"] is None else ko * r["sd_open"]
        three_c = None if r["sd_closed"] is None else kc * r["sd_closed"]
        lines.append(f"{r['swing']:>6g} {fmt(r['z_meas']):>9} {fmt(r['z_open']):>9} "
                     f"{fmt(r['err_open'], '+.3g'):>9} {fmt(three_o, '.2g'):>8} "
                     f"{fmt(r['within_open']):>3} {fmt(r['z_closed']):>9} "
                     f"{fmt(r['err_closed'], '+.3g'):>9} {fmt(three_c, '.2g'):>8} "
                     f"{fmt(r['within_closed']):>3} {fmt(r['u_meas'], '.3g'):>7} "
                     f"{fmt(r['u_closed'], '.3g'):>8} {fmt(r['a_meas'], '.4f'):>8} "
                     f"{fmt(r['a_closed'], '.4f'):>7} {fmt(r['b_meas'], '.4f'):>8} "
                     f"{fmt(r['b_closed'], '.4f'):>7}")
    n = cmp.noise
    lines.append(f"sensor noise (from the run): theta {n.theta_sd:.3g} rad, omega {n.omega_sd:.3g} "
                 f"rad/s per sample at {n.rate_hz:.0f} Hz")
    for kind, label in (("open", "open loop"), ("closed", "closed loop")):
        err = cmp.errors(kind, after=-1.0)
        inside, total = cmp.within(kind)
        if err.size:
            lines.append(f"{label} prediction error: RMS {math.sqrt(float(np.mean(err ** 2))):.3g}, "
                         f"max {float(np.max(np.abs(err))):.3g} (z units) over {err.size} decisions; "
                         f"after swing {AFTER_SWING:g} within {cmp.band[kind]:.2f} sd of the noise "
                         f"(all inside {100 * CONFIDENCE:g} % of the time by noise alone): "
                         f"{inside}/{total}, worst {cmp.worst_sd(kind):.2f} sd")
    if cmp.closed_faulted:
        lines.append("closed loop: the core faulted in the re-run (zero torque from there)")
    return lines

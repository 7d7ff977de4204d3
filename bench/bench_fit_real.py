"""``legswing fit`` on a real pendulum: fit one recording, predict held-out ones of the same pendulum.

The recordings are DFKI's torque-limited simple pendulum (bench/data/
dfki_simple_pendulum/PROVENANCE.md: repository, commit, files, licence,
trimming): a 0.5 kg mass on a 0.5 m rod driven directly by a T-Motor AK80-6,
its encoder angle, its rate and its own torque estimate, logged at 200-500 Hz
by four different controllers. The fit reads them through the public CSV
path (``read_recording`` with ``--time/--angle/--rate/--torque`` columns)
and fits the trajectory-following swing-up (DDP: feedforward torque that
varies apart from the state, so I is identified). The plant found predicts
the other three: from the measured state at each 2 s window's start, the
recorded torque replayed open loop. Windows an open-loop replay cannot follow
(balanced near the top: a start-state error grows > 10x) are left out and
counted, as the fit does.

Per held-out recording it prints the RMS theta error over 2 s windows, the
per-swing peak-speed error and energy error (median over swings, measured
against predicted), and how many windows were followed; ``--out FIG`` draws
measured against predicted theta and the energy per swing.

    python bench/bench_fit_real.py [--tiny] [--out fit_real.png]

``--tiny``: the first 3 s of the fit recording, 3 evaluations, one held-out
recording (CI: the path, not the numbers).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, before numpy is imported

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from legswing.host.analysis.fit import CsvColumns, read_recording  # noqa: E402
from legswing.sim.plant_fit import (  # noqa: E402
    FitOptions,
    FitResult,
    Recording,
    as_fitted,
    fit_plant,
    predicted_windows,
    unstable_windows,
    window_count,
)
from legswing.sim.plant_model import PARAMETER_NAMES  # noqa: E402
from legswing.sim.plant_swings import swing_table  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "dfki_simple_pendulum"
COLUMNS = CsvColumns(time="time", angle="position", rate="velocity", torque="torque")
FIT = "ddp"
HELD_OUT = ("direct_collocation", "energy_shaping", "sac")
PREDICT_WINDOW_S = 2.0


@dataclasses.dataclass
class Prediction:
    name: str
    rec: Recording
    t: np.ndarray
    theta: np.ndarray  # predicted, NaN where none
    omega: np.ndarray
    windows: int
    followed: int
    swings: list[dict[str, Any]]


def predict(result: FitResult, rec: Recording, fit_opts: FitOptions) -> Prediction:
    """The fitted plant on ``rec`` over 2 s windows from the measured state, as the fit would see it."""
    opts = dataclasses.replace(fit_opts, window_s=PREDICT_WINDOW_S, left_out=frozenset())
    (rec,) = as_fitted(result, [rec], fit_opts)
    unstable = unstable_windows(result.parameters, [rec], opts)
    followed = dataclasses.replace(opts, left_out=unstable)
    windows = window_count([rec], opts)
    ((_, t, pth, pom),) = predicted_windows(result.parameters, [rec], followed)
    swings = swing_table(result.parameters, rec.name, rec.dt, rec.theta, rec.omega, pth, pom)
    return Prediction(Path(rec.name).stem, rec, t, pth, pom, windows, windows - len(unstable), swings)


def report(pred: Prediction) -> None:
    ok = np.isfinite(pred.theta)
    n = pred.name
    print(f"heldout_{n}_windows_followed: {pred.followed} of {pred.windows}")
    if not ok.any():
        return
    err = pred.theta[ok] - pred.rec.theta[ok]
    print(f"heldout_{n}_theta_rms_2s: {np.sqrt(np.mean(err ** 2)):.4f} rad")
    print(f"heldout_{n}_omega_rms_2s: {np.sqrt(np.mean((pred.omega[ok] - pred.rec.omega[ok]) ** 2)):.3f} rad/s")
    if not pred.swings:
        return
    peak = np.array([(s["peak_rate_predicted_rad_s"] - s["peak_rate_measured_rad_s"])
                     / s["peak_rate_measured_rad_s"] for s in pred.swings])
    energy = np.array([(s["energy_predicted"] - s["energy_measured"]) / s["energy_measured"]
                       for s in pred.swings if s["energy_measured"] > 0])
    print(f"heldout_{n}_swings: {len(pred.swings)} swings")
    print(f"heldout_{n}_peak_speed_error_median: {100 * np.median(np.abs(peak)):.1f} %")
    print(f"heldout_{n}_peak_speed_error_max: {100 * np.max(np.abs(peak)):.1f} %")
    print(f"heldout_{n}_energy_error_median: {100 * np.median(np.abs(energy)):.1f} %")
    print(f"heldout_{n}_energy_error_max: {100 * np.max(np.abs(energy)):.1f} %")


def plot(path: Path, preds: list[Prediction]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(preds), 2, figsize=(13, 3.0 * len(preds)), squeeze=False,
                             gridspec_kw={"width_ratios": [3, 1]})
    for (ax, ax_e), pred in zip(axes, preds):
        ok = np.isfinite(pred.theta)
        ax.plot(pred.t, pred.rec.theta, color="0.55", lw=1.0, label="measured")
        ax.plot(pred.t[ok], pred.theta[ok], ".", ms=1.2, color="C1", label="predicted (2 s windows)")
        ax.set_ylabel("theta (rad)")
        ax.set_title(f"{pred.name}: {pred.followed} of {pred.windows} windows followed", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
        e_m = [s["energy_measured"] for s in pred.swings]
        e_p = [s["energy_predicted"] for s in pred.swings]
        ax_e.plot(e_m, e_p, "o", ms=3)
        top = max(e_m + e_p + [1e-9])
        ax_e.plot([0, top], [0, top], "k-", lw=0.6)
        ax_e.set_xlabel("energy per swing, measured (N*m*rad)", fontsize=8)
        ax_e.set_ylabel("predicted", fontsize=8)
        ax_e.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="3 s, 3 evaluations, one held-out (CI)")
    ap.add_argument("--out", type=Path, help="figure: measured against predicted, energy per swing")
    args = ap.parse_args()
    fit_rec = read_recording(DATA / f"{FIT}.csv", COLUMNS)
    opts = FitOptions()
    held = HELD_OUT
    if args.tiny:
        n = int(round(3.0 / fit_rec.dt))
        fit_rec = dataclasses.replace(fit_rec, theta=fit_rec.theta[:n], omega=fit_rec.omega[:n],
                                      torque=fit_rec.torque[:n], valid=fit_rec.mask()[:n])
        opts = dataclasses.replace(opts, max_nfev=3)
        held = HELD_OUT[:1]
    t0 = time.perf_counter()
    result = fit_plant([fit_rec], opts)
    took = time.perf_counter() - t0
    print(f"fit_recording_s: {len(fit_rec.theta) * fit_rec.dt:.1f} s")
    print(f"fit_took: {took:.2f} s")
    for name in PARAMETER_NAMES:
        sd = result.sd[name]
        print(f"fit_{name}: {getattr(result.parameters, name):.5g} {'held' if sd is None else f'+-{sd:.2g}'}")
    print(f"fit_gravity_over_inertia: {result.parameters.gravity_moment / result.parameters.inertia:.4g} 1/s^2")
    print(f"fit_theta_rms: {result.rms_theta:.4f} rad")
    print(f"fit_windows_not_white: {result.windows_not_white} of {len(result.window_rms)}")
    print(f"fit_torque_retimed: {1e3 * result.torque_retimed_s:.3g} ms")
    preds = [predict(result, read_recording(DATA / f"{name}.csv", COLUMNS), opts) for name in held]
    for pred in preds:
        report(pred)
    if args.out:
        plot(args.out, preds)
        print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

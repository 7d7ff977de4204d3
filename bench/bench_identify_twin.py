"""`twin --serve` + `identify` + `fit` on plants nobody tuned to (issue 21, Must show).

For each plant drawn from a box (added mass, inertia, viscous and Coulomb
friction, offset: a plant.json each) and each IMU seed: the served twin of
that plant on a pty (``twin --serve --plant P.json``), ``legswing identify``
against it (its run folder), ``legswing fit`` of that run alone; then the fitted I and G against the truth, and the time the
fitted plant's free decay takes from 1 rad to 0.4 rad against the true
plant's. The first plant with its viscous term switched off (c = 0) must
come back flagged: "viscous" among the terms without effect.

    python bench/bench_identify_twin.py [--tiny] [--plants N] [--seeds S]

Prints ``name: value unit`` lines: per run the errors, then the worst over
all runs and whether every run met the targets (I, G within 2 %, decay time
within 5 %; exit 1 if not). The served twin runs in real time: about
``--max-s`` + 5 s per run, plus the fit. ``--tiny``: one plant, one seed, a
6 s trial (CI: the path, exit 0 whatever the figures).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from legswing.host.analysis.fit import run_fit
from legswing.host.ident.trial import IdentifyError, IdentifyOptions, run_identify
from legswing.host.twin.serve import serve
from legswing.host.twin.twin import TwinOptions
from legswing.sim.plant import RigConfig
from legswing.sim.plant_fit import FitResult
from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PARAMETER_NAMES,
    PlantParameters,
    plant_document,
    simulate,
    write_plant_json,
)

BOX_SEED = 2112  # the plants' draw: not a plant anything was tuned on
# The box (torque in N*m at the joint): the rig's bar with an added mass, its
# inertia off the point-mass value by a factor (where the mass sits), viscous
# and Coulomb friction, and the sensor's zero off gravity's.
MASS_BOX = (0.2, 0.8)  # kg added to the rig's bar (sim/plant.py RigConfig)
INERTIA_FACTOR_BOX = (0.85, 1.15)
VISCOUS_BOX = (0.02, 0.08)  # N*m*s/rad
COULOMB_BOX = (0.005, 0.03)  # N*m
OFFSET_BOX = (-0.05, 0.05)  # rad
TARGET_IG_PCT = 2.0
TARGET_DECAY_PCT = 5.0
DECAY_FROM, DECAY_TO = 1.0, 0.4  # rad
MAX_S = 40.0  # the identification trial's bound on the twin (s)
TORQUE_SHARE = 0.5  # pulse torque / G: pumps past 1.2 rad in 12 pulses, never over the top
PULSES = 12
AMP = 1.4  # rad: sin(theta) far enough from theta that G and a spring k come apart
# rad: down to where Coulomb friction (a linear decay) shows beside the viscous
# (exponential); at 0.3 rad the fit dropped a 0.02 N*m tau_c and the decay came out +3..+4.5 %
END_AMP = 0.15
PULSE_S = 0.3  # s
TINY_MAX_S = 6.0  # --tiny: a few pulses and the start of the decay


@dataclasses.dataclass(frozen=True)
class Plant:
    name: str
    truth: PlantParameters

    def torque(self) -> float:
        """The pulse torque a user would pick: about TORQUE_SHARE of the leg's gravity moment
        (its weight times the lever, known roughly), in 0.1 N*m steps."""
        return round(TORQUE_SHARE * self.truth.gravity_moment, 1)

    def options(self, seed: int, work: Path) -> TwinOptions:
        """The served twin of this plant (``twin --serve --plant P.json``), IMU seed ``seed``."""
        path = work / f"{self.name}.json"
        if not path.exists():
            values = {n: getattr(self.truth, n) for n in PARAMETER_NAMES}
            write_plant_json(path, plant_document(values, {n: None for n in PARAMETER_NAMES},
                                                  DEFAULT_COULOMB_SMOOTHING))
        return TwinOptions(plant=str(path), seed=seed)


def _strata(rng: np.random.Generator, box: tuple[float, float], n: int) -> list[float]:
    """One uniform draw in each of n equal strata of ``box``, in a random order."""
    lo, hi = box
    return [lo + (hi - lo) * (float(k) + rng.uniform()) / n for k in rng.permutation(n)]


def box_plants(n: int) -> list[Plant]:
    """``n`` plants across the box: every parameter stratified (a Latin hypercube)."""
    rng = np.random.default_rng(BOX_SEED)
    mass, factor, visc, coul, off = (_strata(rng, b, n) for b in (
        MASS_BOX, INERTIA_FACTOR_BOX, VISCOUS_BOX, COULOMB_BOX, OFFSET_BOX))
    out = []
    for k in range(n):
        rig = RigConfig(added_mass=mass[k])
        truth = PlantParameters(round(rig.inertia() * factor[k], 5), round(rig.gravity_moment(), 4),
                                round(visc[k], 4), round(coul[k], 4), round(off[k], 4))
        out.append(Plant(f"box{k}", truth))
    return out


def decay_time(p: PlantParameters, dt: float = 2e-3, chunk_s: float = 20.0,
               seconds: float = 2000.0) -> float:
    """Free decay released DECAY_FROM from where the plant hangs: when the turning-point
    envelope reaches DECAY_TO (s).

    RK4 at 2 ms (the slowest plant's period is about 1.3 s), chunk by chunk until the
    envelope is below DECAY_TO; log-amplitude interpolated between successive turning
    points; inf if it never gets there within ``seconds``.
    """
    free = dataclasses.replace(p, torque_delay=0.0)
    rest = p.angle_offset  # the amplitude is about where it hangs (k = 0 here)
    th0, om0, t0 = rest + DECAY_FROM, 0.0, 0.0
    times, amps = [0.0], [DECAY_FROM]
    n = int(chunk_s / dt)
    while t0 < seconds:
        th, om = simulate(free, th0, om0, np.zeros(n), dt)
        turn = np.flatnonzero((om[:-1] > 0.0) != (om[1:] > 0.0)) + 1
        times += list(t0 + turn * dt)
        amps += list(np.abs(th[turn] - rest))
        below = [k for k, a in enumerate(amps) if a < DECAY_TO]
        if below:
            k = below[0]
            la, lb = math.log(amps[k - 1]), math.log(amps[k])
            return float(times[k - 1] + (times[k] - times[k - 1]) * (la - math.log(DECAY_TO))
                         / (la - lb))
        th0, om0, t0 = float(th[-1]), float(om[-1]), t0 + n * dt
    return math.inf


@contextlib.contextmanager
def served(link: Path, opts: TwinOptions) -> Iterator[Path]:
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(opts,), kwargs={
        "link": link, "stop": stop, "announce": lambda _p: ready.set()}, daemon=True)
    thread.start()
    try:
        if not ready.wait(30):
            raise RuntimeError("the served twin did not come up within 30 s")
        yield link
    finally:
        stop.set()
        thread.join(30)


def one_run(plant: Plant, seed: int, work: Path, max_s: float) -> tuple[FitResult, Path]:
    link = work / f"tty-{plant.name}-{seed}"
    out = work / f"{plant.name}-{seed}"
    out.mkdir()
    with served(link, plant.options(seed, work)):
        opts = IdentifyOptions(torque=plant.torque(), pulse_s=PULSE_S, pulses=PULSES, amp=AMP,
                               end_amp=END_AMP, max_s=max_s)
        result = run_identify(str(link), out, opts, say=lambda _s: None)
    folder, fit = run_fit([result.run_dir], out / "fit")
    return fit, folder


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="one plant, one seed (CI)")
    ap.add_argument("--plants", type=int, default=4)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--max-s", type=float, default=MAX_S, help="identification trial bound (s)")
    ap.add_argument("--first", type=int, default=0, metavar="K",
                    help="start at plant K of the draw (the draw itself is unchanged)")
    args = ap.parse_args()
    drawn = box_plants(1 if args.tiny else args.plants)
    plants = drawn[args.first:]
    seeds = range(1 if args.tiny else args.seeds)
    max_s = TINY_MAX_S if args.tiny else args.max_s
    worst = {"inertia": 0.0, "gravity_moment": 0.0, "decay": 0.0}
    ok = True
    failed = 0
    with tempfile.TemporaryDirectory(prefix="legswing-identify-") as tmp:
        work = Path(tmp)
        for plant in plants:
            true = plant.truth
            t_true = decay_time(true)
            print(f"{plant.name}_decay_time: {t_true:.3f} s  (I {true.inertia:.5g}, "
                  f"G {true.gravity_moment:.5g}, c {true.viscous:.4g}, tau_c {true.coulomb:.4g}, "
                  f"theta0 {true.angle_offset:+.4f}; pulses {plant.torque():g} N*m)")
            for seed in seeds:
                try:
                    fit, _ = one_run(plant, seed, work, max_s)
                except IdentifyError as exc:  # e.g. a pty number another session's logger holds
                    print(f"{plant.name}_s{seed}_failed: 1 run ({exc})")
                    failed += 1
                    continue
                got = fit.parameters
                e_i = 100.0 * (got.inertia / true.inertia - 1.0)
                e_g = 100.0 * (got.gravity_moment / true.gravity_moment - 1.0)
                e_t = 100.0 * (decay_time(got) / t_true - 1.0)
                tag = f"{plant.name}_s{seed}"
                print(f"{tag}_inertia_error: {e_i:+.2f} %")
                print(f"{tag}_gravity_moment_error: {e_g:+.2f} %")
                print(f"{tag}_decay_time_error: {e_t:+.2f} %")
                print(f"{tag}_terms_without_effect: {','.join(fit.terms_without_effect) or 'none'}")
                worst["inertia"] = max(worst["inertia"], abs(e_i))
                worst["gravity_moment"] = max(worst["gravity_moment"], abs(e_g))
                worst["decay"] = max(worst["decay"], abs(e_t))
                ok = ok and abs(e_i) <= TARGET_IG_PCT and abs(e_g) <= TARGET_IG_PCT \
                    and abs(e_t) <= TARGET_DECAY_PCT
        # a term switched off: the first plant without its viscous friction
        off = Plant("no_viscous", dataclasses.replace(drawn[0].truth, viscous=0.0))
        fit, _ = one_run(off, 0, work, max_s)  # a linear decay: the whole trial
        flagged = "viscous" in fit.terms_without_effect
        print(f"no_viscous_terms_without_effect: {','.join(fit.terms_without_effect) or 'none'}")
        print(f"no_viscous_flagged: {int(flagged)}")
    print(f"worst_inertia_error: {worst['inertia']:.2f} %")
    print(f"worst_gravity_moment_error: {worst['gravity_moment']:.2f} %")
    print(f"worst_decay_time_error: {worst['decay']:.2f} %")
    print(f"runs_failed: {failed} runs")
    ok = ok and failed == 0
    print(f"targets_met: {int(ok and flagged)}")
    return 0 if (ok and flagged) or args.tiny else 1  # --tiny: the path, not the figures


if __name__ == "__main__":
    raise SystemExit(main())

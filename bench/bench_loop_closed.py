"""The loop closed on the twin: identify, fit, tune, run and compare a hidden plant.

A twin with a plant the tools are not told (HIDDEN: another bar and mass
than the rig's, Coulomb friction, an offset and a delay; ``twin --plant
hidden_plant.json``) is identified: `legswing identify` against ``twin
--serve --plant`` (real time, up to 30 s), or with ``--tiny`` (and
``--trial-identification``) a twin trial of the rig's default controller
from rest (pulses of varying height, then the swing) in simulated time;
`legswing fit` fits it; `legswing tune` tunes the controller to the fit
(checked on the fitted plant's twin); the twin of the hidden plant runs a
trial with the tuned set; `legswing compare` predicts that trial per swing
from the fitted plant, open loop and closed loop.

Pass: on every decision after the third swing the prediction error is
within the band of the run's own measurement noise (host/plant/compare.py
says how it is made: k sd, k from the number of decisions), open loop and
closed loop. The control: the same
trial compared with the plant sim/plant.py assumes for the bench
(``assumed_plant_*`` lines) is outside that band on some swings.

    python bench/bench_loop_closed.py [--tiny]

Prints ``name: value unit`` lines; ``loop_closed: 1 pass`` (0 fail).
``--tiny``: shorter trials and fewer noise draws (CI).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

from legswing.host.analysis.fit import run_fit
from legswing.host.plant.compare import Comparison, compare_run, write_comparison
from legswing.host.plant.tune import tune, write_tuned
from legswing.host.twin.twin import TwinOptions, run_twin
from legswing.sim.plant import RigConfig
from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PARAMETER_NAMES,
    PlantParameters,
    plant_document,
    unit_of,
    write_plant_json,
)
from legswing.sim.reference.params import params_to_mapping

# The hidden plant: another bar and mass than the rig's, with every term of the model:
# viscous and Coulomb friction, the sensor's zero 1 degree off gravity's, a 4 ms drive delay.
HIDDEN_RIG = RigConfig(added_mass=0.42, added_mass_radius=0.5)
HIDDEN = PlantParameters(inertia=HIDDEN_RIG.inertia(), gravity_moment=HIDDEN_RIG.gravity_moment(),
                         viscous=0.03, coulomb=0.02, angle_offset=0.0175, torque_delay=0.004,
                         stiffness=0.0)
ASSUMED = RigConfig().pendulum()  # what sim/plant.py states for the bench
IDENTIFY_S = 30.0  # the identification trial's bound (s, real time on the served twin)


def write_hidden(path: Path) -> Path:
    """The hidden plant as the twin's --plant file (the tools under test never read it)."""
    values = {n: getattr(HIDDEN, n) for n in PARAMETER_NAMES}
    write_plant_json(path, plant_document(values, {}, DEFAULT_COULOMB_SMOOTHING))
    return path


def identify_on_served_twin(hidden: str, work: Path) -> Path:
    """`legswing identify` against `twin --serve --plant hidden` (real time, IDENTIFY_S at most):
    its run folder. The pulse torque is what a user would pick, 0.4 of the leg's gravity
    moment roughly known (bench_identify_twin.py's rule)."""
    from legswing.host.ident.trial import IdentifyOptions, run_identify
    from legswing.host.twin.serve import serve

    link = work / "ttyTWIN"
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(TwinOptions(plant=hidden, seed=1),), kwargs={
        "link": link, "stop": stop, "announce": lambda _p: ready.set()}, daemon=True)
    thread.start()
    try:
        if not ready.wait(30):
            raise RuntimeError("the served twin did not come up within 30 s")
        opts = IdentifyOptions(torque=round(0.4 * HIDDEN.gravity_moment, 1), pulse_s=0.3,
                               max_s=IDENTIFY_S)
        return run_identify(str(link), work / "identify", opts, say=lambda _s: None).run_dir
    finally:
        stop.set()
        thread.join(30)


def report(prefix: str, cmp: Comparison) -> bool:
    """Print the comparison's lines; whether every decision after swing 3 is within the band."""
    ok = True
    for kind in ("open", "closed"):
        inside, total = cmp.within(kind)
        err = cmp.errors(kind)
        rms = float((err ** 2).mean() ** 0.5) if err.size else float("nan")
        print(f"{prefix}{kind}_loop_decisions_compared: {total} decisions")
        print(f"{prefix}{kind}_loop_decisions_within_noise: {inside} decisions")
        print(f"{prefix}{kind}_loop_error_rms_after_3: {rms:.4g} rad/s")
        print(f"{prefix}{kind}_loop_band: {cmp.band[kind]:.2f} sd")
        print(f"{prefix}{kind}_loop_worst_error: {cmp.worst_sd(kind):.2f} sd")
        ok &= total > 0 and inside == total
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="short trials, few draws (CI)")
    ap.add_argument("--keep", type=Path, help="keep the runs and results in this folder")
    ap.add_argument("--trial-identification", action="store_true",
                    help="identify from a controller trial instead of `legswing identify`")
    args = ap.parse_args()
    id_swings, trial_swings, draws = (10, 10, 16) if args.tiny else (20, 25, 32)
    work = args.keep or Path(tempfile.mkdtemp(prefix="loop-closed-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    hidden = str(write_hidden(work / "hidden_plant.json"))
    if args.tiny or args.trial_identification:
        ident_run = run_twin(TwinOptions(plant=hidden, swings=id_swings, seed=1),
                             work / "identify").run
    else:
        ident_run = identify_on_served_twin(hidden, work)
    print(f"identification_by_identify: {int(not (args.tiny or args.trial_identification))} -")
    folder, fit = run_fit([ident_run], work / "fit")
    plant_json = folder / "plant.json"
    for name in PARAMETER_NAMES:
        true, got = getattr(HIDDEN, name), getattr(fit.parameters, name)
        unit = unit_of(name, "N*m")
        print(f"hidden_{name}: {true:.6g} {unit}")
        print(f"fit_{name}: {got:.6g} {unit}")

    tuned = tune(plant_json, draws=8 if args.tiny else 32)
    params_path = work / "tuned_params.json"
    write_tuned(tuned, params_path)
    for m in tuned.models:
        print(f"tuned_a{m.name}: {m.a:.4f} -")
        print(f"tuned_b{m.name}: {m.b:.4f} rad/s/(N*m)")
        print(f"tuned_u0: {m.u0:.4f} N*m")
        print(f"tuned_b{m.name}_bound_width: {m.b_bounds[1] - m.b_bounds[0]:.4f} rad/s/(N*m)")
    print(f"tuned_law: {int(tuned.params.law)} code")

    values = json.loads(params_path.read_text())
    trial = run_twin(TwinOptions(plant=hidden, swings=trial_swings, seed=2,
                                 params=dict(params_to_mapping(tuned.params)) | values),
                     work / "trial")
    cmp = compare_run(trial.run, plant_json, draws=draws, seed=3)
    write_comparison(cmp, work)
    passed = report("", cmp)
    # The control: the same trial against the plant assumed without identification
    # (sim/plant.py's rig defaults): the band must catch it.
    assumed = work / "assumed_plant.json"
    write_plant_json(assumed, plant_document(
        {n: 0.0 for n in PARAMETER_NAMES} | {"inertia": ASSUMED.inertia,
                                              "gravity_moment": ASSUMED.gravity_moment,
                                              "viscous": ASSUMED.damping}, {}, 0.05))
    report("assumed_plant_", compare_run(trial.run, assumed, draws=draws, seed=3))
    print(f"trial_final_error: {trial.final_error_pct or 0.0:+.2f} %")
    print(f"sensor_omega_noise: {cmp.noise.omega_sd:.4g} rad/s")
    print(f"wall: {time.perf_counter() - t0:.1f} s")
    print(f"loop_closed: {int(passed)} {'pass' if passed else 'fail'}")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())

"""``legswing tune --plant PLANT.json --out PARAMS.json``: a controller for a fitted plant.

1. The law and its tuning: the preset the evidence picks for the variant
   (:func:`legswing.sim.law_preset.resolve_auto`, or ``--law``) on the kind of
   plant (``rig``: one-way cable, z = theta'; ``paper``: two-way, z = energy),
   applied over the base set (the rig's parameters unless ``--base``).
2. The nominal model of every model the variant adapts: a, b of eq. (7) and
   the steady torque U0, the paper's linearisation (Sec. 3.4.2) on the
   fitted plant (:mod:`legswing.sim.plant_events`); the bounds of a, b and
   the affine offset c are their range over plants drawn from the fit's
   covariance, widened by ``MARGIN`` of the span (and ``MIN_HALF_WIDTH`` of
   the value) on each side: the projection keeps the estimates where the
   fitted plant's uncertainty says the true plant can be.
3. The check: the twin of the fitted plant runs that set
   (:func:`legswing.host.twin.rig_sim.run_sih_loop`: the firmware's App and
   core, the SIH plant, IMU with the sensor's noise and drive, as ``twin
   --plant`` runs them; ``CHECK_SEEDS`` IMU seeds, from the plant's rest
   angle for a one-way set); the set is written only if no seed faults and the
   last ``CHECK_LAST`` swings of every seed are within ``CHECK_PCT`` of z0
   (the plant's own z at the crossing: the sensor's noise is the band's
   business in ``compare``, not the controller's).
   Otherwise :class:`TuneRefused` says why and nothing is written.

The file is a parameter file (:mod:`legswing.host.params_file`): what
``legswing params load`` and ``legswing log --params`` take.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from legswing.host.errors import UserError
from legswing.host.params_file import write_params
from legswing.host.twin.options import rest_angle
from legswing.host.twin.rig_sim import RigSimError, run_sih_loop
from legswing.sim.imu import ImuConfig
from legswing.sim.law_preset import LawPreset, resolve_auto, twin_preset
from legswing.sim.motor import MotorConfig
from legswing.sim.plant_events import draw_plants, linearize, omega_of, period_s, z_of
from legswing.sim.plant_model import PlantFileError, PlantParameters, read_plant_json
from legswing.sim.reference.params import (
    B_MIN_MAGNITUDE,
    VARIANT_NAMES,
    Params,
    Perf,
    Variant,
    params_from_mapping,
    params_to_mapping,
    validate,
)
from legswing.sim.rig import rig_params

DRAWS = 32  # plants drawn from the fit's covariance for the bounds
MARGIN = 0.1  # of the drawn span, on each side (as linearize.C_MARGIN)
MIN_HALF_WIDTH = 0.02  # of |value|: a well identified plant still leaves the law room to adapt
CHECK_SWINGS = 20
CHECK_SEEDS = 3
CHECK_LAST = 5  # swings at the end of the check that must be settled
CHECK_PERIODS_PER_SWING = 2.0  # the check's ticks: this many small-swing periods a swing, plus 2 s
CHECK_PCT = 5.0  # % of z0: the twin's wider settling band (host/twin/options.py SETTLE_PCT)
PAPER_START_ERROR = 0.30  # a two-way plant starts as the paper's simulations do


class TuneRefused(UserError):
    """The set failed its check on the twin of the fitted plant; the message says how."""


@dataclass(frozen=True)
class ModelTuning:
    name: str  # the paper's model number, "1".."3"
    a: float
    b: float
    u0: float
    a_bounds: tuple[float, float]
    b_bounds: tuple[float, float]
    c_bounds: tuple[float, float]


@dataclass
class TuneResult:
    params: Params
    preset: LawPreset
    models: list[ModelTuning]
    draws: int
    check: list[str] = field(default_factory=list)  # one line per seed


def _widened(values: np.ndarray, nominal: float, margin: float = MARGIN) -> tuple[float, float]:
    ok = values[np.isfinite(values)]
    lo, hi = float(min(ok.min(), nominal)), float(max(ok.max(), nominal))
    span = hi - lo
    pad = max(margin * span, MIN_HALF_WIDTH * abs(nominal))
    return lo - pad, hi + pad


def _models(variant: int) -> tuple[int, ...]:
    """Model indices (0..2) whose constants the variant's parameters hold."""
    if variant == Variant.V1MO_1ME_1AD:
        return (0,)
    if variant == Variant.V2MO_2ME_2AD:  # model 3 mirrors model 2 (b3 = -b2)
        return (1,)
    return (1, 2)


def base_params(base: Params | None, variant: str) -> Params:
    p = base if base is not None else rig_params(MotorConfig())
    return dataclasses.replace(p, variant=VARIANT_NAMES[variant])


def plant_kind(p: Params) -> str:
    """The law presets' plant: ``rig`` (the cable only pulls, z = theta') or ``paper``."""
    return "rig" if p.u_min >= 0.0 and p.perf == Perf.OMEGA else "paper"


def tune(plant_path: Path, base: Params | None = None, variant: str = "1Mo-1Me-1Ad",
         law: str | None = None, omega_noise_sd: float | None = None,
         theta_noise_sd: float | None = None, draws: int = DRAWS, seed: int = 0,
         check_swings: int = CHECK_SWINGS) -> TuneResult:
    """The tuned set for the plant of ``plant_path``; TuneRefused if the twin check fails."""
    try:
        plant_file = read_plant_json(plant_path)
        plant = plant_file.parameters_or_error()
    except PlantFileError as exc:
        raise UserError(str(exc)) from None
    if variant not in VARIANT_NAMES:
        raise UserError(f"unknown variant {variant!r}; choose from {', '.join(VARIANT_NAMES)}")
    p = base_params(base, variant)
    kind = plant_kind(p)
    sensor = ImuConfig()
    omega_sd = sensor.omega_noise_sd if omega_noise_sd is None else omega_noise_sd
    theta_sd = sensor.theta_noise_sd if theta_noise_sd is None else theta_noise_sd
    try:
        preset = resolve_auto(variant, kind) if law is None else twin_preset(law, variant, kind)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    p = preset.apply(p, omega_noise_sd=omega_sd)
    plants = draw_plants(plant_file, draws, seed)
    models: list[ModelTuning] = []
    updates: dict[str, Any] = {}
    for k in _models(int(p.variant)):
        lin = linearize(plants, p, k, eps=plant_file.coulomb_smoothing)
        if not (math.isfinite(lin.u0[0]) and math.isfinite(lin.a[0]) and math.isfinite(lin.b[0])):
            raise TuneRefused(f"model {k + 1}: no steady swing at z0 = {p.z0:g} on the fitted plant "
                              f"with a pulse within twice the torque limit ({2 * p.torque_limit:g} "
                              "N*m): choose another z0 or t_s, or a stronger drive")
        name = str(k + 1)
        a_b = _widened(lin.a, float(lin.a[0]))
        b_b = _widened(lin.b, float(lin.b[0]))
        if not (b_b[0] >= B_MIN_MAGNITUDE or b_b[1] <= -B_MIN_MAGNITUDE):
            raise TuneRefused(f"model {name}: b's range over the fit's uncertainty, [{b_b[0]:.3g}, "
                              f"{b_b[1]:.3g}], includes 0: the torque's effect is not known even in "
                              "sign; record a run with more torque (identify) and fit again")
        drift = lin.drift / p.c_scale
        c_b = _widened(drift, 0.0)
        m = ModelTuning(name, float(lin.a[0]), float(lin.b[0]), float(lin.u0[0]), a_b, b_b, c_b)
        models.append(m)
        updates |= {f"a{name}": m.a, f"b{name}": m.b, f"c{name}": 0.0,
                    f"a{name}_lo": a_b[0], f"a{name}_hi": a_b[1], f"b{name}_lo": b_b[0],
                    f"b{name}_hi": b_b[1], f"c{name}_lo": min(c_b[0], 0.0),
                    f"c{name}_hi": max(c_b[1], 0.0)}
    u0 = models[0].u0 if models[0].name != "3" else -models[0].u0
    updates["u0"] = u0
    if not p.u_min <= u0 <= p.u_max:
        raise TuneRefused(f"the steady torque U0 = {u0:.4g} N*m lies outside the drive's "
                          f"[{p.u_min:g}, {p.u_max:g}] N*m: this plant cannot hold z0 = {p.z0:g}")
    try:
        tuned = params_from_mapping(updates, base=p)
    except ValueError as exc:
        raise TuneRefused(f"the tuned set is not a parameter set: {exc}") from None
    status = validate(tuned)
    if status != 0:
        raise TuneRefused(f"the tuned set does not validate: {status.name.lower()}")
    result = TuneResult(tuned, preset, models, draws)
    check_on_twin(result, plant, plant_file.coulomb_smoothing, theta_sd, omega_sd, check_swings)
    return result


def initial_state(p: Params, plant: PlantParameters) -> tuple[float, float]:
    """At rest for a one-way drive (the rig's start, where the plant hangs: the twin's);
    else +30 % of z0 at the bottom (the paper's)."""
    if p.u_min >= 0.0:
        return (rest_angle(plant), 0.0)
    z = p.z0 * (1.0 + PAPER_START_ERROR) if p.perf == Perf.ENERGY else p.z0 * math.sqrt(
        1.0 + PAPER_START_ERROR)
    return (0.0, float(omega_of(p, 1, np.array(z))))


def check_on_twin(result: TuneResult, plant: PlantParameters, eps: float, theta_sd: float,
                  omega_sd: float, swings: int = CHECK_SWINGS) -> None:
    """The set on the twin of the fitted plant; TuneRefused (with why) unless every seed settles."""
    p = result.params
    result.check.append(f"check on the fitted plant's twin: {swings} swings from "
                        f"{'rest' if p.u_min >= 0.0 else '+30 % of z0'}, sensor noise "
                        f"{theta_sd:.3g} rad and {omega_sd:.3g} rad/s per sample")
    ticks = CHECK_PERIODS_PER_SWING * swings * period_s(plant) * 1000.0 + 2000.0
    for seed in range(CHECK_SEEDS):
        imu = ImuConfig(theta_noise_sd=theta_sd, omega_noise_sd=omega_sd, seed=seed)
        try:
            run = run_sih_loop(p, plant, initial_state(p, plant), imu, int(ticks), eps, "tune check")
        except RigSimError as exc:
            raise TuneRefused(f"not written: the twin of the fitted plant refused the set: {exc}") from None
        rising = [state for (_, d), state in zip(run.decisions, run.true_states) if d.event == 1]
        rising = rising[:swings]
        # the plant's own z at each crossing (its true speed), not the noisy measurement
        z_true = [float(z_of(p, 1, np.array(omega))) for _, omega in rising]
        errors = [100.0 * (z - p.z0) / p.z0 for z in z_true]
        tail = errors[-CHECK_LAST:]
        worst = max((abs(e) for e in tail), default=math.inf)
        result.check.append(f"check seed {seed}: {len(rising)} swings, last {len(tail)} within "
                            f"{worst:.2f} % of z0" + (" (the core faulted)" if run.faulted else ""))
        if run.faulted:
            raise TuneRefused(f"not written: on the twin of the fitted plant (seed {seed}) the core "
                              f"faulted (error bits {run.errors:#x}) after {len(rising)} swings")
        if len(rising) < swings or worst > CHECK_PCT:
            raise TuneRefused(f"not written: on the twin of the fitted plant (seed {seed}) the last "
                              f"{CHECK_LAST} of {len(rising)} swings reach {worst:.1f} % from z0 "
                              f"(allowed {CHECK_PCT:g} %): the law does not settle on this plant")


def write_tuned(result: TuneResult, out: Path) -> dict[str, Any]:
    """The set as a parameter file (never over an existing one); what it holds."""
    return write_params(out, params_to_mapping(result.params), changed_only=True)


def summary(result: TuneResult) -> list[str]:
    lines = [f"law: {result.preset.family.name} ({result.preset.label}; legswing.sim.law_preset)"]
    for m in result.models:
        lines.append(f"model {m.name}: a {m.a:.4f} in [{m.a_bounds[0]:.4f}, {m.a_bounds[1]:.4f}], "
                     f"b {m.b:.4f} in [{m.b_bounds[0]:.4f}, {m.b_bounds[1]:.4f}], "
                     f"c in [{m.c_bounds[0]:.3g}, {m.c_bounds[1]:.3g}], U0 {m.u0:.4f} N*m")
    lines.append(f"bounds over {result.draws} plants drawn from the fit's covariance")
    lines.extend(result.check)
    return lines

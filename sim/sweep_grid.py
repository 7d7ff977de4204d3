"""What a sweep runs: plants x starts x seeds x laws, and the table it returns.

A sweep is a list of closed-loop runs (legswing.sim.event_loop, or the native
engine's copy-free C++ twin of it). Its axes:

- plants: (m, c) pairs, a regular m x c grid over the paper's box or random
  draws from it (a Monte Carlo with a stated seed), or general pendulums
  (I, G, c, k, and tau_c, theta0, d for the SIH stack) drawn from a
  fitted plant's uncertainty (:func:`fitted_draws`, legswing.sim.plant_draws);
- start errors: z(0) = (1 + e) z0;
- noise seeds: seed s gives the omega noise the controller sees at each
  event, ``noise_sd * default_rng(s).standard_normal(2 (periods + 1))``
  (rad/s); every plant sees the same sequence for the same seed;
- laws: a named set of parameter values over the base parameters. The
  paper's six are variant x {adaptive, fixed}; the core's law families
  (legswing.sim.law_preset.FAMILIES) run one law per variant.

Runs are ordered plant-major, then start, seed, law: a block of plants is
a contiguous block of rows, which is what the executors hand out.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from legswing.sim.law_preset import FAMILIES, LawFamily, family
from legswing.sim.linearize import PAPER_BOX
from legswing.sim.pendulum import Pendulum
from legswing.sim.plant_draws import draw_plants
from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PlantFile, PlantParameters
from legswing.sim.reference.params import VARIANT_NAMES, Params

# The native engine's integrator and step (s): tests/test_sweep_native.py
# and bench/bench_sweep.py show the agreement with the SciPy reference.
NATIVE_INTEGRATOR = "taylor"
NATIVE_STEP_S = 0.1  # one step per 0.1 s pulse; order-18 Taylor series


@dataclass(frozen=True)
class Law:
    """A control law: parameter values applied over the base parameters."""

    name: str
    values: tuple[tuple[str, float], ...]  # (parameter name, value)
    variant: str = ""  # the variant it runs (VARIANT_NAMES), for tables; "" if it sets none

    def apply(self, base: Params) -> Params:
        fields = {f.name: f for f in dataclasses.fields(base)}
        updates: dict[str, float | int] = {}
        for key, value in self.values:
            if key not in fields:
                raise ValueError(f"law {self.name!r}: unknown parameter {key!r}")
            updates[key] = int(value) if isinstance(getattr(base, key), int) else float(value)
        return dataclasses.replace(base, **updates)


def paper_laws() -> tuple[Law, ...]:
    """The paper's variants, adaptive then fixed."""
    return tuple(
        Law(f"{name} {'adaptive' if adaptive else 'fixed'}",
            (("variant", float(code)), ("adaptive", float(adaptive))), name)
        for name, code in VARIANT_NAMES.items()
        for adaptive in (1, 0)
    )


def family_laws(fam: LawFamily | str) -> tuple[Law, ...]:
    """One adaptive law of the family per variant, named "<variant> <family>".

    A name is looked up in legswing.sim.law_preset.FAMILIES (ValueError if unknown).
    """
    f = family(fam) if isinstance(fam, str) else fam
    return tuple(
        Law(f"{name} {f.name}", (("variant", float(code)), ("adaptive", 1.0), *f.values()), name)
        for name, code in VARIANT_NAMES.items()
    )


def law_by_name(name: str) -> Law:
    """A paper law ("1Mo-1Me-1Ad adaptive") or a family law ("1Mo-1Me-1Ad rls")."""
    known = list(paper_laws()) + [lw for f in FAMILIES.values() for lw in family_laws(f)]
    for law in known:
        if law.name == name:
            return law
    raise ValueError(f"unknown law {name!r}; choose from {', '.join(lw.name for lw in known)}")


def grid_values(lo: float, hi: float, n: int) -> np.ndarray:
    """n evenly spaced values, lo + (hi - lo) i / (n - 1), exactly."""
    if n < 1:
        raise ValueError("grid size must be at least 1")
    if n == 1:
        return np.array([lo])
    return np.array([lo + (hi - lo) * i / (n - 1) for i in range(n)])


# Terms of the fitted model the event-level engines do not simulate (they
# integrate I theta'' = u - c theta' - G sin(theta) - k theta between crossings):
# plants with any of them run on the SIH stack (engine "sih").
EVENT_MISSING_TERMS = ("coulomb", "angle_offset", "torque_delay")
DRAWN_COLUMNS = ("inertia", "gravity_moment", "stiffness", *EVENT_MISSING_TERMS)  # drawn plants


@dataclass(frozen=True)
class Plants:
    """The plant axis: masses and damping, one entry per plant.

    A point mass on the sweep's rod (``Pendulum.point_mass(m, c, length)``)
    unless ``inertia`` and ``gravity_moment`` are given (drawn plants): then
    each plant is ``Pendulum(inertia, gravity_moment, c, stiffness)`` and
    ``m`` is its point-mass equivalent I / l^2 (for the tables and figures).
    Plants drawn from a fit also carry its Coulomb friction, angle offset
    and torque delay, which only the SIH stack simulates.
    """

    m: np.ndarray  # kg
    c: np.ndarray  # N*m*s/rad
    grid_shape: tuple[int, int] | None = None  # (n_m, n_c) when an m-major grid
    source: str = "grid"
    inertia: np.ndarray | None = None  # kg*m^2 (drawn plants)
    gravity_moment: np.ndarray | None = None  # N*m
    stiffness: np.ndarray | None = None  # N*m/rad
    coulomb: np.ndarray | None = None  # N*m (plants drawn from a fit)
    angle_offset: np.ndarray | None = None  # rad
    torque_delay: np.ndarray | None = None  # s
    coulomb_smoothing: float = DEFAULT_COULOMB_SMOOTHING  # rad/s, the fit's tanh width

    def __len__(self) -> int:
        return len(self.m)

    def block(self, lo: int, hi: int) -> Plants:
        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[lo:hi]

        return Plants(self.m[lo:hi], self.c[lo:hi], None, self.source, cut(self.inertia),
                      cut(self.gravity_moment), cut(self.stiffness), cut(self.coulomb),
                      cut(self.angle_offset), cut(self.torque_delay), self.coulomb_smoothing)

    def missing_terms(self) -> list[str]:
        """The terms some plant has that the event-level engines do not simulate."""
        return [t for t in EVENT_MISSING_TERMS
                if getattr(self, t) is not None and bool(np.any(getattr(self, t) != 0.0))]

    def pendulums(self, length: float) -> list[Pendulum]:
        """Each plant as the pendulum the event-level engines integrate.

        ValueError if a plant has a term they do not simulate: dropping it
        would sweep another plant than the one fitted.
        """
        missing = self.missing_terms()
        if missing:
            raise ValueError(
                f"the event-level sweep engines simulate I, G, c and k only, and these plants "
                f"have {', '.join(missing)}: run them on the SIH stack (--engine sih)")
        if self.inertia is None or self.gravity_moment is None:
            return [Pendulum.point_mass(m, c, length) for m, c in zip(self.m.tolist(), self.c.tolist())]
        k = self.stiffness if self.stiffness is not None else np.zeros(len(self.m))
        return [Pendulum(i, g, c, s) for i, g, c, s in zip(
            self.inertia.tolist(), self.gravity_moment.tolist(), self.c.tolist(), k.tolist())]

    def plant_parameters(self, length: float) -> list[PlantParameters]:
        """Each plant with every term of the fitted model (what the SIH plant integrates)."""
        if self.inertia is None or self.gravity_moment is None:
            return [PlantParameters.of_pendulum(Pendulum.point_mass(m, c, length))
                    for m, c in zip(self.m.tolist(), self.c.tolist())]
        n = len(self.m)

        def col(a: np.ndarray | None) -> list[float]:
            return (a if a is not None else np.zeros(n)).tolist()

        return [PlantParameters(inertia=i, gravity_moment=g, viscous=c, coulomb=tc, angle_offset=th0,
                                torque_delay=d, stiffness=k)
                for i, g, c, tc, th0, d, k in zip(
                    col(self.inertia), col(self.gravity_moment), col(self.c), col(self.coulomb),
                    col(self.angle_offset), col(self.torque_delay), col(self.stiffness))]


def box_grid(n_m: int, n_c: int | None = None) -> Plants:
    """The paper's box as an m-major grid (m outer, c inner)."""
    n_c = n_m if n_c is None else n_c
    (m_lo, m_hi), (c_lo, c_hi) = PAPER_BOX["m"], PAPER_BOX["c"]
    ms = grid_values(m_lo, m_hi, n_m)
    cs = grid_values(c_lo, c_hi, n_c)
    return Plants(np.repeat(ms, len(cs)), np.tile(cs, len(ms)), (len(ms), len(cs)), "grid")


def box_draws(n: int, seed: int) -> Plants:
    """n plants drawn uniformly from the paper's box (numpy default_rng(seed))."""
    if n < 1:
        raise ValueError("the number of plants must be at least 1")
    rng = np.random.default_rng(seed)
    (m_lo, m_hi), (c_lo, c_hi) = PAPER_BOX["m"], PAPER_BOX["c"]
    return Plants(rng.uniform(m_lo, m_hi, n), rng.uniform(c_lo, c_hi, n), None, f"monte-carlo seed {seed}")


def fitted_draws(plant: PlantFile, n: int, seed: int, length: float = 1.0) -> Plants:
    """n plants from a fitted plant.json's uncertainty (legswing.sim.plant_draws), every term kept.

    Plants with Coulomb friction, an angle offset or a torque delay
    (:meth:`Plants.missing_terms`) run on the SIH stack only.
    """
    draws = draw_plants(plant, n, seed)

    def col(name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in draws])

    inertia = col("inertia")
    return Plants(inertia / (length * length), col("viscous"), None, f"fit draws seed {seed}",
                  inertia, col("gravity_moment"), col("stiffness"), col("coulomb"),
                  col("angle_offset"), col("torque_delay"), plant.coulomb_smoothing)


@dataclass(frozen=True)
class SweepSpec:
    """Everything a sweep runs; picklable, so a block can go to any worker."""

    params: Params
    plants: Plants
    laws: tuple[Law, ...] = field(default_factory=paper_laws)
    start_errors: tuple[float, ...] = (0.3,)
    seeds: tuple[int, ...] = (0,)
    noise_sd: float = 0.0  # rad/s on the omega the controller sees
    periods: int = 30
    length: float = 1.0  # m, the point-mass pendulum's rod
    energy_mass: str = "model"
    step: float = NATIVE_STEP_S  # native engine's step (s)
    integrator: str = NATIVE_INTEGRATOR  # native engine: "taylor" or "rk4"

    def __post_init__(self) -> None:
        if self.periods < 1:
            raise ValueError("periods must be at least 1")
        if not self.laws or not self.start_errors or not self.seeds:
            raise ValueError("every axis needs at least one value")
        if not (self.noise_sd >= 0.0) or not math.isfinite(self.noise_sd):
            raise ValueError("noise_sd must be a finite number >= 0")

    @property
    def runs_per_plant(self) -> int:
        return len(self.start_errors) * len(self.seeds) * len(self.laws)

    def block(self, lo: int, hi: int) -> SweepSpec:
        return dataclasses.replace(self, plants=self.plants.block(lo, hi))

    def noise(self) -> np.ndarray:
        """(seeds, events) omega noise (rad/s); zeros when noise_sd is 0."""
        events = 2 * (self.periods + 1)
        if self.noise_sd == 0.0:
            return np.zeros((len(self.seeds), events))
        return np.stack([self.noise_sd * np.random.default_rng(s).standard_normal(events)
                         for s in self.seeds])

    def axes(self) -> dict[str, np.ndarray]:
        """Per-run axis columns, in run order (plant, start, seed, law)."""
        n_p, n_e, n_s, n_l = len(self.plants), len(self.start_errors), len(self.seeds), len(self.laws)
        shape = (n_p, n_e, n_s, n_l)
        idx = np.indices(shape).reshape(4, -1)
        out = {
            "plant": idx[0],
            "m": self.plants.m[idx[0]],
            "c": self.plants.c[idx[0]],
            "start_error": np.asarray(self.start_errors, dtype=float)[idx[1]],
            "seed": np.asarray(self.seeds, dtype=np.int64)[idx[2]],
            "law": idx[3],
        }
        for name in DRAWN_COLUMNS:  # drawn plants: the whole pendulum
            values = getattr(self.plants, name)
            if values is not None:
                out[name] = values[idx[0]]
        return out


@dataclass
class SweepTable:
    """One row per run: axes, settling periods (-1 = never), final error."""

    spec: SweepSpec
    columns: dict[str, np.ndarray]
    error_pct: np.ndarray  # (runs, periods + 1), NaN after a stop
    engine: str = ""  # what ran it (sweep_run sets it): "native", "scipy" or "sih"

    @property
    def law_names(self) -> list[str]:
        return [law.name for law in self.spec.laws]

    def select(self, law: int, start: int = 0, seed: int = 0) -> np.ndarray:
        """Row indices of one law, start and seed, in plant order."""
        n_e, n_s, n_l = len(self.spec.start_errors), len(self.spec.seeds), len(self.spec.laws)
        per_plant = n_e * n_s * n_l
        offset = (start * n_s + seed) * n_l + law
        return np.arange(offset, len(self.spec.plants) * per_plant, per_plant)


def settle_periods(error_pct: np.ndarray, stopped: np.ndarray, threshold_pct: float) -> np.ndarray:
    """legswing.sim.metrics.settle_period for every run at once (-1 for None).

    A stopped run is never settled (the loop appends -100 %).
    """
    below = np.abs(error_pct) < threshold_pct  # NaN compares False
    trailing = np.cumprod(below[:, ::-1], axis=1).sum(axis=1)
    settle = error_pct.shape[1] - trailing
    return np.where((trailing == 0) | stopped, -1, settle).astype(np.int32)


def overshoot_pct(error_pct: np.ndarray, start_error: np.ndarray) -> np.ndarray:
    """Largest error past the target after the start (% of z0, >= 0).

    Past the target means on the other side from the start error: below
    z0 for a start above it, above for a start below.
    """
    side = np.where(start_error < 0.0, 1.0, -1.0)[:, None]
    past = np.nan_to_num(side * error_pct[:, 1:], nan=0.0)
    return np.maximum(past.max(axis=1, initial=0.0), 0.0)


def finish_table(spec: SweepSpec, error_pct: np.ndarray, stopped: np.ndarray,
                 steps: np.ndarray | None = None,
                 mean_abs_torque: np.ndarray | None = None) -> SweepTable:
    """Axes plus the metrics every engine reports the same way.

    ``mean_abs_torque``: mean |U| over the pulses of each run (N*m).
    """
    columns = spec.axes()
    columns["settle_2"] = settle_periods(error_pct, stopped, 2.0)
    columns["settle_10"] = settle_periods(error_pct, stopped, 10.0)
    columns["final_error_pct"] = np.where(stopped, -100.0, error_pct[:, -1])
    columns["stopped"] = stopped.astype(bool)
    columns["overshoot_pct"] = overshoot_pct(error_pct, columns["start_error"])
    if mean_abs_torque is not None:
        columns["mean_abs_torque"] = mean_abs_torque
    if steps is not None:
        columns["steps"] = steps
    return SweepTable(spec, columns, error_pct)


def concat_tables(spec: SweepSpec, parts: list[SweepTable]) -> SweepTable:
    """Blocks of plants back into one table (parts in plant order)."""
    error_pct = np.concatenate([p.error_pct for p in parts])
    columns = {k: np.concatenate([p.columns[k] for p in parts]) for k in parts[0].columns}
    columns.update({k: v for k, v in spec.axes().items() if k in ("plant", "m", "c", *DRAWN_COLUMNS)})
    return SweepTable(spec, columns, error_pct)

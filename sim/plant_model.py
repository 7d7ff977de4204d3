"""The fitted plant: a rigid pendulum with friction, an offset, a delay and springs.

    I theta'' = u(t - d) - c theta' - tau_c tanh(theta'/eps) - G sin(theta - theta0) - k theta

I inertia about the pivot, G gravity moment, c viscous, tau_c Coulomb friction
(a smooth sign of width ``eps``, rad/s), theta0 the angle sensor's zero against
gravity's, d >= 0 a torque delay, k springs. It is :class:`legswing.sim.pendulum.Pendulum`
plus Coulomb friction, an offset and a delay; the drive (gear, one-way cable,
motor limit) stays in front of it (:mod:`legswing.sim.motor`).

Torque is in the recording's units: motion alone cannot tell a torque gain
from a common scale of I, G, c and tau_c, so all four are in those units
(``torque_unit``, "N*m" when the recording is calibrated).

The simulation is the one function :func:`simulate_windows`: the C++ plant
(firmware/lib/legswing_plant, tick_plant.hpp: the one the SIH board and
every twin run) through ``legswing._native.plant_simulate_windows``, fixed-step
classical RK4 under a torque held over each sample (zero-order hold), over
many windows at once for the fit. :func:`simulate_windows_reference` is the
same integration in numpy (libm's sin and tanh): the tested reference of the
binding, not used by the fit.

``plant.json`` (:func:`write_plant_json` / :func:`read_plant_json`)::

    {"format": "legswing-plant/1", "model": MODEL, "coulomb_smoothing": eps,
     "torque_unit": "N*m",
     "parameters": {"inertia": {"value", "sd", "unit"}, "gravity_moment", "viscous",
                    "coulomb", "angle_offset", "torque_delay", "stiffness"},
     ...}   # the fit's diagnostics: not_identified, correlations, residuals, ...

A parameter the data did not identify has ``"value": null``; such a file
describes the data but cannot be simulated (:meth:`PlantFile.parameters_or_error`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from legswing.sim.pendulum import Pendulum

FORMAT = "legswing-plant/1"
MODEL = "I theta'' = u(t - d) - c theta' - tau_c tanh(theta'/eps) - G sin(theta - theta0) - k theta"
DEFAULT_COULOMB_SMOOTHING = 0.05  # rad/s: tanh(w/eps) is +-0.96 beyond 0.1 rad/s

# The JSON name of each parameter, and its unit with "U" for the torque unit.
PARAMETER_UNITS: dict[str, str] = {
    "inertia": "U*s^2/rad",
    "gravity_moment": "U",
    "viscous": "U*s/rad",
    "coulomb": "U",
    "angle_offset": "rad",
    "torque_delay": "s",
    "stiffness": "U/rad",
}
PARAMETER_NAMES: tuple[str, ...] = tuple(PARAMETER_UNITS)


class PlantFileError(ValueError):
    """A plant.json that cannot be used; the message is one line naming the fix."""


@dataclass(frozen=True)
class PlantParameters:
    """The seven numbers of :data:`MODEL` (torque in the recording's unit)."""

    inertia: float  # I (U*s^2/rad)
    gravity_moment: float  # G (U)
    viscous: float = 0.0  # c (U*s/rad)
    coulomb: float = 0.0  # tau_c (U)
    angle_offset: float = 0.0  # theta0 (rad)
    torque_delay: float = 0.0  # d (s), >= 0
    stiffness: float = 0.0  # k (U/rad)

    @classmethod
    def of_pendulum(cls, p: Pendulum) -> PlantParameters:
        """The paper's eq. (5) pendulum: no Coulomb friction, offset or delay."""
        return cls(p.inertia, p.gravity_moment, p.damping, 0.0, 0.0, 0.0, p.stiffness)

    def pendulum(self) -> Pendulum:
        """The viscous and spring part as a :class:`Pendulum` (drops tau_c, theta0 and d)."""
        return Pendulum(self.inertia, self.gravity_moment, self.viscous, self.stiffness)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, n) for n in PARAMETER_NAMES], dtype=float)

    @classmethod
    def from_array(cls, x: np.ndarray) -> PlantParameters:
        return cls(*(float(v) for v in x))


def accel(p: PlantParameters, theta: np.ndarray, omega: np.ndarray, torque: np.ndarray,
          eps: float = DEFAULT_COULOMB_SMOOTHING) -> np.ndarray:
    """theta'' of :data:`MODEL` for an already delayed torque (rad/s^2)."""
    return np.asarray(_accel(p.as_array(), theta, omega, torque, eps))


def _accel(q: np.ndarray, theta: np.ndarray, omega: np.ndarray, torque: np.ndarray,
           eps: float) -> np.ndarray:
    # q: parameters in PARAMETER_NAMES order, one column per window (or one for all)
    inertia, gm, c, tc, th0, _, k = q
    return (torque - c * omega - tc * np.tanh(omega / eps)
            - gm * np.sin(theta - th0) - k * theta) / inertia


def delayed_torque(torque: np.ndarray, delay_samples: float) -> np.ndarray:
    """The mean of u(t - d) over each sample when u is held over each sample.

    With d = (m + f) samples (0 <= f < 1), sample i sees u[i-m-1] for the
    fraction f and u[i-m] for the rest: the exact impulse, and smooth in d
    (the fit's finite differences need that). Before the record: its first sample.
    """
    m = int(math.floor(delay_samples))
    f = delay_samples - m
    n = torque.shape[-1]
    idx = np.clip(np.arange(n) - m, 0, n - 1)
    idx1 = np.clip(idx - 1, 0, n - 1)
    return np.asarray((1.0 - f) * torque[..., idx] + f * torque[..., idx1])


def simulate_windows(params: np.ndarray, theta0: np.ndarray, omega0: np.ndarray,
                     torque: np.ndarray, dt: float, eps: float = DEFAULT_COULOMB_SMOOTHING,
                     stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Integrate W windows at once on the C++ plant; the meaning of
    :func:`simulate_windows_reference`, which documents the arguments."""
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    th, om = _native.plant_simulate_windows(np.asarray(params, dtype=float), theta0, omega0,
                                            torque, dt, eps, stride)
    return np.asarray(th), np.asarray(om)


def simulate_windows_reference(params: np.ndarray, theta0: np.ndarray, omega0: np.ndarray,
                               torque: np.ndarray, dt: float,
                               eps: float = DEFAULT_COULOMB_SMOOTHING,
                               stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Integrate W windows at once: RK4 under a torque held per sample (numpy, the
    reference of :func:`simulate_windows`).

    ``params``: shape (7,) or (W, 7), columns in :data:`PARAMETER_NAMES` order
    (each window may have its own plant: the fit's Jacobian is one call);
    ``theta0``, ``omega0``: shape (W,), the state at each window's start;
    ``torque``: shape (W, N), the torque (already delayed) over each of the N
    samples. One RK4 step per ``stride`` samples under their mean torque (the
    same impulse; the fit's speed at 1 kHz, where a 1 ms step is far finer
    than the pendulum needs). Returns theta and omega at every stride-th
    sample, shape (W, N // stride + 1), column 0 the start.
    """
    q = np.asarray(params, dtype=float)
    q = q.T if q.ndim == 2 else q[:, None]  # (7, W) or (7, 1): broadcasts against a (W,) state
    if stride > 1:
        w, n = torque.shape
        n -= n % stride
        torque = torque[:, :n].reshape(w, n // stride, stride).mean(axis=2)
        dt *= stride
    w, n = torque.shape
    th_out = np.empty((w, n + 1))
    om_out = np.empty((w, n + 1))
    th = np.asarray(theta0, dtype=float).copy()
    om = np.asarray(omega0, dtype=float).copy()
    th_out[:, 0], om_out[:, 0] = th, om
    h = dt
    cols = np.ascontiguousarray(torque.T)  # one contiguous row per step
    for i in range(n):
        u = cols[i]
        a1 = _accel(q, th, om, u, eps)
        th2, om2 = th + 0.5 * h * om, om + 0.5 * h * a1
        a2 = _accel(q, th2, om2, u, eps)
        th3, om3 = th + 0.5 * h * om2, om + 0.5 * h * a2
        a3 = _accel(q, th3, om3, u, eps)
        th4, om4 = th + h * om3, om + h * a3
        a4 = _accel(q, th4, om4, u, eps)
        th = th + h / 6.0 * (om + 2.0 * om2 + 2.0 * om3 + om4)
        om = om + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        th_out[:, i + 1], om_out[:, i + 1] = th, om
    return th_out, om_out


def simulate(p: PlantParameters, theta0: float, omega0: float, torque: np.ndarray, dt: float,
             eps: float = DEFAULT_COULOMB_SMOOTHING) -> tuple[np.ndarray, np.ndarray]:
    """One run from (theta0, omega0) under ``torque`` (held per sample, delay applied here)."""
    u = delayed_torque(np.asarray(torque, dtype=float), p.torque_delay / dt)
    th, om = simulate_windows(p.as_array(), np.array([theta0]), np.array([omega0]), u[None, :], dt, eps)
    return th[0], om[0]


# ---- plant.json -------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantFile:
    """A read plant.json: values (None where not identified), sds and the rest as read."""

    values: dict[str, float | None]
    sds: dict[str, float | None]
    coulomb_smoothing: float
    torque_unit: str
    extra: dict[str, Any]

    def parameters_or_error(self) -> PlantParameters:
        missing = [n for n in PARAMETER_NAMES if self.values[n] is None]
        if missing:
            raise PlantFileError(f"the fit did not identify {', '.join(missing)}: "
                                 "this plant cannot be simulated; record a run that excites them")
        return PlantParameters(**{n: float(v) for n, v in self.values.items() if v is not None})


def unit_of(name: str, torque_unit: str) -> str:
    return PARAMETER_UNITS[name].replace("U", torque_unit)


def plant_document(values: Mapping[str, float | None], sds: Mapping[str, float | None],
                   coulomb_smoothing: float, torque_unit: str = "N*m",
                   extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The plant.json document (a dict) for these numbers."""
    params = {n: {"value": values.get(n), "sd": sds.get(n), "unit": unit_of(n, torque_unit)}
              for n in PARAMETER_NAMES}
    doc: dict[str, Any] = {"format": FORMAT, "model": MODEL, "coulomb_smoothing": coulomb_smoothing,
                           "torque_unit": torque_unit, "parameters": params}
    doc.update(extra or {})
    return doc


def write_plant_json(path: Path, doc: Mapping[str, Any]) -> None:
    """Write ``doc`` to ``path``, never over an existing file (FileExistsError)."""
    _check_document(doc, str(path))  # what we write we can read back
    with open(path, "x", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")


def read_plant_json(path: Path) -> PlantFile:
    """Read and validate a plant.json; PlantFileError (one line) when it is not one."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise PlantFileError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    return _check_document(doc, str(path))


def _number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_document(doc: object, where: str) -> PlantFile:
    def bad(what: str) -> PlantFileError:
        return PlantFileError(f"{where}: {what}")

    if not isinstance(doc, dict):
        raise bad("expected a JSON object with 'model' and 'parameters'")
    if doc.get("format", FORMAT) != FORMAT:
        raise bad(f"format {doc.get('format')!r} is not {FORMAT!r}: written by another version?")
    if doc.get("model") != MODEL:
        raise bad(f"model {doc.get('model')!r} is not this legswing's model {MODEL!r}")
    eps_value = doc.get("coulomb_smoothing")
    if not isinstance(eps_value, (int, float)) or not _number(eps_value) or not eps_value > 0:
        raise bad(f"coulomb_smoothing must be a number > 0 (rad/s), got {eps_value!r}")
    eps = float(eps_value)
    torque_unit = doc.get("torque_unit", "N*m")
    if not isinstance(torque_unit, str) or not torque_unit:
        raise bad(f"torque_unit must be a non-empty string, got {torque_unit!r}")
    params = doc.get("parameters")
    if not isinstance(params, dict):
        raise bad("'parameters' must be an object of inertia, gravity_moment, ...")
    unknown = sorted(set(params) - set(PARAMETER_NAMES))
    if unknown:
        raise bad(f"unknown parameter {unknown[0]!r}; the model has {', '.join(PARAMETER_NAMES)}")
    values: dict[str, float | None] = {}
    sds: dict[str, float | None] = {}
    for name in PARAMETER_NAMES:
        entry = params.get(name)
        if not isinstance(entry, dict):
            raise bad(f"parameter {name!r} missing: give {{\"value\", \"sd\", \"unit\"}}")
        value, sd, unit = entry.get("value"), entry.get("sd"), entry.get("unit")
        if value is not None and not _number(value):
            raise bad(f"{name}.value must be a finite number or null, got {value!r}")
        if sd is not None and (not _number(sd) or sd < 0):
            raise bad(f"{name}.sd must be a number >= 0 or null, got {sd!r}")
        if unit != unit_of(name, torque_unit):
            raise bad(f"{name}.unit is {unit!r}, expected {unit_of(name, torque_unit)!r}")
        values[name], sds[name] = (None if value is None else float(value)), (
            None if sd is None else float(sd))
    if values["inertia"] is not None and not values["inertia"] > 0:
        raise bad(f"inertia.value must be > 0, got {values['inertia']}")
    if values["torque_delay"] is not None and values["torque_delay"] < 0:
        raise bad(f"torque_delay.value must be >= 0 s, got {values['torque_delay']}")
    known = {"format", "model", "coulomb_smoothing", "torque_unit", "parameters"}
    extra = {k: v for k, v in doc.items() if k not in known}
    return PlantFile(values, sds, eps, torque_unit, extra)


def parameter_fields() -> tuple[str, ...]:
    """The dataclass field names, in :data:`PARAMETER_NAMES` order (a check for the tests)."""
    return tuple(f.name for f in fields(PlantParameters))

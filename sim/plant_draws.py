"""Plants drawn from a fit's uncertainty: what `sim sweep --plant` and `sim laws --plant` run.

A fitted plant.json (:mod:`legswing.sim.plant_model`) gives each parameter's
value and standard error and the correlations between the fitted ones. The
draws are a multivariate normal with that mean and covariance, truncated to
the physical plants (I > 0, G > 0, c >= 0, tau_c >= 0, d >= 0) by rejection:
a draw outside is discarded and replaced, so the accepted draws are the
normal conditioned on the physical set. Seeded: the same file, count and
seed give the same plants.

A parameter without an sd (held by the fit) is drawn at its value. The
correlations in plant.json are rounded, so the matrix they make may be a
little indefinite: its negative eigenvalues are clipped to zero.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from legswing.sim.plant_model import PARAMETER_NAMES, PlantFile, PlantParameters

# The physical set: name -> (lower bound, bound included).
PHYSICAL: dict[str, tuple[float, bool]] = {
    "inertia": (0.0, False),
    "gravity_moment": (0.0, False),
    "viscous": (0.0, True),
    "coulomb": (0.0, True),
    "torque_delay": (0.0, True),
}
MIN_ACCEPTANCE = 0.01  # fewer physical draws than this share: the fit's uncertainty is not a plant
_ROUNDS = 100  # batches of rejection sampling before giving up (bounded)


class PlantDrawError(ValueError):
    """The file's uncertainty cannot give physical plants; one line saying why."""


def covariance(sds: Mapping[str, float | None],
               correlations: Mapping[str, Mapping[str, float]]) -> np.ndarray:
    """The 7 x 7 covariance in PARAMETER_NAMES order (positive semi-definite)."""
    sd = np.array([float(sds.get(n) or 0.0) for n in PARAMETER_NAMES])
    corr = np.eye(len(PARAMETER_NAMES))
    index = {n: i for i, n in enumerate(PARAMETER_NAMES)}
    for a, row in correlations.items():
        for b, r in row.items():
            if a in index and b in index and a != b:
                i, j = index[a], index[b]
                corr[i, j] = corr[j, i] = max(-1.0, min(1.0, float(r)))
    cov = corr * np.outer(sd, sd)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    return np.asarray((v * np.clip(w, 0.0, None)) @ v.T)


def physical(x: np.ndarray) -> np.ndarray:
    """Per row of ``x`` (PARAMETER_NAMES columns): inside the physical set."""
    ok = np.all(np.isfinite(x), axis=1)
    for name, (lo, closed) in PHYSICAL.items():
        col = x[:, PARAMETER_NAMES.index(name)]
        ok &= (col >= lo) if closed else (col > lo)
    return np.asarray(ok)


def draw_plants(plant: PlantFile, n: int, seed: int) -> list[PlantParameters]:
    """``n`` physical plants from ``plant``'s uncertainty (numpy default_rng(seed)).

    PlantFileError if the file does not identify every parameter;
    PlantDrawError if under MIN_ACCEPTANCE of the normal is physical.
    """
    if n < 1:
        raise ValueError("the number of plants must be at least 1")
    mean = plant.parameters_or_error().as_array()
    correlations = plant.extra.get("correlations") or {}
    if not isinstance(correlations, dict) or not all(isinstance(r, dict) for r in correlations.values()):
        raise PlantDrawError("plant.json: 'correlations' must be an object of objects "
                             "(parameter -> parameter -> r)")
    cov = covariance(plant.sds, correlations)
    w, v = np.linalg.eigh(cov)
    factor = v * np.sqrt(np.clip(w, 0.0, None))  # x = mean + factor z, z ~ N(0, 1)
    rng = np.random.default_rng(seed)
    batch = max(n, 64)
    kept: list[np.ndarray] = []
    have = drawn = 0
    for _ in range(_ROUNDS):
        x = mean + rng.standard_normal((batch, len(mean))) @ factor.T
        good = x[physical(x)]
        drawn += batch
        kept.append(good)
        have += len(good)
        if have >= n:
            break
        if drawn >= 10 * batch and have < MIN_ACCEPTANCE * drawn:
            break
    if have < n:
        share = have / drawn
        raise PlantDrawError(
            f"only {100 * share:.2g} % of the plants drawn from the fit's uncertainty are physical "
            "(I > 0, G > 0, c, tau_c, d >= 0): the fit is too uncertain to draw from; "
            "record a longer run or fit again")
    rows = np.concatenate(kept)[:n]
    return [PlantParameters.from_array(r) for r in rows]

"""plant.json files for the tests of ``--plant PLANT.json`` (sim/plant_model's format)."""

from __future__ import annotations

import json
from pathlib import Path

from legswing.sim.plant_model import DEFAULT_COULOMB_SMOOTHING, PARAMETER_NAMES, plant_document

# Every term of the model nonzero, and a delay of 4.5 ticks (a split tick).
FITTED = {"inertia": 0.1, "gravity_moment": 1.2, "viscous": 0.01, "coulomb": 0.01,
          "angle_offset": 0.02, "torque_delay": 0.0045, "stiffness": 0.05}


def write_plant(path: Path, unit: str = "N*m", **values: float | None) -> Path:
    """A plant.json of FITTED with ``values`` replaced (None: not identified)."""
    doc = plant_document({**FITTED, **values}, {n: None for n in PARAMETER_NAMES},
                         DEFAULT_COULOMB_SMOOTHING, torque_unit=unit)
    path.write_text(json.dumps(doc))
    return path

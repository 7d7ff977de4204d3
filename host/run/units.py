"""The unit of every CSV column legswing writes, and ``units.json`` beside the files.

One table, :data:`UNITS`: a column's unit is the wire schema's unit of the
field it comes from (firmware/proto/schema.toml; tests/test_run_history.py checks
each against it), or the unit of what legswing computes from them. Codes and
bit sets name their table (``Op``, ``ErrorBit`` ... in docs/protocol.md);
"-" is dimensionless; ``z`` is the unit of the performance variable (J for
the energy, rad/s for the speed: parameter ``perf``).

``units.json``: ``{"ticks.csv": {"t_us": "us", ...}, "swings.csv": {...}}``,
written once when a run folder is created (and beside a sweep table), so a
lab's tools read the units without reading our docs; ``replay --out
FILE.csv`` writes ``FILE.units.json`` beside its file.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

UNITS_NAME = "units.json"

_ESTIMATES = {f"{k}{m}": u for m in (1, 2, 3) for k, u in (("a", "-"), ("b", "z/(N*m)"), ("c", "z"))}

UNITS: dict[str, str] = {
    # ticks.csv (host/run/columns.py)
    "host_s": "s",
    "seq": "-",
    "tick": "-",
    "t_us": "us",
    "theta": "rad",
    "omega": "rad/s",
    "fresh": "-",
    "hw_faults": "ErrorBit",
    "op": "Op",
    "op_param": "-",  # a parameter id (docs/parameters.md)
    "op_value": "unit of parameter op_param",
    "op_status": "ParamStatus or CommandStatus",
    "event": "-",
    "acted": "-",
    "adapted": "-",
    "event_lag": "s",
    "z": "J or rad/s",
    "pred_error": "z",
    "u_cmd": "N*m",
    "u_applied": "N*m",
    **_ESTIMATES,
    "theta_f": "rad",
    "omega_f": "rad/s",
    "mode": "Mode",
    "errors": "ErrorBit",
    "app_flags": "AppFlag",
    "motor_state": "MotorState",
    "motor_torque": "N*m (motor shaft)",
    "motor_cmds": "-",
    "motor_asked": "N*m (motor shaft)",
    "motor_cap": "N*m (motor shaft)",
    "motor_reason": "OdriveReason",
    "loop_max_us": "us",
    "overruns": "-",
    "imu_samples": "-",
    "imu_errors": "-",
    "tx_dropped": "-",
    # swings.csv (host/run/swings.py) and load_run's computed columns
    "trial": "-",
    "swing": "swing",
    "t_s": "s",
    "free_decay": "-",
    "error_pct": "%",
    "at_bound": "parameter names",
    # a sweep table (sim/sweep_output.py)
    "plant": "-",
    "m": "kg",
    "c": "N*m*s/rad",
    "inertia": "kg*m^2",  # plants drawn from a fit (sim/plant_draws.py)
    "gravity_moment": "N*m",
    "stiffness": "N*m/rad",
    "coulomb": "N*m",
    "angle_offset": "rad",
    "torque_delay": "s",
    "engine": "-",  # native, scipy or sih (sim/sweep_output.py ENGINE_NOTES)
    "start_error": "-",  # relative to z0
    "seed": "-",
    "law": "-",
    "settle_2": "period",
    "settle_10": "period",
    "final_error_pct": "%",
    "stopped": "-",
    "overshoot_pct": "%",
    "mean_abs_torque": "N*m",
}


def unit_of(column: str) -> str:
    """The unit of ``column`` (a sweep's err_0, err_1 ... are errors in %)."""
    if column in UNITS:
        return UNITS[column]
    if column.startswith("err_") and column[4:].isdigit():
        return "%"
    raise KeyError(f"no unit for column {column!r}: add it to legswing.host.run.units.UNITS")


def units_of(columns: Sequence[str]) -> dict[str, str]:
    return {c: unit_of(c) for c in columns}


def write_units(folder: Path, files: Mapping[str, Sequence[str]]) -> Path:
    """``folder/units.json``: the unit of every column of each CSV file named in ``files``."""
    path = folder / UNITS_NAME
    text = json.dumps({name: units_of(cols) for name, cols in files.items()}, indent=2) + "\n"
    path.write_text(text)
    return path


def write_units_beside(csv_path: Path, columns: Sequence[str]) -> Path:
    """``FILE.units.json`` beside ``FILE.csv`` (a file whose folder is not its own)."""
    path = csv_path.with_name(csv_path.stem + ".units.json")
    text = json.dumps({csv_path.name: units_of(columns)}, indent=2) + "\n"
    path.write_text(text)
    return path

"""Replay a 1 kHz sensor stream through the firmware core.

Reading, validation and writing are shared; only the core differs between
``--impl native`` (the C++ compiled for this machine), ``python`` (the
reference in sim/reference) and ``qemu`` (the C++ cross-compiled for the
Cortex-M7, run under QEMU). Every float is written with ``repr``, the
shortest string that reads back to the same bits, so equal bits give equal
files and ``cmp`` is a bit-for-bit comparison.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legswing.host.params_file import ParamsFileError, load_params
from legswing.sim.reference.params import (
    Params,
    param_values,
)
from legswing.sim.reference.replay import OUTPUT_COLUMNS, OUTPUT_NAMES, Outputs
from legswing.sim.synthetic import Stream

__all__ = ["param_values", "read_stream", "replay_file", "run", "write_outputs", "write_stream"]

IMPLEMENTATIONS = ("native", "python", "qemu")
REQUIRED_COLUMNS = ("t_us", "theta", "omega")


class ReplayInputError(ValueError):
    """The input stream or parameter file is malformed; the message says where."""


@dataclass(frozen=True)
class ReplaySummary:
    ticks: int
    events: int
    pulses: int
    adaptations: int
    final_errors: int
    final_estimates: dict[str, float]
    last_event_error_pct: float | None


def _parse_int(text: str, where: str) -> int:
    try:
        value = int(text.strip())
    except ValueError:
        raise ReplayInputError(f"{where}: {text!r} is not an integer") from None
    if value < 0 or value >= 2**63:
        raise ReplayInputError(f"{where}: {value} is outside 0 .. 2^63-1")
    return value


def _parse_float(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ReplayInputError(f"{where}: {text!r} is not a number") from None


def read_stream(path: Path) -> Stream:
    """Parse ``t_us,theta,omega[,fresh]``; t_us wraps modulo 2^32 like micros()."""
    try:
        handle = path.open(newline="")
    except OSError as exc:
        raise ReplayInputError(f"cannot read {path}: {exc.strerror}") from None
    with handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:  # an empty file is an empty stream
            return _stream([], [], [], [])
        names = [h.strip() for h in header]
        missing = [c for c in REQUIRED_COLUMNS if c not in names]
        if missing:
            raise ReplayInputError(f"{path}: missing column(s) {', '.join(missing)} in header")
        index = {name: names.index(name) for name in (*REQUIRED_COLUMNS, "fresh") if name in names}
        t_us: list[int] = []
        theta: list[float] = []
        omega: list[float] = []
        fresh: list[int] = []
        for row in reader:
            line = reader.line_num
            if not row:
                continue
            if len(row) != len(names):
                raise ReplayInputError(f"{path} line {line}: {len(row)} fields, header has {len(names)}")
            t_us.append(_parse_int(row[index["t_us"]], f"{path} line {line} t_us") & 0xFFFFFFFF)
            theta.append(_parse_float(row[index["theta"]], f"{path} line {line} theta"))
            omega.append(_parse_float(row[index["omega"]], f"{path} line {line} omega"))
            f = _parse_int(row[index["fresh"]], f"{path} line {line} fresh") if "fresh" in index else 1
            if f not in (0, 1):
                raise ReplayInputError(f"{path} line {line} fresh: {f} is not 0 or 1")
            fresh.append(f)
    return _stream(t_us, theta, omega, fresh)


def _stream(t_us: list[int], theta: list[float], omega: list[float], fresh: list[int]) -> Stream:
    return Stream(
        np.array(t_us, dtype=np.uint32),
        np.array(theta, dtype=np.float64),
        np.array(omega, dtype=np.float64),
        np.array(fresh, dtype=np.uint8),
    )


def write_stream(path: Path, stream: Stream) -> None:
    """The input format, floats written to round-trip exactly."""
    with path.open("w", newline="") as handle:
        handle.write("t_us,theta,omega,fresh\n")
        for t, th, om, fr in zip(stream.t_us.tolist(), stream.theta.tolist(),
                                 stream.omega.tolist(), stream.fresh.tolist()):
            handle.write(f"{t},{th!r},{om!r},{fr}\n")


def _native(p: Params, s: Stream) -> Outputs:
    from legswing import _native  # type: ignore[attr-defined]  # compiled extension

    result: Outputs = _native.replay(param_values(p), s.t_us, s.theta, s.omega, s.fresh)
    return result


def _python(p: Params, s: Stream) -> Outputs:
    from legswing.sim.reference.replay import replay

    return replay(p, s.t_us, s.theta, s.omega, s.fresh)


def _qemu(p: Params, s: Stream) -> Outputs:
    from legswing.host.target.qemu import replay_qemu

    result: Outputs = replay_qemu(p, s.t_us, s.theta, s.omega, s.fresh)
    return result


_RUNNERS: dict[str, Callable[[Params, Stream], Outputs]] = {
    "native": _native,
    "python": _python,
    "qemu": _qemu,
}


def run(impl: str, params: Params, stream: Stream) -> Outputs:
    if impl not in _RUNNERS:
        raise ReplayInputError(f"unknown implementation {impl!r}; choose from {', '.join(IMPLEMENTATIONS)}")
    outputs = _RUNNERS[impl](params, stream)
    for name, dtype in OUTPUT_COLUMNS:
        if outputs[name].dtype != np.dtype(dtype) or len(outputs[name]) != len(stream.t_us):
            raise AssertionError(f"{impl}: column {name} has dtype {outputs[name].dtype}, length {len(outputs[name])}")
    return outputs


def write_outputs(path: Path, outputs: Outputs) -> None:
    columns = [outputs[name].tolist() for name in OUTPUT_NAMES]
    with path.open("w", newline="") as handle:
        handle.write(",".join(OUTPUT_NAMES) + "\n")
        for row in zip(*columns):
            handle.write(",".join(map(repr, row)) + "\n")


def summarise(params: Params, outputs: Outputs) -> ReplaySummary:
    n = len(outputs["t_us"])
    events = np.flatnonzero(outputs["event"] != 0)
    last_pct: float | None = None
    acted = np.flatnonzero(outputs["acted"] != 0)
    if len(acted) and params.z0 != 0.0:
        last_pct = 100.0 * (float(outputs["z"][acted[-1]]) - params.z0) / params.z0
    estimates = {
        name: float(outputs[name][-1]) if n else math.nan
        for name in ("a1", "b1", "c1", "a2", "b2", "c2", "a3", "b3", "c3")
    }
    return ReplaySummary(
        ticks=n,
        events=len(events),
        pulses=len(acted),
        adaptations=int(np.count_nonzero(outputs["adapted"])),
        final_errors=int(outputs["errors"][-1]) if n else 0,
        final_estimates=estimates,
        last_event_error_pct=last_pct,
    )


def replay_file(
    input_path: Path, output_path: Path, impl: str = "native", params_path: Path | None = None
) -> ReplaySummary:
    """``legswing replay`` as a function: read, run, write, summarise."""
    try:
        params = load_params(params_path)
    except ParamsFileError as exc:
        raise ReplayInputError(str(exc)) from None
    stream = read_stream(input_path)
    outputs = run(impl, params, stream)
    write_outputs(output_path, outputs)
    return summarise(params, outputs)

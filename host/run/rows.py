"""Telemetry frame -> CSV rows: the one mapping of the wire onto ticks.csv.

See host/run/columns.py for which cells each row fills.
"""

from __future__ import annotations

from legswing.host.run.columns import INDEX, NAMES
from legswing.host.run.tickcsv import Cell
from legswing.host.wire import codec as P

_N = len(NAMES)
_I = INDEX
# (field of the message, its column): what each part of a frame writes as it is
_COMMAND_CELLS = (("op", "op"), ("param_id", "op_param"), ("value", "op_value"),
                  ("status", "op_status"))
_SNAPSHOT_CELLS = tuple((name, name) for name in (
    "u_cmd", "u_applied", "theta_f", "omega_f", "mode", "errors", "app_flags", "motor_state",
    "motor_torque", "motor_cmds", "motor_asked", "motor_cap", "motor_reason", "loop_max_us",
    "overruns", "imu_samples", "imu_errors", "tx_dropped"))
_DECISION_CELLS = tuple((name, name) for name in (
    "event", "acted", "adapted", "event_lag", "z", "pred_error", "u_cmd", "u_applied"))


def telemetry_rows(msg: P.Telemetry, host_s: float | None) -> list[list[Cell]]:
    """One row per tick of ``msg``, oldest first (see telemetry_columns)."""
    rows = [_tick_row(msg, k, host_s) for k in range(len(msg.ticks))]
    _fill(msg, dict(enumerate(rows)), len(rows))
    return rows


def marked_rows(msg: P.Telemetry, host_s: float | None) -> dict[int, list[Cell]]:
    """The rows of ``msg`` a command entry or decision writes to, by tick.

    Each is the row telemetry_rows gives for that tick; every other tick's
    row is a plain one (the tick record, and the snapshot on the last), which
    the bulk path formats (legswing.host.run.bulk_rows).
    """
    n = len(msg.ticks)
    ticks = {c.tick for c in msg.cmds if c.tick < n} | {d.tick for d in msg.decisions if d.tick < n}
    rows = {k: _tick_row(msg, k, host_s) for k in sorted(ticks)}
    _fill(msg, rows, n)
    return rows


def _tick_row(msg: P.Telemetry, k: int, host_s: float | None) -> list[Cell]:
    t = msg.ticks[k]
    row: list[Cell] = [None] * _N
    row[0] = host_s
    row[1] = msg.seq
    row[2] = k
    row[3] = t.t_us
    row[4] = t.theta
    row[5] = t.omega
    row[6] = t.fresh
    row[7] = t.hw_faults
    row[_I["event"]] = 0
    row[_I["acted"]] = 0
    row[_I["adapted"]] = 0
    return row


def _fill(msg: P.Telemetry, rows: dict[int, list[Cell]], n: int) -> None:
    """Put the command entries, the snapshot (row n - 1) and the decisions into ``rows``."""
    for c in msg.cmds:
        row = rows.get(c.tick) if c.tick < n else None
        if row is not None:
            _put(row, c, _COMMAND_CELLS)
    # The snapshot first, so that a decision on the last tick (the same
    # core Output) is what the row shows if the two ever disagreed.
    last = rows.get(n - 1) if n else None
    if last is not None:
        _put_estimates(last, msg.a, msg.b, msg.c)
        _put(last, msg, _SNAPSHOT_CELLS)
    for d in msg.decisions:
        row = rows.get(d.tick) if d.tick < n else None
        if row is not None:
            _put(row, d, _DECISION_CELLS)
            _put_estimates(row, d.a, d.b, d.c)


def _put(row: list[Cell], part: object, cells: tuple[tuple[str, str], ...]) -> None:
    for field, column in cells:
        row[_I[column]] = getattr(part, field)


def _put_estimates(row: list[Cell], a: list[float], b: list[float], c: list[float]) -> None:
    base = _I["a1"]
    for m in range(3):
        row[base + 3 * m] = a[m]
        row[base + 3 * m + 1] = b[m]
        row[base + 3 * m + 2] = c[m]

"""ticks.csv rows of plain telemetry frames, in bulk.

A batch of :class:`legswing.host.wire.bulk.PlainTelemetry` frames is one NumPy
record array; its text is two calls of ``legswing._native.format_rows``
(floats exactly as ``repr``) with the fixed cells put around them. The text
is exactly :func:`legswing.host.run.rows.telemetry_rows` written by
:class:`legswing.host.run.tickcsv.TickCsv`: tests/test_bulk_telemetry.py
compares the two byte for byte.
"""

from __future__ import annotations

import re

import numpy as np

from legswing import _native  # type: ignore[attr-defined]  # compiled extension
from legswing.host.run.columns import NAMES
from legswing.host.wire.bulk import PLAIN_DTYPE, TICK_FIELDS, PlainTelemetry
from legswing.host.wire.codec import TICKS_PER_FRAME

# ticks.csv columns as the bulk path fills them: cells 1..7 of every row
# (seq, tick and the tick record) and cells 18..40 of a frame's last row
# (the snapshot); 8..17 are fixed for a plain frame (no op, no decision).
_ROW_FIRST = NAMES.index("seq")
_ROW_LAST = NAMES.index("hw_faults")
_SNAP_FIRST = NAMES.index("u_cmd")
_FIXED = {"event": "0", "acted": "0", "adapted": "0"}
_GAP = "".join("," + _FIXED.get(name, "") for name in NAMES[_ROW_LAST + 1:_SNAP_FIRST])
_TAIL = _GAP + "," * (len(NAMES) - _SNAP_FIRST)  # rest of a row without the snapshot
_ESTIMATE = re.compile(r"([abc])([123])")


def _snapshot_field(name: str) -> tuple[str, int | None]:
    est = _ESTIMATE.fullmatch(name)
    return (est.group(1), int(est.group(2)) - 1) if est else (name, None)


_SNAPSHOT_FIELDS = [_snapshot_field(name) for name in NAMES[_SNAP_FIRST:]]


def _snapshot_columns(frames: np.ndarray) -> list[np.ndarray]:
    # strided views: format_rows reads the record fields in place
    return [frames[name] if k is None else frames[name][:, k] for name, k in _SNAPSHOT_FIELDS]


_TICK_INDEX = np.tile(np.arange(TICKS_PER_FRAME, dtype=np.uint8), 1024)


def _tick_index(n: int) -> np.ndarray:
    """0, 1, .., 4 repeated for n frames."""
    if n * TICKS_PER_FRAME <= len(_TICK_INDEX):
        return _TICK_INDEX[:n * TICKS_PER_FRAME]
    return np.tile(np.arange(TICKS_PER_FRAME, dtype=np.uint8), n)


def csv_text(frames: list[PlainTelemetry], host_s: float | None,
             marked: dict[int, bytes] | None = None) -> bytes:
    """The frames' ticks.csv rows, five per frame, byte for byte as the row path writes them.

    Numbers are formatted by ``legswing._native.format_rows`` (floats exactly
    as ``repr``); the fixed cells are put around them here. ``marked``: rows
    (5 * frame + tick) whose line (no newline) is given, those a command
    entry or decision writes to; they replace the plain rows there.
    """
    n = len(frames)
    if n == 0:
        return b""
    arr = np.frombuffer(b"".join([f.raw for f in frames]), dtype=PLAIN_DTYPE)
    ticks = arr["ticks"]
    row_cols = [np.repeat(arr["seq"], TICKS_PER_FRAME), _tick_index(n)]
    row_cols += [np.ascontiguousarray(ticks[name]).ravel() for name in TICK_FIELDS]
    if host_s is not None:
        row_cols.insert(0, np.full(n * TICKS_PER_FRAME, float(host_s)))
        start = b""
    else:
        start = b","  # the empty host_s cell
    rows = _native.format_rows(row_cols).split(b"\n")
    snaps = _native.format_rows(_snapshot_columns(arr)).split(b"\n")
    per = 2 * TICKS_PER_FRAME + 1  # pieces per frame: rows, joints, the snapshot
    pieces: list[bytes] = [b""] * (per * n)
    joint = (_TAIL + "\n").encode() + start
    for k in range(TICKS_PER_FRAME):
        pieces[2 * k::per] = rows[k:TICKS_PER_FRAME * n:TICKS_PER_FRAME]
        pieces[2 * k + 1::per] = [joint if k < TICKS_PER_FRAME - 1 else _GAP.encode() + b","] * n
    pieces[per - 1::per] = [s + b"\n" + start for s in snaps[:n]]
    last = TICKS_PER_FRAME - 1
    for row, text in (marked or {}).items():
        # the row's pieces: its cells, then what follows them up to the next row's start
        i, k = divmod(row, TICKS_PER_FRAME)
        at = per * i + 2 * k
        pieces[at] = text[len(start):] + b"\n" + start
        pieces[at + 1] = b""
        if k == last:
            pieces[at + 2] = b""
    return start + b"".join(pieces)[:-len(start) or None]

"""The run's CSV, written continuously: flushed often, synced less often.

Durability policy (docs/host.md):

- Rows go to a user-space buffer and reach the kernel with ``flush()`` at
  least every ``flush_s`` (0.25 s) whenever the logger loop runs, which is
  every read timeout (50 ms) even with no data. Data handed to the kernel
  survives the logger being killed (``kill -9``, a crash): at most the last
  0.25 s is lost.
- ``os.fsync`` every ``fsync_s`` (2 s) and at close pushes the file to the
  disk, which bounds the loss on a power cut or kernel panic without
  paying a disk round trip on every flush.

Floats are written with ``repr``, the shortest text that reads back to the
same bits (``nan``, ``inf`` and ``-0.0`` included), so ``verify`` works from
the CSV alone. Empty cells are "not on this tick": pandas and MATLAB's
``readtable`` read them as NaN.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from legswing.host.run.folder import open_exclusive

Cell = int | float | str | None

FLUSH_S = 0.25
FSYNC_S = 2.0


def format_cell(value: Cell) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class _SyncedFile:
    """A new file (never an existing one) flushed and fsynced on a schedule.

    The schedule bounds what a crash loses: at most ``flush_s`` of data for
    a killed process, ``fsync_s`` for a power cut.
    """

    def __init__(self, path: Path, mode: str, *, flush_s: float, fsync_s: float,
                 now: float) -> None:
        self.path = path
        self._flush_s = flush_s
        self._fsync_s = fsync_s
        self._last_flush = now
        self._last_fsync = now
        newline = "" if "b" not in mode else None
        self._file = os.fdopen(open_exclusive(path), mode, newline=newline, buffering=1 << 16)

    def service(self, now: float) -> None:
        """Flush and sync on schedule; call on every loop turn."""
        if now - self._last_flush >= self._flush_s:
            self._file.flush()
            self._last_flush = now
        if now - self._last_fsync >= self._fsync_s:
            os.fsync(self._file.fileno())
            self._last_fsync = now

    def close(self) -> None:
        if self._file.closed:
            return
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()


class TickCsv(_SyncedFile):
    """Append-only CSV with a fixed header; never opens an existing file."""

    def __init__(
        self,
        path: Path,
        columns: Sequence[str],
        *,
        flush_s: float = FLUSH_S,
        fsync_s: float = FSYNC_S,
        now: float = 0.0,
    ) -> None:
        super().__init__(path, "w", flush_s=flush_s, fsync_s=fsync_s, now=now)
        self.columns = tuple(columns)
        self.rows = 0
        self._file.write(",".join(self.columns) + "\n")
        self._file.flush()

    def write_rows(self, rows: Iterable[Sequence[Cell]]) -> None:
        lines = []
        for row in rows:
            lines.append(",".join([format_cell(v) for v in row]))
        if lines:
            self._file.write("\n".join(lines) + "\n")
            self.rows += len(lines)


class RawCapture(_SyncedFile):
    """The port's bytes, unmodified, under the same flush/sync policy."""

    def __init__(self, path: Path, *, flush_s: float = FLUSH_S, fsync_s: float = FSYNC_S,
                 now: float = 0.0) -> None:
        super().__init__(path, "wb", flush_s=flush_s, fsync_s=fsync_s, now=now)
        self.bytes = 0

    def write(self, data: bytes) -> None:
        self._file.write(data)
        self.bytes += len(data)

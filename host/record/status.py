"""The logger's one-line status: frame rate, losses, current error, â and b̂."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

_WINDOW_S = 2.0


@dataclass
class RateMeter:
    """Frames per second over the last ``window_s`` of host time."""

    window_s: float = _WINDOW_S
    _marks: deque[tuple[float, int]] = field(default_factory=deque)

    def add(self, now: float, frames_total: int) -> None:
        self._marks.append((now, frames_total))
        while len(self._marks) > 2 and now - self._marks[0][0] > self.window_s:
            self._marks.popleft()

    def rate(self) -> float:
        if len(self._marks) < 2:
            return 0.0
        (t0, n0), (t1, n1) = self._marks[0], self._marks[-1]
        return (n1 - n0) / (t1 - t0) if t1 > t0 else 0.0


@dataclass
class Snapshot:
    """What the status line shows; filled by the logger as frames arrive."""

    frames: int = 0
    rows: int = 0
    dropped: int = 0
    crc_errors: int = 0
    damaged: int = 0
    resyncs: int = 0
    gaps: int = 0
    link_up: bool = True
    mode: int | None = None
    errors: int | None = None
    last_error_pct: float | None = None
    a: float | None = None
    b: float | None = None


_MODES = {0: "idle", 1: "run", 2: "FAULT"}


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def status_line(s: Snapshot, rate_hz: float) -> str:
    """E.g. ``200.0 fr/s  frames 1200  drop 0  crc 0  ...  err -3.1%  a 0.98 b 0.150``."""
    mode = "-" if s.mode is None else _MODES.get(s.mode, str(s.mode))
    link = "" if s.link_up else "  PORT LOST (retrying)"
    err_bits = "" if not s.errors else f"  errors 0x{s.errors:x}"
    return (
        f"{rate_hz:6.1f} fr/s  frames {s.frames}  rows {s.rows}  drop {s.dropped}  "
        f"crc {s.crc_errors}  bad {s.damaged}  resync {s.resyncs}  gaps {s.gaps}  "
        f"{mode}{err_bits}  err {_num(s.last_error_pct, '+.1f')}%  "
        f"a {_num(s.a, '.4g')} b {_num(s.b, '.4g')}{link}"
    )

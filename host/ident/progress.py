"""What an identification trial does, read from the growing ticks.csv of its run.

The logger writes ticks.csv as the telemetry arrives; :class:`TickFollower`
reads the rows appended since the last call, and :class:`TrialProgress`
turns them into steps a person can follow: each pulse (k of n, its torque),
the amplitude at each positive turning point after the last pulse, and the
trial's end (idle: it ended by itself; fault: the core stopped it).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

MODE_IDLE, MODE_RUNNING, MODE_FAULT = 0, 1, 2


class TickFollower:
    """The complete rows appended to a CSV since the last :meth:`rows` call."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._header: list[str] | None = None

    def rows(self) -> Iterator[dict[str, str]]:
        try:
            with self.path.open("rb") as f:
                f.seek(self._offset)
                data = f.read()
        except FileNotFoundError:
            return
        end = data.rfind(b"\n")
        if end < 0:
            return
        self._offset += end + 1
        lines = data[:end].decode("utf-8", "replace").splitlines()
        for values in csv.reader(lines):
            if self._header is None:
                self._header = values
                continue
            yield dict(zip(self._header, values))


@dataclass(frozen=True)
class Step:
    kind: str  # "pulse", "decay", "end", "fault"
    text: str


def _number(row: dict[str, str], name: str) -> float:
    text = row.get(name, "")
    return float(text) if text not in ("", None) else math.nan


class TrialProgress:
    """The trial's steps from its ticks (a run that also holds the rows before the Start)."""

    def __init__(self, pulses: int) -> None:
        self.pulses = pulses
        self.pulses_seen = 0
        self.started = False  # a snapshot said RUNNING
        self.finished: str | None = None  # "end" or "fault"
        self._t0_us: int | None = None
        self._prev_omega = math.nan

    def feed(self, row: dict[str, str]) -> list[Step]:
        steps: list[Step] = []
        t_us = int(row["t_us"]) if row.get("t_us") else None
        if t_us is not None and self._t0_us is None:
            self._t0_us = t_us
        t = ((t_us - self._t0_us) & 0xFFFFFFFF) / 1e6 if t_us is not None and self._t0_us is not None else 0.0
        # a pulse is set only in a trial (the rows before the Start are idle)
        if row.get("acted") == "1" and self.finished is None and self.pulses_seen < self.pulses:
            self.pulses_seen += 1
            start = " from rest" if self.pulses_seen == 1 else ""
            steps.append(Step("pulse", f"pulse {self.pulses_seen} of {self.pulses}: "
                              f"{_number(row, 'u_applied'):.4g} N*m{start} at t = {t:.2f} s, "
                              f"theta {_number(row, 'theta'):+.3f} rad, "
                              f"omega {_number(row, 'omega'):+.3f} rad/s"))
            self.started = True
        mode = row.get("mode", "")
        if mode != "":
            m = int(mode)
            if m == MODE_RUNNING:
                self.started = True
            elif self.started and self.finished is None:
                self.finished = "end" if m == MODE_IDLE else "fault"
                what = ("the trial ended by itself (torque off)" if m == MODE_IDLE else
                        f"the core stopped the trial: fault, errors {row.get('errors', '?')} "
                        "(torque off)")
                steps.append(Step(self.finished, f"{what} at t = {t:.2f} s"))
            omega, theta = _number(row, "omega_f"), _number(row, "theta_f")
            if (self.started and self.finished is None and self.pulses_seen >= self.pulses
                    and self._prev_omega > 0.0 >= omega):
                steps.append(Step("decay", f"free decay: amplitude {abs(theta):.3f} rad "
                                  f"at t = {t:.2f} s"))
            if math.isfinite(omega):
                self._prev_omega = omega
        return steps

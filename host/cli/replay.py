"""``legswing replay``: run the firmware logic tick by tick over a sensor stream."""

from __future__ import annotations

import argparse
from pathlib import Path

from legswing.host.analysis.replay import (
    IMPLEMENTATIONS,
    ReplayInputError,
    ReplaySummary,
    replay_file,
)
from legswing.host.errors import UserError
from legswing.host.target.build import TargetError


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "replay",
        help="replay a 1 kHz sensor CSV through the firmware core",
        description="Input header t_us,theta,omega[,fresh]: one row per 1 kHz tick, t_us in "
        "microseconds, theta in rad, omega in rad/s, fresh 1 = new IMU sample (default).",
    )
    p.add_argument("input", type=Path, help="sensor stream CSV")
    p.add_argument("--impl", choices=IMPLEMENTATIONS, default="native", help="core implementation")
    p.add_argument("--out", type=Path, required=True, help="output CSV (one row per input row)")
    p.add_argument("--params", type=Path, help="JSON object overriding the default parameters")
    p.set_defaults(func=_main)


def format_summary(s: ReplaySummary) -> str:
    lines = [
        f"ticks: {s.ticks}",
        f"events: {s.events}",
        f"pulses: {s.pulses}",
        f"adaptations: {s.adaptations}",
        f"error bits: 0x{s.final_errors:08x}",
    ]
    if s.last_event_error_pct is not None:
        lines.append(f"last event error: {s.last_event_error_pct:+.2f} %")
    lines.append("final estimates: " + " ".join(f"{k}={v:.6g}" for k, v in s.final_estimates.items()))
    return "\n".join(lines)


def _main(args: argparse.Namespace) -> int:
    try:
        summary = replay_file(args.input, args.out, args.impl, args.params)
    except (ReplayInputError, TargetError) as exc:  # bad input, or no ARM toolchain/QEMU
        raise UserError(str(exc)) from None
    print(format_summary(summary))
    return 0

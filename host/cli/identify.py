"""``legswing identify``: the guided identification trial (legswing.host.ident.trial)."""

from __future__ import annotations

import argparse
import math
import signal
from pathlib import Path

from legswing.host.errors import UserError


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "identify",
        help="identification trial: known torque pulses, then a free decay, recorded for `fit`",
        description="Records PORT into a new run folder in OUT (as `legswing log`), sets the "
        "identification trial's parameters (ident = 1 and the options given; the others as the "
        "device has them), starts it and prints each step. From rest, a pulse of known torque, "
        "later ones near turning points up to the aimed amplitude, then torque off and a free "
        "decay; the trial ends by itself. Ctrl-C sends an e-stop. Then: `legswing fit RUN --out "
        "DIR`. Only for a port no `legswing log` records yet (identify records it itself).",
    )
    p.add_argument("--port", required=True, help="device path (any name of it) or pyserial URL")
    p.add_argument("--out", type=Path, required=True, help="folder that receives the run folder")
    p.add_argument("--torque", type=_positive, metavar="NM",
                   help="joint torque of each pulse (N*m; default: the device's ident_torque, "
                   "1 N*m after a boot); at most the drive's limit")
    p.add_argument("--pulse-s", type=_positive, metavar="S", help="pulse length (s)")
    p.add_argument("--pulses", type=int, metavar="N", help="pulses (1 .. 32)")
    p.add_argument("--omega", type=_positive, metavar="RAD_S",
                   help="a later pulse fires below this |omega| near a turning point")
    p.add_argument("--amp", type=_positive, metavar="RAD", help="amplitude the pulses aim at")
    p.add_argument("--end-amp", type=float, metavar="RAD",
                   help="the free decay ends at the first turning point below this")
    p.add_argument("--max-s", type=_positive, metavar="S", help="the trial's longest duration")
    p.add_argument("--timeout", type=_positive, default=1.0,
                   help="seconds to wait for each command's reply (default 1)")
    p.set_defaults(func=_identify)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _identify(args: argparse.Namespace) -> int:
    from legswing.host.ident.trial import IdentifyError, IdentifyOptions, run_identify

    if not args.out.is_dir():
        raise UserError(f"--out {args.out}: no such folder; create it first")
    signal.signal(signal.SIGTERM, _interrupt)  # as Ctrl-C: e-stop, then the run closed
    opts = IdentifyOptions(torque=args.torque, pulse_s=args.pulse_s, pulses=args.pulses,
                           omega=args.omega, amp=args.amp, end_amp=args.end_amp,
                           max_s=args.max_s, timeout=args.timeout)
    try:
        result = run_identify(args.port, args.out, opts, say=lambda s: print(s, flush=True))
    except IdentifyError as exc:
        raise UserError(str(exc)) from None
    print(f"run: {result.run_dir}")
    if result.outcome != "end":
        print(f"legswing identify: the trial did not end by itself ({result.outcome}); the run "
              "holds what was recorded")
        return 1
    print(f"next: legswing fit {result.run_dir} --out {args.out}")
    return 0

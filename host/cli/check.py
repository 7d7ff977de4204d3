"""``legswing check``: the guided rig check (first power-on, and after any change to the mounting)."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from legswing.host.device.port import PortError
from legswing.host.device.relay import RelayBusyError
from legswing.host.errors import UserError
from legswing.host.record.logger import LoggerError, log
from legswing.host.run.folder import RunFolderError

DEFAULT_SECONDS = 8.0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "check", help="guided rig check: swing the disarmed pendulum by hand, get pass/fail",
        description="With the motor disarmed (ODrive idle, cable unhooked), swing the pendulum "
        "by hand about 30 degrees and let it swing freely while the check records. From the "
        "telemetry it checks the IMU rate, the loop timing, the sign of θ̇ against dθ/dt, that "
        "θ = 0 is the bottom, the ODrive's state, and each ODrive setting the firmware read at "
        "connect (version, torque_constant, current_lim and the torque cap, modes, watchdog, "
        "velocity limit); each failure comes with its fix. While a "
        "trial runs it judges no mounting (stop the trial first); on the SIH image it skips the "
        "mounting checks. Exit 0 on pass, 1 on fail.")
    p.add_argument("--port", required=True, help="device path or pyserial URL")
    p.add_argument("--duration", type=float, default=DEFAULT_SECONDS,
                   help=f"seconds to record (default {DEFAULT_SECONDS:g})")
    p.add_argument("--armed", action="store_true",
                   help="expect the ODrive in closed loop (the firmware arms it only while a "
                   "trial runs): a motor fault fails the check")
    p.add_argument("--out", type=Path,
                   help="keep the recording: a new run folder is created under this folder")
    p.add_argument("--yes", action="store_true", help="do not wait for Enter before recording")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from legswing.host.analysis.check import check_run, verdict
    from legswing.host.run.read import read_run

    if not args.duration > 0:
        raise UserError(f"--duration must be positive, got {args.duration:g}")
    print("rig check: disarm the motor first (ODrive idle, cable unhooked, no trial running).")
    print(f"  swing the pendulum by hand about 30 degrees and let it go; recording "
          f"{args.duration:g} s.")
    if not args.yes and sys.stdin.isatty():
        input("  press Enter, then swing ... ")
    with tempfile.TemporaryDirectory(prefix="legswing-check-") as tmp:
        out = args.out if args.out is not None else Path(tmp)
        try:
            summary = log(args.port, out, duration=args.duration, status=None)
        except (PortError, LoggerError, RelayBusyError, RunFolderError) as exc:
            raise UserError(str(exc)) from None
        findings = check_run(read_run(summary.run), armed=args.armed)
        for f in findings:
            print(f.line())
        ok = verdict(findings)
        if args.out is not None:
            print(f"run: {summary.run}")
    skipped = [f.name for f in findings if f.skipped]
    if ok:
        print("rig check: PASS" + (f" ({', '.join(skipped)} not judged: see above)" if skipped else ""))
    else:
        print("rig check: FAIL (fix the findings above, then run it again)")
    return 0 if ok else 1

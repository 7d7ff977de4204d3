"""``legswing fit``: the plant model fitted to recordings (legswing.host.analysis.fit)."""

from __future__ import annotations

import argparse
from pathlib import Path

from legswing.host.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "fit",
        help="fit I, G, friction, offset, delay and springs of the pendulum to recordings",
        description="Writes DIR/fit-<stamp>/plant.json (values, standard errors, what the data "
        "did not identify) and fit.png (measured against predicted). Inputs: run folders, or "
        "CSVs of another recorder with --time/--angle/--rate/--torque (SI units, angle zero at "
        "the bottom, counter-clockwise positive). Several inputs are fitted together.",
    )
    p.add_argument("inputs", nargs="+", type=Path, metavar="FILE_OR_RUN")
    p.add_argument("--out", type=Path, required=True, help="folder for the new fit-<stamp> folder")
    p.add_argument("--time", metavar="COL", help="CSV: time column (s)")
    p.add_argument("--angle", metavar="COL", help="CSV: angle column (rad)")
    p.add_argument("--rate", metavar="COL", help="CSV: angular rate column (rad/s)")
    p.add_argument("--torque", metavar="COL", help="CSV: torque column (the recording's unit)")
    p.add_argument("--torque-unit", default="N*m", help="the torque column's unit (default N*m)")
    p.add_argument("--window", type=float, default=1.0, metavar="S",
                   help="simulation-error window (s, default 1)")
    p.add_argument("--torque-limit", type=float, metavar="T",
                   help="the drive's torque limit (torque unit): recorded torque beyond it is "
                   "clipped to it, as the drive delivered")
    p.set_defaults(func=_fit)


def _fit(args: argparse.Namespace) -> int:
    from legswing.host.analysis.fit import CsvColumns, run_fit, summary
    from legswing.sim.plant_fit import FitOptions

    names = (args.time, args.angle, args.rate, args.torque)
    if any(n is not None for n in names) and not all(n is not None for n in names):
        raise UserError("give all four of --time, --angle, --rate and --torque, or none")
    if not 0.05 <= args.window <= 60.0:
        raise UserError(f"--window must be 0.05 .. 60 s, got {args.window:g}")
    for path in args.inputs:
        if not path.exists():
            raise UserError(f"{path}: no such file or run folder")
    if args.torque_limit is not None and not args.torque_limit > 0:
        raise UserError(f"--torque-limit must be > 0, got {args.torque_limit:g}")
    columns = CsvColumns(*names) if all(n is not None for n in names) else None
    opts = FitOptions(window_s=args.window, torque_limit=args.torque_limit)
    folder, result = run_fit(args.inputs, args.out, columns, opts, args.torque_unit)
    for line in summary(result, args.torque_unit):
        print(line)
    print(folder / "plant.json")
    return 0

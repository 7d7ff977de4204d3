"""``legswing compare``: a run against the twin of its fitted plant (legswing.host.plant.compare)."""

from __future__ import annotations

import argparse
from pathlib import Path

from legswing.host.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "compare",
        help="per swing: a run's z, pulse torque and estimates against its fitted plant's twin",
        description="Open loop: the run's recorded torque replayed through the plant from the "
        "measured state at each decision; closed loop: the firmware core with the run's "
        "parameters swinging the plant. Prints the table and the prediction errors against "
        "the run's own measurement noise; writes DIR/compare-<stamp>/compare.csv and "
        "compare.png.",
    )
    p.add_argument("run", type=Path, metavar="RUN", help="run folder (legswing log / twin)")
    p.add_argument("--plant", type=Path, required=True, metavar="PLANT.json",
                   help="the fitted plant (legswing fit)")
    p.add_argument("--trial", type=int, help="the trial to compare (default: the first)")
    p.add_argument("--draws", type=int, default=16,
                   help="noisy copies of the run for the noise band (default 16)")
    p.add_argument("--out", type=Path, help="folder for the new compare-<stamp> folder "
                   "(default: the run folder's parent)")
    p.set_defaults(func=_compare)


def _compare(args: argparse.Namespace) -> int:
    from legswing.host.plant.compare import compare_run, summary, write_comparison

    if not args.run.is_dir():
        raise UserError(f"{args.run}: no such run folder")
    if not args.plant.is_file():
        raise UserError(f"{args.plant}: no such plant file (legswing fit writes plant.json)")
    if not 3 <= args.draws <= 200:
        raise UserError(f"--draws must be 3 .. 200, got {args.draws}")
    cmp = compare_run(args.run, args.plant, trial=args.trial, draws=args.draws)
    folder = write_comparison(cmp, args.out if args.out is not None else args.run.resolve().parent)
    for line in summary(cmp):
        print(line)
    print(folder / "compare.csv")
    return 0

"""``legswing tune``: a controller's parameters for a fitted plant (legswing.host.plant.tune)."""

from __future__ import annotations

import argparse
from pathlib import Path

from legswing.host.errors import UserError
from legswing.sim.law_preset import law_choices
from legswing.sim.reference.params import VARIANT_NAMES


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "tune",
        help="nominal model, bounds, U0 and law for a fitted plant, checked on its twin",
        description="The paper's linearisation on the fitted plant gives a, b and U0; plants "
        "drawn from the fit's covariance give the bounds; the law is the one the evidence "
        "picks (--law auto). The set is run on the twin of the fitted plant and written to "
        "--out only if it settles there. The file is what `legswing params load` takes.",
    )
    p.add_argument("--plant", type=Path, required=True, metavar="PLANT.json",
                   help="the fitted plant (legswing fit)")
    p.add_argument("--out", type=Path, required=True, metavar="PARAMS.json",
                   help="new parameter file (never overwritten)")
    p.add_argument("--variant", choices=list(VARIANT_NAMES), default="1Mo-1Me-1Ad")
    p.add_argument("--law", choices=law_choices(), default="auto",
                   help="control law (default auto: the one docs/laws.md's evidence picks)")
    p.add_argument("--base", type=Path, metavar="PARAMS.json",
                   help="parameters to start from (default: the rig's, examples/rig_params.json)")
    p.add_argument("--omega-noise", type=float, metavar="RAD_S",
                   help="the IMU's rate noise per sample (default: the BNO055 model's 0.05)")
    p.add_argument("--theta-noise", type=float, metavar="RAD",
                   help="the IMU's angle noise per sample (default: the BNO055 model's 0.005)")
    p.add_argument("--draws", type=int, default=32,
                   help="plants drawn from the fit's covariance for the bounds (default 32)")
    p.set_defaults(func=_tune)


def _tune(args: argparse.Namespace) -> int:
    from legswing.host.params_file import ParamsFileError, load_params
    from legswing.host.plant.tune import summary, tune, write_tuned

    if args.out.exists():
        raise UserError(f"--out {args.out} exists; it is never overwritten: choose a new name")
    if not args.plant.is_file():
        raise UserError(f"{args.plant}: no such plant file (legswing fit writes plant.json)")
    if not 4 <= args.draws <= 1000:
        raise UserError(f"--draws must be 4 .. 1000, got {args.draws}")
    for name, value in (("--omega-noise", args.omega_noise), ("--theta-noise", args.theta_noise)):
        if value is not None and not 0.0 <= value < 10.0:
            raise UserError(f"{name} must be 0 .. 10, got {value:g}")
    try:
        base = load_params(args.base) if args.base is not None else None
    except ParamsFileError as exc:
        raise UserError(str(exc)) from None
    law = None if args.law == "auto" else args.law
    result = tune(args.plant, base, args.variant, law, args.omega_noise, args.theta_noise,
                  args.draws)
    written = write_tuned(result, args.out)
    for line in summary(result):
        print(line)
    print(f"{args.out}: {len(written)} parameter(s); load it with "
          f"`legswing params load {args.out} --port PORT`")
    return 0

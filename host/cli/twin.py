"""``legswing twin``: the firmware's own code swinging a simulated pendulum."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from legswing.host.errors import UserError
from legswing.host.target.build import TargetError
from legswing.host.twin.backends import TARGETS
from legswing.host.twin.qemu_device import QemuSihError
from legswing.host.twin.twin import (
    DEFAULT_LAW,
    PLANTS,
    SPEEDS,
    TwinError,
    TwinOptions,
    fault_names,
    format_result,
    run_twin,
)
from legswing.host.wire import codec as P
from legswing.sim.law_preset import law_choices
from legswing.sim.reference.params import VARIANT_NAMES


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "twin",
        help="run the firmware against a simulated pendulum and record it like the rig",
        description="The firmware's loop compiled natively swings a simulated pendulum; its "
        "telemetry goes through a pseudo-terminal into `legswing log`, parameters and start "
        "travel as the host's commands. Prints a summary, writes the plots, verifies the run.",
    )
    p.add_argument("--variant", choices=list(VARIANT_NAMES), default="1Mo-1Me-1Ad")
    p.add_argument("--law", choices=law_choices(), default=DEFAULT_LAW,
                   help="control law (default auto: rls-kf for 1Mo-1Me-1Ad and 2Mo-2Me-1Ad, "
                        "gradient for 2Mo-2Me-2Ad, where rls-kf overshoots more; "
                        "gradient = the paper's law and bounds)")
    p.add_argument("--fixed", dest="adaptive", action="store_false",
                   help="non-adaptive controller (fixed a, b)")
    p.add_argument("--plant", default="paper", metavar="{" + ",".join(PLANTS) + ",PLANT.json}",
                   help="paper: Sec. 4.1 point mass (m 1.889, c 0.0889); rig: Sec. 4.2 bench; "
                   "PLANT.json (`legswing fit`): the rig's drive and controller with that pendulum")
    p.add_argument("--mass", type=float, help="paper: pendulum mass (kg); rig: added mass (kg)")
    p.add_argument("--damping", type=float, help="viscous damping c (N*m*s/rad)")
    p.add_argument("--swings", type=int, default=20, help="full swings to run (default 20)")
    p.add_argument("--speed", choices=SPEEDS, default="max",
                   help="max: as fast as possible; realtime: paced to the wall clock")
    p.add_argument("--seed", type=int, default=0, help="IMU noise seed")
    p.add_argument("--target", choices=TARGETS, default="native",
                   help="native: the SIH firmware (C++ plant + IMU model) in the binding; qemu: "
                   "the same SIH image on QEMU's Cortex-M7 (same ticks.csv); odrive: the rig "
                   "firmware with upstream's ODrive and the SIH plant and IMU model")
    p.add_argument("--noise", type=float,
                   help="IMU noise scale, 1 = the rig's BNO055 model (default 0.2 paper, 1 rig)")
    p.add_argument("--imu-fault", choices=["none", "frozen", "noisy"], default="none",
                   help="inject an IMU fault (every target): frozen repeats the last reading "
                   "as fresh, noisy draws 10x the BNO055 model's noise; the core's plausibility "
                   "check must fault the trial with zero torque (docs/plausibility.md)")
    p.add_argument("--imu-fault-after", type=float, default=5.0, metavar="S",
                   help="the fault begins S seconds after the trial's start (default 5)")
    p.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder that receives the run folder (default ./runs)")
    p.add_argument("--udp", metavar="HOST:PORT",
                   help="stream the run to PlotJuggler as `legswing log --udp` does (use with "
                   "--speed realtime to watch it at the pendulum's pace)")
    p.add_argument("--serve", action="store_true",
                   help="practice target: run the firmware and pendulum on a pty in real time, "
                   "print the port and wait for `legswing log`, `params`, `start` (Ctrl-C ends)")
    p.add_argument("--link", type=Path,
                   help="with --serve: also make this path a symlink to the pty (e.g. /tmp/ttyTWIN)")
    p.set_defaults(func=_main)


def _stop_on_signals() -> None:
    """SIGINT and SIGTERM end the trial as Ctrl-C does: the run closed, the
    logger and the plotting process ended, the summary printed.

    Set deliberately: a shell starts a background job (``legswing twin … &``)
    with SIGINT ignored, and ``kill -INT`` must still stop it; SIGTERM's
    default would end the twin without its cleanup.
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _main(args: argparse.Namespace) -> int:
    _stop_on_signals()
    opts = TwinOptions(variant=args.variant, plant=args.plant, mass=args.mass,
                       damping=args.damping, swings=args.swings, speed=args.speed,
                       seed=args.seed, adaptive=args.adaptive, noise=args.noise, law=args.law,
                       target=args.target, imu_fault=args.imu_fault,
                       imu_fault_after=args.imu_fault_after)
    if args.serve:
        return _serve(opts, args.link)
    if args.link is not None:
        raise UserError("--link goes with --serve")
    _check_out(args.out)
    if args.udp is not None:
        from legswing.host.record.live import parse_udp_target

        try:
            parse_udp_target(args.udp)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    try:
        result = run_twin(opts, args.out, progress=sys.stderr, udp=args.udp)
    except (TwinError, QemuSihError, TargetError) as exc:
        raise UserError(str(exc)) from None
    print(format_result(result))
    if result.interrupted:
        return 130
    if opts.imu_fault != "none":  # the injected fault must be caught, whatever else happened
        caught = result.fault is not None and result.fault[0] & P.ErrorBit.SENSOR_IMPLAUSIBLE
        if not caught:
            print(f"legswing twin: the injected {opts.imu_fault} IMU fault did not fault the "
                  "core", file=sys.stderr)
            return 1
        return 0 if result.verify_ok else 1
    if result.fault is not None:
        print(f"legswing twin: the trial faulted ({fault_names(result.fault[0])})",
              file=sys.stderr)
        return 1
    if result.swings == 0:
        print(f"legswing twin: no swing completed: the pendulum never crossed the bottom rising "
              f"after the start ({opts.plant} plant"
              + (f", damping {opts.damping:g} N*m*s/rad" if opts.damping is not None else "")
              + "); a run without swings verifies nothing about the controller", file=sys.stderr)
        return 1
    return 0 if result.verify_ok else 1


def _check_out(out: Path) -> None:
    """--out: a folder (made if needed) that receives a new run folder; checked before the run."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file; --out takes a folder, in which a new "
                        "run-YYYYmmdd-HHMMSS-N folder is created")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".legswing-write-test-{os.getpid()}"
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write there: {exc.strerror} "
                        "(choose a folder you may write to)") from None


def _serve(opts: TwinOptions, link: Path | None) -> int:
    from legswing.host.twin.serve import serve

    def announce(port: str) -> None:
        print(f"twin serving on {port} (the firmware's 200 Hz telemetry, commands accepted)\n"
              f"  record it:  legswing log --port {port} --out runs --live\n"
              f"  command it: legswing start --port {port}   (Ctrl-C here ends the twin)",
              flush=True)

    try:
        ticks = serve(opts, link=link, announce=announce)
    except TwinError as exc:
        raise UserError(str(exc)) from None
    print(f"twin stopped after {ticks / 1000:.1f} s simulated")
    return 0

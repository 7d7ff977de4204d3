"""``legswing identify``: the guided identification trial, recorded into a run folder.

It starts a logger on the port (the run folder ``legswing fit`` takes as
it is), sets the trial's parameters through the logger's relay, starts the
trial and prints each step as the telemetry arrives, until the core ends
the trial by itself (sim/reference/ident.py). Once the run is closed (its
run.json keeps the trial's parameters) ``ident`` is set back to 0, so that
the next ``legswing start`` runs the controller again.
Ctrl-C (or SIGTERM) sends an e-stop first, then closes the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from legswing.host.device import commands as K
from legswing.host.ident.progress import TickFollower, TrialProgress
from legswing.host.record.logger_process import LoggerOptions, LoggerProcess, LoggerProcessError

POLL_S = 0.05  # how often the growing ticks.csv is read
END_MARGIN_S = 10.0  # past ident_max_s the core has surely ended the trial
TAIL_S = 0.5  # recorded after the end, so the run holds the end's frames
READY_TIMEOUT_S = 15.0


class IdentifyError(RuntimeError):
    """The trial could not run; the message says why."""


@dataclass(frozen=True)
class IdentifyOptions:
    torque: float | None = None  # N*m; None: the device's ident_torque (firmware default 1 N*m)
    pulse_s: float | None = None  # None: the device's value (firmware default 0.25 s)
    pulses: int | None = None
    omega: float | None = None
    amp: float | None = None
    end_amp: float | None = None
    max_s: float | None = None
    timeout: float = K.TIMEOUT_S  # per command


@dataclass(frozen=True)
class IdentifyResult:
    run_dir: Path
    outcome: str  # "end", "fault" or "interrupted"
    pulses: int


_NAMES = {"pulse_s": "ident_pulse_s", "pulses": "ident_pulses", "omega": "ident_omega",
          "amp": "ident_amp", "end_amp": "ident_end_amp", "max_s": "ident_max_s"}


def drive_limit(device: dict[str, float], gear_ratio: float, motor_max: float) -> float:
    """The largest joint torque that reaches the pendulum as asked: the core's u_max and the
    drive's own limit (GetConfig: gear_ratio x motor_max), whichever is lower."""
    return min(device["u_max"], gear_ratio * motor_max)


def trial_params(opts: IdentifyOptions, device: dict[str, float], limit: float
                 ) -> dict[str, float | int]:
    """The parameters the trial is run with, over the device's ``device`` set."""
    torque = opts.torque if opts.torque is not None else device["ident_torque"]
    if not 0.0 < torque <= limit:
        raise IdentifyError(f"--torque {torque:g} N*m is beyond what the drive delivers as asked "
                            f"({limit:g} N*m: u_max and gear_ratio x motor_max); a saturated "
                            "pulse's torque is not known")
    out: dict[str, float | int] = {"ident": 1, "ident_torque": torque}
    for field, name in _NAMES.items():
        value = getattr(opts, field)
        if value is not None:
            out[name] = value
    return out


def run_identify(port: str, out: Path, opts: IdentifyOptions,
                 say: Callable[[str], None] = print) -> IdentifyResult:
    logger = LoggerProcess.start(port, out, LoggerOptions(raw=True))
    try:
        try:
            run = logger.wait_ready(READY_TIMEOUT_S)
        except LoggerProcessError as exc:
            raise IdentifyError(str(exc)) from None
        say(f"recording {run.run_dir} ({run.device})")
        result = _trial(port, run.run_dir, opts, logger.running, say)
    except BaseException:
        logger.abort()
        raise
    time.sleep(TAIL_S)  # not synchronisation: only more of the free swing in the run
    try:
        logger.stop(finished=True)
    except LoggerProcessError as exc:
        raise IdentifyError(str(exc)) from None
    # After the run closed, so that its run.json keeps the trial's set (ident = 1).
    try:
        K.send_params(port, {"ident": 0}, opts.timeout)
        say("ident = 0: the next `legswing start` runs the controller")
    except K.CommandError as exc:
        say(f"ident left at 1 ({exc}): set it back with `legswing params set ident 0 --port PORT`")
    return result


def _trial(port: str, run_dir: Path, opts: IdentifyOptions, logger_alive: Callable[[], bool],
           say: Callable[[str], None]) -> IdentifyResult:
    try:
        device = K.get_all_params(port, opts.timeout)
        config = K.get_config(port, opts.timeout)
        limit = drive_limit(device, config.gear_ratio, config.motor_max)
        wanted = trial_params(opts, device, limit)
        K.send_params(port, wanted, opts.timeout)
        now = K.get_all_params(port, opts.timeout)
    except K.CommandError as exc:
        raise IdentifyError(str(exc)) from None
    n = int(now["ident_pulses"])
    say(f"identification: {n} pulse(s) of {now['ident_torque']:.4g} N*m for "
        f"{now['ident_pulse_s']:g} s (the drive delivers up to {limit:g} N*m), "
        f"aiming at {now['ident_amp']:g} rad; then a free decay to {now['ident_end_amp']:g} rad "
        f"(at most {now['ident_max_s']:g} s)")
    progress = TrialProgress(n)
    follower = TickFollower(run_dir / "ticks.csv")
    outcome = "interrupted"
    try:
        K.start(port, opts.timeout)
        say("start: ok")
        deadline = time.monotonic() + now["ident_max_s"] + END_MARGIN_S
        while progress.finished is None:
            for row in follower.rows():
                for step in progress.feed(row):
                    say(step.text)
            if progress.finished is not None:
                break
            if not logger_alive():
                raise IdentifyError("the logger stopped during the trial; the motor is at the "
                                    "device's mercy: `legswing estop --port PORT`")
            if time.monotonic() > deadline:
                _estop(port, opts.timeout, say)
                raise IdentifyError(f"the trial did not end within ident_max_s + "
                                    f"{END_MARGIN_S:g} s: e-stop sent")
            time.sleep(POLL_S)  # polling a file the logger appends to; not synchronisation
        outcome = progress.finished
    except KeyboardInterrupt:
        _estop(port, opts.timeout, say)
        raise
    except K.CommandError as exc:
        _estop(port, opts.timeout, say)
        raise IdentifyError(str(exc)) from None
    return IdentifyResult(run_dir, outcome, progress.pulses_seen)


def _estop(port: str, timeout: float, say: Callable[[str], None]) -> None:
    try:
        say(f"estop: ok ({K.estop_route(port, timeout)})")
    except K.CommandError as exc:
        say(f"estop FAILED: {exc}")


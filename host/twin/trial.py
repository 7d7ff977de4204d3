"""The twin's driver: one trial from the options to the summary.

The device (a backend, injected or made for ``--target``) ticks on the
simulated clock; ``legswing log`` records it through a pty as it would a
rig (a LoggerProcess: ready line, run folder, stop); the parameters and
Start/Stop travel as a user's commands through the logger's relay.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import TextIO

from legswing.host.device.param_plan import plan_changes
from legswing.host.record.logger_process import LoggerOptions, LoggerProcess, LoggerProcessError
from legswing.host.twin.backends import BackendFactory, make_backend
from legswing.host.twin.device import Device, pty
from legswing.host.twin.options import (
    BOOT_TICKS,
    HANDSHAKE_TIMEOUT_S,
    LOGGER_HANDSHAKE_S,
    MAX_SIM_S_PER_SWING,
    SPEEDS,
    STOP_TAIL_TICKS,
    TwinError,
    TwinOptions,
    TwinSetup,
    build_setup,
    check_free_space,
)
from legswing.host.twin.plotter import Plotter
from legswing.host.twin.summary import TwinResult, fault_names, summarise, write_twin_json
from legswing.host.wire import codec as P
from legswing.sim.reference.params import Params, params_from_values


def run_twin(opts: TwinOptions, out: Path, progress: TextIO | None = None,
             udp: str | None = None, backend: BackendFactory | None = None) -> TwinResult:
    """Run the twin, record it with `legswing log`, verify and plot the run.

    ``backend`` builds the device from the setup (tests and benches pass
    their own); by default the one of ``opts.target`` (backends.make_backend).
    """
    wall0 = time.monotonic() - _process_age()  # the clock the user waits by: from start-up
    setup = build_setup(opts)
    if opts.speed not in SPEEDS:
        raise TwinError(f"unknown speed {opts.speed!r}; choose from {', '.join(SPEEDS)}")
    realtime = opts.speed == "realtime"
    out.mkdir(parents=True, exist_ok=True)
    check_free_space(out, setup, opts.swings)
    plotter = Plotter()  # forked before the pty opens: it holds none of its ends
    try:
        return _run_trial(opts, out, progress, setup, realtime, wall0, plotter, udp, backend)
    except BaseException:
        plotter.close(abandon=True)  # Ctrl-C while it draws: do not wait for the figures
        raise
    finally:
        plotter.close()


def _run_trial(opts: TwinOptions, out: Path, progress: TextIO | None, setup: TwinSetup,
               realtime: bool, wall0: float, plotter: Plotter,
               udp: str | None = None, backend: BackendFactory | None = None) -> TwinResult:
    interrupted = False
    with pty() as (master, _slave, port):
        # The device first (QEMU takes a moment): the logger's handshake
        # must be answered at once, or its retries would add host frames.
        device = backend(setup) if backend is not None else make_backend(setup, opts.target)
        dev = Device(device, master, realtime)
        try:
            # lockstep: a host frame is a tick, and heartbeats would add ticks by the wall clock
            logger = LoggerProcess.start(port, out, LoggerOptions(
                raw=True, host_time=realtime, handshake_timeout=LOGGER_HANDSHAKE_S, udp=udp,
                heartbeat=False))
        except BaseException:
            dev.backend.close()
            raise
        dev.watch(logger)
        try:
            _progress(progress, f"twin ({opts.target}): {setup.description}; {opts.variant}"
                      f"{'' if opts.adaptive else ' (non-adaptive)'}; logging {port}")
            # Nothing ticks before the logger speaks: pyserial discards what
            # arrives before it opens the port, and the log must start at seq 0.
            first = dev.next_frame(15.0)
            if first is None:
                raise TwinError("the logger sent nothing within 15 s")
            dev.step(first)
            info = dev.serve_handshake(logger, HANDSHAKE_TIMEOUT_S)
            dev.free_run(BOOT_TICKS)
            set_params(dev, port, setup.params)
            reply = dev.command(port, P.Start())
            if not isinstance(reply, P.Ack) or reply.status != P.CommandStatus.OK:
                why = (P.CommandStatus(reply.status).name.lower()
                       if isinstance(reply, P.Ack) else type(reply).__name__)
                raise TwinError(f"the firmware refused Start: {why} (`legswing clear` clears "
                                "latched errors; the parameter set must validate; the "
                                "ODrive's settings must match: `legswing check` names them)")
            dev.release()
            limit = int(opts.swings * MAX_SIM_S_PER_SWING * 1000)
            start_tick = dev.tick_count
            shown = -1
            try:
                while (dev.rising_events < opts.swings and dev.tick_count - start_tick < limit
                       and dev.fault is None):
                    dev.free_run(100)
                    dev.check_logger()
                    if dev.rising_events != shown and dev.rising_events % 5 == 0:
                        shown = dev.rising_events
                        _progress(progress,
                                  f"  swing {shown}/{opts.swings} at t = {dev.sim_seconds:.1f} s")
            except KeyboardInterrupt:  # Ctrl-C: stop the trial, close the run, summarise
                interrupted = True
                _progress(progress, f"  interrupted at swing {dev.rising_events}: stopping")
                dev.realtime = False
            if dev.fault is not None:
                _progress(progress, f"  the core faulted at t = {dev.fault[1]:.2f} s "
                          f"({fault_names(dev.fault[0])}): torque 0; stopping")
            if not interrupted:  # after Ctrl-C the simulated trial just ends: be quick
                plotter.warm()  # matplotlib's import beside the stop, the logger's drain and the read
                dev.command(port, P.Stop())
                dev.free_run(STOP_TAIL_TICKS)
            dev.unwatch()
            try:
                logger.stop(finished=not interrupted)
            except LoggerProcessError as exc:
                raise TwinError(str(exc)) from None
            _progress(progress, "logger: " + info.device)  # what the logger says the firmware is
            run = info.run_dir
        except BaseException:
            logger.abort()  # still close the run: the sidecar's end and row count
            raise
        finally:
            dev.unwatch()
            dev.backend.close()
    write_twin_json(run, opts, setup, None)  # the figures' titles name plant, seed and noise
    result = summarise(run, dev, plotter, full=not interrupted)
    # The real-time factor over what the user waits for: start-up, set-up,
    # recording, verify and plots.
    result = dataclasses.replace(result, wall_seconds=time.monotonic() - wall0,
                                 loop_seconds=dev.loop_seconds, interrupted=interrupted,
                                 fault=dev.fault)
    write_twin_json(run, opts, setup, result)
    return result


def set_params(dev: Device, port: str, target: Params) -> None:
    """Read the firmware's parameters over the link, then set the ones that differ."""
    now = dev.command(port, P.GetAllParams())
    if not isinstance(now, P.ParamAll):
        raise TwinError(f"the firmware did not send its parameters: {now}")
    for name, value in plan_changes(params_from_values(list(now.values)), target):
        reply = dev.command(port, P.SetParam(id=P.param_id(name), value=value))
        if not isinstance(reply, P.ParamValue) or reply.status != P.ParamStatus.OK:
            raise TwinError(f"the firmware rejected {name} = {value!r}: {reply}")


def _progress(stream: TextIO | None, text: str) -> None:
    if stream is not None:
        stream.write(text + "\n")
        stream.flush()


def _process_age() -> float:
    """Seconds since this process started (interpreter start-up included), 0 where unknown.

    Linux only (/proc); elsewhere the clock starts at run_twin.
    """
    try:
        stat = Path("/proc/self/stat").read_text()
        start_ticks = int(stat.rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0

"""Commands to the firmware: parameters, start, stop, e-stop, clear faults.

Each function sends one command frame and waits for the reply whose
``req_seq`` is that command's sequence number. If a ``legswing log`` is
recording the port, the command goes through its relay socket
(:mod:`legswing.host.device.relay`, found under any name of the port by
:mod:`legswing.host.device.locate`); if another account's logger holds the
port, an e-stop goes through its e-stop socket
(:mod:`legswing.host.device.estop_socket`) and anything else is refused
naming that logger; otherwise the port is opened directly. A rejected
value, a refused command or no reply within ``timeout`` raises
:class:`CommandError` with a one-line reason.
"""

from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import dataclass
from typing import Any

import serial

from legswing.host.device import estop_socket, locate
from legswing.host.device.port import DEFAULT_BAUD, PortError, close_port, open_port
from legswing.host.wire import codec as P
from legswing.sim.reference.params import INTEGER_PARAMS

TIMEOUT_S = 1.0


class CommandError(RuntimeError):
    """The firmware rejected a command or did not answer; the message says which."""


@dataclass(frozen=True)
class Reply:
    message: Any  # the reply message (ParamValue, ParamAll, Ack, Identity, Config)
    via: str  # "logger" (relay socket), "port", or "e-stop socket of legswing log (pid …)"


def _new_seq() -> int:
    return int.from_bytes(os.urandom(4), "little")


def _matches(reply: P.Message, seq: int, cmd_type: int) -> bool:
    if getattr(reply, "req_seq", None) != seq:
        return False
    if isinstance(reply, (P.Ack, P.Nack)):
        return bool(reply.req_type == cmd_type)
    return True


def _name(msg: P.Message) -> str:
    return type(msg).__name__


def request(port: str, msg: P.Message, timeout: float = TIMEOUT_S,
            baudrate: int = DEFAULT_BAUD) -> Reply:
    """Send ``msg`` and return the firmware's reply to it."""
    seq = _new_seq()
    frame = P.encode_frame(msg, seq=seq)
    # A relay that is not provably this user's logger is never talked to.
    relay_problem = ""
    deadline = time.monotonic() + timeout
    try:
        conn = locate.connect(port, timeout)
    except locate.RelaySecurityError as exc:
        conn, relay_problem = None, f" ({exc})"
    except locate.RelayTimeoutError as exc:
        raise CommandError(f"{_name(msg)} not sent: {exc}{_if_suspended(port)}") from None
    if conn is not None:
        with conn:
            try:
                reply = _via_socket(conn, frame, seq, msg, max(0.0, deadline - time.monotonic()),
                                    timeout)
            except CommandError as exc:
                raise CommandError(f"{exc}{_if_suspended(port)}") from None
        via = "logger"
    elif (holder := locate.lock_holder(port)) is not None:
        # a logger holds the port but is not this user's, or its relay is gone
        return _to_holder(port, msg, holder, timeout, relay_problem)
    else:
        try:
            ser = open_port(port, baudrate)
        except PortError as exc:
            if (holder := locate.lock_holder(port)) is not None:  # a logger came meanwhile
                return _to_holder(port, msg, holder, timeout, relay_problem)
            raise CommandError(f"{exc}{relay_problem}") from None
        try:
            reply = _via_port(ser, frame, seq, msg, timeout)
        except CommandError as exc:
            raise CommandError(f"{exc}; no legswing log is recording {port}") from None
        finally:
            close_port(ser)  # its exclusive claim too
        via = "port"
    if isinstance(reply, P.Nack):
        raise CommandError(f"firmware refused {_name(msg)}: "
                           f"{P.NackReason(reply.reason).name.lower()}")
    return Reply(reply, via)


def _if_suspended(port: str) -> str:
    """Why a logger did not answer, when it is because it is suspended."""
    holder = locate.lock_holder(port)
    if holder is None or not holder.stopped:
        return ""
    return (f"; the logger ({holder.describe()}) is suspended: resume it "
            f"(`fg`, or `kill -CONT {holder.pid}`)")


def _to_holder(port: str, msg: P.Message, holder: locate.Holder, timeout: float,
               relay_problem: str) -> Reply:
    """``msg`` for a port whose lock ``holder`` has and whose relay this user cannot reach.

    An e-stop goes through the holder's e-stop socket (any account may stop
    the motor); any other command is refused here, naming the holder.
    """
    who = holder.describe()
    if not isinstance(msg, P.Estop):
        if holder.uid is not None and holder.uid != os.getuid():
            raise CommandError(
                f"{port} is held by {who}: only that user can command the motor; "
                f"from any account `legswing estop --port {port}` stops it")
        state = (f"is suspended (resume it: `kill -CONT {holder.pid}`)" if holder.stopped
                 else "answers on no relay socket of yours")
        raise CommandError(f"{port} is held by {who}, which {state}{relay_problem}")
    conn = estop_socket.connect(holder, timeout)
    if conn is None:
        hint = (f"it is suspended: `kill -CONT {holder.pid}`" if holder.stopped
                else "not a legswing logger? then stop that process")
        raise CommandError(
            f"the e-stop was NOT delivered: {port} is held by {who}, which answers neither on "
            f"a relay nor on an e-stop socket{relay_problem} ({hint})")
    with conn:
        try:
            ack = estop_socket.send_estop(conn, timeout)
        except estop_socket.EstopRefused as exc:
            raise CommandError(f"the e-stop was NOT confirmed by {who}: {exc}"
                               f"{_if_suspended(port)}") from None
    return Reply(ack, f"e-stop socket of {who}")  # "through the e-stop socket of pid …"


def _timeout(msg: P.Message, port_desc: str, timeout: float) -> CommandError:
    maybe = ("" if _name(msg).startswith("Get") else
             "; it may have reached the device all the same: check its state before repeating it")
    return CommandError(f"no reply to {_name(msg)} from {port_desc} within {timeout:g} s "
                        f"(is the legswing firmware running there?){maybe}")


def _via_socket(conn: socket.socket, frame: bytes, seq: int, msg: P.Message,
                left: float, timeout: float) -> P.Message:
    """Send and await the reply, all within ``left`` of the caller's ``timeout``."""
    deadline = time.monotonic() + left
    try:
        conn.settimeout(max(left, 1e-3))
        conn.sendall(frame)
    except TimeoutError:
        raise CommandError(f"{_name(msg)} not sent: the logger took no bytes within "
                           f"{timeout:g} s (suspended?)") from None
    except OSError as exc:
        raise CommandError(f"{_name(msg)} not sent: the logger's relay socket: "
                           f"{exc.strerror or exc}") from None
    return await_relay_reply(conn, seq, msg, max(0.0, deadline - time.monotonic()),
                             shown=timeout)


def await_relay_reply(conn: socket.socket, seq: int, msg: P.Message,
                      timeout: float, shown: float | None = None) -> P.Message:
    """The reply to command ``msg`` (sent with ``seq``) from a logger's relay socket.

    ``shown``: the timeout the message names (the caller's whole budget).
    """
    dec = P.FrameDecoder()
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        conn.settimeout(left)
        try:
            data = conn.recv(4096)
        except TimeoutError:
            break
        except OSError as exc:
            raise CommandError(f"the logger's relay socket failed before the reply came: "
                               f"{exc.strerror or exc}") from None
        if not data:
            raise CommandError("the logger closed the relay socket before the reply came")
        for reply in dec.feed(data):
            if _matches(reply, seq, msg.TYPE):
                return reply
    raise _timeout(msg, "the device (through the running logger)",
                   timeout if shown is None else shown)


def _via_port(ser: Any, frame: bytes, seq: int, msg: P.Message, timeout: float) -> P.Message:
    try:
        ser.reset_input_buffer()
        ser.write(frame)
        ser.flush()
    except (serial.SerialException, OSError) as exc:
        raise CommandError(f"cannot write to {ser.name}: {exc}") from None
    dec = P.FrameDecoder()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            waiting = ser.in_waiting
            data = ser.read(waiting if waiting > 0 else 1)
        except (serial.SerialException, OSError) as exc:
            raise CommandError(f"reading {ser.name}: {exc}") from None
        for reply in dec.feed(data):
            if _matches(reply, seq, msg.TYPE):
                return reply
    raise _timeout(msg, ser.name, timeout)


# ---------------------------------------------------------------- values


def parse_value(name: str, text: str) -> float:
    """A parameter value from the command line; ValueError says why not."""
    if name == "variant":
        if text in P.VARIANTS:
            return float(P.VARIANTS[text])
        try:
            number = float(text)
        except ValueError:
            number = math.nan
        if number.is_integer():
            return number  # a code: the firmware says whether it knows it (bad_enum)
        raise ValueError(f"variant: {text!r} is not a variant; expected one of "
                         f"{', '.join(P.VARIANTS)} (or its number "
                         f"{', '.join(str(c) for c in P.VARIANTS.values())})")
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{name}: {text!r} is not a number") from None
    if name in INTEGER_PARAMS and not value.is_integer():
        raise ValueError(f"{name} takes an integer, got {text!r}")
    return value


_STATUS_HINTS = {
    "busy": " (a trial is running: stop the trial first, `legswing stop --port PORT`)",
}


def format_value(name: str, value: float) -> str:
    if name == "variant" and float(value).is_integer():
        label = {code: label for label, code in P.VARIANTS.items()}.get(int(value))
        return f"{int(value)} ({label})" if label else str(int(value))
    if name in INTEGER_PARAMS and float(value).is_integer():
        return str(int(value))
    return repr(value)


def get_param(port: str, name: str, timeout: float = TIMEOUT_S) -> float:
    pid = P.param_id(name)
    reply = request(port, P.GetParam(id=pid), timeout).message
    if not isinstance(reply, P.ParamValue) or reply.status != P.ParamStatus.OK:
        status = getattr(reply, "status", None)
        raise CommandError(f"get {name} failed: "
                           f"{P.param_status_name(status) if status is not None else reply}")
    return float(reply.value)


def get_all_params(port: str, timeout: float = TIMEOUT_S) -> dict[str, float]:
    reply = request(port, P.GetAllParams(), timeout).message
    if not isinstance(reply, P.ParamAll):
        raise CommandError(f"unexpected reply {_name(reply)} to GetAllParams")
    return {P.param_name(i): v for i, v in enumerate(reply.values)}


def set_param(port: str, name: str, value: float, timeout: float = TIMEOUT_S) -> float:
    """Set a parameter; returns the value now in force, raises if rejected."""
    pid = P.param_id(name)
    reply = request(port, P.SetParam(id=pid, value=value), timeout).message
    if not isinstance(reply, P.ParamValue):
        raise CommandError(f"unexpected reply {_name(reply)} to SetParam")
    if reply.status != P.ParamStatus.OK:
        raise CommandError(
            f"set {name} = {format_value(name, value)} rejected: "
            f"{P.param_status_name(reply.status)}"
            f"{_STATUS_HINTS.get(P.param_status_name(reply.status), '')}"
            f"{_why(port, name, reply.status, timeout)} "
            f"(unchanged: {format_value(name, reply.value)})")
    return float(reply.value)


def _why(port: str, name: str, status: int, timeout: float) -> str:
    """": <the rule broken>", with the related values read back from the device."""
    from legswing.host.params_file import reason

    if status == P.ParamStatus.BUSY:
        return ""
    try:
        now: dict[str, float] | None = get_all_params(port, timeout)
    except CommandError:
        now = None
    text = reason(name, status, now)
    return f": {text}" if text else ""


def _core_command(port: str, msg: P.Message, timeout: float) -> P.Ack:
    reply = request(port, msg, timeout).message
    if not isinstance(reply, P.Ack):
        raise CommandError(f"unexpected reply {_name(reply)} to {_name(msg)}")
    if reply.status != P.CommandStatus.OK:
        reason = P.CommandStatus(reply.status).name.lower()
        hint = {"faulted": " (latched errors: run `legswing clear` first; or the ODrive "
                           "cannot arm: `legswing check` names the setting)",
                "invalid_params": " (the parameter set does not validate)",
                "running": " (a trial is already running: stop the trial first, "
                           "`legswing stop --port PORT`)"}.get(reason, "")
        raise CommandError(f"{_name(msg).lower()} rejected: {reason}{hint}")
    return reply


def start(port: str, timeout: float = TIMEOUT_S) -> P.Ack:
    return _core_command(port, P.Start(), timeout)


def stop(port: str, timeout: float = TIMEOUT_S) -> P.Ack:
    return _core_command(port, P.Stop(), timeout)


def estop(port: str, timeout: float = TIMEOUT_S) -> P.Ack:
    return _core_command(port, P.Estop(), timeout)


def estop_route(port: str, timeout: float = TIMEOUT_S) -> str:
    """E-stop ``port``; which way it went, in words (CommandError if it did not)."""
    reply = request(port, P.Estop(), timeout)
    if not isinstance(reply.message, P.Ack):
        raise CommandError(f"unexpected reply {_name(reply.message)} to Estop")
    if reply.via == "logger":
        return "through the logger recording it"
    if reply.via == "port":
        return "no logger records it: sent to the port directly"
    return f"through the {reply.via}"


def clear_faults(port: str, timeout: float = TIMEOUT_S) -> P.Ack:
    return _core_command(port, P.ClearFaults(), timeout)


def get_config(port: str, timeout: float = TIMEOUT_S) -> P.Config:
    """The firmware's fixed hardware configuration (``rig_config()`` in the firmware)."""
    reply = request(port, P.GetConfig(), timeout).message
    if not isinstance(reply, P.Config):
        raise CommandError(f"unexpected reply {_name(reply)} to GetConfig")
    return reply


def identify(port: str, timeout: float = TIMEOUT_S) -> P.Identity:
    reply = request(port, P.Identify(), timeout).message
    if not isinstance(reply, P.Identity):
        raise CommandError(f"unexpected reply {_name(reply)} to Identify")
    return reply


def send_params(port: str, overrides: dict[str, float | int], timeout: float = TIMEOUT_S
                ) -> list[tuple[str, float]]:
    """Bring the firmware to ``overrides`` on top of its current set; the changes sent.

    The firmware validates the whole set after each single change, so the
    changes go in an order in which every step is valid (host/device/param_plan.py).
    """
    from legswing.host.device.param_plan import plan_changes
    from legswing.sim.reference.params import params_from_mapping, params_from_values, validate

    current = params_from_values(list(get_all_params(port, timeout).values()))
    target = params_from_mapping(overrides, base=current)
    status = validate(target)
    if status != 0:
        raise CommandError(f"the parameter set would be rejected: {status.name.lower()}")
    plan = plan_changes(current, target)
    for name, value in plan:
        set_param(port, name, value, timeout)
    return plan

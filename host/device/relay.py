"""Commands to a port that a logger is recording: a local relay socket.

A serial port has one reader: while ``legswing log`` holds it, ``legswing
start`` cannot open it too (two readers would each get half of the bytes).
So the logger listens on a Unix socket named after the port; a command
client that finds it sends its framed command there, the logger writes it
to the device unchanged, and copies every reply-stream frame back to each
connected client, which keeps the one whose ``req_seq`` it is waiting for
(an e-stop's Ack goes to its sender only, ahead of its other replies).
The command and its reply are then in the run's byte stream too. How an
e-stop gets through whatever the clients do: docs/host.md, "The e-stop path
through the relay".
"""

from __future__ import annotations

import errno
import os
import resource
import socket
import time
import traceback
from collections import OrderedDict
from pathlib import Path

# where the relay is and how a client finds it: host/device/locate.py
from legswing.host.device import locate
from legswing.host.device.estop_socket import EstopSocket
from legswing.host.device.locate import (
    RelaySecurityError,
    RelayTimeoutError,
    connect,
    peer_uid,
    socket_path,
)
from legswing.host.device.relay_client import RelayClient
from legswing.host.wire import codec as P

__all__ = ["LISTEN_BACKLOG", "RelayBusyError", "RelaySecurityError", "RelayServer",
           "RelayTimeoutError", "connect", "is_estop", "peer_uid", "socket_path"]

LISTEN_BACKLOG = 4  # connections the kernel queues before the relay accepts them
_READ_BYTES = 1 << 18  # read from one client per turn: a flood's e-stop is found at once
MAX_CLIENTS = 8  # command clients served at once; more wait or are turned away
_ACCEPTS_PER_POLL = 4 * MAX_CLIENTS  # bounded: a connection flood cannot stall the logger
MAX_PROBATION = 4  # over-cap connections held a moment (a slot may free), read for e-stops
PROBATION_S = 0.5
IDLE_EVICT_S = 0.5  # an admitted client silent this long gives its slot to a waiting one
ESTOP_HOLD_S = 2.0  # a waiting client that sent an e-stop is kept this long for its ack
_ESTOP_OWNERS = 256  # e-stops whose sender is remembered for routing the ack
# Descriptors kept free for the run's own files (run.json's temp file, its
# directory): one client at a time may hold one of them, for an e-stop only, ONCE_WAIT_S.
FD_HEADROOM = 4
ONCE_WAIT_S = 0.25  # a client on a headroom descriptor waits this long for its e-stop
_ESTOP_FRAME_BYTES = len(P.encode_frame(P.Estop()))


class RelayBusyError(RuntimeError):
    """Another logger already records this port."""


class RelayServer:
    """The logger's side: non-blocking, served in every loop turn that its
    sockets woke (or while ``reviewing``: clients wait over the cap or for
    their replies).

    Nothing here may take the logger down: a fault in serving is counted
    (``faults``, ``last_fault``: the logger writes them to the run) and the
    client it happened on is dropped; the e-stops read until then are still
    handed over.
    """

    def __init__(self, url: str) -> None:
        self.path = socket_path(url)
        try:
            os.lstat(self.path)
        except FileNotFoundError:
            pass
        else:
            # Only this user can place anything in the private directory: a
            # live logger of ours that holds this port is busy; anything else
            # (a socket left by a killed logger, a logger of another device of
            # the same number: locate.serves_port, a dangling symlink, a file)
            # is removed.
            pid = _server_pid(self.path)
            if pid is not None and locate.serves_port(pid, url):
                raise RelayBusyError(f"another legswing log (pid {pid}) is recording {url} "
                                     f"(relay socket {self.path})")
            os.unlink(self.path)
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old_umask = os.umask(0o177)  # the socket is born 0600
        try:
            self._sock.bind(str(self.path))
        finally:
            os.umask(old_umask)
        os.chmod(self.path, 0o600)
        self._inode = os.lstat(self.path).st_ino  # removed at close only while still ours
        self._sock.listen(LISTEN_BACKLOG)
        self._sock.setblocking(False)
        self._clients: list[RelayClient] = []
        # who sent which e-stop (its seq): its ack goes back to that client only
        self._estop_owner: OrderedDict[int, RelayClient] = OrderedDict()
        self._fd_limit = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        self.forwarded = 0
        self.refused = 0  # connections turned away: another uid, or too many clients
        self.dropped = 0  # frames the logger did not write: the port's queue was full
        self.turned_away = 0  # ordinary frames of clients waiting over the cap: not forwarded
        self.evicted = 0  # idle clients closed to make room for a new one
        self.faults = 0  # exceptions caught while serving (a bug): counted, never fatal
        self.last_fault: str | None = None
        self._dropped_replies_gone = 0  # of clients already closed
        self._pid_path = locate.publish_pid(self.path)  # found by the port's lock holder too
        try:
            self.estops = EstopSocket()  # other accounts' e-stops (host/device/estop_socket.py)
        except Exception:
            self.close()
            raise

    # ------------------------------------------------------------ serving
    def poll(self) -> list[bytes]:
        """Accept and read clients; return the complete frames they sent (with
        delimiter), every e-stop first, from admitted and waiting clients alike."""
        estops: list[bytes] = []
        others: list[bytes] = []
        now = time.monotonic()
        # each step in its own boundary: a fault in one never skips the reads
        for step in (self._accept, lambda t: self._read_all(t, estops, others),
                     self._review, self._pump):
            try:
                step(now)
            except Exception as exc:  # noqa: BLE001 - the e-stops read so far still go out
                self.note_fault(exc)
        self.forwarded += len(estops) + len(others)
        return estops + others

    def _accept(self, now: float) -> None:
        for _ in range(_ACCEPTS_PER_POLL):
            try:
                conn, _ = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno in (errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM):
                    self._evict_idle(now)  # room for it next turn, if a client idles
                    return  # out of descriptors: serve who is connected, retry next turn
                raise
            if peer_uid(conn) != os.getuid():
                self.refused += 1
                conn.close()
                continue
            conn.setblocking(False)
            waiting = sum(not c.admitted for c in self._clients)
            if conn.fileno() >= self._fd_limit - FD_HEADROOM:
                # the run's files need descriptors more: one such client at a time
                # is kept ONCE_WAIT_S for an e-stop (its frame may come just after
                # the connect), then closed; any other is closed at once
                if any(c.once for c in self._clients):
                    self.refused += 1
                    conn.close()
                    continue
                self._clients.append(RelayClient(conn, now, admitted=False,
                                                 deadline=now + ONCE_WAIT_S, once=True))
            elif self._admitted() < MAX_CLIENTS or self._evict_idle(now):
                self._clients.append(RelayClient(conn, now, admitted=True, deadline=now))
            else:
                # full: it waits a moment (a slot may free), read meanwhile for an
                # e-stop; with every waiting place taken the oldest waiting one
                # that brought no e-stop gives way (it had its moment)
                if waiting >= MAX_PROBATION:
                    self._give_way()
                self._clients.append(RelayClient(conn, now, admitted=False,
                                                 deadline=now + PROBATION_S))

    def _read_all(self, now: float, estops: list[bytes], others: list[bytes]) -> None:
        for client in list(self._clients):
            try:
                self._read(client, now, estops, others)
            except Exception as exc:  # noqa: BLE001 - a fault costs one client, not the run
                self.note_fault(exc)
                self._drop(client)

    def _read(self, client: RelayClient, now: float, estops: list[bytes],
              others: list[bytes]) -> None:
        frames = client.read(_READ_BYTES, now)
        if frames is None:
            self._drop(client)
            return
        for frame in frames:
            seq = estop_seq(frame)
            if seq is not None:
                estops.append(frame)
                self._estop_owner[seq] = client
                self._estop_owner.move_to_end(seq)
                while len(self._estop_owner) > _ESTOP_OWNERS:
                    self._estop_owner.popitem(last=False)
                client.estops += 1
                if not client.admitted:
                    client.deadline = max(client.deadline, now + ESTOP_HOLD_S)  # for its ack
            elif client.admitted:
                others.append(frame)
            else:
                self.turned_away += 1

    def _review(self, now: float) -> None:
        """Clients waiting over the cap: admitted, oldest first, when a slot is
        free (or an idle client gives way); closed when their moment is over."""
        for client in [c for c in self._clients if not c.admitted]:
            if client.once:
                # on a descriptor of the headroom: it waits for its e-stop (and the
                # e-stop's ack, ESTOP_HOLD_S) no longer than its deadline
                if now >= client.deadline:
                    self.refused += 1
                    self._drop(client)
            elif self._admitted() < MAX_CLIENTS or self._evict_idle(now):
                client.admitted = True
            elif now >= client.deadline:
                self.refused += 1
                self._drop(client)

    def _give_way(self) -> None:
        for client in self._clients:
            if not client.admitted and not client.estops:
                self.refused += 1
                self._drop(client)
                return

    def _evict_idle(self, now: float) -> bool:
        """Close the admitted client idle longest, if IDLE_EVICT_S or more: a new one needs it."""
        idle = [c for c in self._clients if c.admitted and now - c.last_active >= IDLE_EVICT_S]
        if not idle:
            return False
        self.evicted += 1
        self._drop(min(idle, key=lambda c: c.last_active))
        return True

    def _admitted(self) -> int:
        return sum(c.admitted for c in self._clients)

    def _pump(self, now: float) -> None:
        for client in list(self._clients):
            if client.pending and not client.pump(now):
                self._drop(client)

    @property
    def reviewing(self) -> bool:
        """Clients wait over the cap or for replies: poll() must run every turn, woken or not."""
        return any(not c.admitted or c.pending for c in self._clients)

    def wake_fds(self) -> list[int]:
        """Descriptors whose readiness means work for poll(): the listening socket and the clients."""
        return [self._sock.fileno(), *(c.fileno() for c in self._clients)]

    def broadcast(self, msg: P.Message) -> None:
        """Send a reply-stream message to the clients; never raises.

        The ack of an e-stop goes to the client that sent it, ahead of its
        other replies; every other reply goes to every admitted client (each
        keeps the one it waits for).
        """
        try:
            if not self._clients:
                return
            data = P.encode_frame(msg, msg.seq, msg.t_us)
            now = time.monotonic()
            if isinstance(msg, P.Ack) and msg.req_type == P.Estop.TYPE:
                owner = self._estop_owner.pop(msg.req_seq, None)
                targets = [owner] if owner in self._clients else self._clients
                for client in targets:
                    assert client is not None
                    client.queue(data, urgent=True)
            else:
                for client in self._clients:
                    if client.admitted:
                        client.queue(data)
            self._pump(now)
        except Exception as exc:  # noqa: BLE001 - called from the recorder: never fatal
            self.note_fault(exc)

    # ------------------------------------------------------------ bookkeeping
    def note_fault(self, exc: Exception) -> None:
        """Count a fault in serving (a bug): the run says where, the logger goes on."""
        self.faults += 1
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
        self.last_fault = f"{type(exc).__name__}: {exc}{at}"

    def stats(self) -> dict[str, object]:
        """The relay's counters, as the run's sidecar records them."""
        return {"forwarded": self.forwarded, "refused": self.refused,
                "dropped_port_full": self.dropped, "turned_away": self.turned_away,
                "dropped_replies": self._dropped_replies_gone
                + sum(c.dropped_replies for c in self._clients),
                "evicted_idle": self.evicted, "faults": self.faults,
                "last_fault": self.last_fault,
                "estop_socket": {"delivered": self.estops.delivered,
                                 "refused": self.estops.refused}}

    def _drop(self, client: RelayClient) -> None:
        if client in self._clients:
            self._clients.remove(client)
            self._dropped_replies_gone += client.dropped_replies
        client.close()

    def close(self) -> None:
        for client in self._clients:
            client.close()
        self._clients = []
        self._sock.close()
        locate.unpublish(self.path, self._pid_path, self._inode)
        if hasattr(self, "estops"):
            self.estops.close()


def _server_pid(path: Path) -> int | None:
    """The pid of the process listening on ``path``, None if nobody listens."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(path))
        return locate.peer_cred(s)[0]
    except OSError:
        return None
    finally:
        s.close()


def is_estop(frame: bytes) -> bool:
    """True for an intact Estop command frame (with its delimiter)."""
    return estop_seq(frame) is not None


def estop_seq(frame: bytes) -> int | None:
    """The sequence number of an intact Estop command frame, else None.

    Only a frame of an Estop's length is decoded: every frame a client
    sends is asked, a flood included.
    """
    if len(frame) != _ESTOP_FRAME_BYTES:
        return None
    try:
        msg = P.decode_frame(frame.rstrip(b"\x00"))
    except ValueError:  # FrameError, DecodeError
        return None
    return int(msg.seq) if isinstance(msg, P.Estop) else None

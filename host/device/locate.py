"""Where the logger recording a port listens, found the same way under any name, from any shell.

A port has many names: ``/dev/ttyACM0``, ``/dev/serial/by-id/usb-…``, a
symlink such as the twin's ``/tmp/ttyTWIN``, the ``/dev/pts/N`` behind it.
The relay socket is therefore named after what the name leads to, the
character device's number (``st_rdev``), so every name of one device finds
one socket; a path that is not a character device is keyed by its fully
resolved path, a ``socket://`` or ``rfc2217://`` URL by its own text.

The directory does not depend on the environment either (``su``, ``sudo
-u``, cron and ssh sessions differ in ``$XDG_RUNTIME_DIR``): it is always
``/tmp/legswing-<uid>``, private (0700, this user's, not a symlink), checked
at every use.

When the name has changed meanwhile (the twin restarted on a new pty and
the logger reopened it through the link), the device's lock says who holds
it: the logger takes an exclusive ``flock`` on the port, and
``/proc/locks``, readable by every account, names the process. The logger
also publishes its relay under that pid (``pid-<pid>.sock``), so the same
user still finds it; another account learns whose logger it is (and
reaches its e-stop socket, :mod:`legswing.host.device.estop_socket`).

A device number names a device only for a while and only in one place: a
pty's number is reused as soon as it is free, and every devpts mount (a
container, a second ``/dev/pts``) counts its ptys from 0, while /tmp is
shared. A socket found by the number is therefore trusted only if the
process serving it holds the lock of *this* port (``serves_port``); a
logger still alive on a pty that has gone, or on another mount's pty of
the same number, is never talked to, and a new logger takes the name over.
"""

from __future__ import annotations

import hashlib
import os
import pwd
import socket
import stat
import struct
import time
from dataclasses import dataclass
from pathlib import Path

RELAY_BASE = Path("/tmp")  # the relay directory is RELAY_BASE/legswing-<uid>
PROC_LOCKS = Path("/proc/locks")
CONNECT_TIMEOUT_S = 1.0
_CONNECT_RETRY_S = 0.01  # between connects to a full backlog
_UCRED = struct.Struct("3i")  # struct ucred: pid, uid, gid
_MAX_LOCK_LINES = 100_000
_COMMAND_CHARS = 60  # /proc/locks is read whole only up to this many locks


class RelayTimeoutError(RuntimeError):
    """The logger's relay did not accept within the timeout (suspended, or busy)."""


class RelaySecurityError(RuntimeError):
    """The relay's directory or socket is not private to this user: not used."""


def relay_dir() -> Path:
    """This user's private directory for relay sockets, made and checked.

    ``/tmp/legswing-<uid>`` in every shell of the user. It must be a real
    directory (not a symlink) owned by this user with no access for group or
    others; anything else, say one another user made in advance, is refused,
    never used.
    """
    uid = os.getuid()
    path = RELAY_BASE / f"legswing-{uid}"
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise RelaySecurityError(f"cannot create the relay directory {path}: {exc.strerror}") from None
    if not _private_dir(path, uid):
        raise RelaySecurityError(
            f"{path} is not a private directory of uid {uid} (a symlink, another owner, or "
            "open to others): refusing to use it for the relay socket; remove it")
    return path


def _private_dir(path: Path, uid: int) -> bool:
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == uid and st.st_mode & 0o077 == 0


def port_key(url: str) -> str:
    """The port's identity, the same for every name of one device.

    ``chr-<major>-<minor>`` for a character device (symlinks followed),
    ``path-<hash>`` of the resolved path for anything else on disk (or
    missing), ``url-<hash>`` of a pyserial URL's own text.
    """
    if "://" in url:
        return "url-" + _digest(url)
    try:
        st = os.stat(url)
    except OSError:
        st = None
    if st is not None and stat.S_ISCHR(st.st_mode):
        return f"chr-{os.major(st.st_rdev)}-{os.minor(st.st_rdev)}"
    return "path-" + _digest(os.path.realpath(url))


def _digest(text: str) -> str:
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def socket_path(url: str) -> Path:
    """The relay socket of the logger recording ``url``, whatever name ``url`` is."""
    return relay_dir() / f"{port_key(url)}.sock"


def pid_path(pid: int) -> Path:
    """The same relay socket, published under its logger's pid."""
    return relay_dir() / f"pid-{pid}.sock"


def peer_cred(sock: socket.socket) -> tuple[int, int]:
    """(pid, uid) of the process at the other end of a Unix socket (SO_PEERCRED)."""
    pid, uid, _gid = _UCRED.unpack(sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                                   _UCRED.size))
    return int(pid), int(uid)


def peer_uid(sock: socket.socket) -> int:
    """The uid of the process at the other end of a Unix socket (SO_PEERCRED)."""
    return peer_cred(sock)[1]


@dataclass(frozen=True)
class Holder:
    """The process holding a port's exclusive lock (a logger, normally)."""

    pid: int
    uid: int | None  # None when /proc/<pid> is not visible to this account
    command: str = ""  # its command line, printable ASCII, cut short ("" if not visible)

    @property
    def stopped(self) -> bool:
        """Is it suspended (Ctrl-Z, SIGSTOP)? Then it serves nothing until SIGCONT."""
        try:
            stat_line = Path(f"/proc/{self.pid}/stat").read_text()
        except OSError:
            return False
        # "pid (comm) S ...": the state follows the last ")" (comm may hold one)
        return stat_line[stat_line.rfind(")") + 2:][:1] in ("T", "t")

    def describe(self) -> str:
        """``pid 812 (legswing log --port /tmp/ttyTWIN ...), uid 1000 (alice)``."""
        text = f"pid {self.pid}" + (f" ({self.command})" if self.command else "")
        if self.uid is None:
            return text
        try:
            return f"{text}, uid {self.uid} ({pwd.getpwuid(self.uid).pw_name})"
        except KeyError:
            return f"{text}, uid {self.uid}"


def _command_of(pid: int) -> str:
    """What /proc says ``pid`` runs, from ``legswing`` on if it is one; safe to print."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes()[:4096].split(b"\0")
    except OSError:
        return ""
    words = [w.decode("ascii", "replace") for w in argv if w]
    for k, word in enumerate(words):
        if word == "legswing" or word.endswith("/legswing"):
            words = ["legswing", *words[k + 1:]]
            break
    text = "".join(ch if " " <= ch <= "~" else "?" for ch in " ".join(words))
    return text if len(text) <= _COMMAND_CHARS else text[: _COMMAND_CHARS - 3] + "..."


def lock_holder(url: str) -> Holder | None:
    """Who holds the exclusive lock on the device ``url`` names, if anyone.

    ``/proc/locks`` lists every ``flock`` with its pid and the locked inode
    (the device node's filesystem and inode number, symlinks followed), and
    every account may read it. None for a URL, a missing device, no lock.
    """
    if "://" in url:
        return None
    try:
        st = os.stat(url)
        lines = PROC_LOCKS.read_text().splitlines()[:_MAX_LOCK_LINES]
    except OSError:
        return None
    inode = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in lines:
        # "1: FLOCK  ADVISORY  WRITE 8300 00:1b:3 0 EOF"; waiters are marked "->"
        fields = line.split()
        if len(fields) < 6 or fields[1] != "FLOCK":
            continue
        if fields[5] == inode and fields[4].isdigit():
            pid = int(fields[4])
            try:
                uid: int | None = os.stat(f"/proc/{pid}").st_uid
            except OSError:
                uid = None
            return Holder(pid, uid, _command_of(pid))
    return None


def connect(url: str, timeout: float = CONNECT_TIMEOUT_S) -> socket.socket | None:
    """A connection to this user's logger recording ``url``, or None if there is none.

    Tried by the port's identity, then under the pid that holds the port's
    lock (the logger reopened the port under a new identity). Raises
    RelaySecurityError if a socket answers but is not this user's logger.
    """
    conn = _trusted(_connect_to(socket_path(url), timeout, url), url)
    if conn is None:
        holder = lock_holder(url)
        if holder is not None and holder.uid in (None, os.getuid()):
            conn = _trusted(_connect_to(pid_path(holder.pid), timeout, url), url)
    return conn


def _trusted(conn: socket.socket | None, url: str) -> socket.socket | None:
    """``conn`` if its logger holds ``url``'s lock, else None (closed)."""
    if conn is not None and not serves_port(peer_cred(conn)[0], url):
        conn.close()
        return None
    return conn


def serves_port(pid: int, url: str) -> bool:
    """May the relay served by ``pid`` be taken for the logger of ``url``?

    For a character device only if ``pid`` holds its lock (a logger locks
    its port before it opens its relay): the same number may be another
    device's, a reused pty's or another devpts mount's. Any other name has
    no lock to ask and its socket's name is its identity; so has every name
    where /proc/locks cannot be read (not Linux).
    """
    if not _is_char_device(url) or not os.access(PROC_LOCKS, os.R_OK):
        return True
    holder = lock_holder(url)
    return holder is not None and holder.pid == pid


def _is_char_device(url: str) -> bool:
    if "://" in url:
        return False
    try:
        return stat.S_ISCHR(os.stat(url).st_mode)
    except OSError:
        return False


def _connect_to(path: Path, timeout: float, url: str) -> socket.socket | None:
    try:
        if not stat.S_ISSOCK(os.lstat(path).st_mode):
            return None
    except OSError:
        return None
    deadline = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(timeout)
        try:
            s.connect(str(path))
            break
        except (BlockingIOError, TimeoutError):
            # with a timeout a Unix socket whose backlog is full says EAGAIN at
            # once: asked again until the deadline (the logger may be busy)
            s.close()
            if time.monotonic() >= deadline:
                raise RelayTimeoutError(f"the logger recording {url} does not answer within "
                                        f"{timeout:g} s (suspended? `fg` it, or end it so "
                                        "the port is free)") from None
            time.sleep(_CONNECT_RETRY_S)
        except OSError:  # nobody listens (a killed logger's socket)
            s.close()
            return None
    uid = peer_uid(s)
    if uid != os.getuid():
        s.close()
        raise RelaySecurityError(f"the relay socket {path} is served by uid {uid}, not by you: "
                                 "not sending anything there")
    s.settimeout(None)
    return s


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: alive, another user's
        return True
    return True


def publish_pid(path: Path) -> Path | None:
    """Link the relay socket ``path`` under this process's pid; the link, or None.

    Links left by killed loggers (their pid is gone) are removed first.
    """
    for stale in path.parent.glob("pid-*.sock"):
        pid = stale.name[4:-5]
        if pid.isdigit() and not pid_alive(int(pid)):
            stale.unlink(missing_ok=True)
    alias = pid_path(os.getpid())
    try:
        alias.unlink(missing_ok=True)  # a dead logger's: pids are reused
        os.link(path, alias)
    except OSError:
        return None
    return alias


def unpublish(path: Path, alias: Path | None, inode: int) -> None:
    """Remove the relay socket ``path`` and its pid link, each only while it is
    still the socket ``inode`` (another logger may have taken the name over)."""
    for name in (alias, path):
        try:
            if name is not None and os.lstat(name).st_ino == inode:
                name.unlink()
        except OSError:
            pass

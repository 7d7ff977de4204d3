"""What every attack needs: the tree's real commands as bounded processes,
a served twin with its logger, the twin's telemetry read back from a run
folder, helper scripts run by the tree's own Python, shims and other uids.

Nothing here copies legswing's logic: the attacks drive `python -m legswing`
(the CLI), read the run folder's files (ticks.csv, run.json, swings.csv) and
use the tree's wire codec only to build and read protocol frames.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ESTOP_BIT = 16  # docs/protocol.md: ErrorBit.ESTOP
MODE_RUNNING = 1  # docs/host.md: mode 0 idle / 1 running / 2 fault
NOBODY = 65534
_LIVE: list[subprocess.Popen[bytes]] = []  # every process an attack started, killed at the end
# Commands run from a neutral folder: `python -m legswing` and `python -c` put the
# current folder first on sys.path, and a checkout there (this bench's own) would
# be imported instead of the attacked tree's package and native core.
NEUTRAL_CWD = Path(tempfile.gettempdir())


class AttackError(RuntimeError):
    """The set-up of an attack failed (not the attack's verdict)."""


@dataclass
class Tree:
    root: Path
    python: Path
    work: Path  # this run's scratch folder

    def legswing(self, *args: str) -> list[str]:
        return [str(self.python), "-m", "legswing", *args]

    def scratch(self, name: str) -> Path:
        path = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=self.work))
        os.chmod(path, 0o755)
        return path


@dataclass
class Result:
    rc: int | None  # None: killed at the timeout
    out: str
    err: str
    seconds: float

    @property
    def text(self) -> str:
        return (self.out + self.err).strip()

    def first_line(self, width: int = 140) -> str:
        for line in (self.err.strip().splitlines()[-1:] or self.out.strip().splitlines()[-1:]):
            return line[:width]
        return ""


def _child_setup(then: Callable[[], None] | None) -> Callable[[], None]:
    """preexec_fn: default SIGINT/SIGQUIT (a runner started with `&` has them ignored, and
    children would inherit that), then the attack's own set-up."""

    def setup() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGQUIT, signal.SIG_DFL)
        if then is not None:
            then()

    return setup


def run(cmd: Sequence[str], timeout: float, *, env: dict[str, str] | None = None,
        preexec: Callable[[], None] | None = None, cwd: Path | None = None,
        stdin: bytes | None = None) -> Result:
    """Run to the end or kill its whole process group at ``timeout``."""
    t0 = time.monotonic()
    p = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                         env=env, preexec_fn=_child_setup(preexec), cwd=cwd or NEUTRAL_CWD,
                         start_new_session=True)
    _LIVE.append(p)
    try:
        out, err = p.communicate(stdin, timeout=timeout)
        rc: int | None = p.returncode
    except subprocess.TimeoutExpired:
        kill_group(p)
        out, err = p.communicate()
        rc = None
    return Result(rc, out.decode(errors="replace"), err.decode(errors="replace"),
                  time.monotonic() - t0)


class Proc:
    """A long-running command (twin, logger): output to files, killed by its group."""

    def __init__(self, cmd: Sequence[str], log_dir: Path, name: str, *,
                 env: dict[str, str] | None = None,
                 preexec: Callable[[], None] | None = None) -> None:
        self.out_path = log_dir / f"{name}.out"
        self.err_path = log_dir / f"{name}.err"
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.p = subprocess.Popen(list(cmd), stdout=out, stderr=err,
                                      stdin=subprocess.DEVNULL, env=env, cwd=NEUTRAL_CWD,
                                      preexec_fn=_child_setup(preexec), start_new_session=True)
        _LIVE.append(self.p)

    @property
    def pid(self) -> int:
        return self.p.pid

    def alive(self) -> bool:
        return self.p.poll() is None

    def out(self) -> str:
        return self.out_path.read_text(errors="replace")

    def err(self) -> str:
        return self.err_path.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        if self.alive():
            os.kill(self.p.pid, sig)

    def wait(self, timeout: float) -> int | None:
        try:
            return self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGTERM, then the group's SIGKILL at the timeout; the exit code or None."""
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.p.pid, signal.SIGCONT)
                os.kill(self.p.pid, signal.SIGTERM)
        rc = self.wait(timeout)
        kill_group(self.p)
        return rc


def kill_group(p: subprocess.Popen[bytes]) -> None:
    """SIGKILL the process group of one process we started (its session leader)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(p.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        p.wait(5)


def kill_all() -> None:
    for p in _LIVE:
        kill_group(p)


def wait_for(cond: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()


# ---------------------------------------------------------------- the run folder


def ticks_rows(run_dir: Path, last: int | None = None) -> list[dict[str, str]]:
    """Whole rows of ticks.csv (a cut last line is left out), the last ``last`` if given."""
    path = run_dir / "ticks.csv"
    try:
        data = path.read_bytes()
    except OSError:
        return []
    while data.startswith(b"#"):  # a comment line before the header (units, say)
        data = data.partition(b"\n")[2]
    head, _, body = data.partition(b"\n")
    if not body:
        return []
    body = body[: body.rfind(b"\n") + 1]
    lines = body.splitlines()
    if last is not None:
        lines = lines[-last:]
    text = head.decode() + "\n" + b"\n".join(lines).decode(errors="replace")
    return list(csv.DictReader(io.StringIO(text)))


def swings_rows(run_dir: Path) -> list[dict[str, str]]:
    try:
        with open(run_dir / "swings.csv", newline="") as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


def whole_swings(run_dir: Path) -> int:
    """Rising crossings (event 1) logged in swings.csv so far."""
    return sum(1 for r in swings_rows(run_dir) if cell(r, "event") == "1")


def sidecar(run_dir: Path) -> dict[str, Any]:
    try:
        return dict(json.loads((run_dir / "run.json").read_text()))
    except (OSError, ValueError):
        return {}


@dataclass(frozen=True)
class TwinState:
    mode: int | None
    errors: int | None
    torque: float | None
    rows: int

    @property
    def estopped(self) -> bool:
        return self.mode is not None and self.mode != MODE_RUNNING and bool(
            (self.errors or 0) & ESTOP_BIT)

    @property
    def running(self) -> bool:
        return self.mode == MODE_RUNNING

    def __str__(self) -> str:
        return f"mode {self.mode} errors {self.errors} torque {self.torque}"


def cell(row: dict[str, str], name: str) -> str:
    """Column ``name`` of a row, also when its header carries a unit: `name [unit]`, `name (unit)`."""
    if name in row:
        return row[name] or ""
    for key, value in row.items():
        if key and key.startswith(name) and key[len(name):len(name) + 1] in (" ", "[", "("):
            return value or ""
    return ""


def state_of_rows(rows: list[dict[str, str]]) -> TwinState:
    for row in reversed(rows):
        mode = cell(row, "mode")
        if mode != "":
            torque = cell(row, "motor_torque") or cell(row, "u_applied")
            return TwinState(int(float(mode)), int(float(cell(row, "errors") or 0)),
                             float(torque) if torque else None, len(rows))
    return TwinState(None, None, None, len(rows))


def run_state(run_dir: Path) -> TwinState:
    """The twin's state in the last frame a live logger flushed (rows reach the file within 0.25 s)."""
    return state_of_rows(ticks_rows(run_dir, last=50))


# ---------------------------------------------------------------- the served twin


def _link_up(link: Path) -> bool:
    return link.is_symlink() and os.path.exists(link)


@dataclass
class Session:
    """`legswing twin --serve --link LINK` and, if asked, `legswing log` on it."""

    tree: Tree
    dir: Path
    link: Path
    twin: Proc
    logger: Proc | None = None
    run_dir: Path | None = None
    extra: list[Proc] = field(default_factory=list)

    @property
    def pts(self) -> str:
        return os.path.realpath(self.link)

    def state(self, settle: float = 0.6) -> TwinState:
        """The twin's telemetry: from the live logger's run, else a probe logger of 1.5 s."""
        time.sleep(settle)
        if self.logger is not None and self.logger.alive() and self.run_dir is not None:
            return run_state(self.run_dir)
        return probe_state(self.tree, str(self.link), self.dir)

    def wait_estop(self, timeout: float = 3.0) -> TwinState:
        """The twin's state once it shows the e-stop, or after ``timeout`` (slow loggers lag)."""
        end = time.monotonic() + timeout
        st = self.state()
        while not st.estopped and time.monotonic() < end:
            st = self.state(settle=0.25)
        return st

    def close(self) -> None:
        for p in [*self.extra, *([self.logger] if self.logger else []), self.twin]:
            p.stop(8.0)


def serve(tree: Tree, name: str, *, args: Sequence[str] = (), link: Path | None = None) -> Session:
    d = tree.scratch(name)
    link = link or d / "ttyTWIN"
    twin = Proc(tree.legswing("twin", "--serve", "--link", str(link), *args), d, "twin")
    if not wait_for(lambda: _link_up(link) or not twin.alive(), 60):
        twin.stop()
        raise AttackError(f"the served twin made no link within 60 s: {twin.err()[-300:]}")
    if not twin.alive():
        raise AttackError(f"the served twin exited: {twin.err()[-300:]}")
    return Session(tree, d, link, twin)


def start_logger(s: Session, *, port: str | None = None, env: dict[str, str] | None = None,
                 preexec: Callable[[], None] | None = None, name: str = "log",
                 timeout: float = 60.0) -> Proc:
    out = s.dir / f"runs-{name}"
    run_file = s.dir / f"{name}.runfile"
    logger = Proc(s.tree.legswing("log", "--port", port or str(s.link), "--out", str(out),
                                  "--run-file", str(run_file), "--status-every", "1"),
                  s.dir, name, env=env, preexec=preexec)
    if not wait_for(lambda: run_file.exists() or not logger.alive(), timeout):
        raise AttackError(f"the logger made no run within {timeout:g} s: {logger.err()[-300:]}")
    if not logger.alive() and not run_file.exists():
        raise AttackError(f"the logger exited: {logger.err()[-300:]}")
    s.logger = logger
    s.run_dir = Path(json.loads(run_file.read_text())["run"])
    # the first rows are in the file: the logger records
    wait_for(lambda: len(ticks_rows(s.run_dir, last=2)) > 0, 10)  # type: ignore[arg-type]
    return logger


def session(tree: Tree, name: str, *, logger: bool = True, twin_args: Sequence[str] = (),
            **log_kw: Any) -> Session:
    s = serve(tree, name, args=twin_args)
    if logger:
        try:
            start_logger(s, **log_kw)
        except Exception:
            s.close()
            raise
    return s


def start_trial(s: Session, port: str | None = None, env: dict[str, str] | None = None) -> None:
    r = run(s.tree.legswing("start", "--port", port or str(s.link), "--timeout", "5"), 30,
            env=env)
    if r.rc != 0:
        raise AttackError(f"legswing start failed: {r.first_line()}")


def probe_state(tree: Tree, port: str, scratch: Path) -> TwinState:
    """A fresh `legswing log --duration 1.5` on the port: what the twin says now."""
    out = Path(tempfile.mkdtemp(prefix="probe-", dir=scratch))
    r = run(tree.legswing("log", "--port", port, "--out", str(out), "--duration", "1.5"), 30)
    runs = sorted(out.glob("run-*"))
    if not runs:
        return TwinState(None, None, None, 0)
    del r
    return run_state(runs[-1])


# ---------------------------------------------------------------- helpers in the tree's Python


def tree_python(tree: Tree, code: str, *args: str, timeout: float = 60.0,
                preexec: Callable[[], None] | None = None,
                env: dict[str, str] | None = None) -> Result:
    return run([str(tree.python), "-c", code, *args], timeout, preexec=preexec, env=env)


def tree_json(tree: Tree, code: str, *args: str, timeout: float = 60.0,
              preexec: Callable[[], None] | None = None) -> Any:
    """Run ``code`` in the tree's Python; its last stdout line is JSON."""
    r = tree_python(tree, code, *args, timeout=timeout, preexec=preexec)
    if r.rc is None:
        return {"timeout": timeout}
    lines = r.out.strip().splitlines()
    try:
        return json.loads(lines[-1])
    except (IndexError, ValueError):
        raise AttackError(f"helper failed (rc {r.rc}): {r.err.strip()[-400:]}") from None


def relay_sockets(pid: int) -> list[str]:
    """Paths of the listening Unix sockets held by ``pid`` and its descendants (/proc)."""
    pids = [pid]
    with contextlib.suppress(OSError):
        for i in range(64):
            if i >= len(pids):
                break
            for task in Path(f"/proc/{pids[i]}/task").iterdir():
                kids = (task / "children").read_text().split()
                pids.extend(int(k) for k in kids if int(k) not in pids)
    inodes: set[str] = set()
    for p in pids:
        with contextlib.suppress(OSError):
            for fd in Path(f"/proc/{p}/fd").iterdir():
                with contextlib.suppress(OSError):
                    target = os.readlink(fd)
                    if target.startswith("socket:["):
                        inodes.add(target[8:-1])
    paths = []
    for line in Path("/proc/net/unix").read_text().splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 8 and parts[6] in inodes and int(parts[3], 16) & 0x10000:
            paths.append(parts[7])
    return paths


def private_relay(pid: int) -> str:
    """The logger's own command socket: the one no other user may open (if several)."""
    wait_for(lambda: bool(relay_sockets(pid)), 5)
    paths = relay_sockets(pid)
    if not paths:
        raise AttackError("the logger listens on no Unix socket")
    for path in paths:
        with contextlib.suppress(OSError):
            if (os.stat(path).st_mode & 0o077 == 0
                    or os.stat(os.path.dirname(path)).st_mode & 0o077 == 0):
                return path
    return paths[0]


# ---------------------------------------------------------------- other uids, shims, limits


def as_nobody() -> None:
    """preexec_fn: drop to nobody (root runs the attacks), no supplementary groups."""
    os.setgroups([])
    os.setgid(NOBODY)
    os.setuid(NOBODY)


def nobody_env(**extra: str) -> dict[str, str]:
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": "/tmp", "LANG": "C.UTF-8"}
    env.update(extra)
    return env


SYSTEM_PYTHON = "/usr/bin/python3"  # outside /root: other uids can run it
_AS_OTHER = ("import runpy, site, sys; site.addsitedir(sys.argv.pop(1)); "
             "runpy.run_module('legswing', run_name='__main__', alter_sys=True)")


def other_uid_legswing(tree: Tree, *args: str) -> list[str]:
    """`legswing ARGS` as another uid can run it.

    The tree's venv python may sit in a directory only root can enter (a
    pyenv under /root); then the system Python of the same minor version runs
    the venv's site-packages (the editable install's finder included)."""
    try:
        if run([str(tree.python), "-c", "pass"], 30, preexec=as_nobody, env=nobody_env()).rc == 0:
            return tree.legswing(*args)
    except OSError:  # exec refused: a directory on the interpreter's path is closed to it
        pass
    sites = sorted((tree.python.parent.parent / "lib").glob("python3*/site-packages"))
    if not sites or not os.access(SYSTEM_PYTHON, os.X_OK):
        raise AttackError("another uid cannot run the tree's python and there is no "
                          f"{SYSTEM_PYTHON} to run its site-packages")
    want = sites[0].parent.name.removeprefix("python")
    have = run([SYSTEM_PYTHON, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], 30)
    if have.out.strip() != want:
        raise AttackError(f"{SYSTEM_PYTHON} is {have.out.strip()}, the venv is {want}")
    return [SYSTEM_PYTHON, "-c", _AS_OTHER, str(sites[0]), *args]


_SHIM_C = r"""
#define _GNU_SOURCE
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <dlfcn.h>
#include <sys/types.h>
static void nap(void) {
  const char *s = getenv("ATTACK_FSYNC_S");
  double d = s ? atof(s) : 1.5;
  struct timespec ts = { (time_t)d, (long)((d - (double)(time_t)d) * 1e9) };
  while (nanosleep(&ts, &ts) == -1 && errno == EINTR) {}
}
int fsync(int fd) { (void)fd; nap(); return 0; }
int fdatasync(int fd) { (void)fd; nap(); return 0; }
"""


def fsync_shim(work: Path) -> Path:
    """An LD_PRELOAD library whose fsync/fdatasync sleep ATTACK_FSYNC_S seconds."""
    so = work / "slow_fsync.so"
    if not so.exists():
        src = work / "slow_fsync.c"
        src.write_text(_SHIM_C)
        r = run(["cc", "-shared", "-fPIC", "-O1", "-o", str(so), str(src), "-ldl"], 60)
        if r.rc != 0:
            raise AttackError(f"cc failed: {r.err.strip()[-300:]}")
    return so


@contextlib.contextmanager
def tmpfs(work: Path, size: str) -> Iterator[Path]:
    """A small tmpfs (root): a disk that fills."""
    mnt = Path(tempfile.mkdtemp(prefix="tmpfs-", dir=work))
    r = run(["mount", "-t", "tmpfs", "-o", f"size={size},mode=0777", "tmpfs", str(mnt)], 20)
    if r.rc != 0:
        raise AttackError(f"cannot mount a tmpfs: {r.first_line()}")
    try:
        yield mnt
    finally:
        run(["umount", "-l", str(mnt)], 20)
        with contextlib.suppress(OSError):
            mnt.rmdir()


def fill(mnt: Path, leave: int = 0) -> None:
    """Fill a mount to within ``leave`` bytes."""
    st = os.statvfs(mnt)
    free = st.f_bavail * st.f_frsize - leave
    with open(mnt / "filler", "wb") as f, contextlib.suppress(OSError):
        while free > 0:
            n = min(free, 1 << 16)
            f.write(b"\0" * n)
            free -= n


def env_with(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    for k, v in extra.items():
        if v == "":
            env.pop(k, None)
        else:
            env[k] = v
    return env


def children(pid: int) -> list[int]:
    out: list[int] = []
    with contextlib.suppress(OSError):
        for task in Path(f"/proc/{pid}/task").iterdir():
            out.extend(int(k) for k in (task / "children").read_text().split())
    return out


def session_pids(sid: int) -> list[int]:
    """Processes still in session ``sid`` (the session of a command we started)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat_text = (d / "stat").read_text()
            fields = stat_text[stat_text.rfind(")") + 2:].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(d.name))
    return pids


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def which(tool: str) -> bool:
    return shutil.which(tool) is not None

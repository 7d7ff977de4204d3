"""E-stop delivery through the logger's relay under every adverse condition of issue 25.

Each measurement is a fresh set-up: the twin's firmware (the rig build with
upstream's ODrive fw-v0.5.6 built for the host) in real time on a pty, ``legswing log`` as its own
process on that pty, a trial swinging; then the condition is set up and one
e-stop is sent through the relay. Delivered means: upstream's ODrive
applies zero torque with the e-stop latched AND the sender got its Ack,
both within 5 s. The latency is host wall time from the e-stop's write to
the first tick after which the torque is zero.

Conditions: ``baseline``; ``slow_storage`` (every fsync of the logger takes
1.5 s: an LD_PRELOAD shim, tests/slow_fsync.c); ``slow_reader`` (10 000
GetParam over 2 s on one connection that reads nothing, then its Estop);
``over_cap`` (8 busy clients hold every slot, 4 more wait, the e-stop comes
on a 13th connection); ``flood`` (10 000 frames and the Estop in one
write); ``two_estops`` (two clients at once: both must be acked);
``suspended`` (the logger is stopped with SIGSTOP and its backlog full:
``legswing estop --timeout 1`` must fail cleanly within 2.5 s; then SIGCONT
and an e-stop is delivered); ``cpu_load`` (2 busy processes on this
machine's cores). Prints ``name: value unit`` lines.
Run: ``python bench/bench_estop_relay.py [--conditions a,b] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from legswing.host.device import relay  # noqa: E402
from legswing.host.twin import twin as T  # noqa: E402
from legswing.host.twin.device import Device, pty  # noqa: E402
from legswing.host.twin.options import BOOT_TICKS, LOGGER_HANDSHAKE_S  # noqa: E402
from legswing.host.twin.trial import set_params  # noqa: E402
from legswing.host.wire import codec as P  # noqa: E402

DELIVERY_S = 5.0
SLOW_FSYNC_S = 1.5
CONDITIONS = ("baseline", "slow_storage", "slow_reader", "over_cap", "flood", "two_estops",
              "suspended", "cpu_load")
HOG_CODE = """
import socket, sys, time
from legswing.host.device import relay
from legswing.host.wire import codec as P
conn = relay.connect(sys.argv[1])
conn.settimeout(0.2)
print("holding", flush=True)
end = time.monotonic() + float(sys.argv[2])
i = 0
while time.monotonic() < end:  # busy: a command every 50 ms, its reply read
    i += 1
    try:
        conn.sendall(P.encode_frame(P.GetParam(id=i % 40), seq=i))
        conn.recv(65536)
    except OSError:
        pass
    time.sleep(0.05)
"""
BUSY_CODE = "import time\nend = time.monotonic() + float(__import__('sys').argv[1])\n" \
            "while time.monotonic() < end:\n    pass\n"


@dataclass
class Outcome:
    delivered: int = 0
    total: int = 0
    latencies: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _shim(tmp: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("bench_estop_relay: a C compiler is needed for the slow-storage shim")
    out = tmp / "slow_fsync.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-o", str(out),
                    str(ROOT / "tests" / "slow_fsync.c"), "-ldl"], check=True)
    return out


def _logger(port: str, out: Path, run_file: Path, env: dict[str, str]) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "legswing", "log", "--port", port, "--out", str(out), "--raw",
           "--status-every", "3600", "--run-file", str(run_file),
           "--handshake-timeout", f"{LOGGER_HANDSHAKE_S:g}",
           "--no-heartbeat"]  # as the twin's logger: in lockstep a host frame is a tick
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **env}, cwd=ROOT)


class Session:
    """A swinging trial behind a real logger; ``estop_on`` measures one e-stop."""

    def __init__(self, dev: Device, port: str, logger: subprocess.Popen[str]) -> None:
        self.dev = dev
        self.fw = dev.backend.fw  # type: ignore[attr-defined]
        self.port = port
        self.logger = logger

    def stopped(self) -> bool:
        return bool(self.fw.errors & P.ErrorBit.ESTOP) and self.fw.odrive()["torque"] == 0.0

    def run_for(self, seconds: float, each: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.dev.free_run(1)
            if each is not None:
                each()

    def estop_on(self, conns: list[socket.socket], seqs: list[int]) -> tuple[float | None, bool]:
        """Send one Estop on each of ``conns``; (latency to zero torque, every one acked)."""
        for c in conns:
            c.setblocking(False)
        decoders = [P.FrameDecoder() for _ in conns]
        acked = [False] * len(conns)
        t_write = time.monotonic()
        for c, seq in zip(conns, seqs):
            _send_all(c, P.encode_frame(P.Estop(), seq=seq), self.dev)
        latency = None
        while time.monotonic() - t_write < DELIVERY_S and (latency is None or not all(acked)):
            self.dev.free_run(1)
            if latency is None and self.stopped():
                latency = time.monotonic() - t_write
            for k, c in enumerate(conns):
                acked[k] = acked[k] or _acked(c, decoders[k], seqs[k])
        return latency, all(acked)


def _send_all(conn: socket.socket, data: bytes, dev: Device) -> None:
    """Write ``data`` on a non-blocking socket, the device ticking meanwhile."""
    view = memoryview(data)
    deadline = time.monotonic() + DELIVERY_S
    while view and time.monotonic() < deadline:
        try:
            view = view[conn.send(view):]
        except BlockingIOError:
            dev.free_run(1)
        except OSError:  # the logger closed it: this e-stop is not delivered
            return


def _acked(conn: socket.socket, dec: P.FrameDecoder, seq: int) -> bool:
    try:
        data = conn.recv(1 << 16)
    except (BlockingIOError, InterruptedError):
        return False
    except OSError:
        return False
    return any(isinstance(m, P.Ack) and m.req_seq == seq and m.req_type == P.Estop.TYPE
               for m in dec.feed(data))


@contextlib.contextmanager
def session(tmp: Path, env: dict[str, str]) -> Iterator[Session]:
    setup = T.build_setup(T.TwinOptions(speed="realtime"))
    with pty() as (master, _slave, port):
        run_file = tmp / "run.json"
        logger = _logger(port, tmp / "runs", run_file, env)
        try:
            dev = Device(T.make_backend(setup, "odrive"), master, True)
            first = dev.next_frame(15.0)
            if first is None:
                raise RuntimeError(f"the logger sent nothing: {logger.poll()}")
            dev.step(first)
            dev.serve_host(T.HOST_QUIET_S)
            dev.free_run(BOOT_TICKS)
            deadline = time.monotonic() + 30.0
            while not run_file.exists() and time.monotonic() < deadline:
                dev.free_run(10)  # the logger creates its run (slowly, on slow storage)
            dev.free_run(2500 if env else 200)  # and then enters its loop
            set_params(dev, port, setup.params)
            if not isinstance(dev.command(port, P.Start()), P.Ack):
                raise RuntimeError("Start refused")
            dev.release()
            dev.free_run(500)
            yield Session(dev, port, logger)
        finally:
            with contextlib.suppress(ProcessLookupError):
                logger.send_signal(signal.SIGCONT)
            logger.terminate()
            try:
                logger.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                logger.kill()
                logger.wait()


def _connect(s: Session) -> socket.socket:
    conn = relay.connect(s.port)
    if conn is None:
        raise RuntimeError("no relay")
    return conn


def measure(condition: str, tmp: Path, shim: Path | None) -> Outcome:
    env = {"LD_PRELOAD": str(shim), "SLOW_FSYNC_S": f"{SLOW_FSYNC_S:g}"} \
        if condition == "slow_storage" and shim is not None else {}
    out = Outcome()
    extra: list[subprocess.Popen[str]] = []
    held: list[socket.socket] = []
    with session(tmp, env) as s:
        try:
            seqs = [4242]
            if condition == "slow_storage":
                s.run_for(3.0)  # fsyncs of ticks.csv and run.json are under way
                conns = [_connect(s)]
            elif condition == "slow_reader":
                conns = [_connect(s)]
                conns[0].setblocking(False)
                for k in range(100):  # 10 000 GetParam over 2 s; no reply read
                    _send_all(conns[0], b"".join(P.encode_frame(P.GetParam(id=i % 40),
                                                                seq=100 * k + i)
                                                 for i in range(100)), s.dev)
                    s.run_for(0.02)
            elif condition == "over_cap":
                for _ in range(relay.MAX_CLIENTS):
                    extra.append(subprocess.Popen([sys.executable, "-c", HOG_CODE, s.port, "20"],
                                                  stdout=subprocess.PIPE, text=True, cwd=ROOT))
                for h in extra:
                    while h.stdout is not None and h.stdout.readline().strip() != "holding":
                        s.dev.free_run(1)
                for _ in range(relay.MAX_PROBATION):
                    held.append(_connect(s))
                s.run_for(0.1)
                conns = [_connect(s)]
            elif condition == "flood":
                conns = [_connect(s)]
                flood = b"".join(P.encode_frame(P.GetParam(id=i % 40), seq=i)
                                 for i in range(10_000))
                conns[0].setblocking(False)
                _send_all(conns[0], flood, s.dev)  # the Estop follows at once
            elif condition == "two_estops":
                conns = [_connect(s), _connect(s)]
                seqs = [4242, 4243]
                s.run_for(0.05)
            elif condition == "suspended":
                if not _suspended_times_out(s, held):
                    out.notes.append("estop --timeout 1 did not fail cleanly")
                conns = [_connect(s)]
            elif condition == "cpu_load":
                for _ in range(2):
                    extra.append(subprocess.Popen([sys.executable, "-c", BUSY_CODE, "10"]))
                s.run_for(0.5)
                conns = [_connect(s)]
            else:
                conns = [_connect(s)]
            latency, acked = s.estop_on(conns, seqs)
            out.total += len(seqs)
            if latency is not None and acked:
                out.delivered += len(seqs)
                out.latencies.append(latency)
            else:
                out.notes.append(f"latency {latency}, acked {acked}")
            for c in conns:
                c.close()
        finally:
            for p in extra:
                p.kill()
                p.wait()
            for c in held:
                c.close()
    return out


def _suspended_times_out(s: Session, held: list[socket.socket]) -> bool:
    """SIGSTOP the logger, fill its backlog: `estop --timeout 1` must exit 2 in time."""
    os.kill(s.logger.pid, signal.SIGSTOP)
    try:
        for _ in range(relay.LISTEN_BACKLOG + 2):
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.setblocking(False)
            with contextlib.suppress(BlockingIOError, OSError):
                c.connect(str(relay.socket_path(s.port)))
            held.append(c)
        t = time.monotonic()
        cli = subprocess.Popen([sys.executable, "-m", "legswing", "estop", "--port", s.port,
                                "--timeout", "1"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=ROOT)
        while cli.poll() is None and time.monotonic() - t < 10.0:
            time.sleep(0.01)  # no ticks: the stopped logger reads nothing, the pty is full
        took = time.monotonic() - t
        if cli.poll() is None:
            cli.kill()
        _, err = cli.communicate()
        print(f"estop_relay_suspended_cli: exit {cli.returncode} after {took:.2f} s: "
              f"{err.strip()}", flush=True)
        return cli.returncode == 2 and took < 2.5 and len(err.strip().splitlines()) == 1
    finally:
        os.kill(s.logger.pid, signal.SIGCONT)
        for c in held:
            c.close()
        held.clear()
        s.run_for(0.2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tiny", action="store_true",
                    help="baseline and flood once each (tests/test_benches.py runs it in CI)")
    args = ap.parse_args()
    if args.tiny:
        args.conditions, args.repeats = "baseline,flood", 1
    names = [c for c in args.conditions.split(",") if c]
    bad = [c for c in names if c not in CONDITIONS]
    if bad or args.repeats < 1:
        print(f"bench_estop_relay: unknown condition {bad} (choose from {', '.join(CONDITIONS)})"
              if bad else "bench_estop_relay: --repeats must be at least 1", file=sys.stderr)
        raise SystemExit(2)
    print(f"load_average_1min: {os.getloadavg()[0]:.1f}", flush=True)
    all_ok = True
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        shim = _shim(tmp) if "slow_storage" in names else None
        for name in names:
            total = Outcome()
            for k in range(args.repeats):
                d = tmp / f"{name}-{k}"
                d.mkdir()
                o = measure(name, d, shim)
                total.delivered += o.delivered
                total.total += o.total
                total.latencies += o.latencies
                total.notes += o.notes
            worst = max(total.latencies) if total.latencies else float("nan")
            all_ok = all_ok and total.delivered == total.total and not total.notes
            print(f"estop_relay_{name}_delivered: {total.delivered}/{total.total}", flush=True)
            print(f"estop_relay_{name}_worst: {1e3 * worst:.1f} ms", flush=True)
            for note in total.notes:
                print(f"estop_relay_{name}_note: {note}", flush=True)
    print(f"estop_relay_all_delivered: {'yes' if all_ok else 'no'}")


if __name__ == "__main__":
    main()

"""E-stop latency end to end in the twin, under a command flood through the logger.

The twin runs in real time (1 tick a millisecond): the firmware's loop, the
pendulum, the pty and `legswing log` as its own process, as `legswing twin
--speed realtime` does. Once the trial swings, F flood clients connect to
the logger's relay and send GetParam frames as fast as it takes them; then
this process sends one Estop through the relay. The figure is host wall time
from that write to the first tick after which upstream's ODrive applies
zero torque with the e-stop latched. Prints ``name: value unit`` lines.
Run: ``python bench/bench_estop_twin.py [--floods 0,1,4] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from legswing.host.device import relay  # noqa: E402
from legswing.host.record.logger_process import LoggerOptions, LoggerProcess  # noqa: E402
from legswing.host.twin import twin as T  # noqa: E402
from legswing.host.twin.device import Device, pty  # noqa: E402
from legswing.host.twin.options import BOOT_TICKS  # noqa: E402
from legswing.host.twin.trial import set_params  # noqa: E402
from legswing.host.wire import codec as P  # noqa: E402

DEBUG = bool(os.environ.get("BENCH_DEBUG"))
FLOOD_S = 20.0  # a flood client stops by itself after this long
FLOOD_CODE = """
import socket, sys, time
from legswing.host.device import relay
from legswing.host.wire import codec as P
conn = relay.connect(sys.argv[1])
conn.setblocking(False)
batch = b"".join(P.encode_frame(P.GetParam(id=i % 40), seq=i) for i in range(50))
end = time.monotonic() + float(sys.argv[2])
print("flooding", flush=True)
while time.monotonic() < end:
    try:
        conn.send(batch)  # 50 frames (~700 B) a millisecond: above the device's intake
    except BlockingIOError:
        pass
    except OSError:
        break
    time.sleep(0.001)
    try:
        while conn.recv(65536):
            pass
    except (BlockingIOError, OSError):
        pass
"""


def one_run(floods: int) -> float:
    setup = T.build_setup(T.TwinOptions(speed="realtime"))
    with pty() as (master, slave, port), tempfile.TemporaryDirectory() as tmp:
        # no heartbeat, as the twin's own logger: in lockstep a host frame is a tick
        opts = LoggerOptions(handshake_timeout=10.0, heartbeat=False)
        logger = LoggerProcess.start(port, Path(tmp) / "runs", opts)
        flooders: list[subprocess.Popen[str]] = []
        try:
            # the rig firmware on upstream's ODrive: the e-stop must reach the motor
            dev = Device(T.make_backend(setup, "odrive"), master, True)
            fw = dev.backend.fw  # type: ignore[attr-defined]
            first = dev.next_frame(15.0)
            if first is None:
                raise RuntimeError("the logger sent nothing")
            dev.step(first)
            dev.serve_host(T.HOST_QUIET_S)
            dev.free_run(BOOT_TICKS)
            set_params(dev, port, setup.params)
            if not isinstance(dev.command(port, P.Start()), P.Ack):
                raise RuntimeError("Start refused")
            dev.release()
            dev.free_run(500)
            for _ in range(floods):
                f = subprocess.Popen([sys.executable, "-c", FLOOD_CODE, port, str(FLOOD_S)],
                                     stdout=subprocess.PIPE, text=True, cwd=ROOT)
                flooders.append(f)
            for f in flooders:
                while f.stdout is not None and f.stdout.readline().strip() != "flooding":
                    dev.free_run(1)
            dev.free_run(1000)  # the flood runs a second before the e-stop
            conn = relay.connect(port)
            if conn is None:
                raise RuntimeError("no relay")
            with conn:
                t_write = time.monotonic()
                conn.sendall(P.encode_frame(P.Estop(), seq=12345))
                while time.monotonic() - t_write < 5.0:
                    dev.free_run(1)
                    if fw.errors & P.ErrorBit.ESTOP and fw.odrive()["torque"] == 0.0:
                        return time.monotonic() - t_write
            raise RuntimeError(f"the e-stop never landed within 5 s: {fw.counters()}, "
                               f"errors {fw.errors}, waiting {fw.rx_waiting()}")
        finally:
            for f in flooders:
                f.kill()
                f.wait()
            logger.abort()
            if DEBUG:
                for run in (Path(tmp) / "runs").glob("run-*/run.json"):
                    sc = json.loads(run.read_text())
                    print("debug:", sc.get("gaps"), sc.get("relay"), file=sys.stderr)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--floods", default="0,1,4,8", help="flood clients, comma-separated")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tiny", action="store_true", help="a second or two of the same path (tests/test_benches.py runs it in CI)")
    args = ap.parse_args()
    if args.tiny:
        args.floods, args.repeats = "1", 1
    worst = 0.0
    for floods in [int(x) for x in args.floods.split(",")]:
        runs = [one_run(floods) for _ in range(args.repeats)]
        worst = max(worst, *runs)
        print(f"estop_twin_write_to_zero_torque_flood{floods}_max: {1e3 * max(runs):.1f} ms",
              flush=True)
        print(f"estop_twin_write_to_zero_torque_flood{floods}_min: {1e3 * min(runs):.1f} ms",
              flush=True)
    print(f"estop_twin_write_to_zero_torque_worst: {1e3 * worst:.1f} ms")


if __name__ == "__main__":
    main()

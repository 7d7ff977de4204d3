"""Logger CPU per telemetry frame: the row path (before) and the bulk path (now), one run.

Prints ``name: value unit`` lines. The stream is the firmware's own bytes
(legswing._native.Firmware swinging a synthetic pendulum, with set_param
commands and replies in it), fed to a Recorder in 4 KiB reads, as the
logger's loop does. "old" is the same Recorder with the plain FrameDecoder
(every frame a Telemetry dataclass, hand-written COBS, ``telemetry_rows`` +
``TickCsv.write_rows``); "new" is the Recorder as it is (host/wire/bulk.py).
CPU is process time; the best of ``--repeat`` rounds, rounds alternate.
Then the live logger (``legswing log`` on a pty, the native device writing
as fast as the logger takes it): its CPU per frame, start-up included.
Run: ``python bench/bench_logger.py [--frames 40000]``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from legswing.host.record.recorder import Recorder  # noqa: E402
from legswing.host.run.folder import CSV_NAME, create_run_dir  # noqa: E402
from legswing.host.run.read import read_run  # noqa: E402
from legswing.host.wire import codec as P  # noqa: E402
from tests.host_device import NativeDevice, capture  # noqa: E402

RATE_HZ = 200.0


def line(name: str, value: float, unit: str) -> None:
    print(f"{name}: {value:.4g} {unit}", flush=True)


def _record(tmp: Path, chunks: list[bytes], *, old: bool) -> tuple[float, bytes, int]:
    run = create_run_dir(tmp)
    rec = Recorder(run, source="bench", host_clock=True)
    if old:
        rec.decoder = P.FrameDecoder()
    t0 = time.process_time()
    for c in chunks:
        rec.feed(c, 0.25)
        rec.service(0.0)
    rec.close("bench")
    cpu = time.process_time() - t0
    return cpu, (run / CSV_NAME).read_bytes(), rec.telemetry_frames


def bench_in_process(n_frames: int, repeat: int) -> None:
    commands = {i: [P.SetParam(id=P.param_id("lambda_a"), value=0.2 + 1e-4 * i),
                    P.GetAllParams()] for i in range(50, n_frames, 997)}
    stream, frames = capture(n_frames, device=NativeDevice(seed=1), commands=commands)
    chunks = [stream[i:i + 4096] for i in range(0, len(stream), 4096)]
    best = {"old": float("inf"), "new": float("inf")}
    texts: dict[str, bytes] = {}
    counted = 0
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeat):
            for name in ("old", "new"):
                cpu, text, counted = _record(Path(tmp) / f"{name}{r}", chunks, old=name == "old")
                best[name] = min(best[name], cpu)
                texts[name] = text
    old_us = 1e6 * best["old"] / counted
    new_us = 1e6 * best["new"] / counted
    line("logger_frames", counted, "frames")
    line("logger_old_cpu_per_frame", old_us, "us")
    line("logger_new_cpu_per_frame", new_us, "us")
    line("logger_new_over_old", 100.0 * new_us / old_us, "%")
    line("logger_new_headroom_over_200hz", 1e6 / new_us / RATE_HZ, "x (one core)")
    line("logger_ticks_csv_identical", int(texts["old"] == texts["new"]), "bool")


def bench_live(frames: int) -> None:
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        w = subprocess.Popen([sys.executable, str(ROOT / "tests" / "host_device.py"), "--device",
                              "native", "--link", str(tmp / "tty"), "--truth",
                              str(tmp / "truth.jsonl"), "--frames", str(frames), "--linger", "0.5",
                              "--rate", "4000"],
                             stdout=subprocess.PIPE, cwd=ROOT)
        assert w.stdout is not None and w.stdout.readline().strip() == b"READY"
        log = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(tmp / "tty"),
                                "--out", str(tmp / "runs"), "--status-every", "60"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        w.wait()
        log.send_signal(signal.SIGTERM)
        _, _, usage = os.wait4(log.pid, 0)
        run = read_run(next((tmp / "runs").iterdir()))
        cpu = usage.ru_utime + usage.ru_stime
        n = run.sidecar["counters"]["telemetry_frames"]
        line("logger_live_frames", n, "frames")
        line("logger_live_cpu_per_frame", 1e6 * cpu / max(n, 1), "us (start-up included)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--live-frames", type=int, default=0,
                    help="also run the live logger on a pty for this many frames")
    args = ap.parse_args()
    bench_in_process(args.frames, args.repeat)
    if args.live_frames:
        bench_live(args.live_frames)


if __name__ == "__main__":
    main()

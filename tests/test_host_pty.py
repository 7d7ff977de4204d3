"""The logger over a real pseudo-terminal: what reaches disk, case by case.

A writer process (tests/host_device.py) owns a pty, streams telemetry at
200 Hz and answers commands; ``legswing log`` runs as its own process on the
pty's slave, exactly as on a Teensy's /dev/ttyACM0. The writer's truth file
says which frames it wrote, when, and whether each went out intact.
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import signal
import struct
import subprocess
import sys
import termios
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from legswing.host.analysis.verify import verify_run
from legswing.host.device import commands as K
from legswing.host.device import relay
from legswing.host.run.read import Run, read_run
from legswing.host.wire import codec as P

ROOT = Path(__file__).resolve().parents[1]
WRITER = ROOT / "tests" / "host_device.py"


class Rig:
    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.link = tmp / "ttyLEGSWING"
        self.truth_path = tmp / "truth.jsonl"
        self.out = tmp / "runs"
        self.procs: list[subprocess.Popen[bytes]] = []

    def writer(self, *args: str) -> subprocess.Popen[bytes]:
        p = subprocess.Popen([sys.executable, str(WRITER), "--link", str(self.link),
                              "--truth", str(self.truth_path), *args],
                             stdout=subprocess.PIPE, cwd=ROOT)
        self.procs.append(p)
        assert p.stdout is not None
        assert p.stdout.readline().strip() == b"READY"
        return p

    def logger(self, *args: str) -> subprocess.Popen[bytes]:
        p = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(self.link),
                              "--out", str(self.out), "--status-every", "1", *args],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
        self.procs.append(p)
        return p

    def truth(self) -> list[dict]:
        return [json.loads(line) for line in self.truth_path.read_text().splitlines()
                if line.endswith("}")]

    def run(self) -> Run:
        [path] = list(self.out.iterdir())
        return read_run(path)

    def wait_rows(self, n: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            runs = list(self.out.glob("run-*/ticks.csv")) if self.out.exists() else []
            if runs and runs[0].read_bytes().count(b"\n") > n:
                return
            time.sleep(0.05)
        raise AssertionError(f"fewer than {n} rows after {timeout} s")

    def stop(self, p: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> tuple[int, str]:
        p.send_signal(sig)
        out, err = p.communicate(timeout=10)
        return p.returncode, (out or b"").decode() + (err or b"").decode()

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path)
    yield r
    r.close()


def _seqs(run: Run) -> list[int]:
    return sorted({int(s) for s in run.columns["seq"] if s is not None})


def test_records_every_frame_relays_commands_and_verifies(rig: Rig) -> None:
    w = rig.writer("--frames", "700", "--linger", "0.3")
    log = rig.logger("--raw")
    rig.wait_rows(50)
    port = str(rig.link)
    # the logger holds the port; commands reach the device through it
    with pytest.raises(K.CommandError, match="busy"):
        K.set_param(port, "lambda_a", 0.5)  # a trial runs: every set answers busy
    K.stop(port)
    assert K.set_param(port, "lambda_a", 0.5) == 0.5
    with pytest.raises(K.CommandError, match="rejected: lambda"):
        K.set_param(port, "lambda_a", 2.5)  # outside (0, 2): paper eq. 4
    assert K.get_param(port, "lambda_a") == 0.5
    K.start(port)
    w.wait(timeout=20)
    code, text = rig.stop(log)
    assert code == 0, text  # SIGTERM ends the run like Ctrl-C
    run = rig.run()
    truth = rig.truth()
    assert _seqs(run) == [t["seq"] for t in truth]  # every frame written reached disk
    assert run.rows == 5 * len(truth)
    assert run.sidecar["counters"]["dropped_frames"] == 0
    assert run.sidecar["ended"]["reason"] == "interrupted"
    ops = [o for o in run.columns["op"] if o is not None]
    assert ops == [P.Op.START, P.Op.SET_PARAM, P.Op.STOP, P.Op.SET_PARAM, P.Op.SET_PARAM,
                   P.Op.START]
    res = verify_run(run.path)
    assert res.ok, res.mismatch.describe() if res.mismatch else res.notes
    assert res.verified_ticks == run.rows
    assert (run.path / "raw.bin").stat().st_size == run.sidecar["counters"]["raw_bytes"] > 0


def test_corrupted_bytes_cost_only_the_damaged_frames(rig: Rig) -> None:
    w = rig.writer("--frames", "300", "--corrupt", "0.01", "--linger", "0.3")
    log = rig.logger()
    w.wait(timeout=20)
    code, text = rig.stop(log)
    assert code == 0, text
    run = rig.run()
    truth = rig.truth()
    intact = [t["seq"] for t in truth if t["intact"]]
    assert _seqs(run) == intact  # every intact frame decoded, nothing else
    c = run.sidecar["counters"]
    assert c["bad_frames"] > 0 and c["telemetry_frames"] == len(intact)
    assert c["dropped_frames"] == (truth[-1]["seq"] - intact[0] + 1) - len(intact) - (
        sum(1 for t in truth if not t["intact"] and t["seq"] > intact[-1]))


def test_truncated_stream_keeps_every_whole_frame(rig: Rig) -> None:
    w = rig.writer("--frames", "200", "--truncate", "--linger", "0.3")
    log = rig.logger()
    w.wait(timeout=20)
    time.sleep(0.3)
    code, text = rig.stop(log)
    assert code == 0, text
    run = rig.run()
    assert _seqs(run) == list(range(199))  # the half-written last frame is not a row
    assert run.sidecar["counters"]["bad_frames"] == 0
    assert len(run.sidecar["gaps"]) == 1  # the writer closed the pty: recorded
    assert verify_run(run.path).ok


def test_a_vanished_port_is_reopened_and_the_gap_recorded(rig: Rig) -> None:
    w = rig.writer("--frames", "400", "--close-at", "100", "--closed-s", "0.5",
                   "--linger", "0.3")
    log = rig.logger()
    w.wait(timeout=20)
    code, text = rig.stop(log)
    assert code == 0, text
    run = rig.run()
    seqs = _seqs(run)
    truth = rig.truth()
    before = [q for q in seqs if q <= 100]
    # all up to the pull; the frame written just before it may die in flight
    assert before[:100] == list(range(100)) and len(before) in (100, 101)
    assert seqs[-1] == truth[-1]["seq"]  # and recording resumed to the end
    away = {t["seq"] for t in truth if not t["sent"]}
    assert not away & set(seqs)
    gaps = run.sidecar["gaps"]
    assert gaps[0]["back_at"] is not None and gaps[0]["row"] == 5 * len(before)
    # The gap spans the writer's absence: the loss is seen no earlier than the
    # pull and the reopen no earlier than the new pty. (Not back_at - lost_at
    # >= 0.5 s: a logger that started late reads a backlog before the loss.)
    pulled_at = truth[100]["t"]
    returned_at = max(t["t"] for t in truth if not t["sent"])
    assert returned_at - pulled_at >= 0.4  # the writer stayed away 0.5 s
    assert gaps[0]["lost_at"] >= pulled_at and gaps[0]["back_at"] >= returned_at
    c = run.sidecar["counters"]
    assert c["dropped_frames"] == seqs[-1] + 1 - len(seqs) >= len(away)
    # re-read after the reopen; the same set is counted, not stored again
    assert len(run.sidecar["param_snapshots"]) == 1
    assert c["repeated_param_snapshots"] >= 1
    res = verify_run(run.path)
    assert res.mismatch is None and res.verified_ticks == 5 * len(before)
    assert res.skipped_ticks == run.rows - 5 * len(before)  # no start after the gap


def test_kill_9_loses_at_most_the_last_quarter_second(rig: Rig) -> None:
    rig.writer("--frames", "1000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(5 * 200)
    time.sleep(0.4)
    os.kill(log.pid, signal.SIGKILL)
    killed_at = time.time()
    log.wait(timeout=5)
    run = rig.run()
    sent = [t for t in rig.truth() if t["t"] <= killed_at]
    on_disk = run.rows
    # 0.25 s flush period + one 50 ms read timeout + slack for a loaded CI
    # machine (bench/bench_host.py measures the actual loss: 0.045 s)
    before = [t for t in sent if t["t"] <= killed_at - 0.5]
    assert _seqs(run) == list(range(len(_seqs(run))))  # a prefix, no holes
    assert on_disk >= 5 * len(before)
    assert on_disk <= 5 * len(sent)
    print(f"kill -9: rows on disk {on_disk}, rows sent {5 * len(sent)}, "
          f"lost {5 * len(sent) - on_disk} (= {(5 * len(sent) - on_disk) / 1000:.3f} s)")
    assert run.sidecar["ended"] is None  # no clean end: the sidecar says so


def test_logger_fails_clearly_without_firmware(tmp_path: Path) -> None:
    # a pty with nobody behind it: no reply to the identification request
    master, slave = os.openpty()
    try:
        name = os.ttyname(slave)
        p = subprocess.run([sys.executable, "-m", "legswing", "log", "--port", name, "--out",
                            str(tmp_path), "--handshake-timeout", "0.5"],
                           capture_output=True, cwd=ROOT, timeout=20)
        assert p.returncode == 2, p.stderr
        assert b"no data within" in p.stderr and b"Traceback" not in p.stderr, p.stderr
        p = subprocess.run([sys.executable, "-m", "legswing", "log", "--port",
                            str(tmp_path / "nope"), "--out", str(tmp_path)],
                           capture_output=True, cwd=ROOT, timeout=20)
        assert p.returncode == 2 and b"cannot open" in p.stderr
        with pytest.raises(K.CommandError, match="no reply to Start"):
            K.start(name, timeout=0.3)
    finally:
        os.close(master)
        os.close(slave)
    assert list(tmp_path.iterdir()) == []  # no run folder for a run that never started


def test_real_firmware_bytes_over_the_pty_verify(rig: Rig) -> None:
    # legswing._native.Firmware: the firmware's own app loop, protocol encoder and
    # command parser compiled natively; its telemetry checked by the reference
    w = rig.writer("--device", "native", "--frames", "400", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(100)
    port = str(rig.link)
    assert K.identify(port).protocol_version == P.PROTOCOL_VERSION
    with pytest.raises(K.CommandError, match="start rejected: running"):
        K.start(port)  # the device started a trial at tick 100
    w.wait(timeout=20)
    code, text = rig.stop(log)
    assert code == 0, text
    run = rig.run()
    assert _seqs(run) == [t["seq"] for t in rig.truth()]
    assert run.sidecar["firmware"]["firmware_version"] == "legswing twin"
    res = verify_run(run.path)
    assert res.ok, res.mismatch.describe() if res.mismatch else res.notes
    assert res.verified_ticks == run.rows and res.decisions > 5


def test_a_stream_faster_than_the_logger_is_recorded_whole_and_as_offline(tmp_path: Path) -> None:
    """The firmware's bytes written as fast as the pty takes them (the logger's
    batches of many reads): every frame on disk, ticks.csv and swings.csv the
    bytes the recorder writes for the same stream offline, and an e-stop sent
    through the relay mid-flood still reaches the device."""
    from tests.host_device import capture, record

    commands = {i: [P.SetParam(id=P.param_id("lambda_a"), value=0.2 + 1e-3 * i)]
                for i in range(40, 3000, 301)}
    stream, frames = capture(3000, commands=commands)
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    port = tmp_path / "tty"
    port.symlink_to(os.ttyname(slave))
    log = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(port), "--out",
                            str(tmp_path / "runs"), "--no-host-time"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    try:
        assert select.select([master], [], [], 20)[0], "no handshake"
        time.sleep(0.05)
        heard = _read_all(master)
        view = memoryview(stream)
        half = len(view) // 2
        while view:
            if len(view) <= half and half:
                half = 0
                client = relay.connect(str(port))  # the device is a recording: no reply
                assert client is not None
                client.sendall(P.encode_frame(P.Estop(), seq=7))
                client.close()
            try:
                view = view[os.write(master, view[:4096]):]
            except BlockingIOError:
                select.select([], [master], [], 0.05)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            heard += _read_all(master)
            if _input_queue(slave) == 0:
                break
            time.sleep(0.01)
        time.sleep(0.3)
        log.send_signal(signal.SIGTERM)
        out, err = log.communicate(timeout=20)
        assert log.returncode == 0, err
        heard += _read_all(master)
    finally:
        if log.poll() is None:
            log.kill()
        os.close(master)
        os.close(slave)
    [live] = list((tmp_path / "runs").iterdir())
    offline = record(stream, tmp_path / "offline")
    for name in ("ticks.csv", "swings.csv"):
        assert (live / name).read_bytes() == (offline / name).read_bytes(), name
    counters = json.loads((live / "run.json").read_text())["counters"]
    assert counters["telemetry_frames"] == len(frames) and counters["dropped_frames"] == 0
    sent = [P.decode_frame(c) for c in heard.split(b"\x00") if c]
    assert any(isinstance(m, P.Estop) for m in sent)


def _read_all(master: int) -> bytes:
    got = b""
    while True:
        try:
            data = os.read(master, 4096)
        except (BlockingIOError, OSError):
            return got
        if not data:
            return got
        got += data


def _input_queue(fd: int) -> int:
    """Bytes in the pty's input queue the logger has not read yet."""
    return int(struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0])

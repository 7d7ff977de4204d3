"""The live view of ``legswing log``: a terminal view rendered headless, UDP JSON datagrams
(PlotJuggler's format) received on 127.0.0.1, and a recording that loses nothing to either."""

from __future__ import annotations

import io
import json
import signal
import socket
import time

import pytest

from legswing.host.record.live import (
    LiveFeed,
    LiveViewers,
    TerminalView,
    datagram,
    parse_udp_target,
)
from legswing.host.wire import codec as P
from tests.test_host_pty import Rig, rig  # noqa: F401 - the fixture

ROW_FIELDS = ("a1", "b1", "c1", "a2", "b2", "c2", "a3", "b3", "c3")


def _receiver() -> tuple[socket.socket, int]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    return sock, sock.getsockname()[1]


def _drain(sock: socket.socket, seconds: float) -> list[dict]:
    got: list[dict] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            data, _ = sock.recvfrom(65536)
        except TimeoutError:
            continue
        got.append(json.loads(data))  # plain JSON: PlotJuggler's parser reads it as it is
    return got


def _telemetry(t_us: int, theta: float, decision: bool = False) -> P.Telemetry:
    msg = P.Telemetry()
    msg.ticks = [P.TickRecord(t_us=t_us + 1000 * k, theta=theta, omega=-theta) for k in range(5)]
    msg.u_applied = 0.5
    return msg


def test_terminal_view_renders_headless_and_udp_datagrams_arrive() -> None:
    sock, port = _receiver()
    feed = LiveFeed()
    out = io.StringIO()
    viewers = LiveViewers(feed, view=TerminalView(out, ansi=False), udp=("127.0.0.1", port)).start()
    try:
        for i in range(40):
            swing = [{"swing": 1.0, "error_pct": -1.25, "acted": 1, "u_applied": 2.0,
                      **{n: 0.5 for n in ROW_FIELDS}}] if i == 20 else []
            feed.telemetry(_telemetry(5000 * i, 0.01 * i), swing)
        got = _drain(sock, 1.0)
    finally:
        viewers.close()
        sock.close()
    assert len(got) == 40 and viewers.sent == 40
    assert [d["timestamp"] for d in got] == [5000 * i / 1e6 for i in range(40)]  # device s
    assert got[5]["theta"] == 0.05 and got[5]["omega"] == -0.05 and got[5]["torque"] == 0.5
    assert got[20]["error_pct"] == -1.25 and got[20]["swing"] == 1.0 and got[20]["pulse"] == 2.0
    assert all(isinstance(v, (int, float)) for d in got for v in d.values())
    text = out.getvalue()
    assert "θ" in text and "θ̇" in text and "N·m" in text and "1: -1.25 %" in text


def test_a_datagram_is_strict_json_without_nan() -> None:
    text = datagram({"timestamp": 1.0, "theta": float("nan"), "omega": float("inf"), "u": 2.0})
    assert json.loads(text) == {"timestamp": 1.0, "u": 2.0}


def test_a_viewer_that_falls_behind_loses_samples_not_the_recording() -> None:
    feed = LiveFeed(maxlen=10)
    for i in range(25):  # nobody drains: the producer never waits
        feed.telemetry(_telemetry(5000 * i, 0.0), [])
    assert feed.received == 25 and feed.dropped == 15 and len(feed.take(0.0)) == 10


@pytest.mark.parametrize("bad", ["9870", "host:", ":9870", "host:99999", "host:port"])
def test_udp_target_says_what_it_expects(bad: str) -> None:
    with pytest.raises(ValueError, match="expected HOST:PORT"):
        parse_udp_target(bad)


def test_log_live_and_udp_while_recording_every_frame(rig: Rig) -> None:  # noqa: F811
    sock, port = _receiver()
    try:
        writer = rig.writer("--frames", "600")
        logger = rig.logger("--live", "--udp", f"127.0.0.1:{port}")
        got = _drain(sock, 4.0)
        writer.wait(timeout=20)
        got += _drain(sock, 0.5)
        code, text = rig.stop(logger, signal.SIGINT)
    finally:
        sock.close()
    assert code == 0, text
    run = rig.run()
    frames = len({s for s in run.columns["seq"] if s is not None})
    assert frames == len(rig.truth()) == 600  # the live view cost the recording nothing
    assert run.sidecar["counters"]["dropped_frames"] == 0
    assert len(got) >= 0.9 * frames > 100  # one datagram per frame
    assert all(b["timestamp"] > a["timestamp"] for a, b in zip(got, got[1:]))
    assert any("error_pct" in d for d in got)
    assert "live  t" in text and "swing error:" in text and "θ̇" in text


def test_the_served_twin_is_watched_the_same_way(tmp_path) -> None:
    import subprocess
    import sys

    from legswing.host.device import commands as K

    link = tmp_path / "ttyTWIN"
    twin = subprocess.Popen([sys.executable, "-m", "legswing", "twin", "--serve", "--link",
                             str(link)], stdout=subprocess.PIPE, text=True)
    sock, port = _receiver()
    try:
        assert twin.stdout is not None
        assert "twin serving on" in twin.stdout.readline()
        logger = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(link),
                                   "--out", str(tmp_path / "runs"), "--duration", "4",
                                   "--udp", f"127.0.0.1:{port}"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _drain(sock, 1.0)
        K.start(str(link), timeout=2.0)
        got = _drain(sock, 3.5)
        out, err = logger.communicate(timeout=10)
        assert logger.returncode == 0, err
    finally:
        sock.close()
        twin.send_signal(signal.SIGINT)
        twin.communicate(timeout=10)
    assert twin.returncode == 0
    assert any(d.get("mode") == 1.0 for d in got)  # running: the start went through the logger
    assert any("error_pct" in d for d in got)  # and the pendulum swings


def test_a_twin_run_streams_to_udp_too(tmp_path) -> None:
    import subprocess
    import sys

    sock, port = _receiver()
    try:
        twin = subprocess.Popen([sys.executable, "-m", "legswing", "twin", "--swings", "3",
                                 "--out", str(tmp_path), "--udp", f"127.0.0.1:{port}"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        got = []
        while twin.poll() is None:
            got += _drain(sock, 0.5)
        got += _drain(sock, 0.5)
        assert twin.returncode == 0, twin.stderr.read() if twin.stderr else ""
    finally:
        sock.close()
    assert len(got) > 500 and sum("error_pct" in d for d in got) >= 3

"""The error layer, command by command: each bad input of issue 13 gives one line and a
non-zero exit, never a traceback; Ctrl-C stops a command within about a second and a twin run
ends with its summary and a right sidecar."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.twin_process import Twin

ROOT = Path(__file__).resolve().parents[1]
READ_ONLY = Path("/sys/legswing-readonly")  # sysfs refuses mkdir, even to root


def _legswing(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "legswing", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    w = tmp_path_factory.mktemp("bad")
    (w / "binary.bin").write_bytes(bytes(range(256)) * 64)
    (w / "empty.csv").write_text("")
    (w / "random.bin").write_bytes(os.urandom(20000))
    (w / "ticks_like.csv").write_text("t_us,theta,omega\n0,0.1,0.2\n1000,0.1,0.2\n")
    (w / "a_file.txt").write_text("x")
    (w / "outdir").mkdir()
    (w / "existing.csv").write_text("keep me\n")
    (w / "in.csv").write_text("t_us,theta,omega\n0,0.1,1.0\n1000,0.1,1.0\n")
    return w


CASES = [
    (["replay", "binary.bin", "--out", "o1.csv"], 2, "is not a text CSV"),
    (["replay", "empty.csv", "--out", "o2.csv"], 2, "is empty; expected a CSV with the header"),
    (["replay", "in.csv", "--out", "outdir"], 2, "is a folder; --out takes the name of a new file"),
    (["replay", "in.csv", "--out", str(READ_ONLY / "o.csv")], 2, "cannot create it"),
    (["replay", "in.csv", "--out", "existing.csv"], 2, "exists; it is never overwritten"),
    (["twin", "--swings", "1", "--out", "a_file.txt"], 2, "is a file; --out takes a folder"),
    (["twin", "--swings", "1", "--out", str(READ_ONLY)], 2, "cannot write there"),
    (["sim", "reproduce", "--out", "a_file.txt"], 2, "is a file; --out takes a folder"),
    (["sim", "reproduce", "--out", str(READ_ONLY / "x")], 2, "choose a folder you may write to"),
    (["sim", "sweep", "--engine", "scipy", "--grid", "6", "--out", "a_file.txt"], 2, "is a file"),
    (["sim", "rig", "--seeds", "2", "--out", str(READ_ONLY / "rig")], 2, "choose a folder"),
    (["decode", "random.bin", "--out", "dec1"], 2, "no telemetry frame in"),
    (["decode", "ticks_like.csv", "--out", "dec2"], 2, "expected a raw capture"),
    (["decode", "nope.bin", "--out", "dec3"], 2, "cannot read nope.bin"),
    (["decode", "random.bin", "--out", "a_file.txt"], 2, "is a file; --out takes a folder"),
    (["params", "set", "variant", "9Mo", "--port", "a_file.txt"], 2, "expected one of 1Mo-1Me-1Ad"),
    (["start", "--port", "a_file.txt"], 2, "is not a serial port (a regular file)"),
    (["log", "--port", "a_file.txt", "--out", "logs"], 2, "is not a serial port"),
    (["log", "--port", "/nonexistent/tty", "--out", "logs"], 2, "no such device"),
    (["plot", "outdir"], 2, "is not a run folder"),
    (["verify", "outdir"], 2, "not a run folder"),
]


@pytest.mark.parametrize(("args", "code", "message"), CASES, ids=[" ".join(c[0][:2]) + f" {i}"
                                                                    for i, c in enumerate(CASES)])
def test_a_bad_input_is_one_line(work: Path, args: list[str], code: int, message: str) -> None:
    t0 = time.monotonic()
    r = _legswing(*args, cwd=work)
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr and message in r.stderr, r.stderr
    assert len([line for line in r.stderr.splitlines() if line.startswith("legswing")]) == 1
    assert time.monotonic() - t0 < 20  # --out is checked before computing
    assert (work / "existing.csv").read_text() == "keep me\n"


def test_a_bug_is_one_line_too(monkeypatch, capsys) -> None:
    from legswing.host.cli import main as cli_main

    def boom(_args):
        raise ZeroDivisionError("on purpose")

    parser = cli_main.build_parser()
    args = parser.parse_args(["verify", "x"])
    monkeypatch.setattr(cli_main, "build_parser", lambda only=None: parser)
    monkeypatch.setattr(parser, "parse_args", lambda argv=None: args)
    args.func = boom
    assert cli_main.main(["verify", "x"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: on purpose" in err


def test_each_command_builds_from_its_own_module_alone() -> None:
    # main() imports only the module of the command given (cli/main.py's
    # _OWNERS): the table must name every command, each with its module.
    import argparse
    import importlib

    from legswing.host.cli import main as cli_main

    def choices(parser: argparse.ArgumentParser) -> set[str]:
        return set(parser._subparsers._group_actions[0].choices)  # type: ignore[union-attr]

    assert choices(cli_main.build_parser()) == set(cli_main._OWNERS)
    for module in cli_main._COMMANDS:
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(sub)
        assert set(sub.choices) == {c for c, m in cli_main._OWNERS.items() if m == module}, module
    assert choices(cli_main.build_parser("log")) == {"log", "decode"}
    assert cli_main._command_of(["--version"]) is None and cli_main._command_of([]) is None
    assert cli_main._command_of(["log", "--port", "x"]) == "log"
    # the logger the twin starts does not import the twin (nor numpy through it)
    code = ("import sys; from legswing.host.cli import main; main.build_parser('log'); "
            "print('legswing.host.twin.twin' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


def test_ctrl_c_stops_a_sweep_at_once(tmp_path: Path) -> None:
    # Ctrl-C once the sweep has begun (its progress bar, drawn just before the
    # pool forks its workers), not after a fixed sleep: a slow start-up would
    # take the signal instead (docs/lab/2026-12-21-flakes.md).
    p = subprocess.Popen([sys.executable, "-m", "legswing", "sim", "sweep", "--engine", "scipy",
                          "--grid", "11", "--workers", "2", "--out", str(tmp_path)], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        err = _read_until(p, b"sweep:", timeout=60.0)
        p.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        _out, rest = p.communicate(timeout=30)
        seconds = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    text = (err + rest).decode()
    assert p.returncode == 130 and seconds < 2.0, (p.returncode, seconds, text[-800:])
    assert "Traceback" not in text and text.strip().endswith("legswing sim: interrupted")


def _read_until(p: subprocess.Popen[bytes], marker: bytes, timeout: float) -> bytes:
    """``p``'s stderr up to and with ``marker`` (AssertionError on its exit or the timeout)."""
    assert p.stderr is not None
    seen = b""
    deadline = time.monotonic() + timeout
    while marker not in seen:
        left = deadline - time.monotonic()
        assert left > 0, f"no {marker!r} within {timeout} s: {seen.decode()[-500:]}"
        ready, _, _ = select.select([p.stderr], [], [], left)
        if ready:
            chunk = os.read(p.stderr.fileno(), 65536)
            assert chunk, f"it exited before {marker!r}: {seen.decode()[-500:]}"
            seen += chunk
    return seen


def test_ctrl_c_ends_a_realtime_twin_with_its_summary_and_a_right_sidecar(tmp_path: Path) -> None:
    # Ctrl-C once the trial runs (its first progress line), not after a fixed
    # sleep: under load the set-up (logger, handshake, parameters) outlasted
    # the sleep and the signal ended the set-up instead (docs/lab/2026-12-21-flakes.md).
    twin = Twin(["--speed", "realtime", "--swings", "20", "--out", str(tmp_path)])
    try:
        twin.wait_for("swing 0/")
        twin.proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        code = twin.finish(timeout=30)
        seconds = time.monotonic() - t0
    finally:
        twin.kill_all()
    out, err = twin.out.decode(), twin.err.decode()
    assert code == 130 and seconds < 2.0, (seconds, err)
    assert "Traceback" not in err and "interrupted by Ctrl-C" in out
    run = Path(out.splitlines()[0].removeprefix("run: "))
    side = json.loads((run / "run.json").read_text())
    assert side["ended"]["reason"] == "interrupted"
    assert side["counters"]["rows"] == (run / "ticks.csv").read_bytes().count(b"\n") - 1
    assert json.loads((run / "twin.json").read_text())["interrupted"] is True
    assert _legswing("verify", str(run), cwd=tmp_path).returncode == 0


def test_a_finished_twin_run_says_so(tmp_path: Path) -> None:
    r = _legswing("twin", "--swings", "2", "--out", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    run = Path(r.stdout.splitlines()[0].removeprefix("run: "))
    assert json.loads((run / "run.json").read_text())["ended"]["reason"] == "source finished"


def test_a_twin_without_swings_fails(tmp_path: Path) -> None:
    r = _legswing("twin", "--damping", "10", "--swings", "2", "--out", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 1 and "no swing completed" in r.stderr

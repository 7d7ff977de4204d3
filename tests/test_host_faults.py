"""Faults end cleanly: a full disk, an I/O error, an inherited SIG_IGN.

The full disk is real: a 256 KiB tmpfs mounted for the test (needs root; CI
runs as root, and under CI=true a missing root fails instead of skipping).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from legswing.host.record.decode import decode_raw
from legswing.host.run import folder
from legswing.host.run.folder import RunFolderError, write_json_atomic
from legswing.host.run.read import read_run
from tests.host_device import capture
from tests.test_host_pty import Rig

IN_CI = os.environ.get("CI") == "true"
ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def small_disk(size: str = "256k") -> Iterator[Path]:
    if os.getuid() != 0:
        if IN_CI:
            pytest.fail("mounting a small tmpfs needs root (CI runs as root)")
        pytest.skip("needs root to mount a small tmpfs")
    mnt = Path(tempfile.mkdtemp(prefix="legswing-full-"))
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        os.rmdir(mnt)
        if IN_CI:
            pytest.fail(f"cannot mount a tmpfs: {r.stderr.strip()}")
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
        os.rmdir(mnt)


def _check_closed_cleanly(run_dir: Path) -> None:
    sidecar = json.loads((run_dir / "run.json").read_text())  # whole, valid JSON
    assert sidecar["ended"]["reason"].startswith("write failed: ")
    assert "No space left on device" in sidecar["ended"]["reason"]
    csv = (run_dir / "ticks.csv").read_bytes()
    assert csv.endswith(b"\n")  # no half-written row
    assert sidecar["counters"]["rows"] == csv.count(b"\n") - 1  # the header
    assert not (run_dir / ".reserve").exists() and not (run_dir / "run.json.tmp").exists()


def test_decode_on_a_full_disk_gives_one_line_and_a_closed_run(tmp_path: Path) -> None:
    stream, _ = capture(2000)  # ~600 KB of rows: more than the disk holds
    raw = tmp_path / "raw.bin"
    raw.write_bytes(stream)
    with small_disk() as disk:
        with pytest.raises(RunFolderError, match="No space left on device") as exc:
            decode_raw(raw, disk / "runs")
        assert "\n" not in str(exc.value)
        [run_dir] = list((disk / "runs").iterdir())
        _check_closed_cleanly(run_dir)
        r = subprocess.run([sys.executable, "-m", "legswing", "decode", str(raw), "--out",
                            str(disk / "runs2")], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_logger_on_a_full_disk_ends_with_one_line_and_a_closed_run(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    try:
        with small_disk() as disk:
            rig.out = disk / "runs"
            w = rig.writer("--frames", "3000")
            log = rig.logger()
            out, err = log.communicate(timeout=60)
            w.kill()
            assert log.returncode == 2, out + err
            text = err.decode()
            assert "Traceback" not in text
            assert "No space left on device" in text.strip().splitlines()[-1]
            [run_dir] = list(rig.out.iterdir())
            _check_closed_cleanly(run_dir)
            assert read_run(run_dir).rows > 0
    finally:
        rig.close()


def test_atomic_write_keeps_the_old_file_when_space_runs_out() -> None:
    with small_disk("64k") as disk:
        path = disk / "run.json"
        write_json_atomic(path, {"ok": True})
        filler = disk / "filler"
        with open(filler, "wb", buffering=0) as f:  # fill the disk, then free 4 KiB
            with contextlib.suppress(OSError):
                while True:
                    f.write(b"\0" * 4096)
        os.truncate(filler, filler.stat().st_size - 4096)

        big = {"values": ["x" * 100] * 200}  # ~20 KB: cannot fit
        with pytest.raises(OSError) as exc:
            write_json_atomic(path, big)
        assert exc.value.errno == errno.ENOSPC
        assert json.loads(path.read_text()) == {"ok": True}
        assert not (disk / "run.json.tmp").exists()


def test_atomic_write_loops_over_short_writes(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    real = os.write

    def short(fd: int, data: bytes) -> int:  # a writer that takes 7 bytes at a time
        return real(fd, bytes(data[:7]))
    monkeypatch.setattr(folder.os, "write", short)
    obj = {"values": list(range(300))}
    write_json_atomic(tmp_path / "run.json", obj)
    assert json.loads((tmp_path / "run.json").read_text()) == obj


def test_eio_ends_the_run_cleanly_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from legswing.host.run import tickcsv

    stream, _ = capture(300)
    raw = tmp_path / "raw.bin"
    raw.write_bytes(stream)
    real = tickcsv.write_all
    calls = {"n": 0}

    def failing(fd: int, data: bytes) -> None:
        calls["n"] += 1
        if calls["n"] == 3:
            real(fd, data[: len(data) // 2])  # half a chunk reaches the file, then EIO
            raise OSError(errno.EIO, "Input/output error")
        real(fd, data)
    monkeypatch.setattr(tickcsv, "write_all", failing)
    with pytest.raises(RunFolderError, match="Input/output error"):
        decode_raw(raw, tmp_path / "runs")
    [run_dir] = list((tmp_path / "runs").iterdir())
    sidecar = json.loads((run_dir / "run.json").read_text())
    assert sidecar["ended"]["reason"].startswith("write failed: ")
    csv = (run_dir / "ticks.csv").read_bytes()
    assert csv.endswith(b"\n") and sidecar["counters"]["rows"] == csv.count(b"\n") - 1


def test_logger_started_with_sigint_ignored_still_stops_cleanly(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    try:
        rig.writer("--frames", "100000")
        # as a shell starts a background job: SIGINT ignored, inherited
        log = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(rig.link),
                                "--out", str(rig.out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, cwd=ROOT,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
        rig.procs.append(log)
        rig.wait_rows(200)
        code, text = rig.stop(log, signal.SIGINT)
        assert code == 0, text
        assert rig.run().sidecar["ended"]["reason"] == "interrupted"
    finally:
        rig.close()


def test_twin_in_the_background_with_sigint_ignored_stops_its_logger(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "legswing", "twin", "--swings", "3", "--out",
                        str(tmp_path / "runs")], capture_output=True, text=True,
                       cwd=ROOT, timeout=120,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert r.returncode == 0, r.stdout + r.stderr
    [run_dir] = list((tmp_path / "runs").iterdir())
    assert json.loads((run_dir / "run.json").read_text())["ended"] is not None

"""`legswing verify`: a logged run replayed through the reference, bit for bit."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from legswing.host.analysis.verify import verify_run
from legswing.host.cli.main import main
from legswing.host.run.folder import CSV_NAME
from legswing.host.run.read import read_run
from legswing.host.wire import codec as P
from legswing.sim.reference.params import Params
from tests.host_device import capture, record

LAMBDA_A = P.param_id("lambda_a")
Z0 = P.param_id("z0")
NEW_Z0 = 1.02 * Params().z0  # a 2 % higher target: every later decision depends on it

# A session on the firmware's own command handling (the native device starts
# the trial itself at frame 20): set while running (rejected: busy), stop, set
# a new target z0 (accepted) and a learning rate out of range (rejected),
# start, a long run that acts and adapts towards the new target, e-stop, start while faulted
# (rejected), clear, start again.
RESTART = 460  # frame of the last, accepted Start
SESSION: dict[int, list[P.Message]] = {
    30: [P.SetParam(id=LAMBDA_A, value=0.5)],
    50: [P.Stop()],
    55: [P.SetParam(id=Z0, value=NEW_Z0), P.SetParam(id=LAMBDA_A, value=7.0)],
    60: [P.Start()],
    450: [P.Estop()],
    455: [P.Start()],
    RESTART: [P.ClearFaults(), P.Start()],
}
FRAMES = 560


def test_a_whole_session_verifies_bit_for_bit(tmp_path: Path) -> None:
    stream, frames = capture(FRAMES, commands=SESSION)
    run = record(stream, tmp_path)
    res = verify_run(run)
    assert res.mismatch is None, res.mismatch.describe() if res.mismatch else ""
    assert res.verified_ticks == 5 * len(frames) and res.skipped_ticks == 0
    assert res.ops == 10  # autostart + the nine commands above, each logged before its tick
    assert res.decisions > 5 and res.compared_values > 10 * res.decisions
    assert res.ok
    # the new target was in force while the law acted and adapted, so a
    # firmware that applied another value than it logged would not verify
    rd = read_run(run)
    adapted = np.flatnonzero(rd.array("adapted") > 0)
    assert np.count_nonzero((adapted > 5 * 60) & (adapted < 5 * 450)) >= 2


def _tamper(run: Path, column: str, pick: int = 0) -> int:
    """Flip the lowest mantissa bit of the pick-th filled cell of ``column``."""
    path = run / CSV_NAME
    lines = path.read_text().splitlines()
    col = lines[0].split(",").index(column)
    seen = -1
    for i, line in enumerate(lines[1:], start=1):
        cells = line.split(",")
        if cells[col] and float(cells[col]) != 0.0:
            seen += 1
            if seen == pick:
                (bits,) = struct.unpack("<Q", struct.pack("<d", float(cells[col])))
                cells[col] = repr(struct.unpack("<d", struct.pack("<Q", bits ^ 1))[0])
                lines[i] = ",".join(cells)
                path.write_text("\n".join(lines) + "\n")
                return i - 1
    raise AssertionError(f"no {column} cell to tamper with")


def test_one_flipped_bit_is_the_first_difference(tmp_path: Path, capsys) -> None:
    stream, _ = capture(200, commands=SESSION)
    for column, pick in (("z", 2), ("b1", 30), ("u_applied", 1), ("theta_f", 5)):
        run = record(stream, tmp_path / column)
        row = _tamper(run, column, pick)
        res = verify_run(run)
        assert res.mismatch is not None
        assert (res.mismatch.row, res.mismatch.field) == (row, column)
        assert res.mismatch.logged != res.mismatch.reference
    # through the command line: exit 1 and the tick named
    assert main(["verify", str(run)]) == 1
    assert "first difference at row" in capsys.readouterr().out


def test_lost_frames_skip_to_the_next_start(tmp_path: Path) -> None:
    _, frames = capture(FRAMES, commands=SESSION)
    # frames 100..102 never arrive: the state after them is unknown
    stream = b"".join(frames[:100] + frames[103:])
    run = record(stream, tmp_path)
    res = verify_run(run)
    assert res.mismatch is None
    assert any("gap after seq 99" in n for n in res.notes)
    # from frame 103 to the accepted start after the clear at frame RESTART (a
    # Start is applied once the ODrive confirms closed loop: a few ticks on)
    cols = read_run(run).columns
    starts = [i for i, (op, status) in enumerate(zip(cols["op"], cols["op_status"], strict=True))
              if op == P.Op.START and status == 0]
    restart_row = next(i for i in starts if i >= 5 * (RESTART - 3))
    assert 5 * (RESTART - 3) < restart_row < 5 * (RESTART - 3) + 20
    assert res.skipped_ticks == restart_row - 5 * (103 - 3)
    assert res.verified_ticks == 5 * (len(frames) - 3) - res.skipped_ticks


def test_a_run_without_boot_or_start_is_not_a_pass(tmp_path: Path, capsys) -> None:
    _, frames = capture(40)
    res = verify_run(record(b"".join(frames[5:]), tmp_path))
    assert res.verified_ticks == 0 and not res.ok
    assert main(["verify", str(res.run)]) == 1
    assert "no tick could be replayed" in capsys.readouterr().out


def test_a_start_the_firmware_refuses_before_the_core_is_not_a_mismatch(tmp_path: Path) -> None:
    """The native firmware refuses Start until upstream's ODrive reports closed loop
    (about 130 ticks after boot): an app-level refusal, noted, not a core difference."""
    from legswing.host.twin.odrive_upstream import powered_odrive
    from tests.host_device import NativeDevice
    from tests.odrive_upstream_fixture import require_upstream_odrive

    require_upstream_odrive()
    dev = NativeDevice(seed=3, start_at=5, odrive=powered_odrive())  # far too early: refused
    stream = b"".join(dev.frame()[1] for _ in range(200))
    res = verify_run(record(stream, tmp_path))
    assert res.mismatch is None, res.mismatch.describe() if res.mismatch else ""
    assert any("refused by the firmware" in n for n in res.notes)
    assert res.ok


def test_a_zero_logged_with_the_wrong_sign_is_a_difference(tmp_path: Path) -> None:
    """0.0 == -0.0 in Python, but not in bits: verify must tell them apart."""
    stream, _ = capture(200, commands=SESSION)
    run = record(stream, tmp_path)
    path = run / CSV_NAME
    lines = path.read_text().splitlines()
    col = lines[0].split(",").index("u_applied")
    for i, line in enumerate(lines[1:], start=1):
        cells = line.split(",")
        if cells[col] == "0.0":
            cells[col] = "-0.0"
            lines[i] = ",".join(cells)
            break
    else:
        raise AssertionError("no zero torque cell")
    path.write_text("\n".join(lines) + "\n")
    res = verify_run(run)
    assert res.mismatch is not None
    assert (res.mismatch.row, res.mismatch.field) == (i - 1, "u_applied")


def test_a_cut_ticks_csv_fails_though_its_rows_match(tmp_path) -> None:
    import shutil

    from tests.host_device import NativeDevice, capture, record

    stream, _ = capture(400, device=NativeDevice(seed=5))
    run = record(stream, tmp_path / "runs")
    assert main(["verify", str(run)]) == 0
    cut = tmp_path / "cut"
    shutil.copytree(run, cut)
    lines = (cut / "ticks.csv").read_bytes().splitlines(keepends=True)
    (cut / "ticks.csv").write_bytes(b"".join(lines[: len(lines) // 2]))
    res = verify_run(cut)
    assert res.mismatch is None and res.verified_ticks > 0  # what is there still matches
    assert res.missing_rows == len(lines) - len(lines) // 2 and not res.ok
    assert main(["verify", str(cut)]) == 1


def test_a_run_cut_by_a_crash_verifies_what_is_on_disk(tmp_path, capsys) -> None:
    """What ``kill -9`` of the logger leaves: run.json without an end, whose last
    count includes rows not yet flushed, and a half-written last row."""
    import json
    import shutil

    from tests.host_device import NativeDevice, capture, record

    stream, _ = capture(400, device=NativeDevice(seed=5))
    run = record(stream, tmp_path / "runs")
    crashed = tmp_path / "crashed"
    shutil.copytree(run, crashed)
    sidecar = json.loads((crashed / "run.json").read_text())
    sidecar["ended"] = None
    sidecar["counters"]["rows"] += 35  # buffered by the logger when it died
    (crashed / "run.json").write_text(json.dumps(sidecar))
    data = (crashed / "ticks.csv").read_bytes()
    (crashed / "ticks.csv").write_bytes(data[: len(data) - 2000])  # cut inside a row
    res = verify_run(crashed)
    assert res.cut and res.missing_rows > 35 and res.mismatch is None and res.ok
    assert main(["verify", str(crashed)]) == 0
    out = capsys.readouterr().out
    assert "the run was cut" in out and "PASS (cut run)" in out
    # a run its logger closed, with rows missing: still a failure (copied incompletely)
    closed = tmp_path / "closed"
    shutil.copytree(run, closed)
    (closed / "ticks.csv").write_bytes(data[: len(data) - 2000])
    assert not verify_run(closed).ok and main(["verify", str(closed)]) == 1

"""The host survives whatever the device sends: intact frames with insane fields.

A valid-CRC ParamAll holding NaN for an integer parameter, or a logged
set_param holding inf, crashed the recorder (and so `legswing log` and
`legswing decode`) with a traceback; the frames after it were lost and
`ended` stayed null. Now each is counted and skipped.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

from legswing.host.record.decode import decode_raw
from legswing.host.run.read import read_run
from legswing.host.wire import codec as P
from tests.host_device import capture

VARIANT = P.param_id("variant")


def _param_all(values_patch: dict[int, float], seq: int = 7) -> bytes:
    values = [0.0] * len(P.PARAMS)
    for name in ("m_hat", "l_hat", "t_s"):
        values[P.param_id(name)] = 1.0
    for pid, v in values_patch.items():
        values[pid] = v
    return P.encode_frame(P.ParamAll(req_seq=1, values=values), seq=seq)


def _telemetry_with_cmd(template: bytes, value: float, pid: int) -> bytes:
    tel = P.decode_frame(template[:-1])
    assert isinstance(tel, P.Telemetry)
    tel.cmds = [P.AppliedCommand(tick=0, op=int(P.Op.SET_PARAM), param_id=pid, value=value,
                                 status=0)]
    return P.encode_frame(tel, seq=tel.seq, t_us=tel.t_us)


def _hostile_capture() -> tuple[bytes, int]:
    stream, frames = capture(40)
    head = stream[: stream.index(frames[10])]
    bad = (_param_all({VARIANT: math.nan})
           + _telemetry_with_cmd(frames[10], math.inf, VARIANT)
           + _telemetry_with_cmd(frames[10], math.inf, P.param_id("lambda_a"))
           + _param_all({P.param_id("eps"): math.inf}))
    tail = stream[len(head):]
    return head + bad + tail, 4


def test_decode_counts_and_skips_bad_fields_and_keeps_every_frame_after(tmp_path: Path) -> None:
    data, n_bad = _hostile_capture()
    raw = tmp_path / "raw.bin"
    raw.write_bytes(data)
    s = decode_raw(raw, tmp_path / "out")
    assert s.invalid == n_bad
    run = read_run(s.run)
    assert run.rows == 5 * 40  # every good frame, before and after the bad ones
    assert run.sidecar["ended"]["reason"] == "end of capture"
    assert run.sidecar["counters"]["invalid_messages"] == n_bad
    assert run.sidecar["params"]["variant"] == 0  # the NaN was never taken


def test_legswing_decode_gives_a_summary_not_a_traceback(tmp_path: Path) -> None:
    data, n_bad = _hostile_capture()
    raw = tmp_path / "raw.bin"
    raw.write_bytes(data)
    r = subprocess.run([sys.executable, "-m", "legswing", "decode", str(raw), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert f"frames with bad fields (skipped): {n_bad}" in r.stdout

"""Hypothesis fuzz of the firmware's command parser, through the native binding.

Random bytes and mutated command frames go to a freshly booted firmware over
its host link. The firmware must not crash, must accept exactly the frames the
Python decoder accepts (the two halves frame alike), and must change nothing
(parameters, mode, errors, estimates, torque) unless a command executed.
The C++ fuzz loop in firmware/test/test_fuzz runs far more inputs under
sanitizers (tests/test_firmware_native.py); this one checks agreement.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legswing import _native
from legswing.host.wire import codec as p

EXAMPLES = 600
TRIED = {"inputs": 0, "intact_frames": 0, "executed": 0}

_commands = st.one_of(
    st.builds(p.SetParam, id=st.integers(0, 60),
              value=st.one_of(st.floats(width=64), st.sampled_from([0.0, 1.0, 2.0, 0.5, 3.0]))),
    st.builds(p.GetParam, id=st.integers(0, 65535)),
    st.sampled_from([p.Identify(), p.GetAllParams(), p.Start(), p.Stop(), p.Estop(),
                     p.ClearFaults(), p.GetConfig(), p.Ack(), p.Telemetry()]),
)


@st.composite
def _inputs(draw: st.DrawFn) -> bytes:
    if draw(st.booleans()):
        return draw(st.binary(max_size=300))
    frames = [p.encode_frame(m, seq=draw(st.integers(0, 2**32 - 1)))
              for m in draw(st.lists(_commands, min_size=1, max_size=3))]
    data = bytearray(b"".join(frames))
    for _ in range(draw(st.integers(0, 4))):
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        kind = draw(st.integers(0, 3))
        if kind == 0:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif kind == 1:
            data[i] = 0
        elif kind == 2:
            del data[i]
        else:
            data.insert(i, draw(st.integers(0, 255)))
    return bytes(data)


def _raw_size(m: p.Message) -> int:
    return len(p.cobs_decode(p.encode_frame(m, seq=m.seq, t_us=m.t_us)[:-1]))


def _snapshot(fw: _native.Firmware) -> tuple:
    out = fw.output()
    return (fw.params(), fw.mode, fw.errors, out["a"], out["b"], out["c"])


@given(_inputs())
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_parser_survives_and_rejected_input_changes_nothing(data):
    fw = _native.Firmware({"motor_min": -20.0, "motor_max": 20.0}, odrive=None)  # the parser only
    t = 1000
    for i in range(150):  # boot: a few IMU samples through the filter
        fw.tick(t, imu=(0.0, 0.0) if i % 10 == 0 else None)
        t += 1000
    before = _snapshot(fw)
    torques = []
    rx = data + b"\x00"
    for i in range(12):  # at most one command per tick
        _, torque, _ = fw.tick(t, imu=(0.0, 0.0) if i % 10 == 0 else None, rx=rx if i == 0 else b"")
        torques.append(torque)
        t += 1000
    c = fw.counters()
    # the frames the firmware took are the ones the host decoder finds intact,
    # minus those over the firmware's 64-byte command limit (schema max_command_frame)
    dec = p.FrameDecoder()
    intact = [m for m in dec.feed(b"\x00" + rx) if _raw_size(m) <= p.MAX_COMMAND_FRAME]
    assert c["rx_frames"] == len(intact)
    TRIED["inputs"] += 1
    TRIED["intact_frames"] += len(intact)
    if c["commands_applied"] == 0:
        assert _snapshot(fw) == before
        assert set(torques) == {0.0}
    else:
        TRIED["executed"] += 1


def test_fuzz_figures():
    # runs after the fuzz test in file order: report how much was tried
    print(f"\nhypothesis fuzz: {TRIED['inputs']} inputs, {TRIED['intact_frames']} intact "
          f"frames, {TRIED['executed']} inputs executed a command, crashes 0")
    assert TRIED["inputs"] == EXAMPLES or TRIED["inputs"] == 0  # 0 when run alone (-k)

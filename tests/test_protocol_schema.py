"""One schema, two halves: the generated files are current and C++ agrees with Python."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from legswing import _native
from legswing.host.wire import codec as p
from tests.conftest import load_tool

ROOT = Path(__file__).resolve().parent.parent


def test_generated_files_are_up_to_date():
    # tools/gen_protocol.py --check regenerates in memory and compares
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_protocol.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_param_ids_match_the_core_table():
    # the core's LEGSWING_PARAMS table, via the binding, is authoritative
    table = _native.param_table()
    assert [(row[0], row[1]) for row in table] == list(p.PARAMS)
    assert len(p.PARAM_NAMES) == _native.PARAM_COUNT


def _tools():
    return load_tool("gen_protocol"), load_tool("params_table")


def test_the_parameter_table_has_one_source():
    # params.toml is the table: the compiled C++ table and the Python
    # reference's are generated from it bit for bit, and no hand copy is left.
    import struct

    from legswing.sim.reference import params as ref

    _, tbl = _tools()
    rows = tbl.load()
    bits = struct.Struct("<d").pack
    native = _native.param_table()
    assert [r.name for r in rows] == [n[0] for n in native] == [i.name for i in ref.PARAM_TABLE]
    for row, (name, kind, default, unit, doc, lo, hi), info in zip(rows, native, ref.PARAM_TABLE):
        assert (kind, unit, doc) == (row.kind, row.unit, row.doc) == (info.kind, info.unit, info.doc)
        for a, b, c in ((default, row.default, info.default), (lo, row.min, info.min),
                        (hi, row.max, info.max)):
            assert bits(a) == bits(b) == bits(c), name
    hpp = (ROOT / "firmware/lib/legswing_core/src/legswing/params.hpp").read_text()
    assert "  X(" not in hpp and "enum Law" not in hpp  # the table and enums are generated
    assert "_p(" not in (ROOT / "sim/reference/params.py").read_text()
    assert not (ROOT / "tools" / "gen_param_doc.py").exists()
    # every enum parameter's codes, by name, in both languages
    for row in rows:
        if row.enum is None:
            continue
        cls = getattr(ref, row.enum)
        assert [(m.name, int(m)) for m in cls] == [(tbl.py_member(n), c) for n, c in row.values]
        assert ref.ENUM_LAST[row.name] == len(row.values) - 1


def test_the_enum_check_comes_from_the_table():
    # validate()'s bad_enum covers exactly the parameters with named codes
    from legswing.sim.reference.params import PARAM_IDS, Params, param_values

    _, tbl = _tools()
    named = {r.name: int(r.max) for r in tbl.load() if r.values}
    assert set(named) >= {"variant", "adaptive", "law", "meas_filter", "rls_proj", "rls_p0_shape"}
    for name, last in named.items():
        values = param_values(Params())
        values[PARAM_IDS[name]] = float(last + 1)
        assert _native.validate(values) == int(p.ParamStatus.BAD_ENUM), name
    values = param_values(Params())
    values[PARAM_IDS["event_samples"]] = 9.0  # a count, not a code: range
    assert _native.validate(values) == int(p.ParamStatus.RANGE)


def test_a_stale_parameter_table_fails_the_check(tmp_path):
    # an edit of params.toml that is not regenerated: --check's comparison sees
    # the C++ header, the Python table and the doc change
    gen, tbl = _tools()
    text = tbl.PARAMS_TOML.read_text().replace('default = 0.95', 'default = 0.97', 1)
    edited = tmp_path / "params.toml"
    edited.write_text(text)
    files = gen.generate(params_toml=edited)
    stale = {rel for rel, body in files.items() if (ROOT / rel).read_text() != body}
    assert stale == {tbl.OUT_HPP, tbl.OUT_PY, tbl.OUT_DOC}


def test_params_toml_refuses_an_inconsistent_row(tmp_path):
    gen, tbl = _tools()
    good = tbl.PARAMS_TOML.read_text()
    bad = {
        "id = 3\n": ("id = 4\n", "row 3"),
        'name = "t_s"\nid = 7\nkind = "D"\ndefault = 0.1': ('name = "t_s"\nid = 7\nkind = "D"\ndefault = 5.0',
                                                          "outside"),
        "when = { meas_filter = [\"kalman\"] }": ("when = { meas_filter = [\"kalmann\"] }", "not a value"),
        "values = { clip = 0, cov = 1 }": ("values = { clip = 0, cov = 2 }", "codes 0..max"),
    }
    for old, (new, message) in bad.items():
        assert old in good, old
        path = tmp_path / "params.toml"
        path.write_text(good.replace(old, new, 1))
        try:
            tbl.load(path)
        except tbl.ParamsError as exc:
            assert message in str(exc), (message, str(exc))
        else:
            raise AssertionError(f"accepted {new!r}")


def test_every_core_code_has_one_source():
    # Names and values of the core's codes come from the schema: the generated
    # C++ header static_asserts legswing::k<Prefix><Name> == value (names and
    # values checked at compile time), and the reference and the host use the
    # generated Python classes themselves, not copies.
    import tomllib

    from legswing.sim.reference import core, errors, params
    from legswing.sim.reference.autogen import codes

    schema = tomllib.loads((ROOT / "firmware" / "proto" / "schema.toml").read_text())
    core_enums = {n: e for n, e in schema["enums"].items() if e.get("core")}
    assert set(core_enums) == {"ParamStatus", "CommandStatus", "Mode", "ErrorBit", "Variant"}
    table = tomllib.loads((ROOT / "firmware" / "proto" / "params.toml").read_text())["param"]
    for name, enum in core_enums.items():
        cls = getattr(codes, name)
        # an enum with from_param takes its codes from that parameter (params.toml)
        values = enum["values"] if "from_param" not in enum else next(
            row["values"] for row in table if row["name"] == enum["from_param"])
        want = {("V" + k.upper() if k[:1].isdigit() else k.upper()): v for k, v in values.items()}
        assert {m.name: int(m.value) for m in cls} == want, name
        assert getattr(p, name) is cls, f"host re-defines {name}"
    assert errors.ErrorBit is codes.ErrorBit
    assert core.Mode is codes.Mode and core.CommandStatus is codes.CommandStatus
    assert params.ParamStatus is codes.ParamStatus and params.Variant is codes.Variant
    assert params.VARIANT_NAMES == {"1Mo-1Me-1Ad": 0, "2Mo-2Me-1Ad": 1, "2Mo-2Me-2Ad": 2}  # paper Sec. 3.5


@given(st.binary(max_size=600))
@settings(max_examples=200, deadline=None)
def test_crc_and_cobs_agree_with_cpp(data):
    assert _native.proto_crc16(data) == p.crc16(data)
    enc = p.cobs_encode(data)
    assert _native.proto_cobs_encode(data) == enc
    assert _native.proto_cobs_decode(enc) == data


@given(st.binary(max_size=80))
@settings(max_examples=300, deadline=None)
def test_cobs_decoders_agree_on_garbage(data):
    data = data.replace(b"\x00", b"\x01")
    try:
        want: bytes | None = p.cobs_decode(data)
    except p.CobsError:
        want = None
    assert _native.proto_cobs_decode(data) == want


_f64 = st.floats(allow_nan=True, allow_infinity=True, width=64)
_u8 = st.integers(0, 255)
_u32 = st.integers(0, 2**32 - 1)


def _ticks() -> st.SearchStrategy[list[p.TickRecord]]:
    rec = st.builds(p.TickRecord, t_us=_u32, theta=_f64, omega=_f64, fresh=_u8, hw_faults=_u32)
    return st.lists(rec, min_size=p.TICKS_PER_FRAME, max_size=p.TICKS_PER_FRAME)


_decision = st.builds(
    p.Decision, tick=_u8, event=st.integers(-128, 127), event_lag=_f64, z=_f64, acted=_u8,
    adapted=_u8, pred_error=_f64, u_cmd=_f64, u_applied=_f64,
    a=st.lists(_f64, min_size=3, max_size=3), b=st.lists(_f64, min_size=3, max_size=3),
    c=st.lists(_f64, min_size=3, max_size=3))
_cmd = st.builds(p.AppliedCommand, tick=_u8, op=_u8, param_id=st.integers(0, 65535),
                 value=_f64, status=_u8)
_telemetry = st.builds(
    p.Telemetry, ticks=_ticks(), cmds=st.lists(_cmd, max_size=5),
    decisions=st.lists(_decision, max_size=5), theta_f=_f64, errors=_u32, overruns=_u32,
    a=st.lists(_f64, min_size=3, max_size=3), u_applied=_f64, mode=_u8)
_messages = st.one_of(
    _telemetry,
    st.builds(p.Identity, req_seq=_u32, firmware_version=st.text("abc .0123", max_size=32),
              build_flags=st.text("-Oabcf=", max_size=160), protocol_version=_u8),
    st.builds(p.ParamValue, req_seq=_u32, id=st.integers(0, 65535), value=_f64, status=_u8),
    st.builds(p.ParamAll, req_seq=_u32, values=st.lists(_f64, max_size=64)),
    st.builds(p.Ack, req_seq=_u32, req_type=_u8, status=_u8),
    st.builds(p.Nack, req_seq=_u32, req_type=_u8, reason=_u8),
    st.builds(p.Config, req_seq=_u32, theta_sign=st.integers(-128, 127), gear_ratio=_f64),
    st.builds(p.SetParam, id=st.integers(0, 65535), value=_f64),
    st.builds(p.GetParam, id=st.integers(0, 65535)),
    st.sampled_from([p.Identify(), p.GetAllParams(), p.Start(), p.Stop(), p.Estop(),
                     p.ClearFaults(), p.GetConfig()]),
)


@given(_messages, _u32, _u32)
@settings(max_examples=400, deadline=None)
def test_cpp_decodes_and_reencodes_every_python_frame(msg, seq, t_us):
    # Python encodes; the generated C++ decoder reads it into its struct and
    # the C++ encoder writes it again: same bytes, so both read the schema alike.
    frame = p.encode_frame(msg, seq=seq, t_us=t_us)
    status, again = _native.proto_reencode(frame[:-1])
    assert status == 0
    assert again == frame


def test_cpp_rejects_what_python_rejects():
    raw = bytearray(p.cobs_decode(p.encode_frame(p.SetParam(id=1, value=2.0), seq=3)[:-1]))
    raw[12] ^= 0x01  # one payload bit, CRC left as it was
    with_bad_crc = p.cobs_encode(bytes(raw))
    assert _native.proto_reencode(with_bad_crc)[0] == 4  # kFrameCrcError (frame.hpp)
    dec = p.FrameDecoder()
    dec.feed(b"\x00" + with_bad_crc + b"\x00")
    assert dec.stats.crc_errors == 1
    raw = bytearray(p.cobs_decode(p.encode_frame(p.GetParam(id=1))[:-1]))
    raw[1] = 0x7E  # unknown type, CRC fixed up
    raw[-2:] = p.crc16(bytes(raw[:-2])).to_bytes(2, "little")
    assert _native.proto_reencode(p.cobs_encode(bytes(raw)))[0] == 7  # unknown (binding)


def test_annotated_frames_in_docs_are_current():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "annotate_frame.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

#!/usr/bin/env python3
"""Generate the wire protocol's C++ and Python halves from one schema.

Inputs:  firmware/proto/schema.toml (frames, codes) and firmware/proto/params.toml
         (the parameter table; a parameter's wire id is its row there).
Outputs: firmware/lib/legswing_proto/src/legswing/proto/autogen/messages.hpp/.cpp
         host/wire/autogen/messages.py
         sim/reference/autogen/codes.py (the core's codes: the reference and the
         host both take them from here, so every name has one source)
         and, through tools/params_table.py, the parameter table's C++ header,
         the Python reference's table and docs/parameters.md's table

    python tools/gen_protocol.py           # rewrite the generated files
    python tools/gen_protocol.py --check   # exit 1 if any is out of date

tests/test_protocol_schema.py runs --check, so generation is a checked step,
not an optional one.
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import params_table  # tools/: the parameter table's reader and generators
from params_table import camel, cpp_banner, py_banner, py_member

ROOT = Path(__file__).resolve().parent.parent
SCHEMA = ROOT / "firmware" / "proto" / "schema.toml"
SOURCE = "firmware/proto/schema.toml"  # as the generated files name it
PARAMS_TOML = params_table.PARAMS_TOML
OUT_HPP = "firmware/lib/legswing_proto/src/legswing/proto/autogen/messages.hpp"
OUT_CPP = "firmware/lib/legswing_proto/src/legswing/proto/autogen/messages.cpp"
OUT_PY = "host/wire/autogen/messages.py"
OUT_CODES = "sim/reference/autogen/codes.py"
CODES_MODULE = "legswing.sim.reference.autogen.codes"
LAYOUT_MODULE = "legswing.host.wire.layout"

HEADER_SIZE = 10  # version u8, type u8, seq u32, t_us u32
CRC_SIZE = 2

# scalar type -> (C++ type, struct code, size, Python type, Python default)
SCALARS = {
    "u8": ("uint8_t", "B", 1, "int", "0"),
    "i8": ("int8_t", "b", 1, "int", "0"),
    "u16": ("uint16_t", "H", 2, "int", "0"),
    "u32": ("uint32_t", "I", 4, "int", "0"),
    "f64": ("double", "d", 8, "float", "0.0"),
}


class SchemaError(Exception):
    """The schema is inconsistent."""


@dataclass(frozen=True)
class Field:
    name: str
    type: str
    count: int | None  # fixed array length
    max: int | None  # variable array (or str) capacity
    unit: str
    doc: str

    @property
    def scalar(self) -> bool:
        return self.type in SCALARS

    @property
    def is_str(self) -> bool:
        return self.type == "str"


@dataclass(frozen=True)
class Struct:
    name: str
    doc: str
    fields: tuple[Field, ...]
    msg_id: int | None = None
    stream: str | None = None


def read_params(path: Path) -> tuple[list[tuple[str, str]], list[params_table.Param]]:
    """(name, kind) of every parameter in id order, and the full rows."""
    rows = params_table.load(path)
    return [(p.name, p.kind) for p in rows], rows


def _codes_from_params(raw: dict, rows: list[params_table.Param]) -> None:
    """An enum with ``from_param`` takes its values from that parameter's codes."""
    for ename, e in raw["enums"].items():
        if "from_param" in e:
            p = params_table.by_name(rows, e["from_param"])
            if p.enum != ename or p.prefix != e.get("prefix"):
                raise SchemaError(f"enums.{ename}: params.toml names it {p.enum} / {p.prefix}")
            e["values"] = dict(p.values)


def load(schema_path: Path) -> tuple[dict, dict[str, Struct]]:
    raw = tomllib.loads(schema_path.read_text())
    proto = raw["protocol"]

    def size_ref(v: object, where: str) -> int | None:
        if v is None:
            return None
        if isinstance(v, str):
            if v not in proto:
                raise SchemaError(f"{where}: unknown constant {v!r}")
            v = proto[v]
        if not isinstance(v, int) or v < 1:
            raise SchemaError(f"{where}: bad array size {v!r}")
        return v

    structs: dict[str, Struct] = {}
    for kind, items in (("struct", raw.get("struct", [])), ("message", raw["message"])):
        for item in items:
            fields = []
            for f in item["fields"]:
                where = f"{item['name']}.{f['name']}"
                fld = Field(
                    name=f["name"],
                    type=f["type"],
                    count=size_ref(f.get("count"), where),
                    max=size_ref(f.get("max"), where),
                    unit=f.get("unit", ""),
                    doc=f.get("doc", ""),
                )
                if fld.count is not None and fld.max is not None:
                    raise SchemaError(f"{where}: count and max both given")
                if fld.is_str and fld.max is None:
                    raise SchemaError(f"{where}: str needs max")
                if fld.max is not None and fld.max > 255:
                    raise SchemaError(f"{where}: max above 255 (u8 count)")
                if not (fld.scalar or fld.is_str or fld.type in structs):
                    raise SchemaError(f"{where}: unknown type {fld.type!r}")
                fields.append(fld)
            s = Struct(
                name=item["name"],
                doc=item.get("doc", ""),
                fields=tuple(fields),
                msg_id=item.get("id") if kind == "message" else None,
                stream=item.get("stream") if kind == "message" else None,
            )
            if s.name in structs:
                raise SchemaError(f"duplicate name {s.name}")
            structs[s.name] = s
    ids = [s.msg_id for s in structs.values() if s.msg_id is not None]
    if len(ids) != len(set(ids)):
        raise SchemaError("duplicate message id")
    for s in structs.values():
        if s.stream is not None and s.stream not in raw["streams"]:
            raise SchemaError(f"{s.name}: unknown stream {s.stream!r}")
    return raw, structs


def max_size(structs: dict[str, Struct], name: str) -> int:
    total = 0
    for f in structs[name].fields:
        if f.is_str:
            total += 1 + (f.max or 0)
            continue
        one = SCALARS[f.type][2] if f.scalar else max_size(structs, f.type)
        if f.count is not None:
            total += one * f.count
        elif f.max is not None:
            total += 1 + one * f.max
        else:
            total += one
    return total


# ------------------------------------------------------------------ C++


def gen_hpp(raw: dict, structs: dict[str, Struct], params: list[tuple[str, str]]) -> str:
    proto = raw["protocol"]
    out: list[str] = []
    w = out.append
    out += cpp_banner(SOURCE, "Message structs, codes and payload encoders/decoders of the legswing wire",
                      "protocol. Framing (COBS, CRC-16/CCITT-FALSE, header) is in frame.hpp.")
    w("#pragma once")
    w("")
    w("#include <stddef.h>")
    w("#include <stdint.h>")
    w("")
    w('#include "legswing/core.hpp"')
    w('#include "legswing/errors.hpp"')
    w('#include "legswing/params.hpp"')
    w('#include "legswing/proto/wire.hpp"')
    w("")
    w("namespace legswing {")
    w("namespace proto {")
    w("")
    w(f"constexpr uint8_t kProtocolVersion = {proto['version']};")
    w(f"constexpr uint8_t kTicksPerFrame = {proto['ticks_per_frame']};")
    w(f"constexpr uint32_t kTickUs = {proto['tick_us']};")
    w(f"constexpr size_t kMaxFrame = {proto['max_frame']};  ///< unencoded, header..crc (bytes)")
    w(f"constexpr size_t kMaxCommandFrame = {proto['max_command_frame']};  ///< host -> device limit")
    w(f"constexpr size_t kHeaderSize = {HEADER_SIZE};")
    w(f"constexpr size_t kCrcSize = {CRC_SIZE};")
    w(f"constexpr uint16_t kWireParamCount = {len(params)};")
    w("static_assert(kWireParamCount == kParamCount,")
    w('              "params.toml changed: run python tools/gen_protocol.py");')
    w("")
    w("enum Stream : uint8_t {")
    for name, val in raw["streams"].items():
        w(f"  kStream{camel(name)} = {val},")
    w(f"  kStreamCount = {len(raw['streams'])},")
    w("};")
    w("")
    w("enum MsgType : uint8_t {")
    for s in structs.values():
        if s.msg_id is not None:
            w(f"  kMsg{s.name} = 0x{s.msg_id:02X},  ///< {s.doc}")
    w("};")
    w("")
    for ename, e in raw["enums"].items():
        if e.get("core"):
            w(f"// {ename}: {e['doc']} (core enum; values checked here)")
            for vname, val in e["values"].items():
                cname = f"legswing::{e['prefix']}{camel(vname)}"
                w(f'static_assert({cname} == {val}, "schema {ename}.{vname} != core");')
            w("")
        else:
            w(f"// {e['doc']}")
            w(f"enum {ename} : uint8_t {{")
            for vname, val in e["values"].items():
                w(f"  k{ename}{camel(vname)} = {val},")
            w("};")
            w("")
    w('static_assert(kMaxCommandFrame <= kMaxFrame, "a command frame is a frame");')
    w("")
    w("// A message's largest frame fits its link's limit (commands: host -> device).")
    w("template <typename T>")
    w("constexpr bool fits_frame() {")
    w("  return kHeaderSize + T::kMaxPayload + kCrcSize <=")
    w("         (T::kStream == kStreamCommand ? kMaxCommandFrame : kMaxFrame);")
    w("}")
    w("")
    for s in structs.values():
        w(f"// {s.doc}")
        w(f"struct {s.name} {{")
        if s.msg_id is not None:
            w(f"  static constexpr uint8_t kType = kMsg{s.name};")
            w(f"  static constexpr uint8_t kStream = kStream{camel(s.stream or '')};")
            w(f"  static constexpr size_t kMaxPayload = {max_size(structs, s.name)};")
        for f in s.fields:
            ctype = "char" if f.is_str else (SCALARS[f.type][0] if f.scalar else f.type)
            unit = f" ({f.unit})" if f.unit and f.unit != "-" else ""
            comment = f"  ///< {f.doc}{unit}" if f.doc else ""
            if f.count is not None:
                w(f"  {ctype} {f.name}[{f.count}];{comment}")
            elif f.max is not None:
                w(f"  uint8_t {f.name}_count;  ///< used elements of {f.name}")
                w(f"  {ctype} {f.name}[{f.max}];{comment}")
            else:
                w(f"  {ctype} {f.name};{comment}")
        if not s.fields:
            w("  uint8_t unused_;  ///< empty payload")
        w("};")
        if s.msg_id is not None:
            w(f'static_assert(fits_frame<{s.name}>(), "{s.name} too big");')
        w("")
    for s in structs.values():
        w(f"bool encode(Writer* w, const {s.name}& v);")
        w(f"bool decode(Reader* r, {s.name}* v);")
    w("")
    w("// Stream of a message type, or 0xFF for an unknown type.")
    w("uint8_t stream_of(uint8_t type);")
    w("")
    w("// Call f(static_cast<T*>(nullptr)) with T the message struct of `type`;")
    w("// false for an unknown type (lets tests and tools handle every message).")
    w("template <typename F>")
    w("bool with_message_type(uint8_t type, F&& f) {")
    out += _cpp_switch_on_type(structs, lambda s: [f"f(static_cast<{s.name}*>(nullptr));",
                                                   "return true;"], "return false;")
    w("}")
    w("")
    w("// Payload decode that must consume exactly n bytes.")
    w("template <typename T>")
    w("bool decode_payload(const uint8_t* p, size_t n, T* v) {")
    w("  Reader r = {p, n, 0, true};")
    w("  return decode(&r, v) && r.ok && r.pos == n;")
    w("}")
    w("")
    w("}  // namespace proto")
    w("}  // namespace legswing")
    return "\n".join(out) + "\n"


def _cpp_switch_on_type(structs: dict[str, Struct], case: Callable[[Struct], list[str]],
                        default: str) -> list[str]:
    """``switch (type)`` with a case per message (its lines from ``case``) and a default."""
    lines = ["  switch (type) {"]
    for s in structs.values():
        if s.msg_id is not None:
            lines += [f"    case kMsg{s.name}:", *(f"      {line}" for line in case(s))]
    return [*lines, "    default:", f"      {default}", "  }"]


def _cpp_field(f: Field) -> str:
    """One field's step of a wire_fields list (legswing/proto/fields.hpp)."""
    if f.is_str:
        return f"if (!p.text(v.{f.name}_count, v.{f.name})) return;"
    if f.max is not None:
        return f"if (!p.counted(v.{f.name}_count, v.{f.name})) return;"
    if f.count is not None:
        return f"p.array(v.{f.name});"
    return f"p.one(v.{f.name});"


def gen_cpp(raw: dict, structs: dict[str, Struct]) -> str:
    out: list[str] = []
    w = out.append
    out += cpp_banner(SOURCE)
    w('#include "legswing/proto/autogen/messages.hpp"')
    w('#include "legswing/proto/fields.hpp"')
    w("")
    w("namespace legswing {")
    w("namespace proto {")
    w("")
    w("// Each struct's fields in wire order: encode and decode walk the same list.")
    for s in structs.values():
        w("")
        w("template <typename Pass, typename S>")
        w(f"LEGSWING_PROTO_INLINE void wire_fields(Pass& p, S& v, const {s.name}*) {{")
        for f in s.fields:
            w(f"  {_cpp_field(f)}")
        if not s.fields:
            w("  p.none(v.unused_);")
        w("}")
        w(f"bool encode(Writer* w, const {s.name}& v) {{ return encode_fields(w, v); }}")
        w(f"bool decode(Reader* r, {s.name}* v) {{ return decode_fields(r, v); }}")
    w("")
    w("uint8_t stream_of(uint8_t type) {")
    out += _cpp_switch_on_type(structs, lambda s: [f"return kStream{camel(s.stream or '')};"],
                               "return 0xFF;")
    w("}")
    w("")
    w("}  // namespace proto")
    w("}  // namespace legswing")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ Python


def _py_type(f: Field) -> str:
    base = "str" if f.is_str else (SCALARS[f.type][3] if f.scalar else f.type)
    if f.is_str:
        return "str"
    return f"list[{base}]" if (f.count is not None or f.max is not None) else base


def _py_default(f: Field) -> str:
    if f.is_str:
        return '""'
    if f.count is not None:
        elem = SCALARS[f.type][4] if f.scalar else f"{f.type}()"
        return f"field(default_factory=lambda: [{elem} for _ in range({f.count})])"
    if f.max is not None:
        return "field(default_factory=list)"
    return SCALARS[f.type][4] if f.scalar else f"field(default_factory={f.type})"


def _segments(s: Struct) -> list[list[Field] | Field]:
    """Runs of scalar fields (one struct.Struct each) and the fields between."""
    segs: list[list[Field] | Field] = []
    for f in s.fields:
        if f.scalar and f.max is None:
            if segs and isinstance(segs[-1], list):
                segs[-1].append(f)
            else:
                segs.append([f])
        else:
            segs.append(f)
    return segs


def _fmt(run: list[Field]) -> str:
    return "<" + "".join(f"{f.count or ''}{SCALARS[f.type][1]}" for f in run)


def _py_segment(seg: list[Field] | Field) -> str:
    """One entry of a class's LAYOUT (host/wire/layout.py encodes and decodes it)."""
    if isinstance(seg, list):
        names = ", ".join(repr(f.name) for f in seg) + ("," if len(seg) == 1 else "")
        return f"Scalars({_fmt(seg)!r}, ({names}))"
    f = seg
    if f.is_str:
        return f"Text({f.name!r}, {f.max})"
    if f.scalar:
        return f"ScalarList({f.name!r}, {f.max}, {SCALARS[f.type][1]!r})"
    if f.count is not None:
        return f"Nested({f.name!r}, {f.type}, count={f.count})"
    if f.max is not None:
        return f"Nested({f.name!r}, {f.type}, maximum={f.max})"
    return f"Nested({f.name!r}, {f.type})"


def gen_py(raw: dict, structs: dict[str, Struct], params: list[tuple[str, str]]) -> str:
    proto = raw["protocol"]
    out: list[str] = []
    w = out.append
    out += py_banner(SOURCE, "Message dataclasses, codes and payload encoders/decoders of the legswing wire",
                     "protocol. Framing (COBS, CRC, header, streaming decoder) is in host/wire/codec.py,",
                     "which re-exports everything here.")
    w("import struct")
    w("from dataclasses import dataclass, field")
    w("from enum import IntEnum, IntFlag")
    w("from typing import ClassVar")
    w("")
    w(f"from {LAYOUT_MODULE} import (  # the one codec; the classes below are its tables")
    w("    DecodeError, Nested, Payload, ScalarList, Scalars, Segment, Text,")
    w(")")
    core = [n for n, e in raw["enums"].items() if e.get("core")]
    w(f"from {CODES_MODULE} import {', '.join(core)}  # the core's codes: one source")
    w("")
    w(f"PROTOCOL_VERSION = {proto['version']}")
    w(f"TICKS_PER_FRAME = {proto['ticks_per_frame']}")
    w(f"TICK_US = {proto['tick_us']}")
    w(f"MAX_FRAME = {proto['max_frame']}  # unencoded bytes, header..crc")
    w(f"MAX_COMMAND_FRAME = {proto['max_command_frame']}")
    w(f"HEADER_SIZE = {HEADER_SIZE}")
    w(f"CRC_SIZE = {CRC_SIZE}")
    w(f"CRC_NAME = {proto['crc']!r}")
    w("")
    w("# (name, kind) of each parameter; wire id = index (firmware/proto/params.toml)")
    w("PARAMS: tuple[tuple[str, str], ...] = (")
    for name, kind in params:
        w(f"    ({name!r}, {kind!r}),")
    w(")")
    w("PARAM_NAMES: tuple[str, ...] = tuple(name for name, _ in PARAMS)")
    w("PARAM_IDS: dict[str, int] = {name: i for i, name in enumerate(PARAM_NAMES)}")
    w("")
    w("")
    w("class UnknownTypeError(DecodeError):")
    w('    """No message has this type id."""')
    w("")
    w("")
    w("class Stream(IntEnum):")
    for name, val in raw["streams"].items():
        w(f"    {name.upper()} = {val}")
    w("")
    w("")
    w("class MsgType(IntEnum):")
    for s in structs.values():
        if s.msg_id is not None:
            w(f"    {re.sub(r'(?<!^)(?=[A-Z])', '_', s.name).upper()} = 0x{s.msg_id:02X}")
    w("")
    _py_enums(w, {n: e for n, e in raw["enums"].items() if not e.get("core")})
    for s in structs.values():
        w("")
        w("@dataclass(slots=True)")
        w(f"class {s.name}(Payload):")
        w(f'    """{s.doc}."""')
        w("")
        if s.msg_id is not None:
            w(f"    TYPE: ClassVar[int] = 0x{s.msg_id:02X}")
            w(f"    STREAM: ClassVar[int] = {raw['streams'][s.stream]}")
        if s.fields:
            w("    LAYOUT: ClassVar[tuple[Segment, ...]] = (")
            for seg in _segments(s):
                w(f"        {_py_segment(seg)},")
            w("    )")
        for f in s.fields:
            unit = f" ({f.unit})" if f.unit and f.unit != "-" else ""
            w(f"    {f.name}: {_py_type(f)} = {_py_default(f)}  # {f.doc}{unit}")
        if s.msg_id is not None:
            w("    seq: int = 0  # header: sequence number in its stream")
            w("    t_us: int = 0  # header: device clock (us)")
        w("")
    msgs = [s for s in structs.values() if s.msg_id is not None]
    w("")
    w("Message = " + " | ".join(s.name for s in msgs))
    w("")
    w("MESSAGE_CLASSES: dict[int, type[Message]] = {")
    for s in msgs:
        w(f"    0x{s.msg_id:02X}: {s.name},")
    w("}")
    w("")
    w("STREAM_OF_TYPE: dict[int, int] = {t: c.STREAM for t, c in MESSAGE_CLASSES.items()}")
    w("")
    w("")
    w("def encode_payload(msg: Message) -> bytes:")
    w('    """The payload bytes of a message (no header, no CRC, no COBS)."""')
    w("    out = bytearray()")
    w("    try:")
    w("        msg._encode(out)")
    w("    except struct.error as exc:")
    w("        raise ValueError(f'{type(msg).__name__}: {exc}') from None")
    w("    return bytes(out)")
    w("")
    w("")
    w("def decode_payload(msg_type: int, payload: bytes, seq: int = 0, t_us: int = 0) -> Message:")
    w('    """Decode a payload of type `msg_type`; raises DecodeError unless it fits exactly."""')
    w("    cls = MESSAGE_CLASSES.get(msg_type)")
    w("    if cls is None:")
    w("        raise UnknownTypeError(f'unknown message type 0x{msg_type:02X}')")
    w("    try:")
    w("        msg, end = cls._decode(payload, 0)")
    w("    except struct.error:")
    w("        raise DecodeError(f'{cls.__name__}: payload too short ({len(payload)} bytes)') from None")
    w("    if end != len(payload):")
    w("        raise DecodeError(f'{cls.__name__}: {len(payload) - end} trailing bytes')")
    w("    msg.seq = seq")
    w("    msg.t_us = t_us")
    w("    return msg")
    public = [
        "PROTOCOL_VERSION", "TICKS_PER_FRAME", "TICK_US", "MAX_FRAME", "MAX_COMMAND_FRAME",
        "HEADER_SIZE", "CRC_SIZE", "CRC_NAME", "PARAMS", "PARAM_NAMES", "PARAM_IDS",
        "DecodeError", "UnknownTypeError", "Stream", "MsgType", *raw["enums"], *structs,
        "Message", "MESSAGE_CLASSES", "STREAM_OF_TYPE", "encode_payload", "decode_payload",
    ]
    w("")
    w("__all__ = [")
    for name in public:
        w(f"    {name!r},")
    w("]")
    return "\n".join(out) + "\n"


def _py_enums(w: Callable[[str], None], enums: dict) -> None:
    for ename, e in enums.items():
        base = "IntFlag" if e.get("flags") else "IntEnum"
        w("")
        w(f"class {ename}({base}):")
        w(f'    """{e["doc"]}."""')
        w("")
        for vname, val in e["values"].items():
            w(f"    {py_member(vname)} = {val}")
        w("")


def gen_codes(raw: dict) -> str:
    """The core's codes (enums marked core = true) for the Python reference."""
    core = {n: e for n, e in raw["enums"].items() if e.get("core")}
    out: list[str] = []
    w = out.append
    out += py_banner(SOURCE, "The core's codes: the one source of these names for the Python reference",
                     "(legswing.sim.reference) and the host (legswing.host.wire re-exports them).",
                     "The generated C++ header static_asserts each value against the core's enums.")
    w("from enum import IntEnum, IntFlag")
    w("")
    _py_enums(w, core)
    w("")
    w("# Variant labels as users write them (paper Sec. 3.5) -> code")
    w("VARIANT_NAMES: dict[str, int] = {")
    for vname, val in raw["enums"]["Variant"]["values"].items():
        w(f"    {vname.replace('_', '-')!r}: {val},")
    w("}")
    w("VARIANT_LABELS: dict[int, str] = {code: name for name, code in VARIANT_NAMES.items()}")
    w("")
    w(f"__all__ = {[*core, 'VARIANT_NAMES', 'VARIANT_LABELS']!r}")
    return "\n".join(out) + "\n"


def generate(schema: Path = SCHEMA, params_toml: Path = PARAMS_TOML) -> dict[str, str]:
    raw, structs = load(schema)
    params, rows = read_params(params_toml)
    _codes_from_params(raw, rows)
    return {
        OUT_HPP: gen_hpp(raw, structs, params),
        OUT_CPP: gen_cpp(raw, structs),
        OUT_PY: gen_py(raw, structs, params),
        OUT_CODES: gen_codes(raw),
        **params_table.generate(params_toml),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="fail if a generated file is stale")
    args = ap.parse_args(argv)
    try:
        files = generate()
    except (SchemaError, params_table.ParamsError, OSError, tomllib.TOMLDecodeError,
            KeyError) as exc:
        print(f"gen_protocol: {exc}", file=sys.stderr)
        return 2
    stale = []
    for rel, text in files.items():
        path = ROOT / rel
        current = path.read_text() if path.exists() else None
        if current != text:
            stale.append(rel)
            if not args.check:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text)
    if args.check and stale:
        print("gen_protocol: out of date: " + ", ".join(stale), file=sys.stderr)
        print("run: python tools/gen_protocol.py", file=sys.stderr)
        return 1
    for rel in stale:
        print(f"wrote {rel}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

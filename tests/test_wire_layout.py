"""The generated messages are tables for one codec (host/wire/layout.py), not code of their own.

Their bytes are checked elsewhere against the C++ codec (test_protocol_schema.py)
and the annotated frames of docs/protocol.md; this checks that every struct and
message encodes through the one codec and that its table lists its fields.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from legswing.host.wire import layout
from legswing.host.wire.autogen import messages

CLASSES = [getattr(messages, name) for name in messages.__all__
           if isinstance(getattr(messages, name), type)
           and dataclasses.is_dataclass(getattr(messages, name))]
HEADER_FIELDS = ("seq", "t_us")  # a message's frame header, not its payload


def _layout_names(cls: type[layout.Payload]) -> list[str]:
    names: list[str] = []
    for segment in cls.LAYOUT:
        names.extend(segment.names if isinstance(segment, layout.Scalars) else [segment.name])
    return names


def test_every_message_and_struct_is_a_table() -> None:
    assert {c.__name__ for c in CLASSES} >= {"Telemetry", "TickRecord", "Identity", "Estop"}
    for cls in CLASSES:
        assert issubclass(cls, layout.Payload), cls
        assert "_encode" not in vars(cls) and "_decode" not in vars(cls), cls


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_the_table_lists_the_payload_fields_in_order(cls: type[layout.Payload]) -> None:
    fields = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    if hasattr(cls, "TYPE"):
        assert fields[-2:] == list(HEADER_FIELDS)
        fields = fields[:-2]
    assert _layout_names(cls) == fields


def test_a_scalar_run_refuses_a_format_that_does_not_match_its_names() -> None:
    with pytest.raises(ValueError, match="2 items for 1 names"):
        layout.Scalars("<Id", ("only",))


def test_the_codec_reports_what_does_not_fit() -> None:
    with pytest.raises(ValueError, match=r"^Decision\.a: need 3 values$"):
        messages.Decision(a=[1.0])._encode(bytearray())
    with pytest.raises(ValueError, match=r"^Telemetry\.cmds: over 5 items$"):
        messages.encode_payload(messages.Telemetry(cmds=[messages.AppliedCommand()] * 6))
    payload = bytearray(messages.encode_payload(messages.Telemetry()))
    payload[5 * 25] = 6  # the cmds count, after five 25-byte TickRecords
    with pytest.raises(messages.DecodeError, match=r"Telemetry\.cmds: count 6 over 5"):
        messages.decode_payload(messages.Telemetry.TYPE, bytes(payload))


def test_the_cpp_codec_is_one_walk_over_each_structs_field_list() -> None:
    # messages.cpp lists fields (wire_fields) and calls no put_/get_ of its own:
    # the byte layout is in legswing/proto/fields.hpp only
    root = Path(__file__).resolve().parent.parent
    cpp = (root / "firmware/lib/legswing_proto/src/legswing/proto/autogen/messages.cpp").read_text()
    assert re.findall(r"\b(?:put|get)_\w+\(", cpp) == []  # a call, not a field such as input_mode
    lists = cpp.count("void wire_fields(")
    assert lists == len(CLASSES) == cpp.count("return encode_fields(w, v);")

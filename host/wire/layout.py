"""One payload encoder and decoder for every message, driven by each message's field table.

The generated :mod:`legswing.host.wire.autogen.messages` declares each struct and
message once: a dataclass deriving from :class:`Payload` whose ``LAYOUT`` lists
its fields in wire order as segments. A segment is a run of scalars (one
``struct.Struct``), a string, a counted list or a nested struct; it encodes its
part of a message and decodes it back. So the per-message code is a table, and
the byte layout (docs/protocol.md) is written here once.

Decoding appends each field's value in declaration order; the dataclass is then
built positionally, which is why ``LAYOUT`` follows the fields' order.
"""

from __future__ import annotations

import operator
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, Self

_U8 = struct.Struct("<B")
_ITEM = re.compile(r"(\d*)([a-zA-Z?])")


class DecodeError(ValueError):
    """A payload does not match its message layout."""


class Segment(Protocol):
    """A stretch of a payload: some fields of a message, in wire order."""

    def encode(self, owner: str, msg: Any, out: bytearray) -> None:
        """Append this stretch of `msg` to `out`; ValueError if a field does not fit."""

    def decode(self, owner: str, buf: bytes, pos: int, values: list[Any]) -> int:
        """Append the fields' values read at `pos` to `values`; the position after them."""


@dataclass(frozen=True)
class Scalars:
    """Scalar fields and fixed scalar arrays in a row: one struct format (``"<I2d"``)."""

    fmt: str  # one item per field; a count before the code makes it a fixed array
    names: tuple[str, ...]
    _struct: struct.Struct = field(init=False, repr=False)
    _counts: tuple[int, ...] = field(init=False, repr=False)  # 0: a scalar
    _get: Callable[[Any], Any] = field(init=False, repr=False)
    _arrays: tuple[tuple[int, str, int], ...] = field(init=False, repr=False)  # (index, name, count)
    _flat: bool = field(init=False, repr=False)  # no arrays: values go through as they are

    def __post_init__(self) -> None:
        items = _ITEM.findall(self.fmt[1:])
        if len(items) != len(self.names):
            raise ValueError(f"{self.fmt!r}: {len(items)} items for {len(self.names)} names")
        counts = tuple(int(n or 0) for n, _ in items)
        getter = operator.attrgetter(*self.names)
        # attrgetter of one name gives the value, of several a tuple: always a tuple here
        get = getter if len(self.names) > 1 else (lambda msg: (getter(msg),))
        object.__setattr__(self, "_struct", struct.Struct(self.fmt))
        object.__setattr__(self, "_counts", counts)
        object.__setattr__(self, "_get", get)
        arrays = [(i, name, n) for i, (name, n) in enumerate(zip(self.names, counts)) if n]
        object.__setattr__(self, "_arrays", tuple(reversed(arrays)))
        object.__setattr__(self, "_flat", not arrays)

    def encode(self, owner: str, msg: Any, out: bytearray) -> None:
        values = self._get(msg)
        if self._flat:
            out += self._struct.pack(*values)
            return
        args = list(values)
        for i, name, count in self._arrays:  # last first: the indices before stay put
            if len(args[i]) != count:
                raise ValueError(f"{owner}.{name}: need {count} values")
            args[i:i + 1] = args[i]
        out += self._struct.pack(*args)

    def decode(self, owner: str, buf: bytes, pos: int, values: list[Any]) -> int:
        row = self._struct.unpack_from(buf, pos)
        if self._flat:
            values.extend(row)
            return pos + self._struct.size
        k = 0
        for count in self._counts:
            if count:
                values.append(list(row[k:k + count]))
                k += count
            else:
                values.append(row[k])
                k += 1
        return pos + self._struct.size


def _count(owner: str, name: str, maximum: int, buf: bytes, pos: int) -> int:
    """The u8 element count in front of a variable field."""
    (n,) = _U8.unpack_from(buf, pos)
    if n > maximum:
        raise DecodeError(f"{owner}.{name}: count {n} over {maximum}")
    return int(n)


@dataclass(frozen=True)
class Text:
    """An ASCII string: u8 length, then the bytes (at most `maximum`)."""

    name: str
    maximum: int

    def encode(self, owner: str, msg: Any, out: bytearray) -> None:
        data = getattr(msg, self.name).encode("ascii")
        if len(data) > self.maximum:
            raise ValueError(f"{owner}.{self.name}: over {self.maximum} bytes")
        out += _U8.pack(len(data))
        out += data

    def decode(self, owner: str, buf: bytes, pos: int, values: list[Any]) -> int:
        n = _count(owner, self.name, self.maximum, buf, pos)
        pos += 1
        if pos + n > len(buf):
            raise DecodeError(f"{owner}.{self.name}: truncated")
        values.append(bytes(buf[pos:pos + n]).decode("ascii", "replace"))
        return pos + n


@dataclass(frozen=True)
class ScalarList:
    """Up to `maximum` scalars of one struct code, after a u8 count."""

    name: str
    maximum: int
    code: str

    def encode(self, owner: str, msg: Any, out: bytearray) -> None:
        items = getattr(msg, self.name)
        if len(items) > self.maximum:
            raise ValueError(f"{owner}.{self.name}: over {self.maximum} items")
        out += _U8.pack(len(items))
        out += struct.pack(f"<{len(items)}{self.code}", *items)

    def decode(self, owner: str, buf: bytes, pos: int, values: list[Any]) -> int:
        n = _count(owner, self.name, self.maximum, buf, pos)
        pos += 1
        values.append(list(struct.unpack_from(f"<{n}{self.code}", buf, pos)))
        return pos + struct.calcsize(f"<{self.code}") * n


@dataclass(frozen=True)
class Nested:
    """One struct, or a list of them: fixed (`count`) or counted (u8, at most `maximum`)."""

    name: str
    kind: type[Payload]
    count: int | None = None
    maximum: int | None = None

    def encode(self, owner: str, msg: Any, out: bytearray) -> None:
        value = getattr(msg, self.name)
        if self.count is None and self.maximum is None:
            value._encode(out)
            return
        if self.count is not None and len(value) != self.count:
            raise ValueError(f"{owner}.{self.name}: need {self.count} items")
        if self.maximum is not None:
            if len(value) > self.maximum:
                raise ValueError(f"{owner}.{self.name}: over {self.maximum} items")
            out += _U8.pack(len(value))
        for item in value:
            item._encode(out)

    def decode(self, owner: str, buf: bytes, pos: int, values: list[Any]) -> int:
        if self.count is None and self.maximum is None:
            one, pos = self.kind._decode(buf, pos)
            values.append(one)
            return pos
        if self.maximum is not None:
            n = _count(owner, self.name, self.maximum, buf, pos)
            pos += 1
        else:
            n = self.count or 0
        items: list[Payload] = []
        for _ in range(n):
            item, pos = self.kind._decode(buf, pos)
            items.append(item)
        values.append(items)
        return pos


class Payload:
    """A struct or message whose bytes follow its ``LAYOUT`` (empty: no payload)."""

    __slots__ = ()
    LAYOUT: ClassVar[tuple[Segment, ...]] = ()
    # LAYOUT when it is one run of plain scalars (TickRecord...): packed and built directly
    _FLAT: ClassVar[Scalars | None] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        only = cls.LAYOUT[0] if len(cls.LAYOUT) == 1 else None
        cls._FLAT = only if isinstance(only, Scalars) and only._flat else None

    def _encode(self, out: bytearray) -> None:
        flat = self._FLAT
        if flat is not None:
            out += flat._struct.pack(*flat._get(self))
            return
        owner = type(self).__name__
        for segment in self.LAYOUT:
            segment.encode(owner, self, out)

    @classmethod
    def _decode(cls, buf: bytes, pos: int) -> tuple[Self, int]:
        make: Callable[..., Self] = cls  # the dataclass's fields, in LAYOUT order
        flat = cls._FLAT
        if flat is not None:
            return make(*flat._struct.unpack_from(buf, pos)), pos + flat._struct.size
        values: list[Any] = []
        for segment in cls.LAYOUT:
            pos = segment.decode(cls.__name__, buf, pos, values)
        return make(*values), pos

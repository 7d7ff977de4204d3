"""Every ODrive property, function and enum value docs/rig.md names exists in upstream fw-v0.5.6.

The reference is upstream's own property tree, ``Firmware/odrive-interface.yaml``
in the vendored tarball (``odrive-fw-v0.5.6.tar.gz``, the file upstream's
generator makes odrivetool's names from): an ``odrv0.a.b.c`` in rig.md's
odrivetool lines must resolve through its interfaces (ODrive3 and the
interfaces it implements, relative type names resolved as the generator
does, innermost scope first), and an enum or flag constant
(``CONTROL_MODE_TORQUE_CONTROL``, ``AXIS_ERROR_WATCHDOG_TIMER_EXPIRED``) must
be one of its value types, with the number rig.md gives beside it.
"""

from __future__ import annotations

import functools
import os
import re
import tarfile
from pathlib import Path
from typing import Any

import pytest
import yaml  # pyyaml: in '.[test]' (upstream's generator needs it); never skipped

from legswing.host.target import odrive_build

ROOT = Path(__file__).resolve().parents[1]
RIG_MD = ROOT / "docs" / "rig.md"
INTERFACE_YAML = "Firmware/odrive-interface.yaml"


def _interface_yaml() -> dict[str, Any]:
    try:
        archive = odrive_build.tarball()
    except odrive_build.OdriveBuildError as exc:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(str(exc))
    return _read_yaml(archive)


@functools.cache
def _read_yaml(archive: Path) -> dict[str, Any]:
    with tarfile.open(archive) as tar:
        for member in tar:  # stop at the file: the archive is 5 MB of gzip
            if member.name.endswith(INTERFACE_YAML):
                handle = tar.extractfile(member)
                assert handle is not None
                loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
                return yaml.load(handle.read(), Loader=loader)  # noqa: S506 (a safe loader)
    raise AssertionError(f"{archive} holds no {INTERFACE_YAML}")


class Tree:
    """Upstream's interfaces and value types, looked up as its generator resolves names."""

    def __init__(self, doc: dict[str, Any]) -> None:
        self.interfaces: dict[str, dict[str, Any]] = doc["interfaces"]
        self.valuetypes: dict[str, dict[str, Any]] = doc["valuetypes"]

    def _resolve(self, name: str, scope: str) -> str | None:
        parts = scope.split(".")
        for n in range(len(parts), -1, -1):
            full = ".".join([*parts[:n], name])
            if full in self.interfaces or full in self.valuetypes:
                return full
        return None

    def _members(self, node: dict[str, Any], scope: str) -> dict[str, tuple[Any, str]]:
        """name -> (definition, scope) for attributes and functions, with implemented ones."""
        out: dict[str, tuple[Any, str]] = {}
        implements = node.get("implements")
        for base in [implements] if isinstance(implements, str) else implements or []:
            full = self._resolve(base, scope)
            if full in self.interfaces:
                out.update(self._members(self.interfaces[full], full))
        for name, value in (node.get("attributes") or {}).items():
            out[name] = (value, f"{scope}.{_camel(name)}")
        for name, value in (node.get("functions") or {}).items():
            out[name] = ({"function": value}, scope)
        return out

    def lookup(self, path: str) -> Any:
        """The definition at odrv0.<path>; KeyError naming the first missing part."""
        node: Any = self.interfaces["ODrive3"]
        scope = "ODrive3"
        done: list[str] = []
        for part in path.split("."):
            members = self._members(node, scope) if isinstance(node, dict) else {}
            if part not in members:
                raise KeyError(f"odrv0.{'.'.join([*done, part])}")
            node, scope = members[part]
            done.append(part)
            type_name = _type_name(node)
            if type_name is not None:
                full = self._resolve(type_name, scope.rsplit(".", 1)[0])
                if full in self.interfaces:
                    node, scope = self.interfaces[full], full
        return node

    def constants(self) -> dict[str, int]:
        """odrivetool's enum and flag names (AXIS_STATE_IDLE, AXIS_ERROR_...) -> value."""
        out: dict[str, int] = {}
        for full, vt in self.valuetypes.items():
            parts = full.split(".")
            # a bare "Mode" takes its owner's name: Encoder.Mode -> ENCODER_MODE_
            name = parts[-2] + parts[-1] if parts[-1] == "Mode" else parts[-1]
            out.update(_numbered(_prefix(name), vt.get("values"), flags=False))
        for full, iface in self.interfaces.items():
            err = (iface.get("attributes") or {}).get("error")
            if isinstance(err, dict) and "flags" in err:
                owner = "ODrive" if full in ("ODrive", "ODrive3") else full.split(".")[-1]
                out.update(_numbered(_prefix(owner) + "_ERROR", err["flags"], flags=True))
        return out


def _camel(name: str) -> str:
    return "".join(w.capitalize() for w in name.split("_"))


def _type_name(node: Any) -> str | None:
    text = node.get("type") if isinstance(node, dict) else node
    if not isinstance(text, str):
        return None
    return text.replace("readonly", "").strip() or None


def _prefix(camel: str) -> str:
    special = {"ODrive": "ODRIVE"}
    if camel in special:
        return special[camel]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", camel).upper()


def _numbered(prefix: str, values: dict[str, Any] | None, *, flags: bool) -> dict[str, int]:
    out: dict[str, int] = {}
    nxt = 0
    for name, spec in (values or {}).items():
        explicit = (spec or {}).get("bit" if flags else "value")
        nxt = int(explicit) if explicit is not None else nxt
        out[f"{prefix}_{_prefix(name) if not name.isupper() else name}"] = (1 << nxt) if flags else nxt
        nxt += 1
    return out


# odrv0.<path> as rig.md writes it (a call's parentheses left off).
PROPERTY = re.compile(r"odrv0\.([A-Za-z_][\w.]*[A-Za-z_0-9])")
# An upstream constant and, where rig.md gives it, its number: "= NAME  # 1" or "NAME (0x800)".
CONSTANT = re.compile(r"\b((?:AXIS|CONTROL_MODE|INPUT_MODE|MOTOR_TYPE|ENCODER_MODE|ODRIVE|MOTOR|ERROR|"
                      r"ENCODER|CONTROLLER|STREAM_PROTOCOL_TYPE)_[A-Z_]+)\b(?:\s*(?:#|\()\s*(0x[0-9a-fA-F]+|\d+))?")


def _rig_names() -> tuple[set[str], dict[str, int | None]]:
    text = RIG_MD.read_text()
    props = {m.group(1) for m in PROPERTY.finditer(text)}
    consts: dict[str, int | None] = {}
    for m in CONSTANT.finditer(text):
        if m.group(2) is not None:
            consts[m.group(1)] = int(m.group(2), 0)
        else:
            consts.setdefault(m.group(1), None)
    return props, consts


def test_every_odrive_property_rig_md_names_exists_in_upstream_0_5_6() -> None:
    tree = Tree(_interface_yaml())
    props, _ = _rig_names()
    assert len(props) >= 20, sorted(props)  # the set-up is there to be checked
    missing = []
    for path in sorted(props):
        try:
            tree.lookup(path)
        except KeyError as exc:
            missing.append(str(exc))
    assert not missing, f"docs/rig.md names properties upstream 0.5.6 lacks: {missing}"


def test_every_odrive_constant_rig_md_names_has_upstreams_value() -> None:
    known = Tree(_interface_yaml()).constants()
    _, consts = _rig_names()
    wrong = {name: (given, known.get(name)) for name, given in consts.items()
             if name not in known or (given is not None and given != known[name])}
    assert not wrong, f"docs/rig.md constant: (its number, upstream 0.5.6's): {wrong}"
    assert len(consts) >= 8, consts


def test_the_lookup_refuses_what_upstream_lacks() -> None:
    # the check checks: a 0.5.1 name and an invented one are refused, real ones found
    tree = Tree(_interface_yaml())
    assert tree.lookup("axis0.motor.config.current_lim")["type"] == "float32"
    assert tree.lookup("axis0.controller.config.enable_torque_mode_vel_limit") is not None
    for bad in ("axis0.motor.config.current_limit", "axis0.config.watchdog"):
        with pytest.raises(KeyError):
            tree.lookup(bad)
    known = tree.constants()
    assert known["AXIS_STATE_CLOSED_LOOP_CONTROL"] == 8
    assert known["AXIS_ERROR_WATCHDOG_TIMER_EXPIRED"] == 0x800
    assert known["CONTROL_MODE_TORQUE_CONTROL"] == 1 and known["INPUT_MODE_PASSTHROUGH"] == 1
    assert "AXIS_ERROR_DC_BUS_UNDER_VOLTAGE" not in known  # 0.5.1's; 0.5.6 moved it to odrv0.error

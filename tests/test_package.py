"""The package's shape: one import package, rooms that import downward only."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import legswing
from legswing.host.target import build
from legswing.host.target.source import has_source, missing_source_message

ROOT = Path(__file__).resolve().parents[1]

# host/'s rooms, top floor first: a room may import the rooms below it only.
FLOORS: tuple[tuple[str, ...], ...] = (
    ("cli",),
    ("plant",),
    ("twin", "ident"),
    ("analysis", "record"),
    ("device", "run"),
    ("target", "wire"),
    ("errors", "params_file"),
)
FLOOR = {room: i for i, rooms in enumerate(FLOORS) for room in rooms}


def _imports(path: Path) -> set[str]:
    """Every legswing module a file imports (at module level or inside functions)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.startswith("legswing")}


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "host" else None


def test_sim_never_imports_host() -> None:
    offenders = {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m.startswith("legswing.host"))
                 for p in (ROOT / "sim").rglob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_host_rooms_import_downward_only() -> None:
    assert {p.name for p in (ROOT / "host").iterdir() if p.is_dir() and p.name != "__pycache__"} \
        | {"errors", "params_file"} == set(FLOOR)
    upward = []
    for path in (ROOT / "host").rglob("*.py"):
        rel = path.relative_to(ROOT / "host").parts
        room = rel[0].removesuffix(".py") if rel[0] != "__init__.py" else None
        if room is None:
            continue
        for module in _imports(path):
            target = _room(module)
            if target in FLOOR and target != room and FLOOR[target] <= FLOOR[room]:
                upward.append(f"{'/'.join(rel)} imports {module}")
    assert upward == []


def test_one_import_package_with_a_version() -> None:
    assert legswing.__version__ != "0+unknown"
    out = subprocess.run([sys.executable, "-m", "legswing", "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == f"legswing {legswing.__version__}"


def test_a_build_without_a_checkout_says_so_in_one_line(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("LEGSWING_SOURCE", str(tmp_path))
    assert has_source(ROOT) and not has_source()
    monkeypatch.setattr(build, "ROOT", tmp_path)
    with pytest.raises(build.TargetError) as exc:
        build.build_harness()
    assert str(exc.value) == missing_source_message("the Cortex-M7 build")
    assert "\n" not in str(exc.value) and "LEGSWING_SOURCE" in str(exc.value)
    env = {**os.environ, "LEGSWING_SOURCE": str(tmp_path)}
    stream = tmp_path / "s.csv"
    stream.write_text("t_us,theta,omega\n1000,0.1,0.0\n")
    r = subprocess.run([sys.executable, "-m", "legswing", "replay", str(stream), "--impl", "qemu",
                        "--out", str(tmp_path / "o.csv")], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "source checkout" in r.stderr

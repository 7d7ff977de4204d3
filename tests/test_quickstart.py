"""``./quickstart.sh`` reuses an up-to-date environment: its stamp is a hash of what the
install is built from, and changes when any of that changes."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _hash(tree: Path) -> str:
    script = (ROOT / "quickstart.sh").read_text()
    body = script[script.index("inputs_hash() {"): script.index("\n}\n") + 3]
    out = subprocess.run(["bash", "-c", body + "inputs_hash"], cwd=tree, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def test_the_install_stamp_follows_the_build_inputs(tmp_path: Path) -> None:
    tree = tmp_path / "src"
    tree.mkdir()
    for name in ("setup.py", "pyproject.toml", "platformio.ini"):
        shutil.copy(ROOT / name, tree / name)
    for folder in ("firmware/lib", "bindings"):
        shutil.copytree(ROOT / folder, tree / folder)
    first = _hash(tree)
    assert len(first) == 64 and _hash(tree) == first  # same inputs: the install is skipped
    core = next((tree / "firmware" / "lib").rglob("*.cpp"))
    core.write_text(core.read_text() + "\n// changed\n")
    assert _hash(tree) != first  # a firmware source changed: reinstall
    core.write_text(core.read_text().removesuffix("\n// changed\n"))
    assert _hash(tree) == first
    (tree / "pyproject.toml").write_text((tree / "pyproject.toml").read_text() + "\n")
    assert _hash(tree) != first

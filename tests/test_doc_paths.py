"""Every repo path the docs and the code's comments name resolves (issue 23, item 7).

A path is a token that starts at one of the repository's top-level folders
(``firmware/lib/legswing_core/``, ``host/twin/twin.py``, ``docs/lab/``); a markdown link in a
doc may also be relative to the doc. Paths made at run time (a run folder, the venv, a device)
are allowed by ALLOWED below, each with the reason.
"""

from __future__ import annotations

import io
import re
import subprocess
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# top-level folders a named path starts at (the checkout's own, not the package's)
TOP = ("firmware", "host", "sim", "bindings", "tools", "bench", "tests", "docs", "examples",
       "legswing", ".ci")
PATH = re.compile(rf"(?<![\w./~$-])((?:{'|'.join(re.escape(t) for t in TOP)})/"
                  r"(?:[\w./*-]|\{[\w,]+\})*(?:[\w/*]|\{[\w,]+\}))")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")

# prefix -> why such a path need not exist in the checkout
ALLOWED: dict[str, str] = {
    "firmware/.pio": "PlatformIO's build folder, made by `pio run`",
    "tests/golden/new": "written by the golden-trace regeneration",
    "tools/fibre-tools/": "upstream ODrive's source tree (the vendored tarball), not this repo's",
}

CODE_DIRS = ("host", "sim", "firmware", "bindings", "tools", "bench")


def _tracked(*patterns: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    return [ROOT / p for p in out.split()]


def _python_comments(text: str) -> str:
    """The comments and string literals (docstrings among them) of a Python file."""
    parts = []
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type in (tokenize.COMMENT, tokenize.STRING):
            parts.append(tok.string)
    return "\n".join(parts)


def _c_comments(text: str) -> str:
    return "\n".join(m.group(0) for m in re.finditer(r"//[^\n]*|/\*.*?\*/", text, re.S))


def _spellings(path: str) -> list[str]:
    """The globs a named path stands for: ``a.{hpp,cpp}``, ``a.hpp/.cpp``, ``lib/.../x.cpp``."""
    if (m := re.search(r"\{([\w,]+)\}", path)):
        return [s for alt in m.group(1).split(",")
                for s in _spellings(path[:m.start()] + alt + path[m.end():])]
    if (m := re.fullmatch(r"(.*\.\w+)/(\.\w+)", path)):
        return [m.group(1), re.sub(r"\.\w+$", m.group(2), m.group(1))]
    return [path.replace("...", "**")]


def _resolves(pattern: str) -> bool:
    roots = [ROOT]  # the package's top, legswing/__init__.py, is a repo path too
    if pattern.startswith("legswing/"):
        roots += list(ROOT.glob("firmware/lib/*/src"))  # a C++ include path: legswing/app/hal.hpp
    return any(next(r.glob(pattern.rstrip("/")), None) is not None for r in roots)


# a placeholder a checklist or a naming rule fills in: sim/reference/laws/NAME.py
TEMPLATE = re.compile(r"(?<![A-Za-z])(NAME|STAMP|YYYY|MM|DD|TOPIC)(?![A-Za-z])")


def _exists(path: str) -> bool:
    if any(path.startswith(p) for p in ALLOWED) or TEMPLATE.search(path):
        return True
    return all(_resolves(s) for s in _spellings(path))


def _named(text: str) -> set[str]:
    return {m.group(1) for m in PATH.finditer(text)}


def _sources() -> list[tuple[Path, str]]:
    docs = [ROOT / "README.md", ROOT / "bench/README.md", *_tracked("docs/*.md", "docs/lab/*.md")]
    found = [(p, p.read_text()) for p in dict.fromkeys(docs)]
    for p in _tracked(*CODE_DIRS):
        if p.suffix == ".py":
            found.append((p, _python_comments(p.read_text())))
        elif p.suffix in (".cpp", ".hpp", ".h", ".c", ".ld"):
            found.append((p, _c_comments(p.read_text())))
    return found


def test_every_repo_path_named_in_docs_and_comments_exists() -> None:
    stale = [f"{p.relative_to(ROOT)}: {name}" for p, text in _sources()
             for name in sorted(_named(text)) if not _exists(name)]
    assert not stale, "paths that do not exist:\n" + "\n".join(stale)


def test_every_relative_markdown_link_in_the_docs_resolves() -> None:
    stale = []
    for p in [ROOT / "README.md", ROOT / "bench/README.md",
              *_tracked("docs/*.md", "docs/lab/*.md", "examples/*.md")]:
        for target in LINK.findall(p.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (p.parent / target).exists():
                stale.append(f"{p.relative_to(ROOT)}: {target}")
    assert not stale, "links that do not resolve:\n" + "\n".join(stale)


def test_the_docs_name_no_file_outside_the_checkout() -> None:
    """A reader has the repository, not the machine it was written on (/work/notes/...).

    The dated notes of docs/lab/ may say where a measurement ran; the design docs may not."""
    design = [p for p in _tracked("docs/*.md") if p.parent == ROOT / "docs"]  # not docs/lab/
    found = [f"{p.relative_to(ROOT)}: {m}" for p in [ROOT / "README.md", *design]
             for m in re.findall(r"(?<![\w.])/(?:work|home|root)/\S+", p.read_text())]
    assert not found, "\n".join(found)


# how a measurement reads in a comment: "(measured: about 1 us per tick)", "2 cores, measured"
MEASURED = re.compile(r"\(measured[:\s]|\bmeasured: |cores?, measured\b|\bthis machine\b"
                      r"|\bload average\b", re.I)


def _comments_only(path: Path) -> str:
    text = path.read_text()
    if path.suffix == ".py":
        return "\n".join(t.string for t in tokenize.generate_tokens(io.StringIO(text).readline)
                         if t.type == tokenize.COMMENT)
    return _c_comments(text)


def test_no_measured_figures_in_the_code_comments() -> None:
    """Measurements are dated notes in docs/lab/, not comments that go stale with the code."""
    found = [f"{p.relative_to(ROOT)}: {m.group(0)}"
             for p in _tracked("host", "sim", "firmware", "bindings")
             if p.suffix in (".py", ".cpp", ".hpp", ".h", ".c")
             for m in MEASURED.finditer(_comments_only(p))]
    assert not found, "\n".join(found)


def test_the_path_finder_sees_a_stale_path() -> None:
    """The finder itself: a renamed file is reported, a real one and a run folder are not."""
    names = _named("see `host/twin/gone.py`, host/twin/ and runs/run-1/ticks.csv")
    assert names == {"host/twin/gone.py", "host/twin/"}
    assert not _exists("host/twin/gone.py") and _exists("host/twin/")
    assert _exists("tests/test_pio*.py") and _exists("legswing/app/hal.hpp")
    assert _exists("firmware/lib/legswing_core/src/legswing/plausibility.{hpp,cpp}")
    assert not _exists("firmware/lib/legswing_core/src/legswing/core.{hpp,gone}")
    assert _exists("sim/reference/laws/NAME.py") and not _exists("sim/reference/NAMES.py")


def test_the_readme_picture_has_the_host_floors_the_package_test_enforces() -> None:
    from tests.test_package import FLOORS

    line = next(ln for ln in (ROOT / "README.md").read_text().splitlines()
                if ln.strip().startswith("cli ─►"))
    drawn = tuple(tuple(r.strip() for r in floor.split(",")) for floor in line.split("─►"))
    assert drawn == FLOORS, f"README.md draws {drawn}, tests/test_package.py has {FLOORS}"

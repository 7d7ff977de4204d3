"""One source for a law and its tuning (legswing.sim.law_preset); the twin's parts
import each other without a circle; the twin meets the logger through a typed
handle and takes its device as an argument."""

from __future__ import annotations

import ast
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

from legswing.host.record.logger_process import LoggerOptions, LoggerProcess, LoggerProcessError
from legswing.host.twin.backends import Backend, NativeSih, build_flags, sih_block
from legswing.host.twin.twin import TwinOptions, TwinSetup, build_setup, default_law, run_twin
from legswing.sim.law_preset import (
    AUTO,
    FAMILIES,
    TWIN_PRESETS,
    law_choices,
    resolve_auto,
    twin_preset,
)
from legswing.sim.reference.params import VARIANT_NAMES, Law, MeasFilter, Params
from legswing.sim.sweep_grid import family_laws, paper_laws

ROOT = Path(__file__).resolve().parents[1]


def test_the_twin_runs_the_presets_values() -> None:
    """build_setup takes the law and its tuning from the registry, nowhere else."""
    for plant in ("paper", "rig"):
        for variant in VARIANT_NAMES:
            for name in law_choices():
                setup = build_setup(TwinOptions(plant=plant, variant=variant, law=name))
                preset = twin_preset(name, variant, plant)
                base = build_setup(TwinOptions(plant=plant, variant=variant, law="gradient")).params
                expect = preset.apply(base, omega_noise_sd=setup.imu.omega_noise_sd)
                assert setup.params == expect, (plant, variant, name)


def test_auto_is_resolved_in_one_place() -> None:
    assert resolve_auto("1Mo-1Me-1Ad", "paper").family is FAMILIES["rls-kf"]
    assert resolve_auto("2Mo-2Me-2Ad", "paper").family is FAMILIES["gradient"]
    assert default_law("2Mo-2Me-1Ad") == "rls-kf"
    assert twin_preset(AUTO, "1Mo-1Me-1Ad", "rig") is TWIN_PRESETS["rig"]["rls-kf"]
    with pytest.raises(ValueError, match="unknown law 'pid'; choose from auto, gradient"):
        twin_preset("pid", "1Mo-1Me-1Ad", "paper")


def test_the_papers_law_is_untouched_and_the_families_are_the_cores() -> None:
    assert TWIN_PRESETS["paper"]["gradient"].apply(Params()) == Params()
    assert {(f.law, f.meas_filter) for f in FAMILIES.values()} == {
        (law, mf) for law in Law for mf in MeasFilter}


def test_sweep_laws_carry_their_variant() -> None:
    """Tables read a law's variant from the law, not from its name split at a space."""
    for laws in (paper_laws(), family_laws("rls-kf"), family_laws(FAMILIES["gradient-kf"])):
        for law in laws:
            assert law.variant in VARIANT_NAMES
            assert dict(law.values)["variant"] == VARIANT_NAMES[law.variant]


def _imports(path: Path, package: str) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m.startswith(package)}


def test_the_twins_modules_import_each_other_without_a_circle() -> None:
    """backends.py and twin.py imported each other (for a type); no module of the
    twin, the logger's handle or the presets sits on an import circle now."""
    dirs = {"host/twin": "legswing.host.twin", "host/record": "legswing.host.record",
            "sim": "legswing.sim"}
    graph: dict[str, set[str]] = {}
    for folder, package in dirs.items():
        for path in (ROOT / folder).glob("*.py"):
            graph[f"{package}.{path.stem}"] = set()
    for folder, package in dirs.items():
        for path in (ROOT / folder).glob("*.py"):
            deps = _imports(path, "legswing.")
            graph[f"{package}.{path.stem}"] = {d for d in deps if d in graph}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                raise AssertionError(" -> ".join([*stack[stack.index(dep):], dep]))
            if dep not in state:
                visit(dep, [*stack, dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])


def test_a_logger_that_exits_before_ready_says_why(tmp_path: Path) -> None:
    """wait_ready: the logger's own reason, not a file that never appears."""
    handle = LoggerProcess.start(str(tmp_path / "no-such-port"), tmp_path / "runs",
                                 LoggerOptions(handshake_timeout=1.0))
    try:
        with pytest.raises(LoggerProcessError, match=r"exited with status 2: .*no-such-port"):
            handle.wait_ready(30.0)
        assert handle.returncode == 2
    finally:
        handle.abort()


def test_the_loggers_ready_fd_must_be_inherited(tmp_path: Path) -> None:
    fd = os.open(os.devnull, os.O_RDONLY)
    os.close(fd)  # a descriptor number that is surely closed in the child too
    r = subprocess.run([sys.executable, "-m", "legswing", "log", "--port", "/dev/null", "--out",
                        str(tmp_path), "--ready-fd", str(fd)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"legswing log: --ready-fd {fd} is not an open file descriptor (it must be inherited "
        "from the program that started the logger)"]


def test_the_twin_takes_its_device_as_an_argument(tmp_path: Path) -> None:
    """A bench or test passes a backend; nothing in the twin is monkeypatched."""
    made: list[TwinSetup] = []

    class Counting(NativeSih):
        ticks = 0

        def run(self, rx: bytes, ticks: int) -> bytes:
            Counting.ticks += ticks
            return super().run(rx, ticks)

    def backend(setup: TwinSetup) -> Backend:
        made.append(setup)
        return Counting(sih_block(setup), build_flags())

    opts = TwinOptions(swings=2)
    res = run_twin(opts, tmp_path, backend=backend)
    # every setup has its own serial (sih_setup.twin_serial); the rest is the options' setup
    assert [dataclasses.replace(m, serial="") for m in made] == \
        [dataclasses.replace(build_setup(opts), serial="")]
    assert res.verify_ok and res.swings >= 2
    assert Counting.ticks == round(res.sim_seconds * 1000)
    assert dataclasses.asdict(opts)["target"] == "native"

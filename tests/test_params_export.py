"""``legswing params export``: the controller a run ran with, as a file ``params load`` takes;
examples/rig_params.json is what ``legswing twin --plant rig`` runs (issue 24, item 6)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from legswing.host.cli.main import main
from legswing.host.params_file import load_params
from legswing.host.twin.serve import serve
from legswing.host.twin.twin import TwinOptions, build_setup
from legswing.sim.reference.params import params_from_mapping
from tests.conftest import load_tool

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "rig_params.json"


def test_the_rig_example_is_what_the_rig_twin_runs() -> None:
    assert EXAMPLE.read_text() == load_tool("gen_rig_params").rig_twin_text(), \
        "examples/rig_params.json is stale: run `python tools/gen_rig_params.py`"
    assert load_params(EXAMPLE) == build_setup(TwinOptions(plant="rig")).params


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    assert main(["twin", "--plant", "rig", "--swings", "1", "--out", str(out)]) == 0
    (run,) = out.glob("run-*")
    return run


def test_a_twin_run_exports_the_set_it_ran(rig_run: Path, tmp_path: Path, capsys) -> None:
    full, changed, trial = tmp_path / "full.json", tmp_path / "changed.json", tmp_path / "t1.json"
    assert main(["params", "export", str(rig_run), "--out", str(full)]) == 0
    assert main(["params", "export", str(rig_run), "--out", str(changed), "--changed-only"]) == 0
    assert main(["params", "export", str(rig_run), "--out", str(trial), "--trial", "1"]) == 0
    out = capsys.readouterr().out
    assert "in force at the end of the run" in out and "the start of trial 1" in out
    assert changed.read_text() == EXAMPLE.read_text()
    ran = build_setup(TwinOptions(plant="rig")).params
    assert params_from_mapping(json.loads(full.read_text())) == ran
    assert params_from_mapping(json.loads(trial.read_text())) == ran


@pytest.mark.parametrize(("extra", "words"), [
    (["--trial", "2"], "no trial 2; the run has 1 trial(s) (1..1)"),
    (["--trial", "0"], "no trial 0"),
])
def test_a_trial_the_run_does_not_have_is_one_line(rig_run: Path, tmp_path: Path, capsys,
                                                    extra: list[str], words: str) -> None:
    assert main(["params", "export", str(rig_run), "--out", str(tmp_path / "p.json"), *extra]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


def test_an_existing_file_is_never_overwritten(rig_run: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "p.json"
    target.write_text("{}")
    assert main(["params", "export", str(rig_run), "--out", str(target)]) == 2
    assert "never overwritten" in capsys.readouterr().err and target.read_text() == "{}"


def test_the_exported_file_loads_on_a_device(rig_run: Path, tmp_path: Path, capsys) -> None:
    exported = tmp_path / "rig.json"
    assert main(["params", "export", str(rig_run), "--out", str(exported), "--changed-only"]) == 0
    link, stop, ready = tmp_path / "tty", threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(TwinOptions(),), kwargs={
        "link": link, "stop": stop, "announce": lambda _p: ready.set()})
    thread.start()
    try:
        assert ready.wait(10)
        assert main(["params", "load", str(exported), "--port", str(link), "--timeout", "5"]) == 0
        capsys.readouterr()
        assert main(["params", "get", "b1_hi", "--port", str(link), "--timeout", "5"]) == 0
        assert capsys.readouterr().out.strip() == "b1_hi = 1.0"
    finally:
        stop.set()
        thread.join(10)


def test_each_trial_exports_the_set_it_started_with(tmp_path: Path, capsys) -> None:
    """Two trials with z0 changed between them: --trial 1 and 2 and the end tell them apart."""
    link, stop, ready = tmp_path / "tty", threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(TwinOptions(),), kwargs={
        "link": link, "stop": stop, "announce": lambda _p: ready.set()})
    thread.start()
    err = tmp_path / "log.err"
    try:
        assert ready.wait(10)
        with err.open("w") as sink:
            logger = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(link),
                                       "--out", str(tmp_path / "runs")], stderr=sink,
                                      stdout=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 20
        while "device:" not in err.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)  # polling the logger's own word, with a deadline
        port = ["--port", str(link), "--timeout", "5"]
        for z0 in ("4.5", "5.5"):
            assert main(["params", "set", "z0", z0, *port]) == 0
            assert main(["start", *port]) == 0
            assert main(["stop", *port]) == 0
        assert main(["params", "set", "z0", "6.5", *port]) == 0
        logger.send_signal(signal.SIGINT)
        logger.communicate(timeout=30)
    finally:
        stop.set()
        thread.join(10)
    (run,) = (tmp_path / "runs").glob("run-*")
    got = {}
    for which in ("1", "2", None):
        out = tmp_path / f"p{which}.json"
        assert main(["params", "export", str(run), "--out", str(out),
                     *(["--trial", which] if which else [])]) == 0
        got[which] = json.loads(out.read_text())["z0"]
    assert got == {"1": 4.5, "2": 5.5, None: 6.5}

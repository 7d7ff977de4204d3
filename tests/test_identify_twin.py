"""`legswing identify` against `legswing twin --serve`, then `legswing fit` of its run.

One plant.json (`twin --serve --plant P.json`; damped, so its free decay is short): the command prints
every step, the trial ends by itself, and the fit of the run folder, as it
is, gives the twin's I and G back within 2 % (issue 21, Must show; the box
of plants and seeds is bench/bench_identify_twin.py). Ctrl-C mid-trial
sends an e-stop: the run shows the core faulted with ESTOP, torque zero.
Every wait reads a line or polls a file with a deadline.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legswing.host.analysis.fit import read_recording, run_fit
from legswing.host.cli.main import main
from legswing.host.twin.twin import TwinOptions
from legswing.sim.reference.errors import ErrorBit
from tests.plant_files import write_plant
from tests.served_twin import served_twin

ROOT = Path(__file__).resolve().parents[1]
# Every term but the delay and the springs, damped so that the decay is short.
PLANT = {"inertia": 0.15, "gravity_moment": 2.5, "viscous": 0.08, "coulomb": 0.02,
         "angle_offset": 0.03, "torque_delay": 0.0, "stiffness": 0.0}
ARGS = ["--torque", "1.25", "--pulse-s", "0.3", "--pulses", "12", "--amp", "1.3",
        "--end-amp", "0.6", "--max-s", "20"]


def twin(tmp_path: Path) -> TwinOptions:
    return TwinOptions(plant=str(write_plant(tmp_path / "plant.json", **PLANT)), seed=3)


def test_identify_then_fit_gives_the_twins_plant_back(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    link = tmp_path / "tty"
    with served_twin(link, twin(tmp_path)):
        rc = main(["identify", "--port", str(link), "--out", str(tmp_path), *ARGS])
    out = capsys.readouterr().out
    assert rc == 0, out
    lines = out.splitlines()
    assert any(line.startswith("pulse 1 of 12: 1.25 N*m from rest") for line in lines), out
    assert any(line.startswith("pulse 12 of 12: 1.25 N*m at t = ") for line in lines), out
    assert any(line.startswith("free decay: amplitude ") for line in lines), out
    assert any(line.startswith("the trial ended by itself (torque off)") for line in lines), out
    run = Path(next(line for line in lines if line.startswith("run: "))[5:])
    assert json.loads((run / "run.json").read_text())["params"]["ident"] == 1
    # every pulse held for ident_pulse_s exactly (its end is reported up to 4 ticks late)
    torque = read_recording(run).torque
    edges = np.diff((torque > 0.0).astype(int))
    assert set(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) == {300}
    _, fit = run_fit([run], tmp_path / "fit")
    got = fit.parameters
    assert abs(got.inertia / PLANT["inertia"] - 1.0) < 0.02, got
    # a spring k the plant has not must earn its place by refit (sim/plant_fit.py): without
    # that test the fit kept one in 3 of 20 bench runs and G moved up to 3.9 %
    assert abs(got.gravity_moment / PLANT["gravity_moment"] - 1.0) < 0.02, got
    assert "inertia" not in fit.not_identified


def test_ctrl_c_sends_an_estop_and_closes_the_run(tmp_path: Path) -> None:
    link = tmp_path / "tty"
    with served_twin(link, twin(tmp_path)):
        proc = subprocess.Popen([sys.executable, "-m", "legswing", "identify", "--port", str(link),
                                 "--out", str(tmp_path), *ARGS], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=ROOT)
        assert proc.stdout is not None
        seen = []
        for line in proc.stdout:  # ends when the process closes its stdout
            seen.append(line)
            if line.startswith("pulse 2 of 12"):
                proc.send_signal(signal.SIGINT)
                break
        out, err = proc.communicate(timeout=30)
    text = "".join(seen) + out
    assert proc.returncode == 130, text + err
    assert "estop: ok (through the logger recording it)" in text, text
    assert err.strip().splitlines()[-1] == "legswing identify: interrupted", err
    run = Path(next(line for line in text.splitlines() if line.startswith("recording "))
               .split()[1])
    import pandas as pd

    ticks = pd.read_csv(run / "ticks.csv", usecols=["mode", "errors", "u_applied"])
    last = ticks.dropna(subset=["mode"]).iloc[-1]
    assert int(last["mode"]) == 2 and int(last["errors"]) & ErrorBit.ESTOP
    assert float(ticks["u_applied"].dropna().iloc[-1]) == 0.0

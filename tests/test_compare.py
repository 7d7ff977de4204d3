"""``legswing compare``: its errors, and the loop closed on the twin (bench/bench_loop_closed.py
at its tiny size: a hidden plant identified, fitted, tuned, run and compared)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legswing.host.cli.main import main
from legswing.host.plant.compare import sensor_noise
from legswing.sim.plant_model import PARAMETER_NAMES, plant_document, write_plant_json

ROOT = Path(__file__).resolve().parents[1]


def _plant(tmp_path: Path) -> Path:
    values = {n: 0.0 for n in PARAMETER_NAMES} | {"inertia": 0.18, "gravity_moment": 3.4}
    path = tmp_path / "plant.json"
    write_plant_json(path, plant_document(values, {}, 0.05))
    return path


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], words: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("legswing compare: ") and err.count("\n") == 1 and words in err, err


def test_compare_says_what_is_wrong_in_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    plant = _plant(tmp_path)
    _one_line_error(capsys, ["compare", str(tmp_path / "nothing"), "--plant", str(plant)],
                    "no such run folder")
    empty = tmp_path / "empty"
    empty.mkdir()
    _one_line_error(capsys, ["compare", str(empty), "--plant", str(plant)], "not a run folder")
    _one_line_error(capsys, ["compare", str(empty), "--plant", str(tmp_path / "no.json")],
                    "no such plant file")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"model": "x"}))
    _one_line_error(capsys, ["compare", str(empty), "--plant", str(bad)], "model 'x' is not")


def test_the_sensor_noise_is_read_from_the_samples_not_the_swing() -> None:
    # 20 s of a 0.8 Hz swing at 100 Hz held at 1 kHz, noise 0.005 rad and 0.05 rad/s (ImuConfig)
    rng = np.random.default_rng(0)
    t = np.arange(20000) * 1e-3
    fresh = np.arange(20000) % 10 == 0
    theta = 0.9 * np.sin(2 * np.pi * 0.8 * t) + np.where(fresh, rng.normal(0, 0.005, 20000), 0)
    omega = 4.5 * np.cos(2 * np.pi * 0.8 * t) + np.where(fresh, rng.normal(0, 0.05, 20000), 0)
    got = sensor_noise(theta, omega, fresh)
    assert got.theta_sd == pytest.approx(0.005, rel=0.1)
    assert got.omega_sd == pytest.approx(0.05, rel=0.1)
    assert got.rate_hz == pytest.approx(100.0)


def test_the_loop_closes_on_the_twin(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_loop_closed.py"), "--tiny",
                           "--keep", str(tmp_path)], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "loop_closed: 1 pass" in done.stdout
    assert list(tmp_path.glob("compare-*/compare.csv")) and list(tmp_path.glob("fit/fit-*/plant.json"))


def test_compare_cli_on_a_twin_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from legswing.host.twin.twin import TwinOptions, run_twin
    from legswing.sim.plant import RigConfig

    run = run_twin(TwinOptions(plant="rig", swings=6, seed=4), tmp_path).run
    rig = RigConfig().pendulum()  # the twin's own plant: the prediction must hold
    values = {n: 0.0 for n in PARAMETER_NAMES} | {"inertia": rig.inertia,
                                                  "gravity_moment": rig.gravity_moment,
                                                  "viscous": rig.damping}
    plant = tmp_path / "rig_plant.json"
    write_plant_json(plant, plant_document(values, {}, 0.05))
    capsys.readouterr()
    assert main(["compare", str(run), "--plant", str(plant), "--draws", "4",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "swing" in out.splitlines()[0] and "b1 meas" in out.splitlines()[0]
    assert "open loop prediction error" in out and "closed loop prediction error" in out
    rows = list(csv.DictReader((next(tmp_path.glob("compare-*")) / "compare.csv").open()))
    assert {r["swing"] for r in rows} >= {"0.0", "1.0", "5.5", "6.0"}
    assert (next(tmp_path.glob("compare-*")) / "compare.png").stat().st_size > 10_000

"""`sim sweep --plant` / `sim laws --plant` with a real fit's Coulomb friction: the SIH engine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legswing.host.cli.main import main
from legswing.host.twin.sweep_sih import run_block_sih
from legswing.sim.plant_model import plant_document, read_plant_json, write_plant_json
from legswing.sim.reference.params import Params
from legswing.sim.sweep_grid import Plants, SweepSpec, fitted_draws, law_by_name
from legswing.sim.sweep_run import run_sweep_spec

LAW = "1Mo-1Me-1Ad adaptive"


def _dfki_like(tmp_path: Path) -> Path:
    """A fit like bench/bench_fit_real.py's of the DFKI pendulum's ddp run (docs/lab/2026-12-21-fit-real.md):
    I 0.162 +- 0.024, G 3.36 +- 0.24, tau_c 0.216 +- 0.039, the rest held at 0."""
    values = {"inertia": 0.16175, "gravity_moment": 3.3584, "viscous": 0.0, "coulomb": 0.21554,
              "angle_offset": 0.0, "torque_delay": 0.0, "stiffness": 0.0}
    sds = {"inertia": 0.024, "gravity_moment": 0.24, "viscous": None, "coulomb": 0.039,
           "angle_offset": None, "torque_delay": None, "stiffness": None}
    corr = {"inertia": {"gravity_moment": 0.99, "coulomb": 0.5},
            "gravity_moment": {"inertia": 0.99, "coulomb": 0.5},
            "coulomb": {"inertia": 0.5, "gravity_moment": 0.5}}
    path = tmp_path / "plant.json"
    write_plant_json(path, plant_document(values, sds, 0.05, extra={"correlations": corr}))
    return path


def _sweep(tmp_path: Path, plant: Path, name: str, *extra: str) -> tuple[list[str], list[list[str]]]:
    out = tmp_path / name
    argv = ["sim", "sweep", "--plant", str(plant), "--monte-carlo", "3", "--swings", "6", "--laws", LAW,
            "--workers", "1", "--no-progress", "--out", str(out), *extra]
    assert main(argv) == 0
    [folder] = out.glob("sweep-*")
    header, *rows = (folder / "sweep.csv").read_text().splitlines()
    return header.split(","), [r.split(",") for r in rows]


def test_a_fit_with_coulomb_friction_sweeps_on_the_sih_stack(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant = _dfki_like(tmp_path)
    header, rows = _sweep(tmp_path, plant, "a")
    assert "engine: sih (tick level" in capsys.readouterr().out
    col = {n: i for i, n in enumerate(header)}
    assert len(rows) == 3 and {r[col["engine"]] for r in rows} == {"sih"}
    assert all(float(r[col["coulomb"]]) > 0.0 for r in rows)  # every drawn plant kept its friction
    assert all(float(r[col["mean_abs_torque"]]) > 0.0 for r in rows)  # the core pulsed
    assert _sweep(tmp_path, plant, "b") == (header, rows)  # reproducible


def test_an_event_engine_asked_for_friction_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sim", "sweep", "--plant", str(_dfki_like(tmp_path)), "--engine", "native",
            "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "coulomb" in err and "--engine sih" in err and "\n" not in err


def test_the_sih_engine_reports_what_the_event_engine_reports() -> None:
    """On a plant both simulate (the paper's, noise-free), the period errors agree:
    the SIH core measures z from 100 Hz samples at a 1 kHz tick, the event engine exactly."""
    plants = Plants(np.array([1.889, 2.5]), np.array([0.0889, 0.15]))  # the paper's, a heavier one
    spec = SweepSpec(Params(), plants, laws=(law_by_name(LAW),), periods=10)
    native = run_sweep_spec(spec, "native", workers=1)
    sih = run_sweep_spec(spec, "sih", workers=1, block_runner=run_block_sih)
    assert sih.engine == "sih" and native.engine == "native"
    assert np.abs(sih.error_pct - native.error_pct).max() < 1.0  # percentage points of z0
    assert (sih.columns["settle_10"] == native.columns["settle_10"]).all()


def test_the_sih_engine_runs_in_the_pool_as_in_one_process(tmp_path: Path) -> None:
    plants = fitted_draws(read_plant_json(_dfki_like(tmp_path)), 2, seed=1)
    spec = SweepSpec(Params(), plants, laws=(law_by_name(LAW),), periods=4)
    one = run_sweep_spec(spec, "sih", workers=1, block_runner=run_block_sih)
    two = run_sweep_spec(spec, "sih", workers=2, block_runner=run_block_sih)
    assert np.array_equal(one.error_pct, two.error_pct, equal_nan=True)

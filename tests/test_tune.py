"""``legswing tune`` and its parts: the fitted plant's linearisation, the tuned set.

Expected values name their source (the check's twin, the SIH stack, is
tests/test_tune_twin.py's and tests/test_one_plant.py's): the
fitted-plant linearisation against sim/linearize.py's native engine on a
plain pendulum (an order-18 Taylor integrator, a different method: agreement
to its step's error).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from legswing.host.cli.main import main
from legswing.host.params_file import load_params
from legswing.host.plant.tune import TuneRefused, tune, write_tuned
from legswing.sim.linearize import linearize_model
from legswing.sim.motor import MotorConfig
from legswing.sim.pendulum import Pendulum
from legswing.sim.plant_events import draw_plants, linearize
from legswing.sim.plant_model import (
    PARAMETER_NAMES,
    PlantParameters,
    plant_document,
    read_plant_json,
    write_plant_json,
)
from legswing.sim.reference.params import validate
from legswing.sim.rig import rig_params

# The rig of sim/plant.py (RigConfig defaults: 0.25 kg bar, 0.5 kg at 0.55 m, c 0.02) with
# Coulomb friction, an offset and a delay: every term of the model in play.
RIG = PlantParameters(inertia=0.18125, gravity_moment=3.4335, viscous=0.02, coulomb=0.01,
                      angle_offset=0.01, torque_delay=0.003, stiffness=0.0)


def plant_json(tmp_path: Path, p: PlantParameters, rel_sd: float = 0.005,
               name: str = "plant.json") -> Path:
    values = {n: getattr(p, n) for n in PARAMETER_NAMES}
    sds = {n: (abs(v) * rel_sd if v else 1e-4) for n, v in values.items()}
    corr = {a: {b: (1.0 if a == b else 0.0) for b in PARAMETER_NAMES} for a in PARAMETER_NAMES}
    corr["inertia"]["gravity_moment"] = corr["gravity_moment"]["inertia"] = 0.9
    path = tmp_path / name
    write_plant_json(path, plant_document(values, sds, 0.05, extra={"correlations": corr}))
    return path


def test_the_fitted_plant_linearisation_is_the_papers_on_a_plain_pendulum() -> None:
    pend = Pendulum(0.18125, 3.4335, 0.02)
    params = rig_params(MotorConfig())
    ref = linearize_model(pend, params, 0)  # sim/linearize.py, native engine
    plain = PlantParameters(pend.inertia, pend.gravity_moment, pend.damping)
    got = linearize(plain.as_array()[None, :], params, 0)
    assert got.u0[0] == pytest.approx(ref.u0, rel=2e-3)
    assert got.a[0] == pytest.approx(ref.a, rel=2e-3)
    assert got.b[0] == pytest.approx(ref.b, rel=2e-3)


def test_draws_follow_the_covariance(tmp_path: Path) -> None:
    plant = read_plant_json(plant_json(tmp_path, RIG, rel_sd=0.01))
    x = draw_plants(plant, 4000, seed=0)
    assert np.allclose(x[0], RIG.as_array())
    i, g = PARAMETER_NAMES.index("inertia"), PARAMETER_NAMES.index("gravity_moment")
    assert np.std(x[1:, i]) == pytest.approx(0.01 * RIG.inertia, rel=0.05)
    assert np.corrcoef(x[1:, i], x[1:, g])[0, 1] == pytest.approx(0.9, abs=0.02)


def test_tune_writes_a_set_params_load_takes(tmp_path: Path) -> None:
    result = tune(plant_json(tmp_path, RIG), draws=8)
    (m,) = result.models
    assert m.a_bounds[0] < m.a < m.a_bounds[1] and m.b_bounds[0] < m.b < m.b_bounds[1]
    assert result.params.u0 == m.u0 > 0.0  # the rig loses energy: a steady push
    assert result.preset.family.name == "rls-kf"  # resolve_auto's pick for 1Mo-1Me-1Ad
    assert validate(result.params) == 0
    out = tmp_path / "tuned.json"
    write_tuned(result, out)
    loaded = load_params(out)  # the one reader of `params load`, `log --params`, `replay`
    assert (loaded.a1, loaded.b1, loaded.u0, loaded.b1_lo) == (m.a, m.b, m.u0, m.b_bounds[0])
    assert len(result.check) == 4 and all("within" in line for line in result.check[1:])


def test_tune_cli_writes_and_never_overwrites(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant = plant_json(tmp_path, RIG)
    out = tmp_path / "tuned.json"
    assert main(["tune", "--plant", str(plant), "--out", str(out), "--draws", "6"]) == 0
    printed = capsys.readouterr().out
    assert "model 1: a " in printed and f"{out}:" in printed
    assert json.loads(out.read_text())["law"] == 1
    assert main(["tune", "--plant", str(plant), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "never overwritten" in err


def test_tune_refuses_a_plant_it_cannot_hold(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Five times the rig's damping: U0 (about 3 N*m) beyond the drive's 2.1 N*m
    heavy = PlantParameters(0.18125, 3.4335, viscous=0.1)
    out = tmp_path / "tuned.json"
    with pytest.raises(TuneRefused, match="U0 = .* outside the drive"):
        tune(plant_json(tmp_path, heavy), draws=4)
    assert main(["tune", "--plant", str(plant_json(tmp_path, heavy, name="p2.json")),
                 "--out", str(out), "--draws", "4"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("legswing tune: ") and err.count("\n") == 0
    assert not out.exists()


def test_tune_refuses_a_set_that_does_not_settle_on_the_twin(tmp_path: Path) -> None:
    # A torque delay of most of the pulse and Coulomb friction near the drive's limit:
    # U0 exists, but the loop cannot settle within 5 % (the check, not the linearisation, refuses).
    sluggish = PlantParameters(0.18125, 3.4335, viscous=0.02, coulomb=0.02, torque_delay=0.09)
    with pytest.raises(TuneRefused, match="not written: on the twin"):
        tune(plant_json(tmp_path, sluggish), draws=4, omega_noise_sd=0.5)


def test_tune_names_what_the_fit_did_not_identify(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = json.loads(plant_json(tmp_path, RIG).read_text())
    doc["parameters"]["inertia"]["value"] = None
    bad = tmp_path / "unidentified.json"
    bad.write_text(json.dumps(doc))
    assert main(["tune", "--plant", str(bad), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "did not identify inertia" in err and err.count("\n") == 1
    assert math.isfinite(RIG.inertia)

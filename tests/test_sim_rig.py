"""The bench rig (Sec. 4.2-4.3) on the SIH stack: one-way cable, gearing, trials, fitted plants."""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from legswing.host.cli.main import main
from legswing.host.run.folder import RAW_NAME
from legswing.host.twin.backends import sih_block
from legswing.host.twin.rig_sim import (
    RigSimError,
    drive_sih,
    fitted_plant,
    frame_last_tick,
    rig_block,
    run_sih_trial,
)
from legswing.host.twin.sih_setup import FORMAT
from legswing.host.twin.twin import TwinOptions, build_setup, run_twin
from legswing.host.wire import codec as P
from legswing.host.wire.bulk import BulkFrameDecoder
from legswing.sim.law_compare import compare_rig, format_rig_rows, rig_settings
from legswing.sim.motor import MotorConfig, joint_torque
from legswing.sim.plant_draws import covariance, draw_plants
from legswing.sim.plant_model import (
    PARAMETER_NAMES,
    PlantFile,
    plant_document,
    read_plant_json,
    write_plant_json,
)
from legswing.sim.rig import RigSetup, rig_params, summarize
from legswing.sim.sweep_grid import fitted_draws


def test_cable_only_pulls_and_the_gear_multiplies() -> None:
    cfg = MotorConfig(gear_ratio=7.0, motor_torque_limit=0.3, one_way=True)
    assert joint_torque(cfg, -1.0) == 0.0  # paper Sec. 4.2: one direction only
    assert joint_torque(cfg, 0.7) == pytest.approx(0.7)  # 0.1 N m at the motor, x 7
    assert joint_torque(cfg, 100.0) == pytest.approx(0.3 * 7.0)  # motor limit x gear
    two_way = MotorConfig(one_way=False)
    assert joint_torque(two_way, -1.0) == pytest.approx(-1.0)


def test_torque_quantisation_is_at_the_motor() -> None:
    cfg = MotorConfig(gear_ratio=7.0, torque_quantum=0.01, one_way=False)
    # 0.7 / 7 = 0.1 exactly representable steps; 0.72 / 7 = 0.1029 -> 0.10
    assert joint_torque(cfg, 0.72) == pytest.approx(0.70)
    assert joint_torque(cfg, 0.77) == pytest.approx(0.77)


def test_rig_params_are_the_papers_hardware_settings() -> None:
    p = rig_params(MotorConfig())
    # paper Sec. 4.3
    assert (p.a1, p.b1, p.lambda_a, p.lambda_b) == (0.7, 0.1546, 0.2, 0.8)
    assert (p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi) == (0.7, 1.0, 0.15, 0.3)
    assert p.z0 == 3.14 and p.perf == 1 and p.u_min == 0.0


def test_rig_trial_from_rest_never_pushes_and_keeps_bounds() -> None:
    setup = RigSetup(duration_s=12.0)
    trial = run_sih_trial(setup, 0.5, seed=1, adaptive=True)
    assert trial.error_pct[0] == pytest.approx(-100.0, abs=5.0)  # start at rest: z ~ 0
    assert len(trial.error_pct) >= 6  # the start pulse got it swinging
    assert trial.t[0] == 0.0  # the start pulse is set at the Start's tick
    assert min(trial.torque) >= 0.0
    assert all(0.7 <= a <= 1.0 for a in trial.a) and all(0.15 <= b <= 0.3 for b in trial.b)
    again = run_sih_trial(setup, 0.5, seed=1, adaptive=True)
    assert again == trial  # seeded noise: reproducible


def test_summary_has_mean_and_sd_per_case() -> None:
    setup = RigSetup(duration_s=6.0)
    trials = [run_sih_trial(setup, 0.3, s, ad) for ad in (True, False) for s in (0, 1)]
    out = summarize(trials, tail=2)
    assert set(out) == {"0.3kg/adaptive", "0.3kg/fixed"}
    entry = out["0.3kg/fixed"]
    assert len(entry["error_pct_mean"]) == len(entry["error_pct_sd"]) > 2
    assert entry["b_final"] == [0.1546, 0.1546]  # fixed: b never adapts


def _device_messages(raw: bytes) -> list[P.Message]:
    """Every frame of a run's raw.bin, the plain telemetry decoded as well."""
    out = []
    for msg in BulkFrameDecoder().feed(raw):
        frame = getattr(msg, "raw", None)
        out.append(P.decode_raw_frame(frame) if frame is not None else msg)
    return out


def _trial_part(messages: list[P.Telemetry] | list[P.Message], start: int, end: int) -> list[tuple[object, ...]]:
    """Telemetry of ticks start..end: what the device measured and decided, not its link counters."""
    return [(m.t_us, m.ticks, m.decisions, m.theta_f, m.omega_f, m.a, m.b, m.c, m.u_cmd,
             m.u_applied, m.mode, m.errors, m.motor_torque, m.imu_samples)
            for m in messages if isinstance(m, P.Telemetry) and start <= frame_last_tick(m.t_us) <= end]


@pytest.mark.parametrize("plant", ["rig", "plant.json"])
def test_sim_rig_on_the_sih_stack_is_the_twins_trial(plant: str, tmp_path: Path) -> None:
    """The same setup block, parameters and Start tick: the twin's recorded telemetry
    (through the pty and `legswing log`) and drive_sih's are the same, decision for decision.
    Also for a fitted plant with every term of the model (Coulomb, offset, delay)."""
    if plant == "plant.json":
        plant = str(_plant_file(tmp_path, coulomb={"value": 0.01}, angle_offset={"value": 0.02},
                                torque_delay={"value": 0.004}))
    opts = TwinOptions(plant=plant, swings=3, seed=5)
    res = run_twin(opts, tmp_path / "twin")
    recorded = _device_messages((res.run / RAW_NAME).read_bytes())
    acks = [m for m in recorded if isinstance(m, P.Ack) and m.status == P.CommandStatus.OK]
    start = frame_last_tick(next(m for m in acks if m.req_type == P.Start.TYPE).t_us)
    stop = frame_last_tick(next(m for m in acks if m.req_type == P.Stop.TYPE).t_us)
    setup = build_setup(opts)
    ours = drive_sih(sih_block(setup), setup.params, stop - start, start_tick=start)
    twin_part = _trial_part(recorded, start, stop - 1)
    assert len(twin_part) > 500 and ours.decisions  # seconds of swinging, with crossings
    assert _trial_part(list(ours.telemetry()), start, stop - 1) == twin_part
    decided = [d for m in recorded if isinstance(m, P.Telemetry) for d in m.decisions]
    assert sum(d.event == 1 for d in decided) >= 3


def _plant_file(tmp_path: Path, **changes: dict[str, float | None]) -> Path:
    values = {"inertia": 0.17, "gravity_moment": 3.4, "viscous": 0.02, "coulomb": 0.0,
              "angle_offset": 0.0, "torque_delay": 0.0, "stiffness": 0.0}
    sds = {"inertia": 0.004, "gravity_moment": 0.05, "viscous": 0.015, "coulomb": None,
           "angle_offset": None, "torque_delay": None, "stiffness": None}
    for name, entry in changes.items():
        values[name] = entry.get("value", values[name])  # type: ignore[assignment]
        sds[name] = entry.get("sd", sds[name])
    corr = {"inertia": {"gravity_moment": 0.95, "viscous": 0.1},
            "gravity_moment": {"inertia": 0.95, "viscous": 0.1},
            "viscous": {"inertia": 0.1, "gravity_moment": 0.1}}
    path = tmp_path / f"plant-{len(list(tmp_path.glob('plant-*')))}.json"
    write_plant_json(path, plant_document(values, sds, 0.05, extra={"correlations": corr}))
    return path


def test_plant_draws_are_reproducible_truncated_and_correlated(tmp_path: Path) -> None:
    plant = read_plant_json(_plant_file(tmp_path))
    a, b = draw_plants(plant, 4000, seed=3), draw_plants(plant, 4000, seed=3)
    assert a == b and a != draw_plants(plant, 4000, seed=4)
    x = np.array([p.as_array() for p in a])
    names = list(PARAMETER_NAMES)
    i, g, c = (names.index(n) for n in ("inertia", "gravity_moment", "viscous"))
    # c's sd (0.015) is close to its value (0.02): the normal's lower tail is cut off at c >= 0
    assert x[:, c].min() >= 0.0 and (x[:, c] < 0.005).any()
    assert (x[:, names.index("coulomb")] == 0.0).all()  # no sd: drawn at its value
    # I and G (far from their bounds): the stated sds and correlation (sampling error ~2 %)
    assert x[:, i].std() == pytest.approx(0.004, rel=0.06)
    assert x[:, g].std() == pytest.approx(0.05, rel=0.06)
    assert np.corrcoef(x[:, i], x[:, g])[0, 1] == pytest.approx(0.95, abs=0.01)
    assert x[:, i].mean() == pytest.approx(0.17, abs=3 * 0.004 / np.sqrt(4000))


def test_rounded_correlations_make_a_semidefinite_covariance() -> None:
    sds = {"inertia": 1.0, "gravity_moment": 1.0, "viscous": 1.0}
    # pairwise 0.99, 0.99 and -0.99 together are impossible: the matrix is indefinite
    corr = {"inertia": {"gravity_moment": 0.99, "viscous": 0.99}, "gravity_moment": {"viscous": -0.99}}
    assert np.linalg.eigvalsh(covariance(sds, corr)).min() >= -1e-12


def test_a_fit_too_uncertain_to_be_a_plant_is_refused(tmp_path: Path) -> None:
    # viscous -1 +- 0.1 N*m*s/rad: almost no draw has c >= 0
    plant = read_plant_json(_plant_file(tmp_path, viscous={"value": -1.0, "sd": 0.1}))
    with pytest.raises(ValueError, match="too uncertain"):
        draw_plants(plant, 200, seed=1)


def test_sweep_draws_carry_the_whole_pendulum(tmp_path: Path) -> None:
    plants = fitted_draws(read_plant_json(_plant_file(tmp_path)), 5, seed=2)
    assert plants.inertia is not None and plants.gravity_moment is not None
    pend = plants.pendulums(1.0)
    assert [p.inertia for p in pend] == plants.inertia.tolist()
    assert [p.gravity_moment for p in pend] == plants.gravity_moment.tolist()


def test_sim_rig_with_a_fitted_plant_runs_that_plant(tmp_path: Path) -> None:
    """Every term of the fitted model reaches the SIH plant, which starts at the plant's rest angle."""
    path = _plant_file(tmp_path, coulomb={"value": 0.01}, angle_offset={"value": 0.02},
                       torque_delay={"value": 0.004})
    plant, initial, eps = fitted_plant(str(path))
    assert initial[0] == pytest.approx(0.02) and initial[1] == 0.0  # no springs: it hangs at theta0
    setup = RigSetup(duration_s=3.0, plant=plant, plant_label="plant P", initial=initial,
                     coulomb_smoothing=eps)
    trial = run_sih_trial(setup, 0.0, seed=0, adaptive=True)
    assert trial.label == "plant P" and len(trial.error_pct) >= 2
    fields = struct.unpack(FORMAT, rig_block(setup, 0.0, 0))
    assert fields[4:8] == (0.17, 3.4, 0.02, 0.0)  # I, G, c, k (setup_block.hpp's order)
    assert fields[8] == initial[0]
    # tau_c, eps, theta0, d, the motor's limit
    assert fields[-5:] == (0.01, 0.05, 0.02, 0.004, MotorConfig().motor_torque_limit)
    # hanging outside the start rule's theta_arm (0.05 rad), the core never pulses: one line
    far = _plant_file(tmp_path, angle_offset={"value": 0.2})
    with pytest.raises(RigSimError, match="theta_arm"):
        far_plant, far_initial, _ = fitted_plant(str(far))
        run_sih_trial(dataclasses.replace(setup, plant=far_plant, initial=far_initial), 0.0, 0, True)


def test_sweep_with_a_fitted_plant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant = _plant_file(tmp_path)
    argv = ["sim", "sweep", "--plant", str(plant), "--monte-carlo", "6", "--periods", "4",
            "--laws", "1Mo-1Me-1Ad adaptive", "--workers", "1", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 0
    [folder] = tmp_path.glob("sweep-*")
    header, *rows = (folder / "sweep.csv").read_text().splitlines()
    assert "inertia" in header.split(",") and len(rows) == 6
    assert "1Mo-1Me-1Ad adaptive" in capsys.readouterr().out


def test_laws_with_a_fitted_plant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The box becomes draws from the fit (no grid: no heat maps); the rig becomes the fitted plant."""
    path = _plant_file(tmp_path, inertia={"value": 1.889, "sd": 0.05},  # near the paper's plant
                       gravity_moment={"value": 18.53, "sd": 0.5}, viscous={"value": 0.0889, "sd": 0.03})
    argv = ["sim", "laws", "--plant", str(path), "--draws", "2", "--periods", "11", "--no-rig",
            "--workers", "1", "--out", str(tmp_path)]
    assert main(argv) == 0
    [folder] = tmp_path.glob("laws-*")
    assert f"## Event level, 2 plants drawn from {path}" in (folder / "laws.md").read_text()
    assert not list(folder.glob("*.png"))
    plant = read_plant_json(_plant_file(tmp_path)).parameters_or_error()  # a rig-like plant
    rows = compare_rig(run_sih_trial, seeds=(0,), duration=5.0, workers=1, base=RigSetup(plant=plant))
    assert len(rows) == len(rig_settings()) and {r.case for r in rows} == {"fitted plant"}
    assert "| gradient (paper rig) | fitted plant | 1 |" in format_rig_rows(rows)


def _one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
    return err


def test_fitted_plant_mistakes_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = ["--out", str(tmp_path / "o")]
    coulomb = str(_plant_file(tmp_path, coulomb={"value": 0.01, "sd": 0.002}))
    assert "no such file" in _one_line_exit_2(["sim", "rig", "--plant", str(tmp_path / "none.json"), *out],
                                              capsys)
    other_unit = tmp_path / "volts.json"
    doc = json.loads(Path(coulomb).read_text())
    doc["torque_unit"] = "V"
    for entry in doc["parameters"].values():
        entry["unit"] = entry["unit"].replace("N*m", "V")
    other_unit.write_text(json.dumps(doc))
    assert "not N*m" in _one_line_exit_2(["sim", "rig", "--plant", str(other_unit), *out], capsys)
    # the event-level engine asked for a plant it cannot simulate (the default is the SIH stack)
    assert "coulomb" in _one_line_exit_2(["sim", "sweep", "--plant", coulomb, "--engine", "native", *out],
                                         capsys)
    assert "--bounds box" in _one_line_exit_2(
        ["sim", "sweep", "--plant", str(_plant_file(tmp_path)), "--bounds", "box", *out], capsys)
    assert "--springs and --plant" in _one_line_exit_2(
        ["sim", "rig", "--plant", str(_plant_file(tmp_path)), "--springs", *out], capsys)
    assert "--draws" in _one_line_exit_2(["sim", "laws", "--draws", "0", *out], capsys)
    unfit = _plant_file(tmp_path, inertia={"value": None})
    assert "did not identify inertia" in _one_line_exit_2(["sim", "sweep", "--plant", str(unfit), *out],
                                                         capsys)


def test_plant_file_values_are_what_the_draws_centre_on(tmp_path: Path) -> None:
    plant: PlantFile = read_plant_json(_plant_file(tmp_path, inertia={"sd": 0.0},
                                                   gravity_moment={"sd": 0.0}, viscous={"sd": 0.0}))
    assert {p.inertia for p in draw_plants(plant, 10, seed=0)} == {0.17}

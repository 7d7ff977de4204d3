"""``legswing fit``: the plant model, plant.json and the fit on recordings made with the model."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from legswing.host.analysis.fit import CsvColumns, held_torque, read_recording, stale_samples
from legswing.host.cli.main import main
from legswing.sim.plant import RigConfig, TickPlant
from legswing.sim.plant_fit import REMOVAL_STATISTIC_MIN, FitOptions, Recording, fit_plant
from legswing.sim.plant_model import (
    PARAMETER_NAMES,
    PlantFileError,
    PlantParameters,
    parameter_fields,
    plant_document,
    read_plant_json,
    simulate,
    write_plant_json,
)
from legswing.sim.plant_swings import turning_points
from legswing.sim.plant_synthetic import (
    RIG_LIKE,
    balanced_recording,
    bang_bang_recording,
    quantised,
    synthetic_recording,
)
from legswing.sim.plant_whiteness import ljung_box_p

DT = 2e-3  # 500 Hz keeps each fit to about a second


def test_model_without_extra_terms_is_the_tick_plant() -> None:
    # the same RK4 as sim/plant.py: with tau_c = theta0 = d = 0 the two agree to rounding
    p = PlantParameters(inertia=0.18125, gravity_moment=3.4335, viscous=0.02, stiffness=0.1)
    torque = np.r_[np.full(300, 0.8), np.zeros(700)]
    theta, omega = simulate(p, 0.3, 0.0, torque, 1e-3)
    tick = TickPlant(dataclasses.replace(RigConfig().pendulum(), stiffness=0.1), 0.3, 0.0,
                     dt=1e-3, substeps=1)
    ref = np.array([tick.step(float(u)) for u in torque])
    assert np.max(np.abs(theta[1:] - ref[:, 0])) < 1e-12
    assert np.max(np.abs(omega[1:] - ref[:, 1])) < 1e-11
    assert parameter_fields() == PARAMETER_NAMES


def test_fit_recovers_the_parameters_of_a_noisy_recording() -> None:
    p = dataclasses.replace(RIG_LIKE, stiffness=0.0)
    recs = [synthetic_recording(p, 8.0, dt=DT, seed=s, name=f"seed{s}") for s in (1, 2)]  # fitted together
    res = fit_plant(recs, FitOptions())
    got = res.parameters
    assert res.inertia_identified and not res.not_identified
    assert got.inertia == pytest.approx(p.inertia, rel=0.01)
    assert got.gravity_moment == pytest.approx(p.gravity_moment, rel=0.01)
    assert got.viscous == pytest.approx(p.viscous, rel=0.1)
    assert got.coulomb == pytest.approx(p.coulomb, rel=0.1)
    assert got.torque_delay == pytest.approx(p.torque_delay, abs=0.5e-3)
    assert res.rms_theta < 3e-3


def test_a_term_that_does_not_matter_is_flagged() -> None:
    p = dataclasses.replace(RIG_LIKE, coulomb=0.0, stiffness=0.0)
    res = fit_plant([synthetic_recording(p, 12.0, dt=DT, seed=4)], FitOptions())
    assert "coulomb" in res.terms_without_effect
    assert "viscous" not in res.terms_without_effect
    assert res.parameters.coulomb == 0.0 and res.sd["coulomb"] is None  # held at zero, refitted


def test_bang_bang_torque_in_phase_with_the_rate_leaves_inertia_unidentified() -> None:
    p = dataclasses.replace(RIG_LIKE, torque_delay=0.0, stiffness=0.0)
    res = fit_plant([bang_bang_recording(p, 10.0, dt=DT)], FitOptions())
    assert not res.inertia_identified
    assert {"inertia", "gravity_moment", "viscous", "coulomb", "stiffness"} <= set(res.not_identified)
    assert res.values()["inertia"] is None
    ratio = res.ratios["gravity_moment/inertia"]["value"]
    assert ratio == pytest.approx(p.gravity_moment / p.inertia, rel=0.01)


def test_pulse_end_from_its_duration_or_midway_between_reports() -> None:
    nan = math.nan
    reported = np.array([0.0, nan, 2.0, nan, nan, nan, 2.0, nan, nan, nan, nan, 0.0])
    acted = np.array([0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0], bool)
    # the pulse starts exactly on its acted tick; it ended somewhere in ticks 7..11: at 9
    assert held_torque(reported, acted).tolist() == [0, 0, 2, 2, 2, 2, 2, 2, 2, 0, 0, 0]
    # a pulse of 5 ticks (the run's t_s) ends at tick 7, which the reports allow
    assert held_torque(reported, acted, 5).tolist() == [0, 0, 2, 2, 2, 2, 2, 0, 0, 0, 0, 0]
    # a duration the reports contradict (still on at tick 6) falls back to midway
    assert held_torque(reported, acted, 3).tolist() == [0, 0, 2, 2, 2, 2, 2, 2, 2, 0, 0, 0]


def _document() -> dict[str, object]:
    return plant_document({n: getattr(RIG_LIKE, n) for n in PARAMETER_NAMES},
                          {n: 0.001 for n in PARAMETER_NAMES}, 0.05)


def test_plant_json_round_trip_and_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "plant.json"
    write_plant_json(path, _document())
    assert read_plant_json(path).parameters_or_error() == RIG_LIKE
    with pytest.raises(FileExistsError):
        write_plant_json(path, _document())


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["parameters"].pop("inertia"), "parameter 'inertia' missing"),
    (lambda d: d["parameters"]["inertia"].update(value=-1.0), "inertia.value must be > 0"),
    (lambda d: d["parameters"]["torque_delay"].update(value=-0.001), "torque_delay.value must be >= 0"),
    (lambda d: d["parameters"]["viscous"].update(unit="N*m"), "viscous.unit is 'N*m'"),
    (lambda d: d["parameters"].update(mass={}), "unknown parameter 'mass'"),
    (lambda d: d.update(coulomb_smoothing=0), "coulomb_smoothing must be a number > 0"),
    (lambda d: d.update(model="x"), "model 'x' is not"),
])
def test_plant_json_reader_rejects_bad_files_in_one_line(tmp_path: Path, change, message) -> None:  # type: ignore[no-untyped-def]
    doc = json.loads(json.dumps(_document()))
    change(doc)
    path = tmp_path / "plant.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(PlantFileError) as err:
        read_plant_json(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_unidentified_plant_cannot_be_simulated(tmp_path: Path) -> None:
    doc = _document()
    doc["parameters"]["inertia"]["value"] = None  # type: ignore[index]
    path = tmp_path / "plant.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(PlantFileError, match="did not identify inertia"):
        read_plant_json(path).parameters_or_error()


def test_cli_fits_a_csv_and_writes_a_new_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = synthetic_recording(dataclasses.replace(RIG_LIKE, stiffness=0.0), 5.0, dt=DT, seed=5)
    csv = tmp_path / "other_lab.csv"
    t = DT * np.arange(len(rec.theta))
    data = np.column_stack([t, rec.theta, rec.omega, rec.torque])
    rows = "\n".join(",".join(repr(float(x)) for x in row) for row in data)
    csv.write_text("time,angle,rate,tau\n" + rows + "\n")
    args = [str(csv), "--out", str(tmp_path / "fits"), "--time", "time", "--angle", "angle",
            "--rate", "rate", "--torque", "tau"]
    assert main(["fit", *args]) == 0
    assert main(["fit", *args]) == 0
    folders = sorted((tmp_path / "fits").iterdir())
    assert len(folders) == 2  # a second fit never overwrites the first
    plant = read_plant_json(folders[0] / "plant.json")
    assert plant.values["inertia"] == pytest.approx(RIG_LIKE.inertia, rel=0.02)
    assert (folders[0] / "fit.png").stat().st_size > 0
    assert (folders[0] / "fit_energy.png").stat().st_size > 0  # energy per swing
    swings = plant.extra["residuals"]["per_swing"]
    assert len(swings) >= 5 and {"energy_measured", "energy_predicted", "peak_rate_measured_rad_s",
                                 "peak_rate_predicted_rad_s", "theta_rms_rad"} <= set(swings[0])
    assert plant.extra["residuals_white"] is True
    assert all("white_p" in w for w in plant.extra["residuals"]["per_window"])
    assert "inertia:" in capsys.readouterr().out


def test_cli_errors_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "x.csv"
    csv.write_text("a,b\n1,2\n")
    assert main(["fit", str(csv), "--out", str(tmp_path)]) == 2
    assert main(["fit", str(csv), "--out", str(tmp_path), "--time", "a", "--angle", "b",
                 "--rate", "c", "--torque", "d"]) == 2
    assert main(["fit", str(tmp_path / "missing"), "--out", str(tmp_path)]) == 2
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert main(["fit", str(empty), "--out", str(tmp_path), "--time", "a", "--angle", "b",
                 "--rate", "c", "--torque", "d"]) == 2
    assert main(["fit", str(csv), "--out", str(tmp_path), "--time", "a", "--angle", "b",
                 "--rate", "b", "--torque", "a", "--torque-limit", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("legswing fit: ") for line in err)
    assert "no column 'c'" in err[1]
    assert "--torque-limit must be > 0" in err[4]


# ---- what real recordings do to a naive fitter (issue 21, Build 2's list) ----------------

SIMPLE = dataclasses.replace(RIG_LIKE, torque_delay=0.0, stiffness=0.0)
HOLD_K = FitOptions(fixed={"stiffness": 0.0})  # 10 s of small swings cannot tell k from G


def _late(rec, samples: int = 1):  # type: ignore[no-untyped-def]
    """The torque as a recorder that logs it ``samples`` late shows it."""
    return dataclasses.replace(rec, torque=np.concatenate([np.zeros(samples), rec.torque[:-samples]]))


def test_torque_logged_one_sample_late_is_retimed_not_fitted_as_friction() -> None:
    rec = synthetic_recording(SIMPLE, 10.0, dt=DT, seed=3)
    res = fit_plant([_late(rec)], HOLD_K)
    # d >= 0 alone pins d at 0 and moves c instead (6d6c1be; docs/lab/2026-12-21-fit-real.md)
    assert res.torque_retimed_s == pytest.approx(DT)
    assert res.parameters.viscous == pytest.approx(SIMPLE.viscous, rel=0.05)
    assert res.parameters.inertia == pytest.approx(SIMPLE.inertia, rel=0.005)


def test_drive_limit_clips_recorded_torque_overshoot() -> None:
    limit = 1.0
    truth = synthetic_recording(SIMPLE, 10.0, dt=DT, seed=6)  # pulses up to 1.5: the drive gave 1.0
    delivered = np.clip(truth.torque, -limit, limit)
    th, om = simulate(SIMPLE, 0.5, 0.0, delivered, DT)
    rng = np.random.default_rng(6)
    rec = dataclasses.replace(truth, theta=th[:-1] + rng.normal(0, 1e-3, len(delivered)),
                              omega=om[:-1] + rng.normal(0, 1e-2, len(delivered)))
    res = fit_plant([rec], dataclasses.replace(HOLD_K, torque_limit=limit))
    assert res.torque_clipped_samples == int(np.count_nonzero(np.abs(truth.torque) > limit)) > 0
    assert res.parameters.inertia == pytest.approx(SIMPLE.inertia, rel=0.01)
    assert res.parameters.gravity_moment == pytest.approx(SIMPLE.gravity_moment, rel=0.01)


def test_closed_loop_balancing_near_the_top_is_left_out_and_reported() -> None:
    free = synthetic_recording(SIMPLE, 8.0, dt=DT, seed=7, name="free")
    top = balanced_recording(SIMPLE, 4.0, dt=DT, seed=7)
    res = fit_plant([free, top], HOLD_K)
    unstable = {name for name, _ in res.windows_unstable}
    assert unstable == {"balanced"}  # every window of the balanced run, none of the free one
    assert sum(1 for name, _ in res.windows_unstable if name == "balanced") >= 3
    assert res.parameters.inertia == pytest.approx(SIMPLE.inertia, rel=0.01)
    assert res.parameters.gravity_moment == pytest.approx(SIMPLE.gravity_moment, rel=0.01)


def test_unknown_external_torque_is_found_and_left_out() -> None:
    rec = synthetic_recording(SIMPLE, 12.0, dt=DT, seed=8)
    push = np.zeros(len(rec.torque))
    at = int(6.3 / DT)
    push[at : at + int(0.3 / DT)] = 1.0  # a hand: the plant feels it, the log does not
    th, om = simulate(SIMPLE, 0.5, 0.0, rec.torque + push, DT)
    rng = np.random.default_rng(8)
    pushed = dataclasses.replace(rec, theta=th[:-1] + rng.normal(0, 1e-3, len(push)),
                                 omega=om[:-1] + rng.normal(0, 1e-2, len(push)))
    res = fit_plant([pushed], HOLD_K)
    left = [start for _, start in res.windows_left_out]
    assert left and all(start * DT <= 6.6 and start * DT + 1.0 >= 6.3 for start in left)
    assert res.parameters.inertia == pytest.approx(SIMPLE.inertia, rel=0.01)


def test_a_model_missing_a_term_is_flagged_by_whiteness_a_right_one_is_not() -> None:
    springy = dataclasses.replace(SIMPLE, stiffness=0.6)
    rec = synthetic_recording(springy, 10.0, dt=DT, seed=3)
    assert not fit_plant([rec], HOLD_K).residuals_white  # k held at 0 where the plant has one
    right = fit_plant([synthetic_recording(SIMPLE, 10.0, dt=DT, seed=3)], HOLD_K)
    assert right.residuals_white
    assert all("white_p" in w for w in right.window_rms)


def test_a_spring_no_plant_has_must_earn_its_place_by_refit() -> None:
    # 10 s of swings below 1 rad: corr(G, k) -0.98; 6d6c1be kept k = 0.36 +- 0.16 (2.2 sd)
    # and G came out -10.7 %; refitted without k the error rises by what the noise explains (with
    # the window starts corrected, k's sd is honest and the 2-sd rule may drop it before any refit)
    rec = synthetic_recording(SIMPLE, 10.0, dt=DT, seed=3)
    res = fit_plant([rec], FitOptions())
    assert "stiffness" in res.terms_without_effect and res.parameters.stiffness == 0.0
    assert res.removal_tested.get("stiffness", 0.0) < REMOVAL_STATISTIC_MIN
    assert res.parameters.gravity_moment == pytest.approx(SIMPLE.gravity_moment, rel=0.01)


def test_a_real_spring_survives_the_refit_test() -> None:
    springy = dataclasses.replace(SIMPLE, stiffness=0.3)  # about 4 sd on this record
    res = fit_plant([synthetic_recording(springy, 10.0, dt=DT, seed=3)], FitOptions())
    assert "stiffness" not in res.terms_without_effect
    assert res.removal_tested["stiffness"] > REMOVAL_STATISTIC_MIN
    assert res.parameters.stiffness == pytest.approx(0.3, rel=0.1)
    assert res.parameters.gravity_moment == pytest.approx(SIMPLE.gravity_moment, rel=0.01)


def test_ljung_box_p_is_uniform_on_white_noise_and_small_on_a_curve() -> None:
    rng = np.random.default_rng(0)
    p = np.array([ljung_box_p(rng.normal(size=50)) for _ in range(400)])
    assert 0.005 < np.mean(p < 0.05) < 0.1  # about 5 %
    assert ljung_box_p(np.sin(np.linspace(0, 3, 50)) + 0.1 * rng.normal(size=50)) < 1e-6


def _csv(path: Path, t: np.ndarray, theta: np.ndarray, omega: np.ndarray, torque: np.ndarray) -> None:
    rows = "\n".join(",".join(repr(float(x)) for x in r) for r in np.column_stack([t, theta, omega, torque]))
    path.write_text("t,th,om,tau\n" + rows + "\n")


def test_csv_with_irregular_steps_stale_repeats_and_quantisation(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    dt = 2e-3
    rec = synthetic_recording(SIMPLE, 10.0, dt=dt, seed=9, theta_noise=2e-4, omega_noise=5e-3)
    t = dt * np.arange(len(rec.theta)) + rng.uniform(-0.3, 0.3, len(rec.theta)) * dt  # jitter
    theta = quantised(rec.theta, 2 * np.pi / 4096)  # a 12-bit encoder
    omega = quantised(rec.omega, 0.02)
    torque = quantised(rec.torque, 0.01)
    stale = rng.random(len(t)) < 0.05  # the recorder repeats the last sample
    stale[0] = False
    for i in np.flatnonzero(stale):
        theta[i], omega[i] = theta[i - 1], omega[i - 1]
    csv = tmp_path / "other_lab.csv"
    _csv(csv, t, theta, omega, torque)
    found = stale_samples(t, theta, omega)
    moving = stale & (np.abs(omega) * np.r_[dt, np.diff(t)] > 2 * 2 * np.pi / 4096)
    assert moving.sum() > 100 and found[moving].all()  # every repeat the rate says is stale
    assert not found[~stale].any()  # a quantised angle that did not move a count is a sample
    got = read_recording(csv, CsvColumns("t", "th", "om", "tau"))  # stale rows left out, resampled
    res = fit_plant([got], HOLD_K)
    assert res.parameters.inertia == pytest.approx(SIMPLE.inertia, rel=0.01)
    assert res.parameters.gravity_moment == pytest.approx(SIMPLE.gravity_moment, rel=0.01)


def test_turning_points_ignore_noise_at_rest() -> None:
    t = np.arange(0, 4, 1e-3)
    omega = np.where(t < 3, np.cos(2 * np.pi * t), 0.0) + np.random.default_rng(0).normal(0, 0.05, len(t))
    cuts = turning_points(omega, 0.3)
    # the sign changes of cos(2 pi t), 0.25 .. 2.75 s; none in the noise at rest after 3 s
    assert np.allclose(np.array(cuts) * 1e-3, [0.25, 0.75, 1.25, 1.75, 2.25, 2.75], atol=0.03)


def test_inertia_is_judged_on_the_windows_fitted_not_on_those_left_out() -> None:
    # the balanced run's kicks vary apart from the state, but its windows are left out:
    # the bang-bang windows that remain fix G/I only
    p = dataclasses.replace(SIMPLE, coulomb=0.0)
    res = fit_plant([bang_bang_recording(p, 8.0, dt=DT), balanced_recording(p, 4.0, dt=DT, seed=2)],
                    HOLD_K)
    assert {name for name, _ in res.windows_unstable} == {"balanced"}
    assert not res.inertia_identified and res.values()["inertia"] is None
    ratio = res.ratios["gravity_moment/inertia"]["value"]
    assert ratio == pytest.approx(p.gravity_moment / p.inertia, rel=0.01)


def test_a_recording_balanced_throughout_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match="no window an open-loop replay can follow") as err:
        fit_plant([balanced_recording(SIMPLE, 4.0, dt=DT, seed=3)], HOLD_K)
    assert "\n" not in str(err.value)


def _pumped_through_a_100_hz_imu(p: PlantParameters, seed: int, seconds: float = 40.0) -> Recording:
    """The identify trial's shape on the exact model: four pulses of 0.5 G fired just before the
    negative turning point, then a free decay; theta and theta' sampled at 100 Hz with the twin's
    IMU noise (sim/imu.py ImuConfig), quantised, interpolated onto the 1 kHz grid as the reader does."""
    dt, every = 1e-3, 10
    n = int(round(seconds / dt))
    rng = np.random.default_rng(seed)
    u, th, om = np.zeros(n), np.zeros(n + 1), np.zeros(n + 1)
    th[0] = p.angle_offset
    pulses, on_until, level = 1, 300, round(0.5 * p.gravity_moment, 1)  # the first from rest
    for i in range(n):  # each later pulse decided on the state, tick by tick, as the trial does
        if i < on_until:
            u[i] = level
        elif pulses < 4 and -0.6 < om[i] < 0.0 and i > on_until + 500 and th[i] < p.angle_offset:
            on_until, pulses, u[i] = i + 300, pulses + 1, level
        a, b = simulate(p, th[i], om[i], u[i : i + 1], dt)
        th[i + 1], om[i + 1] = a[1], b[1]
    lsb = math.pi / 180.0 / 16.0
    t = np.arange(n) * dt
    ts = t[::every]
    th_s = quantised(th[:-1:every] + rng.normal(0.0, 0.005, ts.size), lsb)
    om_s = quantised(om[:-1:every] + rng.normal(0.0, 0.05, ts.size), lsb)
    return Recording(f"imu{seed}", dt, np.interp(t, ts, th_s), np.interp(t, ts, om_s), u)


def test_a_noisy_start_state_does_not_bend_the_friction_pair() -> None:
    # box2 of bench/bench_identify_twin.py: a measured window start off by the IMU's rate noise
    # (0.05 rad/s) biased c low and tau_c high (mean of 4 seeds -5 %, +15 %; G +7 % on one)
    p = PlantParameters(inertia=0.08622, gravity_moment=1.8823, viscous=0.0329, coulomb=0.025,
                        angle_offset=-0.0244)
    got = [fit_plant([_pumped_through_a_100_hz_imu(p, s)], FitOptions()).parameters for s in range(4)]
    assert np.mean([g.viscous for g in got]) == pytest.approx(p.viscous, rel=0.03)
    assert np.mean([g.coulomb for g in got]) == pytest.approx(p.coulomb, rel=0.08)
    assert max(abs(g.gravity_moment / p.gravity_moment - 1.0) for g in got) < 0.02

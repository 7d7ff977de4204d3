"""The one plant (firmware/lib/legswing_plant/.../tick_plant.hpp) through the binding.

    I theta'' = u(t - d) - c theta' - tau_c tanh(theta'/eps) - G sin(theta - theta0) - k theta

Each term against an independent high-accuracy solution (SciPy's DOP853 at
rtol 1e-12); its libm-free tanh against libm; the drive and the delay of the
SIH plant; the fit's window simulator against its numpy reference; and the
twin's ``--plant PLANT.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from legswing import _native
from legswing.host.twin.options import TwinError, TwinOptions, build_setup
from legswing.host.twin.sih_setup import pack_setup
from legswing.host.twin.twin import run_twin
from legswing.sim.imu import ImuConfig
from legswing.sim.pendulum import Pendulum
from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PlantParameters,
    simulate_windows,
    simulate_windows_reference,
)
from tests.plant_files import FITTED, write_plant

EPS = DEFAULT_COULOMB_SMOOTHING
BASE = PlantParameters(inertia=0.1, gravity_moment=1.2)
TERMS = {  # one term switched on at a time, each large enough to matter over 2 s
    "viscous": {"viscous": 0.05},
    "coulomb": {"coulomb": 0.08},
    "angle_offset": {"angle_offset": 0.3},
    "stiffness": {"stiffness": 0.4},
    "all": {"viscous": 0.02, "coulomb": 0.03, "angle_offset": -0.2, "stiffness": 0.1},
}


def _ulps(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.spacing(np.abs(b))))


def test_tanh_within_three_ulp_of_libm_and_odd() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate([np.linspace(-25.0, 25.0, 200_001), rng.uniform(-1e-3, 1e-3, 50_000),
                        rng.uniform(-1e-12, 1e-12, 1000), np.array([0.1733, 0.3466, 22.0, 1e300])])
    y = _native.det_tanh(x)
    assert _ulps(y, np.tanh(x)) <= 3.0  # expm1 (1 ulp), t + 2 and the division
    assert (_native.det_tanh(-x) == -y).all()  # odd, bit for bit
    edge = _native.det_tanh(np.array([math.inf, -math.inf, math.nan, -0.0]))
    assert edge[0] == 1.0 and edge[1] == -1.0 and math.isnan(edge[2])
    assert edge[3] == 0.0 and math.copysign(1.0, edge[3]) < 0.0


def _exact(p: PlantParameters, x0: tuple[float, float], segments: list[tuple[float, float]]
           ) -> np.ndarray:
    """(theta, omega) after each piecewise-constant torque segment (duration, torque)."""
    def rhs(_t: float, y: np.ndarray, u: float) -> list[float]:
        th, om = y
        acc = (u - p.viscous * om - p.coulomb * math.tanh(om / EPS)
               - p.gravity_moment * math.sin(th - p.angle_offset) - p.stiffness * th) / p.inertia
        return [om, acc]

    y = np.array(x0, dtype=float)
    out = []
    for duration, u in segments:
        sol = solve_ivp(rhs, (0.0, duration), y, args=(u,), method="DOP853", rtol=1e-12,
                        atol=1e-13)
        y = sol.y[:, -1]
        out.append(y.copy())
    return np.array(out)


SEGMENTS = [(0.4, 0.5), (0.4, -0.3), (0.8, 0.0), (0.4, 0.2)]  # s, N*m: 2 s


@pytest.mark.parametrize("term", list(TERMS))
def test_each_term_against_an_independent_solution(term: str) -> None:
    p = dataclasses.replace(BASE, **TERMS[term])
    dt = 1e-3
    torque = np.concatenate([np.full(round(d / dt), u) for d, u in SEGMENTS])[None, :]
    th, om = simulate_windows(p.as_array(), np.array([0.4]), np.array([0.0]), torque, dt, EPS)
    ends = np.cumsum([round(d / dt) for d, _ in SEGMENTS])
    exact = _exact(p, (0.4, 0.0), SEGMENTS)
    assert np.max(np.abs(th[0, ends] - exact[:, 0])) < 1e-9
    assert np.max(np.abs(om[0, ends] - exact[:, 1])) < 1e-8


def _block(p: PlantParameters, initial: tuple[float, float], **config: float) -> bytes:
    firmware = {"gear_ratio": 1.0, "motor_min": -100.0, "motor_max": 100.0, **config}
    one_way = bool(firmware.pop("one_way", 0.0))
    limit = firmware.pop("motor_limit", None)
    return pack_setup(p, initial, ImuConfig(), firmware, one_way, coulomb_smoothing=EPS,
                      motor_limit=limit)


def _run_sih_plant(block: bytes, motor: np.ndarray) -> np.ndarray:
    plant = _native.SihPlant(block)
    plant.release()
    return np.array([plant.step(float(u)) for u in motor])


@pytest.mark.parametrize("delay_ticks", [0.0, 3.0, 7.4])
def test_the_tick_plant_delays_its_torque_by_d(delay_ticks: float) -> None:
    """A torque step seen d later; a fractional d splits the tick (sim/plant_model.py delayed_torque)."""
    dt = 1e-3
    p = dataclasses.replace(BASE, **TERMS["all"], torque_delay=delay_ticks * dt)
    motor = np.concatenate([np.zeros(100), np.full(400, 0.5), np.zeros(500)])
    got = _run_sih_plant(_block(p, (0.4, 0.0)), motor)
    d = delay_ticks * dt
    exact = _exact(p, (0.4, 0.0), [(0.1 + d, 0.0), (0.4, 0.5), (0.5 - d, 0.0)])
    # whole ticks: exact; a split tick holds the mean torque (the exact impulse, moved within it)
    tol = 1e-8 if delay_ticks == int(delay_ticks) else 2e-5
    assert np.max(np.abs(got[-1] - exact[-1])) < tol
    # and not the undelayed plant: the delay is visible
    if delay_ticks:
        undelayed = _exact(p, (0.4, 0.0), [(0.1, 0.0), (0.4, 0.5), (0.5, 0.0)])
        assert np.max(np.abs(got[-1] - undelayed[-1])) > 1e-4


def test_the_drive_limits_the_motor_and_the_cable_only_pulls() -> None:
    p = BASE
    motor = np.array([0.5, 2.0, -0.5, -2.0])
    plant = _native.SihPlant(_block(p, (0.0, 0.0), gear_ratio=7.0, motor_limit=0.3, one_way=1.0,
                                    motor_min=0.0, motor_max=1.0))
    assert [plant.joint_torque(u) for u in motor] == [7.0 * 0.3, 7.0 * 0.3, 0.0, 0.0]
    two_way = _native.SihPlant(_block(p, (0.0, 0.0), gear_ratio=7.0, motor_limit=0.3))
    assert two_way.joint_torque(-2.0) == pytest.approx(-2.1)


def test_the_paper_pendulum_is_the_special_case_bit_for_bit() -> None:
    """tau_c = theta0 = d = 0: the same bits as the paper's pendulum.hpp RK4 (plant_rk4_step)."""
    pend = Pendulum.point_mass(1.889, 0.0889)
    motor = 0.7 * np.sin(np.arange(2000) * 0.004)
    got = _run_sih_plant(_block(PlantParameters.of_pendulum(pend), (0.1, 2.0)), motor)
    th, om = 0.1, 2.0
    for k, u in enumerate(motor):
        for _ in range(10):
            th, om = _native.plant_rk4_step(pend.inertia, pend.gravity_moment, pend.damping,
                                            pend.stiffness, th, om, float(u), 1e-4)
        assert (th, om) == tuple(got[k]), k


def test_the_window_simulator_is_its_numpy_reference() -> None:
    rng = np.random.default_rng(2)
    w, n = 6, 400
    rows = np.tile(dataclasses.replace(BASE, **TERMS["all"]).as_array(), (w, 1))
    rows[:, 0] *= rng.uniform(0.8, 1.2, w)  # each window its own plant (the fit's Jacobian)
    th0, om0 = rng.uniform(-1, 1, w), rng.uniform(-3, 3, w)
    torque = rng.uniform(-0.5, 0.5, (w, n))
    for stride in (1, 4, 7):
        a = simulate_windows(rows, th0, om0, torque, 1e-3, EPS, stride)
        b = simulate_windows_reference(rows, th0, om0, torque, 1e-3, EPS, stride)
        assert a[0].shape == b[0].shape == (w, n // stride + 1)
        assert np.max(np.abs(a[0] - b[0])) < 1e-12 and np.max(np.abs(a[1] - b[1])) < 1e-11
    one = simulate_windows(rows[0], th0, om0, torque, 1e-3, EPS)  # (7,): one plant for all
    assert one[0].shape == (w, n + 1)


# ---- the twin's --plant PLANT.json -------------------------------------------------------


def test_a_plant_json_is_the_rigs_drive_with_that_pendulum(tmp_path: Path) -> None:
    setup = build_setup(TwinOptions(plant=str(write_plant(tmp_path / "p.json"))))
    assert setup.plant == PlantParameters(**FITTED)
    assert setup.one_way and setup.firmware_config == {} and setup.preset_plant == "rig"
    theta, omega = setup.initial  # at rest where gravity and the springs balance
    assert omega == 0.0 and 0.0 < theta < FITTED["angle_offset"]
    assert abs(1.2 * math.sin(theta - 0.02) + 0.05 * theta) < 1e-15
    assert setup.coulomb_smoothing == EPS


@pytest.mark.parametrize("target", ["native", "odrive"])
def test_a_twin_swings_a_fitted_plant(tmp_path: Path, target: str) -> None:
    """Both device families run the one plant from the same block, and the run verifies."""
    path = write_plant(tmp_path / "p.json")
    res = run_twin(TwinOptions(plant=str(path), swings=2, seed=3, target=target), tmp_path)
    assert res.verify_ok, res.verify_text
    assert res.swings == 2
    twin = json.loads((res.run / "twin.json").read_text())
    assert twin["plant_model"] == {**FITTED, "coulomb_smoothing": EPS}


@pytest.mark.parametrize(("values", "unit", "message"), [
    ({"coulomb": None}, "N*m", "did not identify coulomb"),
    ({}, "count", "torque is in 'count', not N\\*m"),
    ({"torque_delay": 0.5}, "N*m", "beyond the simulated drive"),
    ({"coulomb": -0.1}, "N*m", "coulomb must be >= 0"),
])
def test_a_plant_json_the_twin_cannot_run_is_one_clear_error(
        tmp_path: Path, values: dict[str, float | None], unit: str, message: str) -> None:
    path = write_plant(tmp_path / "p.json", unit, **values)
    with pytest.raises(TwinError, match=message):
        build_setup(TwinOptions(plant=str(path)))


def test_plant_json_errors_on_the_command_line(tmp_path: Path) -> None:
    path = write_plant(tmp_path / "p.json", inertia=None)
    (tmp_path / "bad.json").write_text("{")
    for plant, message in ((str(path), "did not identify inertia"),
                           (str(tmp_path / "bad.json"), "not JSON"),
                           ("nowhere.json", "unknown plant 'nowhere.json' (no such file)")):
        r = subprocess.run([sys.executable, "-m", "legswing", "twin", "--plant", plant,
                            "--out", str(tmp_path / "runs")], capture_output=True, text=True,
                           timeout=120, cwd=tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    with pytest.raises(TwinError, match="--mass and --damping"):
        build_setup(TwinOptions(plant=str(write_plant(tmp_path / "q.json")), mass=0.3))


def test_the_served_twin_serves_a_fitted_plant(tmp_path: Path) -> None:
    """``twin --serve --plant PLANT.json``: the same setup as the twin's, served in real time."""
    from legswing.host.twin.serve import serve

    path = str(write_plant(tmp_path / "p.json"))
    assert serve(TwinOptions(plant=path), seconds=0.2) > 0
    with pytest.raises(TwinError, match="did not identify stiffness"):
        serve(TwinOptions(plant=str(write_plant(tmp_path / "q.json", stiffness=None))), seconds=0.2)

"""The twin end to end: firmware binding -> pty -> `legswing log` -> run folder -> verify.

Real processes and a real pseudo-terminal; nothing is mocked. Expected
values: the run must verify bit for bit (reference implementation, exact),
lose no frame, and the controller must pull the paper plant's +30 % start
error down (paper Sec. 4.1, Fig. 4a).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from legswing.host.device.param_plan import UnreachableParams, plan_changes
from legswing.host.run.read import read_run
from legswing.host.twin.twin import TwinError, TwinOptions, build_setup, run_twin
from legswing.sim.motor import MotorConfig
from legswing.sim.reference.params import PARAM_IDS, Params, set_param
from legswing.sim.rig import rig_params


def test_twin_end_to_end(tmp_path: Path) -> None:
    res = run_twin(TwinOptions(swings=8, seed=1, variant="2Mo-2Me-2Ad"), tmp_path)
    assert res.verify_ok, res.verify_text
    assert res.dropped == 0 and res.damaged == 0
    assert res.frames == res.frames_sent  # every frame the firmware sent reached disk
    assert res.swings == 8
    for name in ("ticks.csv", "run.json", "raw.bin", "twin.json", "fig7_error_torque.png",
                 "fig8_estimates.png"):
        assert (res.run / name).stat().st_size > 0, name
    run = read_run(res.run)
    # the parameters reached the firmware through the host's commands
    assert run.sidecar["params"]["variant"] == 2 and run.sidecar["params"]["z0"] == Params().z0
    assert run.rows == 5 * res.frames  # every tick of every frame is a row
    # from +30 % the 2Ad controller reaches the noise floor in a few swings (paper Fig. 4c)
    assert res.mean_abs_error_last5_pct is not None and res.mean_abs_error_last5_pct < 2.0
    twin = json.loads((res.run / "twin.json").read_text())
    assert twin["verify_ok"] is True and twin["dropped_frames"] == 0


def test_same_seed_same_device_data(tmp_path: Path) -> None:
    a = run_twin(TwinOptions(swings=2, seed=7, plant="rig"), tmp_path / "a")
    b = run_twin(TwinOptions(swings=2, seed=7, plant="rig"), tmp_path / "b")
    c = run_twin(TwinOptions(swings=2, seed=8, plant="rig"), tmp_path / "c")
    assert (a.run / "ticks.csv").read_bytes() == (b.run / "ticks.csv").read_bytes()
    assert (a.run / "twin.json").read_bytes() == (b.run / "twin.json").read_bytes()
    assert (a.run / "ticks.csv").read_bytes() != (c.run / "ticks.csv").read_bytes()


def test_realtime_is_paced_to_the_wall_clock(tmp_path: Path) -> None:
    res = run_twin(TwinOptions(swings=1, speed="realtime"), tmp_path)
    assert res.verify_ok and res.dropped == 0
    assert res.wall_seconds >= 0.9 * res.sim_seconds


@pytest.mark.parametrize(
    ("opts", "message"),
    [
        (TwinOptions(plant="moon"), "unknown plant"),
        (TwinOptions(variant="3Mo"), "unknown variant"),
        (TwinOptions(swings=0), "at least 1"),
        (TwinOptions(mass=-1.0), "--mass must be"),
        (TwinOptions(params={"lambda_a": 3.0}), "LAMBDA"),
    ],
)
def test_bad_options_are_clear_errors(opts: TwinOptions, message: str) -> None:
    with pytest.raises(TwinError, match=message):
        build_setup(opts)


def test_param_plan_reaches_the_rig_set_through_valid_sets() -> None:
    target = rig_params(MotorConfig())
    p = Params()
    plan = plan_changes(p, target)
    for name, value in plan:  # each step accepted by the validator, as the firmware does
        p, status = set_param(p, PARAM_IDS[name], value)
        assert status == 0, (name, value, status)
    assert p == target


def test_param_plan_reports_an_unreachable_set() -> None:
    # b1's interval cannot flip sign one value at a time: it would contain 0
    target = Params(b1=-0.2, b1_lo=-0.3, b1_hi=-0.1)
    with pytest.raises(UnreachableParams, match="b1"):
        plan_changes(Params(), target)

"""The identification trial (ident = 1) in the core: its pulses, its end, its checks.

The reference core swings a rig-like pendulum in closed loop (RK4 at 1 kHz,
a 100 Hz IMU without noise); the native core, fed the same inputs, must
give the same bytes. Expected values: the trial's rules (ident.hpp) and
the reference, exact.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from legswing.sim.motor import MotorConfig
from legswing.sim.reference import core as ref
from legswing.sim.reference.autogen.codes import Mode
from legswing.sim.reference.errors import ErrorBit
from legswing.sim.reference.params import PARAM_IDS, Params, ParamStatus, validate
from legswing.sim.rig import rig_params
from tests.core_drive import ROW, run_native, run_reference

INERTIA, G, C = 0.18125, 3.4335, 0.1  # rig at 0.5 kg, damped so that the decay is short


def ident_params(**kw: Any) -> Params:
    base = rig_params(MotorConfig())
    p = dataclasses.replace(base, ident=1, ident_torque=2.0, ident_pulse_s=0.25, ident_pulses=8,
                            ident_omega=0.6, ident_amp=0.8, ident_end_amp=0.3, ident_max_s=60.0)
    return dataclasses.replace(p, **kw)


def _accel(th: float, om: float, u: float) -> float:
    return (u - C * om - G * math.sin(th)) / INERTIA


def closed_loop(p: Params, ticks: int, estop_at: int | None = None
                ) -> tuple[list[tuple[Any, ...]], list[ref.Output]]:
    """The reference core on the pendulum; the script that replays its inputs, its outputs."""
    s = ref.new_state(p)
    th, om, h = 0.0, 0.0, 1e-3
    script: list[tuple[Any, ...]] = []
    outs: list[ref.Output] = []
    meas = (0.0, 0.0)
    u = 0.0
    for k in range(ticks):
        if k == 20:
            script.append(("start",))
            assert ref.core_start(s, p) == 0
        if estop_at is not None and k == estop_at:
            script.append(("estop",))
            ref.core_estop(s)
        fresh = k % 10 == 0
        if fresh:
            meas = (th, om)
        t_us = 1000 * (k + 1)
        o = ref.core_step(p, s, t_us, meas[0], meas[1], fresh, 0)
        script.append(("tick", t_us, meas[0], meas[1], fresh, 0))
        outs.append(o)
        u = o.u_applied
        a1 = _accel(th, om, u)
        a2 = _accel(th + 0.5 * h * om, om + 0.5 * h * a1, u)
        a3 = _accel(th + 0.5 * h * (om + 0.5 * h * a1), om + 0.5 * h * a2, u)
        a4 = _accel(th + h * (om + 0.5 * h * a2), om + h * a3, u)
        th += h / 6.0 * (om + 2 * (om + 0.5 * h * a1) + 2 * (om + 0.5 * h * a2) + om + h * a3)
        om += h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    return script, outs


def test_the_trial_pulses_then_decays_and_ends_by_itself() -> None:
    p = ident_params()
    script, outs = closed_loop(p, 40_000)
    starts = [k for k, o in enumerate(outs) if o.acted]
    assert len(starts) == p.ident_pulses
    assert starts[0] == 20  # the first tick after the Start: from rest
    for k in starts:
        on = [o.u_applied for o in outs[k:k + 250]]
        assert on == [p.ident_torque] * 250 and outs[k + 250].u_applied == 0.0
    # a pumping pulse (before the negative turning point) spans it: omega_f takes
    # both signs under the torque, so the pulse is not a multiple of sign(omega)
    # (Coulomb) nor of omega (damping); a braking one (after the positive) holds back
    pumps = [k for k in starts[1:] if outs[k].theta_f < 0.0]
    assert pumps
    for k in starts[1:]:
        om = [o.omega_f for o in outs[k:k + 250]]
        assert om[0] < 0.0
        if k in pumps:
            assert max(om) > 0.0, k
    end = next(k for k, o in enumerate(outs) if k > 20 and o.mode == Mode.IDLE)
    assert end < 20 + 1000 * p.ident_max_s
    assert all(o.u_applied == 0.0 and o.mode == Mode.IDLE for o in outs[end:])
    # it ended at a turning point below ident_end_amp, after the last pulse
    assert end > starts[-1] + 250 and abs(outs[end].theta_f) < p.ident_end_amp
    # the pulses reached the amplitude they aim at
    assert max(abs(o.theta_f) for o in outs) >= p.ident_amp
    assert run_reference(p, script) == run_native(p, script)


def test_the_trial_ends_at_ident_max_s_whatever_the_swing() -> None:
    p = ident_params(ident_end_amp=0.0, ident_max_s=3.0)
    script, outs = closed_loop(p, 6000)
    end = next(k for k, o in enumerate(outs) if k > 20 and o.mode == Mode.IDLE)
    assert end == 20 + 3000 + 1  # the first tick more than 3 s after the first pulse
    assert all(o.u_applied == 0.0 for o in outs[end:])
    assert run_reference(p, script) == run_native(p, script)


def test_an_estop_in_a_pulse_zeroes_the_torque_at_once() -> None:
    p = ident_params()
    script, outs = closed_loop(p, 400, estop_at=100)  # the first pulse runs 20 .. 270
    assert outs[99].u_applied == p.ident_torque
    assert all(o.u_applied == 0.0 and o.mode == Mode.FAULT for o in outs[100:])
    assert outs[100].errors & ErrorBit.ESTOP
    assert run_reference(p, script) == run_native(p, script)


def test_a_sensor_fault_in_a_pulse_zeroes_the_torque() -> None:
    p = ident_params()
    script, _ = closed_loop(p, 100)
    script.append(("tick", 101_000, math.nan, 0.0, True, 0))
    rows = [ROW.unpack(r) for r in run_native(p, script) if len(r) == ROW.size]
    assert rows[-2][10] == p.ident_torque and rows[-1][10] == 0.0
    assert rows[-1][-2] == Mode.FAULT
    assert run_reference(p, script) == run_native(p, script)


def test_every_setting_is_checked_only_when_the_trial_is_on() -> None:
    p = ident_params()
    assert validate(p) == ParamStatus.OK
    assert validate(dataclasses.replace(p, ident_torque=p.u_max * 1.01)) == ParamStatus.LIMITS
    assert validate(dataclasses.replace(p, u_min=0.5, ident_torque=0.4)) == ParamStatus.LIMITS
    assert validate(dataclasses.replace(p, ident_end_amp=p.ident_amp)) == ParamStatus.SAFETY
    assert validate(dataclasses.replace(p, ident_amp=p.theta_max)) == ParamStatus.SAFETY
    assert validate(dataclasses.replace(p, ident=2)) == ParamStatus.BAD_ENUM
    assert validate(dataclasses.replace(p, ident_pulses=0)) == ParamStatus.RANGE
    off = dataclasses.replace(p, ident=0, ident_torque=p.u_max * 2.0, ident_end_amp=2.5)
    assert validate(off) == ParamStatus.OK  # not read: the controller runs as before
    # the native core refuses the same sets, status for status
    script: list[tuple[Any, ...]] = [("set", PARAM_IDS["ident_torque"], p.u_max * 1.01),
                                     ("set", PARAM_IDS["ident_end_amp"], 1.0),
                                     ("set", PARAM_IDS["ident_pulses"], 33.0),
                                     ("set", PARAM_IDS["ident"], 0.5)]
    assert run_reference(p, script) == run_native(p, script)
    assert [r[0] for r in run_native(p, script)] == [ParamStatus.LIMITS, ParamStatus.SAFETY,
                                                    ParamStatus.RANGE, ParamStatus.NOT_INTEGER]

"""omega at a crossing from a line fit over the last samples (event_samples >= 3).

The reference detector is exercised directly (its bits equal the C++
detector's: the three-way test below, and the hypothesis scripts of
test_equivalence.py draw event_samples); the noise it removes is measured
on sampled pendulum swings whose true bottom speed is known.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from legswing.host.analysis.replay import run
from legswing.sim.imu import crossing_noise_at, crossing_noise_factor
from legswing.sim.reference.event_detector import EventDetector, detector_update
from legswing.sim.reference.params import Params, ParamStatus, param_values, validate
from legswing.sim.synthetic import swinging_stream
from tests.test_qemu_replay import assert_three_agree

G_OVER_L = 9.81


def _crossing(samples: int, t0_us: int, omega: float, slope: float, curv: float,
              noise: np.ndarray | None = None, step_us: int = 10_000) -> tuple[float, float]:
    """Feed samples of omega(t) = omega + slope x - curv omega x^2 / 2 (x = t - t_c), with
    theta = omega x, crossing at t_c = 4.3 steps after the first of eight samples;
    returns (fitted or interpolated omega, true omega)."""
    d = EventDetector()
    t_c = 4.3 * step_us * 1e-6
    c = None
    detector_update(d, 0.05, t0_us & 0xFFFFFFFF, -0.5, omega, samples, curv)  # arms
    for j in range(8):
        t = (j + 1) * step_us * 1e-6
        x = t - t_c
        w = omega + slope * x - 0.5 * curv * omega * x * x
        if noise is not None:
            w += float(noise[j])
        t_us = (t0_us + (j + 1) * step_us) & 0xFFFFFFFF  # the core's clock wraps
        c = detector_update(d, 0.05, t_us, omega * x, w, samples, curv)
        if c.direction:
            break
    assert c is not None and c.direction == 1
    return c.omega, omega


def test_the_fit_removes_the_curvature_the_interpolation_keeps() -> None:
    """A noise-free bottom of a swing: omega'' = -(g/l) omega. The fit (with the
    same g/l) recovers omega at the crossing to 1e-7; what is left is the
    curvature's own estimate, -(g/l) times the interpolated omega."""
    fitted, true = _crossing(5, 0, 3.14, -0.15, G_OVER_L)
    interpolated, _ = _crossing(2, 0, 3.14, -0.15, G_OVER_L)
    assert abs(fitted - true) < 1e-3 * abs(interpolated - true)
    assert abs(fitted - true) < 1e-7
    # no curvature model (event_curv = 0): a straight line through a curve reads low
    straight, _ = _crossing(5, 0, 3.14, -0.15, 0.0)
    bent, _ = _crossing(5, 0, 3.14, -0.15, G_OVER_L)
    assert straight != bent


def test_too_few_samples_or_a_long_span_keep_the_interpolation() -> None:
    interpolated, _ = _crossing(2, 0, 3.14, 0.0, G_OVER_L)
    # 6 samples reach the crossing (5 before it, the arming one included, and the one after)
    assert _crossing(8, 0, 3.14, 0.0, G_OVER_L)[0] == interpolated
    # 40 ms between samples: 5 samples span 0.16 s > 0.1 s
    slow_interp, _ = _crossing(2, 0, 3.14, 0.0, G_OVER_L, step_us=40_000)
    assert _crossing(5, 0, 3.14, 0.0, G_OVER_L, step_us=40_000)[0] == slow_interp
    # the microsecond clock wraps inside the window: elapsed times stay right
    wrapped, _ = _crossing(5, 2**32 - 25_000, 3.14, -0.15, G_OVER_L)
    assert wrapped == _crossing(5, 0, 3.14, -0.15, G_OVER_L)[0]
    assert wrapped != _crossing(2, 2**32 - 25_000, 3.14, -0.15, G_OVER_L)[0]


def test_the_fit_averages_the_samples_noise_as_its_model_says() -> None:
    """Gaussian noise on each sample, crossings at random phases: the sd of the
    fitted omega over the interpolated one is the fit's variance formula's
    (crossing_noise_factor averages it over the phase; here the phase is 0.3)."""
    rng = np.random.default_rng(5)
    errors: dict[int, list[float]] = {2: [], 4: []}
    for _ in range(3000):
        noise = 0.01 * rng.standard_normal(8)
        for n in errors:
            got, true = _crossing(n, 0, 3.14, 0.0, G_OVER_L, noise)
            errors[n].append(got - true)
    sd = {n: float(np.std(e)) for n, e in errors.items()}
    # this fixture's crossing sits at 0.3 of the last step: the factors at that phase
    expected = crossing_noise_at(4, 0.3) / crossing_noise_at(2, 0.3)
    assert abs(sd[4] / sd[2] - expected) < 0.05, (sd, expected)
    assert sd[4] < 0.85 * sd[2]
    assert abs(float(np.mean(errors[4]))) < 3 * sd[4] / math.sqrt(3000)


def test_crossing_noise_factor() -> None:
    assert math.isclose(crossing_noise_factor(2), math.sqrt(2.0 / 3.0), rel_tol=1e-5)
    assert crossing_noise_factor(8) < crossing_noise_factor(4) < crossing_noise_factor(2)


def test_event_samples_is_validated() -> None:
    for value in (1, 9):
        p = dataclasses.replace(Params(), event_samples=value)
        assert validate(p) == ParamStatus.RANGE
    p = dataclasses.replace(Params(), event_curv=-1.0)
    assert validate(p) == ParamStatus.RANGE
    from legswing import _native

    assert _native.validate(param_values(dataclasses.replace(Params(), event_samples=9))) == int(
        ParamStatus.RANGE)


def test_fitted_events_bit_exact_on_the_cortex_m7_under_qemu() -> None:
    """The fit at every crossing of a noisy swing, python / native / QEMU, bit for bit;
    its z differs from the interpolation's (the fit ran)."""
    stream = swinging_stream(8000, seed=11, amplitude=1.1, period_s=0.8, noise=0.01)
    base = Params(law=1, meas_filter=1)
    for samples, curv in ((8, 9.81), (3, 0.0)):
        p = dataclasses.replace(base, event_samples=samples, event_curv=curv)
        fitted = assert_three_agree(p, stream, f"event fit {samples} samples, curv {curv}")
        plain = run("python", dataclasses.replace(base, event_samples=2), stream)
        events = np.flatnonzero(fitted["event"] != 0)
        assert len(events) > 10
        assert np.count_nonzero(fitted["z"][events] != plain["z"][events]) > 0.9 * len(events)


def test_the_twin_fits_on_the_paper_plant_with_the_new_laws_only() -> None:
    from legswing.host.twin.twin import EVENT_SAMPLES, TwinOptions, build_setup

    setup = build_setup(TwinOptions())
    paper = setup.params
    assert paper.event_samples == EVENT_SAMPLES >= 3
    # its filter's r is the fit's noise (in z units: dz/domega = m l^2 omega0), not the interpolation's
    omega0 = math.sqrt(2.0 * paper.z0 / (paper.m_hat * paper.l_hat ** 2))
    r = paper.m_hat * paper.l_hat ** 2 * omega0 * crossing_noise_factor(EVENT_SAMPLES) * \
        setup.imu.omega_noise_sd
    assert math.isclose(paper.kf_r_sd, r, rel_tol=1e-12)
    assert build_setup(TwinOptions(plant="rig")).params.event_samples == 2
    assert build_setup(TwinOptions(law="gradient")).params.event_samples == 2

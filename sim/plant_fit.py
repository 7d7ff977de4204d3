"""Fit :data:`legswing.sim.plant_model.MODEL` to recordings of theta, theta' and torque.

Two stages, each on every recording at once:

1. Equation error (linear least squares): theta'' from a smoothed derivative
   of theta' regressed on [u, theta', tanh(theta'/eps), sin theta, cos theta,
   theta] (sin(theta - theta0) expands to sin/cos), for every whole-sample
   delay up to ``max_delay_s``; the delay with the smallest residual wins.
   Only a start: the derivative amplifies noise and the delay is a whole sample.
2. Simulation error (scipy ``least_squares``): the recording cut into windows;
   each window integrated from its measured start state under the recorded
   torque (:func:`legswing.sim.plant_model.simulate_windows`), theta and
   theta' compared (each scaled by its spread in the data). d >= 0 is a bound,
   not a hope: a torque logged one sample late would otherwise fit d < 0.

Standard errors come from the Jacobian at the optimum, s^2 (J'J)^-1, times
the residuals' correlation time along a window (they are one smooth error
curve per window, not independent draws); still approximate.

What the data cannot tell is said, not hidden:

- I is not identified when the torque is (almost) a function of the state
  the regression already has (e.g. bang-bang torque in phase with theta'):
  then the fit holds I = 1 and reports G/I, c/I and k/I (``ratios``; tau_c/I
  is confounded with the torque then); I, G, c, tau_c and k get no value;
- parameters in a direction the Jacobian cannot see (a near-null singular
  vector) are ``not_identified``;
- a window whose theta RMS is ``outlier_factor`` times the median is left
  out and the fit repeated (an unknown external torque, a start the
  open-loop replay cannot follow); the windows left out are listed;
- a term whose value is within two standard errors of zero is listed in
  ``terms_without_effect``: removing it would change nothing the data shows;
  it is then held at zero and the rest fitted again;
- a term strongly correlated with I or G (a spring k with G) must earn
  its place by refit: fitted again without it, it is kept only if the
  windows' simulation error rises more than the noise explains (a
  likelihood-ratio test, :func:`removal_statistic`); its sd alone cannot
  say, the neighbour absorbs or lends it;
- residuals that are not white (:mod:`legswing.sim.plant_whiteness`) flag a
  model that misses something the data show.

What real recordings do to a naive fitter, handled before stage 2
(docs/fit.md has the list and the why): a torque logged late is re-timed
(:func:`torque_lateness`); a torque beyond the drive's limit is clipped
(``torque_limit``); windows an open-loop replay cannot follow (balanced
near the top) are left out (:func:`unstable_windows`), judged with the
start and again with the fit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from legswing.sim.plant_model import (
    DEFAULT_COULOMB_SMOOTHING,
    PARAMETER_NAMES,
    PlantParameters,
    simulate_windows,
)
from legswing.sim.plant_whiteness import (
    WHITENESS_STEP_S,
    WINDOW_P_MIN,
    ljung_box_p,
    not_white,
    without_start_error,
)

# Terms that may be zero in a plant; I and G never are.
OPTIONAL_TERMS: tuple[str, ...] = ("viscous", "coulomb", "angle_offset", "torque_delay", "stiffness")
SCALED_BY_INERTIA: tuple[str, ...] = ("gravity_moment", "viscous", "coulomb", "stiffness")
# Torque variance left unexplained by the state regressors below which I is not identified
# (bang-bang in phase with a noisy theta': 0.015; random pulses: 0.8).
TORQUE_INDEPENDENCE_MIN = 0.05
# Smallest / largest singular value of the column-scaled Jacobian below which a direction is
# blind (I and G under bang-bang torque: 4e-5; G against k on 10 s of small swings: 5e-3).
CONDITION_MIN = 1e-3
# |correlation| with I or G (terms every plant has) above which an optional term's own sd no
# longer tells whether the data need it (G against a spurious k below 1.2 rad: -0.96): such a
# term is tested by refit. Not c against tau_c: both can be real, and a refit without either
# leaves the other to stand in for it (a real tau_c of 0.02 N*m went that way on the twin).
CORRELATED = 0.9
ALWAYS_PRESENT: tuple[str, ...] = ("inertia", "gravity_moment")
# The rise in the simulation error, in noise variances of one independent sample, a term must buy
# to be kept: chi^2 with one degree of freedom at p = 0.001 (spurious springs on synthetic
# swings scored 5.1; a real k = 0.3 on 10 s, 20; k = 0.6, 300).
REMOVAL_STATISTIC_MIN = 10.83


@dataclass(frozen=True)
class Recording:
    """One recording on a uniform time grid (the reader resamples it)."""

    name: str
    dt: float  # s
    theta: np.ndarray  # rad, angle zero at the bottom, counter-clockwise positive
    omega: np.ndarray  # rad/s
    torque: np.ndarray  # recording's unit, held over each sample
    valid: np.ndarray | None = None  # samples to compare against (False: stale or left out)

    def mask(self) -> np.ndarray:
        return np.ones(self.theta.shape, bool) if self.valid is None else self.valid


@dataclass
class FitOptions:
    coulomb_smoothing: float = DEFAULT_COULOMB_SMOOTHING  # eps (rad/s)
    window_s: float = 1.0  # simulation-error window (s)
    step_s: float = 0.004  # RK4 step of the fit's simulation, a whole number of samples (s)
    max_delay_s: float = 0.03  # largest torque delay searched and allowed (s)
    derivative_s: float = 0.02  # Savitzky-Golay window for theta'' (s)
    fixed: dict[str, float] = field(default_factory=dict)  # parameters held, e.g. {"stiffness": 0}
    max_nfev: int = 60  # least_squares evaluations (each one simulation per free parameter)
    drop_terms_without_effect: bool = True  # refit with them held at zero
    left_out: frozenset[tuple[str, int]] = frozenset()  # windows (recording, start sample) not fitted
    outlier_factor: float = 5.0  # a window this many times the median window RMS is left out
    max_retime_s: float = 0.01  # torque logged up to this late is re-timed (at least one sample)
    torque_limit: float | None = None  # the drive's limit: a recorded torque beyond it is clipped
    unstable_gain: float = 10.0  # a window that grows a start-state error this much is left out
    # each window's start state corrected by least squares (its error curves projected out of the
    # residuals): a measured start is off by the sensor's noise, and that error, carried through
    # the window, otherwise bends the friction pair (docs/fit.md). Off by default until the
    # spring's loss of power it costs (a real k = 0.3 on 10 s then fails the refit test) is settled.
    fit_start_state: bool = True


@dataclass
class FitResult:
    parameters: PlantParameters  # the optimum (I = 1 if I was not identified)
    sd: dict[str, float | None]
    correlations: dict[str, dict[str, float]]
    inertia_identified: bool
    not_identified: list[str]
    terms_without_effect: list[str]
    ratios: dict[str, dict[str, float | None]]  # X/I when I was not identified
    start: PlantParameters  # the equation-error start
    window_rms: list[dict[str, float | int | str]]  # per window: recording, t0, theta and omega RMS
    rms_theta: float  # rad, over all compared samples
    rms_omega: float  # rad/s
    nfev: int
    windows_left_out: list[tuple[str, int]] = field(default_factory=list)  # (recording, start sample)
    sd_inflation: float = 1.0  # variance factor for the residuals' correlation along a window
    windows_unstable: list[tuple[str, int]] = field(default_factory=list)  # open loop cannot follow
    torque_retimed_s: float = 0.0  # the recorded torque was moved this much earlier (logged late)
    torque_clipped_samples: int = 0  # samples beyond FitOptions.torque_limit, clipped to it
    windows_not_white: int = 0  # windows whose residuals fail the whiteness test
    residuals_white: bool = True  # False: the model leaves structure in the residuals (plant_whiteness)
    cost: float = 0.0  # sum of the squared scaled residuals at the optimum
    noise_variance: float = 0.0  # s^2: cost per degree of freedom
    removal_tested: dict[str, float] = field(default_factory=dict)  # term -> removal_statistic

    def values(self) -> dict[str, float | None]:
        """The values for plant.json: None where not identified."""
        v = {n: getattr(self.parameters, n) for n in PARAMETER_NAMES}
        return {n: (None if n in self.not_identified else x) for n, x in v.items()}


# ---- stage 1: equation error -------------------------------------------------------------


def _local_quadratic(x: np.ndarray, dt: float, window_s: float, deriv: int) -> np.ndarray:
    """Savitzky-Golay (quadratic, centred) value or first derivative; edges padded with the end value.

    Written out (np.convolve) rather than scipy.signal: that import alone costs ~1 s.
    """
    half = max(2, int(round(window_s / dt / 2)))
    half = min(half, max(1, (len(x) - 1) // 2))
    k = np.arange(-half, half + 1, dtype=float)
    vander = np.column_stack([np.ones_like(k), k, k * k])
    coef = np.linalg.pinv(vander)[deriv]  # the fitted polynomial's value (0) or slope (1) at k = 0
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    out = np.convolve(padded, coef[::-1], mode="valid")
    return np.asarray(out / dt if deriv == 1 else out)


def _smoothed(rec: Recording, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(theta', theta'') smoothed by a local quadratic fit."""
    return (_local_quadratic(rec.omega, rec.dt, window_s, 0),
            _local_quadratic(rec.omega, rec.dt, window_s, 1))


def _regressors(theta: np.ndarray, omega: np.ndarray, eps: float) -> np.ndarray:
    return np.column_stack([omega, np.tanh(omega / eps), np.sin(theta), np.cos(theta), theta])


def equation_error(recs: Sequence[Recording], opts: FitOptions,
                   keep: Sequence[np.ndarray] | None = None) -> tuple[PlantParameters, float]:
    """The linear start and how much of the torque's variance the state does not explain.

    ``keep``: per recording, the samples to regress on (the windows the fit
    uses: a torque that varies apart from the state only in windows left out
    does not identify I in the others).
    """
    max_shift = max(0, int(opts.max_delay_s / recs[0].dt))
    shift, beta, u, x = _shift_regression(recs, opts, range(max_shift + 1), keep)
    # the torque's own part: what of u the state regressors cannot explain
    x1 = np.column_stack([x, np.ones(len(u))])
    g, *_ = np.linalg.lstsq(x1, u, rcond=None)
    var_u = float(np.var(u))
    independence = float(np.var(u - x1 @ g)) / var_u if var_u > 0 else 0.0
    b_u = beta[0]
    inertia = 1.0 / b_u if independence > TORQUE_INDEPENDENCE_MIN and b_u > 0 else 1.0
    b = beta[1:] * inertia
    return PlantParameters(
        inertia=inertia,
        gravity_moment=float(math.hypot(b[2], b[3])),
        viscous=float(-b[0]),
        coulomb=float(-b[1]),
        angle_offset=float(math.atan2(b[3], -b[2])),
        torque_delay=shift * recs[0].dt,
        stiffness=float(-b[4]),
    ), independence


def _shift_regression(recs: Sequence[Recording], opts: FitOptions, shifts: Sequence[int],
                      keep: Sequence[np.ndarray] | None = None,
                      ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """theta'' regressed on the torque shifted by each of ``shifts`` samples and the state.

    Returns the best shift (smallest residual), its coefficients [u, state...],
    the torque so shifted and the state regressors. A negative shift moves
    the torque earlier: a torque logged that many samples late.
    """
    eps = opts.coulomb_smoothing
    rows_x, rows_u, rows_a = [], [], []
    reach = max(abs(m) for m in shifts)
    edge = reach + int(opts.derivative_s / recs[0].dt) + 1
    for k, rec in enumerate(recs):
        omega, alpha = _smoothed(rec, opts.derivative_s)
        rows = np.zeros(len(rec.theta), bool)
        rows[edge : len(rec.theta) - edge] = True
        if keep is not None:
            rows &= keep[k]
        rows_x.append(_regressors(rec.theta[rows], omega[rows], eps))
        rows_a.append(alpha[rows])
        rows_u.append(np.stack([np.roll(rec.torque, m)[rows] for m in shifts]))
    x = np.vstack(rows_x)
    a = np.concatenate(rows_a)
    u_all = np.concatenate(rows_u, axis=1)
    best: tuple[float, int, np.ndarray] | None = None
    for i in range(u_all.shape[0]):
        design = np.column_stack([u_all[i], x])
        beta, *_ = np.linalg.lstsq(design, a, rcond=None)
        sse = float(np.sum((design @ beta - a) ** 2))
        if best is None or sse < best[0]:
            best = (sse, i, beta)
    assert best is not None
    _, i, beta = best
    return int(shifts[i]), beta, u_all[i], x


def torque_lateness(recs: Sequence[Recording], opts: FitOptions) -> int:
    """Samples by which the torque was logged late (0 if not): the equation error's best shift.

    A torque logged late acts before the log shows it, a negative delay; d >= 0
    would then pin d at 0 and move c and I instead, so the torque is re-timed
    by this before the fit.
    """
    late = max(1, int(round(opts.max_retime_s / recs[0].dt)))
    # searched against the delays d >= 0 allows too: re-timed only when earlier beats them all
    shift, *_ = _shift_regression(recs, opts, range(-late, int(opts.max_delay_s / recs[0].dt) + 1))
    return max(0, -shift)


def retimed(recs: Sequence[Recording], samples: int) -> list[Recording]:
    """Each recording's torque moved ``samples`` earlier (the last value held at the end)."""
    if samples <= 0:
        return list(recs)
    return [dataclasses.replace(r, torque=np.concatenate([r.torque[samples:],
                                                          np.full(samples, r.torque[-1])]))
            for r in recs]


def clipped(recs: Sequence[Recording], limit: float | None) -> tuple[list[Recording], int]:
    """Torque beyond the drive's ``limit`` clipped to it (what the drive delivered), and how many samples."""
    if limit is None:
        return list(recs), 0
    count = sum(int(np.count_nonzero(np.abs(r.torque) > limit)) for r in recs)
    return [dataclasses.replace(r, torque=np.clip(r.torque, -limit, limit)) for r in recs], count


# ---- stage 2: simulation error -----------------------------------------------------------


@dataclass(frozen=True)
class _Windows:
    rec_index: np.ndarray  # (W,)
    start: np.ndarray  # (W,) sample index of each window's start in its recording
    theta: np.ndarray  # (W, N+1) measured
    omega: np.ndarray
    mask: np.ndarray  # (W, N+1) compared samples
    torque: np.ndarray  # every recording's torque, end to end
    offset: np.ndarray  # (W,) where the window's recording starts in ``torque``
    length: np.ndarray  # (W,) that recording's length
    n: int  # samples per window
    stride: int  # samples per RK4 step; theta, omega and mask are at these steps

    def delayed(self, delay_samples: float) -> np.ndarray:
        """(W, N): the torque each window sees under a delay (see plant_model.delayed_torque)."""
        m = int(math.floor(delay_samples))
        f = delay_samples - m
        j = self.start[:, None] + np.arange(self.n)[None, :]
        last = self.length[:, None] - 1
        i0 = self.offset[:, None] + np.clip(j - m, 0, last)
        i1 = self.offset[:, None] + np.clip(j - m - 1, 0, last)
        return np.asarray((1.0 - f) * self.torque[i0] + f * self.torque[i1])


def _windows(recs: Sequence[Recording], opts: FitOptions) -> _Windows:
    dt = recs[0].dt
    stride = _stride(dt, opts)
    n = max(2, int(round(opts.window_s / dt / stride))) * stride
    ri, st, th, om, mk = [], [], [], [], []
    offsets = np.cumsum([0] + [len(r.torque) for r in recs])
    for k, rec in enumerate(recs):
        valid = rec.mask()
        # window starts from the smoothed state: a noisy start would bias every window
        omega_s, _ = _smoothed(rec, opts.derivative_s)
        theta_s = _smoothed_theta(rec, opts.derivative_s)
        # the smoothing's half width in from the start: the padded edge biases the state there
        first = int(round(opts.derivative_s / dt)) + 1
        for s in range(first, len(rec.theta) - n, n):
            if (rec.name, s) in opts.left_out:
                continue
            ri.append(k)
            st.append(s)
            t_w = rec.theta[s : s + n + 1 : stride].copy()
            o_w = rec.omega[s : s + n + 1 : stride].copy()
            t_w[0], o_w[0] = theta_s[s], omega_s[s]
            m_w = valid[s : s + n + 1 : stride].copy()
            m_w[0] = False  # the start is the (smoothed) measured state itself
            th.append(t_w)
            om.append(o_w)
            mk.append(m_w)
    if not st:
        raise ValueError(f"no window of {opts.window_s:g} s fits in the recordings: record longer")
    rec_index = np.array(ri)
    return _Windows(rec_index, np.array(st), np.array(th), np.array(om), np.array(mk),
                    np.concatenate([r.torque for r in recs]), offsets[rec_index],
                    np.array([len(recs[k].torque) for k in ri]), n, stride)


def _kept_samples(recs: Sequence[Recording], opts: FitOptions) -> list[np.ndarray]:
    """Per recording: the samples inside the windows the fit uses."""
    win = _windows(recs, opts)
    keep = [np.zeros(len(r.theta), bool) for r in recs]
    for k, s in zip(win.rec_index, win.start):
        keep[int(k)][int(s) : int(s) + win.n + 1] = True
    return keep


def _stride(dt: float, opts: FitOptions) -> int:
    return max(1, int(round(opts.step_s / dt)))


def _smoothed_theta(rec: Recording, window_s: float) -> np.ndarray:
    return _local_quadratic(rec.theta, rec.dt, window_s, 0)


def _simulate_sets(sets: np.ndarray, win: _Windows, dt: float,
                   eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Every window under each of S parameter sets (S, 7) in one integration: (S, W, N+1)."""
    s_count, w = len(sets), len(win.start)
    u = np.concatenate([win.delayed(q[PARAMETER_NAMES.index("torque_delay")] / dt) for q in sets])
    rows = np.repeat(sets, w, axis=0)
    th, om = simulate_windows(rows, np.tile(win.theta[:, 0], s_count),
                              np.tile(win.omega[:, 0], s_count), u, dt, eps, win.stride)
    return th.reshape(s_count, w, -1), om.reshape(s_count, w, -1)


def fit_plant(recs: Sequence[Recording], opts: FitOptions | None = None) -> FitResult:
    """Fit every recording together (they share dt); see the module docstring.

    Terms without effect in the first fit are then held at zero and the rest
    refitted once (with ``opts.drop_terms_without_effect``): a free term the
    data cannot see only lends its uncertainty to its neighbours (k to G).
    """
    opts = opts or FitOptions()
    if not recs:
        raise ValueError("no recording to fit")
    if any(abs(r.dt - recs[0].dt) > 1e-9 * recs[0].dt for r in recs):
        raise ValueError("recordings with different sample steps: resample them to one")
    recs, clipped_samples = clipped(recs, opts.torque_limit)
    late = torque_lateness(recs, opts)
    recs = retimed(recs, late)
    start, _ = equation_error(recs, opts)
    unstable = unstable_windows(_physical(start), recs, opts)
    if len(unstable) == len(_windows(recs, opts).start):
        raise ValueError("no window an open-loop replay can follow (balanced near the top "
                         "throughout?): record free swings or pulses from the bottom")
    opts = dataclasses.replace(opts, left_out=opts.left_out | unstable)
    result = _fit_refined(recs, opts)
    # judged again with the fitted plant: the linear start can be tens of % off in G/I
    more = unstable_windows(result.parameters, recs, opts) - set(result.windows_left_out)
    if more:
        unstable |= more
        opts = dataclasses.replace(opts, left_out=opts.left_out | more)
        result = _fit_refined(recs, opts)
    result.windows_unstable = sorted(unstable)
    result.torque_retimed_s = late * recs[0].dt
    result.torque_clipped_samples = clipped_samples
    return result


def _fit_refined(recs: Sequence[Recording], opts: FitOptions) -> FitResult:
    """The fit, again without the windows it could not follow, again without the terms of no effect."""
    first = _fit_once(recs, opts)
    first.windows_left_out = sorted(opts.left_out)
    outliers = _outlier_windows(first, recs, opts)
    if outliers:
        opts = dataclasses.replace(opts, left_out=opts.left_out | outliers)
        first = _fit_once(recs, opts)
        first.windows_left_out = sorted(opts.left_out)
    drop = [n for n in first.terms_without_effect if n not in opts.fixed]
    if not opts.drop_terms_without_effect:
        return first
    if not drop:
        return _removal_tested(recs, opts, first)
    held = dataclasses.replace(opts, fixed={**opts.fixed, **{n: 0.0 for n in drop}})
    second = _held_at_zero(_fit_once(recs, held), first, drop)
    return _removal_tested(recs, held, second)


def _held_at_zero(reduced: FitResult, before: FitResult, held: Sequence[str]) -> FitResult:
    """``reduced`` (fitted with ``held`` at zero) carrying what ``before`` found and counted."""
    reduced.windows_left_out = before.windows_left_out
    reduced.terms_without_effect = sorted(set(held) | set(before.terms_without_effect)
                                          | set(reduced.terms_without_effect),
                                          key=PARAMETER_NAMES.index)
    reduced.removal_tested = {**before.removal_tested, **reduced.removal_tested}
    reduced.nfev += before.nfev
    return reduced


def removal_statistic(full: FitResult, reduced: FitResult) -> float:
    """How much the simulation error rose when a term was held at zero, in units the noise explains.

    Twice the log-likelihood ratio of Gaussian residuals: the rise in the sum
    of squares over s^2, divided by the residuals' correlation time (a
    window's error is one smooth curve: a rise spread over tau correlated
    samples is worth one independent one). chi^2(1) if the term is not there.
    """
    per_sample = full.noise_variance * full.sd_inflation
    return (reduced.cost - full.cost) / per_sample if per_sample > 0 else math.inf


def _correlated_terms(result: FitResult, opts: FitOptions) -> list[str]:
    """Optional terms still free whose correlation with I or G hides whether they matter.

    Least significant (|value| / sd) first.
    """
    out = []
    for n in OPTIONAL_TERMS:
        if n in opts.fixed or n in result.removal_tested or n in result.not_identified:
            continue
        sd = result.sd.get(n)
        if sd is None or not result.correlations.get(n):
            continue
        with_present = [abs(c) for m, c in result.correlations[n].items() if m in ALWAYS_PRESENT]
        if max(with_present, default=0.0) >= CORRELATED:
            out.append((abs(getattr(result.parameters, n)) / sd if sd > 0 else math.inf, n))
    return [n for _, n in sorted(out)]


def _removal_tested(recs: Sequence[Recording], opts: FitOptions, full: FitResult) -> FitResult:
    """Each strongly correlated term refitted away: kept only if removal_statistic says it must be."""
    for _ in OPTIONAL_TERMS:  # at most one test per term
        candidates = _correlated_terms(full, opts)
        if not candidates:
            break
        n = candidates[0]
        held = dataclasses.replace(opts, fixed={**opts.fixed, n: 0.0})
        reduced = _fit_once(recs, held)
        stat = removal_statistic(full, reduced)
        full.removal_tested[n] = round(stat, 3)
        if stat >= REMOVAL_STATISTIC_MIN:
            full.nfev += reduced.nfev
            continue
        reduced.removal_tested = dict(full.removal_tested)
        full, opts = _held_at_zero(reduced, full, [n]), held
    return full


def _physical(p: PlantParameters) -> PlantParameters:
    """``p`` with no negative friction (an equation-error start can have some; it would grow errors)."""
    return dataclasses.replace(p, viscous=max(p.viscous, 0.0), coulomb=max(p.coulomb, 0.0))


def _start_sensitivity(q: np.ndarray, win: _Windows, dt: float, eps: float,
                       delta: float = 1e-4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How a start-state error travels along each window: (W, 2, N+1) for theta and for theta'.

    Column 0 of axis 1: a start angle ``delta`` off; column 1: a start rate
    ``delta * wn`` off (wn = sqrt(G/I), the same energy). Divided by delta,
    so a linear oscillator's curves stay within 1. Also returns wn (as an array).
    """
    w = len(win.start)
    wn = math.sqrt(max(abs(q[1] / q[0]), 1e-12))
    u = win.delayed(q[PARAMETER_NAMES.index("torque_delay")] / dt)
    th0, om0 = win.theta[:, 0], win.omega[:, 0]
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging window is an answer here
        th, om = simulate_windows(q, np.concatenate([th0, th0 + delta, th0]),
                                  np.concatenate([om0, om0, om0 + delta * wn]),
                                  np.concatenate([u, u, u]), dt, eps, win.stride)
        base_t, base_o = th[:w], om[:w]
        s_th = np.stack([(th[w:2 * w] - base_t) / delta, (th[2 * w:] - base_t) / delta], axis=1)
        s_om = np.stack([(om[w:2 * w] - base_o) / delta, (om[2 * w:] - base_o) / delta], axis=1)
    return s_th, s_om, np.array(wn)


def unstable_windows(p: PlantParameters, recs: Sequence[Recording],
                     opts: FitOptions) -> frozenset[tuple[str, int]]:
    """Windows an open-loop replay cannot follow: a start-state error grows ``unstable_gain`` times.

    Near the top a pendulum diverges as exp(t sqrt(G/I)) (x55 over 1 s for
    G/I = 16 s^-2): a recording balanced there by a closed loop is the loop's,
    not the plant's, to explain; a replay of its torque from a start measured
    to the sensor's noise ends anywhere. Left out and reported, not fitted.
    """
    dt = recs[0].dt
    win = _windows(recs, opts)
    s_th, s_om, wn = _start_sensitivity(p.as_array(), win, dt, opts.coulomb_smoothing)
    # a window that diverged (inf, NaN) grew without bound
    growth = np.concatenate([np.abs(s_th), np.abs(s_om) / wn], axis=1)
    gain = np.max(np.where(np.isfinite(growth), growth, np.inf), axis=(1, 2))
    return frozenset((recs[int(win.rec_index[j])].name, int(win.start[j]))
                     for j in np.flatnonzero(gain > opts.unstable_gain))


def _outlier_windows(result: FitResult, recs: Sequence[Recording],
                     opts: FitOptions) -> frozenset[tuple[str, int]]:
    """Windows the model cannot follow (a hand, an impact, a bad start): far above the median."""
    rms = np.array([float(w["theta_rms_rad"]) for w in result.window_rms])
    if rms.size < 4:
        return frozenset()
    limit = opts.outlier_factor * float(np.median(rms))
    return frozenset((str(w["recording"]), int(w["start_sample"]))
                     for w, r in zip(result.window_rms, rms) if r > limit)


def _fit_once(recs: Sequence[Recording], opts: FitOptions) -> FitResult:
    from scipy.optimize import least_squares

    if not recs:
        raise ValueError("no recording to fit")
    dt = recs[0].dt
    if any(abs(r.dt - dt) > 1e-9 * dt for r in recs):
        raise ValueError("recordings with different sample steps: resample them to one")
    eps = opts.coulomb_smoothing
    start, independence = equation_error(recs, opts, _kept_samples(recs, opts))
    inertia_identified = independence > TORQUE_INDEPENDENCE_MIN
    fixed = dict(opts.fixed)
    if not inertia_identified:
        fixed["inertia"] = 1.0
    free = [n for n in PARAMETER_NAMES if n not in fixed]
    free_index = [PARAMETER_NAMES.index(n) for n in free]
    lo = {"inertia": 1e-12, "gravity_moment": 0.0, "viscous": 0.0, "coulomb": 0.0,
          "angle_offset": -math.pi, "torque_delay": 0.0, "stiffness": -np.inf}
    hi = {"angle_offset": math.pi, "torque_delay": opts.max_delay_s}
    if not inertia_identified:
        # with I held, tau_c also absorbs the torque's part in phase with theta' (1/I - 1) u
        lo["coulomb"] = -np.inf
    lower = np.array([lo[n] for n in free])
    upper = np.array([hi.get(n, np.inf) for n in free])
    base = start.as_array()
    for n, v in fixed.items():
        base[PARAMETER_NAMES.index(n)] = v
    # the finite-difference step of each parameter: relative, with a floor for terms near zero
    g0 = max(abs(start.gravity_moment), 1e-9)
    typical = {"inertia": abs(base[0]), "gravity_moment": g0, "viscous": 0.01 * g0,
               "coulomb": 0.01 * g0, "angle_offset": 0.01, "torque_delay": 1e-3,
               "stiffness": 0.01 * g0}
    x0 = np.array([base[i] for i in free_index])
    span = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    x0 = np.clip(x0, lower + 1e-6 * span, upper - 1e-6 * span)
    win = _windows(recs, opts)
    s_th = float(np.std(win.theta)) or 1.0
    s_om = float(np.std(win.omega)) or 1.0
    mask = win.mask

    def full(x: np.ndarray) -> np.ndarray:
        q = base.copy()
        q[free_index] = x
        return q

    def residual_sets(sets: np.ndarray) -> np.ndarray:
        th, om = _simulate_sets(sets, win, dt, eps)
        e_th, e_om = (th - win.theta) / s_th, (om - win.omega) / s_om
        if opts.fit_start_state:
            e_th, e_om = _start_error_removed(sets[0], win, dt, eps, e_th, e_om, s_th, s_om)
        r = np.concatenate([e_th[:, mask], e_om[:, mask]], axis=1)
        return np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3)

    cache: dict[bytes, np.ndarray] = {}

    def steps(x: np.ndarray) -> np.ndarray:
        h = 1e-6 * np.maximum(np.abs(x), [typical[n] for n in free])
        return np.where(x + h > upper, -h, h)  # stay inside the bounds

    def evaluate(x: np.ndarray) -> np.ndarray:
        # the point and its finite-difference neighbours in one integration
        h = steps(x)
        sets = np.vstack([full(x)] + [full(x + h[i] * np.eye(len(x))[i]) for i in range(len(x))])
        r = residual_sets(sets)
        cache.clear()
        cache[x.tobytes()] = r
        return r

    def fun(x: np.ndarray) -> np.ndarray:
        r = cache.get(x.tobytes())
        return (r if r is not None else evaluate(x))[0]

    def jac(x: np.ndarray) -> np.ndarray:
        r = cache.get(x.tobytes())
        if r is None:
            r = evaluate(x)
        return ((r[1:] - r[0]) / steps(x)[:, None]).T

    sol = least_squares(fun, x0, jac=jac, bounds=(lower, upper), x_scale="jac",
                        max_nfev=opts.max_nfev, method="trf",
                        ftol=1e-10, xtol=1e-10, gtol=1e-10)
    p = PlantParameters.from_array(full(sol.x))
    jmat = jac(sol.x)
    m, k = jmat.shape
    start_dof = 2 * len(win.start) if opts.fit_start_state else 0  # two start values per window
    s2 = 2.0 * float(sol.cost) / max(1, m - k - start_dof)
    col = np.linalg.norm(jmat, axis=0)
    col = np.where(col > 0, col, 1.0)
    jn = jmat / col
    _, sv, vt = np.linalg.svd(jn, full_matrices=False)
    blind = set()
    for s_i, v in zip(sv, vt):
        if s_i < CONDITION_MIN * sv[0]:
            blind |= {free[i] for i in np.flatnonzero(np.abs(v) > 0.3)}
    th_fit, om_fit = _simulate_sets(p.as_array()[None, :], win, dt, eps)
    e_th, e_om = th_fit[0] - win.theta, om_fit[0] - win.omega
    if opts.fit_start_state:
        e3_th, e3_om = _start_error_removed(p.as_array(), win, dt, eps, e_th[None] / s_th,
                                            e_om[None] / s_om, s_th, s_om)
        e_th, e_om = e3_th[0] * s_th, e3_om[0] * s_om
    inflation = max(_correlation_time(e_th, mask), _correlation_time(e_om, mask))
    cov_n = np.linalg.pinv(jn.T @ jn, rcond=1e-12) * s2 * inflation
    cov = cov_n / np.outer(col, col)
    sd_free = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    sd: dict[str, float | None] = {n: None for n in PARAMETER_NAMES}
    for i, n in enumerate(free):
        sd[n] = float(sd_free[i])
    # held parameters keep sd None: not measured
    corr: dict[str, dict[str, float]] = {}
    denom = np.outer(sd_free, sd_free)
    with np.errstate(divide="ignore", invalid="ignore"):
        cc = np.where(denom > 0, cov / denom, 0.0)
    for i, a in enumerate(free):
        corr[a] = {b: round(float(cc[i, j]), 4) for j, b in enumerate(free) if j != i}
    not_identified = sorted(blind, key=PARAMETER_NAMES.index)
    ratios: dict[str, dict[str, float | None]] = {}
    if not inertia_identified:
        not_identified = sorted(set(not_identified) | {"inertia", *SCALED_BY_INERTIA},
                                key=PARAMETER_NAMES.index)
        for n in ("gravity_moment", "viscous", "stiffness"):  # coulomb: confounded with u
            ratios[f"{n}/inertia"] = {"value": getattr(p, n), "sd": sd[n]}
    without_effect = [n for n in OPTIONAL_TERMS
                      if n in free and n not in blind and sd[n] is not None
                      and abs(getattr(p, n)) <= 2.0 * float(sd[n] or 0.0)]
    th, om = th_fit[0], om_fit[0]
    white_p = _whiteness(p, win, th - win.theta, om - win.omega, dt, eps)
    window_rms: list[dict[str, float | int | str]] = []
    for j in range(len(win.start)):
        mj = mask[j]
        if not mj.any():
            continue  # nothing compared in this window
        window_rms.append({
            "white_p": round(float(white_p[j]), 6),
            "recording": recs[int(win.rec_index[j])].name,
            "start_sample": int(win.start[j]),
            "t0_s": round(float(win.start[j] * dt), 6),
            "theta_rms_rad": float(np.sqrt(np.mean((th[j] - win.theta[j])[mj] ** 2))),
            "omega_rms_rad_s": float(np.sqrt(np.mean((om[j] - win.omega[j])[mj] ** 2))),
        })
    return FitResult(
        parameters=p, sd=sd, correlations=corr, inertia_identified=inertia_identified,
        not_identified=not_identified, terms_without_effect=without_effect, ratios=ratios,
        start=start, window_rms=window_rms,
        rms_theta=float(np.sqrt(np.mean((th - win.theta)[mask] ** 2))),
        rms_omega=float(np.sqrt(np.mean((om - win.omega)[mask] ** 2))),
        nfev=int(sol.nfev), sd_inflation=inflation,
        windows_not_white=int(np.count_nonzero(white_p < WINDOW_P_MIN)),
        residuals_white=not not_white(int(np.count_nonzero(white_p < WINDOW_P_MIN)),
                                      int(np.count_nonzero(mask.any(axis=1)))),
        cost=2.0 * float(sol.cost), noise_variance=s2,
    )


def _start_error_removed(q: np.ndarray, win: _Windows, dt: float, eps: float,
                         e_th: np.ndarray, e_om: np.ndarray, s_th: float,
                         s_om: float) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (S, W, N+1) less, per window, their least-squares fit by the start-state error curves.

    The first-order effect of fitting each window's start (theta, theta') as
    well: what a start off by the sensor's noise explains is not the plant's
    to explain. The curves are those of ``q`` (the point being evaluated) for
    every set: the finite-difference neighbours share them.
    """
    sens_th, sens_om, _ = _start_sensitivity(q, win, dt, eps)
    m = win.mask[:, None, :]
    basis = np.concatenate([np.where(m, sens_th / s_th, 0.0), np.where(m, sens_om / s_om, 0.0)],
                           axis=2)  # (W, 2, 2(N+1))
    basis = np.nan_to_num(basis, nan=0.0, posinf=0.0, neginf=0.0)
    gram = np.einsum("wak,wbk->wab", basis, basis) + 1e-12 * np.eye(2)
    e = np.concatenate([np.where(win.mask, e_th, 0.0), np.where(win.mask, e_om, 0.0)], axis=2)
    coef = np.linalg.solve(gram[None], np.einsum("wak,swk->swa", basis, e)[..., None])[..., 0]
    rest = e - np.einsum("swa,wak->swk", coef, basis)
    n1 = e_th.shape[2]
    return rest[:, :, :n1], rest[:, :, n1:]


def _whiteness(p: PlantParameters, win: _Windows, err_th: np.ndarray, err_om: np.ndarray,
               dt: float, eps: float) -> np.ndarray:
    """Per window: the smaller Ljung-Box p-value of the theta and theta' residuals (plant_whiteness).

    The start-state error's own curves are projected out first: they are the
    start's measurement noise, not the model's fault.
    """
    s_th, s_om, _ = _start_sensitivity(p.as_array(), win, dt, eps)
    every = max(1, int(round(WHITENESS_STEP_S / (dt * win.stride))))
    out = np.ones(len(win.start))
    for j in range(len(win.start)):
        k = np.flatnonzero(win.mask[j])
        if k.size < 8 * every:
            continue  # too short to say
        if not all(np.isfinite(a).all() for a in (s_th[j][:, k], s_om[j][:, k], err_th[j][k], err_om[j][k])):
            continue  # the fitted plant diverges here: the residual RMS says so, not this test
        ps = []
        for err, sens in ((err_th[j], s_th[j]), (err_om[j], s_om[j])):
            rest = without_start_error(err[k], sens[:, k].T)
            ps.append(ljung_box_p(rest[::every]))
        out[j] = min(ps)
    return out


def _correlation_time(err: np.ndarray, mask: np.ndarray, max_lag: int = 200) -> float:
    """1 + 2 sum of the residuals' autocorrelation along each window (in compared samples).

    A window's residuals are one smooth error curve, not independent draws:
    s^2 (J'J)^-1 alone would be too small by this factor (2-5x in sd on noisy
    synthetic data, and terms of no effect then look significant).
    """
    e = np.where(mask, err, 0.0)
    e = e - e.sum(axis=1, keepdims=True) / np.maximum(mask.sum(axis=1, keepdims=True), 1)
    e = np.where(mask, e, 0.0)
    power = float(np.sum(e * e))
    if power == 0.0:
        return 1.0
    tau = 1.0
    for k in range(1, min(max_lag, e.shape[1] - 1)):
        rho = float(np.sum(e[:, :-k] * e[:, k:])) / power
        if rho < 0.05:
            break
        tau += 2.0 * rho
    return tau


def predicted_windows(p: PlantParameters, recs: Sequence[Recording],
                      opts: FitOptions) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """Per recording: (name, t, theta predicted, omega predicted), window by window.

    Predicted values are at the fit's RK4 steps; NaN between them and outside windows.
    """
    out = []
    dt = recs[0].dt
    win = _windows(recs, opts)
    th3, om3 = _simulate_sets(p.as_array()[None, :], win, dt, opts.coulomb_smoothing)
    th, om = th3[0], om3[0]
    for k, rec in enumerate(recs):
        pt = np.full(rec.theta.shape, np.nan)
        po = np.full(rec.theta.shape, np.nan)
        for j in np.flatnonzero(win.rec_index == k):
            s = int(win.start[j])
            pt[s : s + win.n + 1 : win.stride] = th[j]
            po[s : s + win.n + 1 : win.stride] = om[j]
        out.append((rec.name, np.arange(len(rec.theta)) * dt, pt, po))
    return out


def as_fitted(result: FitResult, recs: Sequence[Recording], opts: FitOptions) -> list[Recording]:
    """The recordings as the fit saw them: torque clipped to the limit and re-timed."""
    out, _ = clipped(recs, opts.torque_limit)
    return retimed(out, int(round(result.torque_retimed_s / recs[0].dt)))


def fit_predictions(result: FitResult, recs: Sequence[Recording],
                    opts: FitOptions) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`predicted_windows` of the fitted plant on the windows the fit used."""
    used = dataclasses.replace(opts, left_out=opts.left_out | frozenset(result.windows_left_out))
    return predicted_windows(result.parameters, as_fitted(result, recs, opts), used)


def window_count(recs: Sequence[Recording], opts: FitOptions) -> int:
    """How many windows of ``opts.window_s`` the recordings hold (those left out not counted)."""
    return len(_windows(recs, opts).start)

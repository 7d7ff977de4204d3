"""Are a fit's residuals white? A Ljung-Box test per window, at a decimated rate.

The simulation error of a model that fits is the sensors' noise plus the
effect of the (noisy) measured start state. The second part is known: two
curves per window, the sensitivity of theta and theta' to the start state.
They are projected out, the rest decimated to ``step_s`` and tested with
Ljung-Box: Q = n (n + 2) sum_{k=1..h} rho_k^2 / (n - k), chi-square with h
degrees of freedom when the residual is white.

Why decimated: a sensor's own filter (an IMU's low-pass, a 100 Hz sample
held in a 1 kHz log) makes its noise correlated over a few ms, which a
model cannot and need not explain. At 20 ms steps that noise is white, while
a model error (at the pendulum's 0.5-2 Hz) spans 25 steps or more and shows
as correlation at the first lags.
"""

from __future__ import annotations

import numpy as np

WHITENESS_STEP_S = 0.02  # decimated step of the test (s); see the module docstring
WHITENESS_LAGS = 10  # h: the first 0.2 s of correlation
WINDOW_P_MIN = 0.005  # per window and signal (theta, theta'): 1 % per window, Bonferroni over the two


def ljung_box_p(x: np.ndarray, lags: int = WHITENESS_LAGS) -> float:
    """The Ljung-Box p-value of ``x`` being white (1.0 when too short to say)."""
    # the chi-square survival function is Q(h/2, q/2); scipy.stats alone would cost ~1 s to import
    from scipy.special import gammaincc

    x = np.asarray(x, float)
    n = len(x)
    h = min(lags, n // 4)
    if h < 2:
        return 1.0
    e = x - x.mean()
    power = float(e @ e)
    if power == 0.0:
        return 1.0
    rho = np.array([float(e[:-k] @ e[k:]) / power for k in range(1, h + 1)])
    q = n * (n + 2) * float(np.sum(rho * rho / (n - np.arange(1, h + 1))))
    return float(gammaincc(h / 2.0, q / 2.0))


def without_start_error(residual: np.ndarray, sensitivities: np.ndarray) -> np.ndarray:
    """``residual`` (n,) less its least-squares fit by the start-state ``sensitivities`` (n, m)."""
    design = np.column_stack([np.ones(len(residual)), sensitivities])
    beta, *_ = np.linalg.lstsq(design, residual, rcond=None)
    return np.asarray(residual - design @ beta)


def not_white(flagged: int, windows: int) -> bool:
    """The fit's verdict from its windows' verdicts.

    Each window fails by chance with probability 1 %; "more than one window
    and more than 10 %" then happens by chance with probability < 2 % for
    any number of windows (binomial: 0.1 % at 5 windows, 1.7 % at 20,
    falling after), while a model error fails nearly every window.
    """
    return flagged > max(1, 0.1 * windows)

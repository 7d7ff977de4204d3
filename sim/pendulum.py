"""The continuous pendulum of eq. (5), integrated with scipy's ``solve_ivp``.

Eq. (5) (paper Sec. 3.4.1), counter-clockwise positive:

    m l^2 theta'' + c theta' + m g l sin(theta) = T

We integrate the general rigid-body form

    I theta'' + c theta' + G sin(theta) + k theta = T

with I = m l^2 and G = m g l for the paper's point mass, and the bench rig's
distributed bar (I != m l^2) as another instance. k is an optional linear
restoring stiffness (the rig's springs); 0 for the paper.

Eq. (6) as printed, x2' = -c/(m l^2) x2 + (g/l) sin(x1) - u/(m l^2), has two
sign errors: +g/l sin(x1) makes theta = 0 an unstable (inverted) equilibrium
and -u/(m l^2) reverses the torque. :func:`eq6_literal_rhs` keeps that
reading for the record (docs/simulation.md shows it diverges); it is not a
pendulum and no closed loop uses it.

Tolerances: every solve uses :data:`RTOL` / :data:`ATOL` with DOP853 unless
the caller passes others; events at theta = 0 are located by solve_ivp's
root finder to machine precision in t.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

RTOL = 1e-10  # relative tolerance of every solve_ivp call
ATOL = 1e-12  # absolute tolerance (rad, rad/s)
METHOD = "DOP853"
G_EARTH = 9.81  # m/s^2: the paper does not state g; 9.81 is the usual choice


@dataclass(frozen=True)
class Pendulum:
    """A rigid pendulum: I theta'' + c theta' + G sin(theta) + k theta = T."""

    inertia: float  # I about the pivot (kg*m^2)
    gravity_moment: float  # G = (mass * g * distance of the centre of mass) (N*m)
    damping: float = 0.0  # c, viscous (N*m*s/rad; the paper writes Ns/m^2)
    stiffness: float = 0.0  # k, linear spring about theta = 0 (N*m/rad)

    @classmethod
    def point_mass(cls, m: float, c: float, length: float = 1.0, g: float = G_EARTH) -> Pendulum:
        """Eq. (5): a point mass m on a massless rod of ``length``."""
        return cls(inertia=m * length * length, gravity_moment=m * g * length, damping=c)

    def accel(self, theta: float, omega: float, torque: float) -> float:
        """theta'' of eq. (5) (rad/s^2)."""
        return (
            torque
            - self.damping * omega
            - self.gravity_moment * math.sin(theta)
            - self.stiffness * theta
        ) / self.inertia

    def energy(self, theta: float, omega: float) -> float:
        """Mechanical energy of the plant itself (J), springs included."""
        kinetic = 0.5 * self.inertia * omega * omega
        potential = self.gravity_moment * (1.0 - math.cos(theta))
        return kinetic + potential + 0.5 * self.stiffness * theta * theta

    def rhs(self, torque: float) -> Callable[[float, np.ndarray], list[float]]:
        """The state-space right-hand side x' = F(x, T) for a constant torque."""
        inv_i = 1.0 / self.inertia
        c, gm, k = self.damping, self.gravity_moment, self.stiffness

        def f(_t: float, x: np.ndarray) -> list[float]:
            th = float(x[0])
            om = float(x[1])
            return [om, (torque - c * om - gm * math.sin(th) - k * th) * inv_i]

        return f


def eq6_literal_rhs(m: float, c: float, length: float, g: float, u: float) -> Callable[
    [float, np.ndarray], list[float]
]:
    """Eq. (6) exactly as printed (wrong signs): an inverted pendulum."""

    def f(_t: float, x: np.ndarray) -> list[float]:
        return [
            float(x[1]),
            -c / (m * length**2) * float(x[1])
            + g / length * math.sin(float(x[0]))
            - u / (m * length**2),
        ]

    return f


@dataclass(frozen=True)
class Segment:
    """Result of one integration segment."""

    t: float  # time at the end of the segment (s)
    theta: float  # rad
    omega: float  # rad/s
    crossed: bool  # the segment ended at a theta = 0 crossing
    nfev: int  # right-hand-side evaluations used


def _crossing_event(direction: int) -> Callable[[float, np.ndarray], float]:
    def event(_t: float, x: np.ndarray) -> float:
        return float(x[0])

    event.terminal = True  # type: ignore[attr-defined]
    event.direction = float(direction)  # type: ignore[attr-defined]
    return event


def integrate(
    plant: Pendulum,
    torque: float,
    t0: float,
    t1: float,
    theta: float,
    omega: float,
    crossing: int = 0,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> Segment:
    """Integrate under a constant torque from t0 until t1 or a crossing.

    ``crossing`` = +1 (theta rising through 0), -1 (falling) or 0 (none): the
    only crossing direction that can come next. Crossings alternate, so after
    a rising crossing at theta = 0 we look for a falling one only; that is
    also what stops solve_ivp from "finding" the crossing we start on.
    """
    # Imported here: the twin, the logger and the CLI import this module for
    # Pendulum alone and should not pay for scipy (~0.4 s).
    from scipy.integrate import solve_ivp

    events = [_crossing_event(crossing)] if crossing != 0 else None
    sol = solve_ivp(
        plant.rhs(torque),
        (t0, t1),
        [theta, omega],
        method=METHOD,
        rtol=rtol,
        atol=atol,
        events=events,
    )
    if sol.status < 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    if events is not None and sol.status == 1:
        y = sol.y_events[0][0]
        # The root finder leaves |theta| ~ 1e-16; the crossing is theta = 0.
        return Segment(float(sol.t_events[0][0]), 0.0, float(y[1]), True, int(sol.nfev))
    return Segment(float(sol.t[-1]), float(sol.y[0, -1]), float(sol.y[1, -1]), False, int(sol.nfev))

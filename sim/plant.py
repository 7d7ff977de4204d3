"""Deterministic tick-level plant: one 1 kHz control tick at a time.

The Python reference of the tick plant: every twin runs the C++ one
(firmware/lib/legswing_plant, tick_plant.hpp, docs/simulation.md "The one
plant"), which for the paper's eq. (5) does these operations in this order
(with the libm-free sine). ``TickPlant`` stays for the Python tick loop
(sim/tick_loop.py), the golden traces' input streams and the tests. The
continuous model is the
same :class:`legswing.sim.pendulum.Pendulum` as the event-level simulation; here it
is advanced by a fixed-step classical Runge-Kutta (RK4) with ``substeps``
steps per tick under the torque held constant over the tick (zero-order
hold, what a motor driver commanded once per tick does). Pure float
arithmetic in a fixed order: the same inputs give the same bits on every
run; nothing reads a clock.

The bench rig of Sec. 4.2 is :class:`RigConfig`: a 0.6 m acrylic bar
(distributed mass, so I != m l^2) plus an added point mass, optional springs.
Numbers the paper does not give (bar mass, where the mass sits, friction,
spring lever) are stated assumptions, listed in docs/simulation.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from legswing.sim.pendulum import G_EARTH, Pendulum

TICK_S = 1e-3  # control period of the firmware loop (s), paper Sec. 4.2: 1 kHz


@dataclass(frozen=True)
class RigConfig:
    """The bench pendulum of paper Sec. 4.2 (pivot at one end of the bar)."""

    bar_length: float = 0.6  # m, paper Sec. 4.2
    bar_mass: float = 0.25  # kg, assumed: acrylic (1190 kg/m^3) 0.6 m x 30 mm x 12 mm
    added_mass: float = 0.5  # kg, paper Sec. 4.3: 0.3 or 0.5
    added_mass_radius: float = 0.55  # m from the pivot, assumed (near the free end)
    damping: float = 0.02  # N*m*s/rad, assumed (bearing, cable and Bowden friction)
    springs: bool = False  # model the tension and compensation springs
    spring_rate: float = 1.13  # N/m each, paper Sec. 4.2
    spring_lever: float = 0.05  # m, assumed radius at which the cable acts
    g: float = G_EARTH  # m/s^2

    def inertia(self) -> float:
        """Bar about its end (m L^2 / 3) plus the point mass (kg*m^2)."""
        bar = self.bar_mass * self.bar_length * self.bar_length / 3.0
        return bar + self.added_mass * self.added_mass_radius * self.added_mass_radius

    def gravity_moment(self) -> float:
        """(m_bar L/2 + m_add r) g: the G of G sin(theta) (N*m)."""
        first_moment = self.bar_mass * 0.5 * self.bar_length + self.added_mass * self.added_mass_radius
        return first_moment * self.g

    def stiffness(self) -> float:
        """Both springs act through the cable lever: k = 2 k_s r^2 (N*m/rad)."""
        if not self.springs:
            return 0.0
        return 2.0 * self.spring_rate * self.spring_lever * self.spring_lever

    def pendulum(self) -> Pendulum:
        return Pendulum(self.inertia(), self.gravity_moment(), self.damping, self.stiffness())


class TickPlant:
    """A :class:`Pendulum` advanced one control tick per :meth:`step`.

    ``theta`` (rad), ``omega`` (rad/s) and ``ticks`` are the state; ``t``
    (s) is ``ticks * dt``, so time never accumulates rounding.
    """

    def __init__(
        self,
        pendulum: Pendulum,
        theta: float = 0.0,
        omega: float = 0.0,
        dt: float = TICK_S,
        substeps: int = 10,
    ) -> None:
        if not (dt > 0.0) or substeps < 1:
            raise ValueError("dt must be > 0 and substeps >= 1")
        self.pendulum = pendulum
        self.dt = dt
        self.substeps = substeps
        self.theta = float(theta)
        self.omega = float(omega)
        self.ticks = 0

    @property
    def t(self) -> float:
        return self.ticks * self.dt

    def step(self, torque: float) -> tuple[float, float]:
        """Advance one tick under a constant ``torque`` (N*m); new (theta, omega)."""
        p = self.pendulum
        inv_i = 1.0 / p.inertia
        c, gm, k = p.damping, p.gravity_moment, p.stiffness
        h = self.dt / self.substeps
        th, om = self.theta, self.omega
        for _ in range(self.substeps):
            # Classical RK4 on x = (theta, omega), x' = (omega, f(theta, omega)).
            a1 = (torque - c * om - gm * math.sin(th) - k * th) * inv_i
            th2, om2 = th + 0.5 * h * om, om + 0.5 * h * a1
            a2 = (torque - c * om2 - gm * math.sin(th2) - k * th2) * inv_i
            th3, om3 = th + 0.5 * h * om2, om + 0.5 * h * a2
            a3 = (torque - c * om3 - gm * math.sin(th3) - k * th3) * inv_i
            th4, om4 = th + h * om3, om + h * a3
            a4 = (torque - c * om4 - gm * math.sin(th4) - k * th4) * inv_i
            th = th + h / 6.0 * (om + 2.0 * om2 + 2.0 * om3 + om4)
            om = om + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.theta, self.omega = th, om
        self.ticks += 1
        return th, om

    def energy(self) -> float:
        """The plant's own mechanical energy (J)."""
        return self.pendulum.energy(self.theta, self.omega)

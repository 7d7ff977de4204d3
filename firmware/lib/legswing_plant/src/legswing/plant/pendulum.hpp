// The paper's pendulum (eq. 5), integrated by fixed-step classical RK4.
//
//   I theta'' + c theta' + G sin(theta) + k theta = T
//
// (I = m l^2, G = m g l for the paper's point mass; k a linear spring, 0 for
// the paper.) Same model as sim/pendulum.py; the SciPy integration there is
// the reference. Portable C++17: no heap, no exceptions, no libm (the sine is
// legswing::plant::det_sin), so a run gives the same bits on the host and on
// the Cortex-M7.
#pragma once

#include "legswing/plant/trig.hpp"

namespace legswing {
namespace plant {

struct Pendulum {
  double inertia;         ///< I about the pivot (kg*m^2), > 0
  double gravity_moment;  ///< G = m g l_cm (N*m)
  double damping;         ///< c, viscous (N*m*s/rad)
  double stiffness;       ///< k, linear spring about theta = 0 (N*m/rad)
};

struct PlantState {
  double theta;  ///< rad
  double omega;  ///< rad/s
};

// Eq. (5) solved for theta'' (rad/s^2) under torque T (N*m), with
// inv_inertia = 1 / I (sim/plant.py's TickPlant uses the same order).
inline double accel(const Pendulum& p, double inv_inertia, double theta, double omega,
                    double torque) {
  // theta'' = (T - c theta' - G sin(theta) - k theta) / I
  return (torque - p.damping * omega - p.gravity_moment * det_sin(theta) - p.stiffness * theta) *
         inv_inertia;
}

// One classical RK4 step of length h (s) under a constant torque; the same
// operations in the same order as TickPlant.step's substep.
inline PlantState rk4_step(const Pendulum& p, const PlantState& x, double torque, double h) {
  const double inv_i = 1.0 / p.inertia;
  const double th = x.theta, om = x.omega;
  const double a1 = accel(p, inv_i, th, om, torque);
  const double th2 = th + 0.5 * h * om, om2 = om + 0.5 * h * a1;
  const double a2 = accel(p, inv_i, th2, om2, torque);
  const double th3 = th + 0.5 * h * om2, om3 = om + 0.5 * h * a2;
  const double a3 = accel(p, inv_i, th3, om3, torque);
  const double th4 = th + h * om3, om4 = om + h * a3;
  const double a4 = accel(p, inv_i, th4, om4, torque);
  return {th + h / 6.0 * (om + 2.0 * om2 + 2.0 * om3 + om4),
          om + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)};
}

// One control tick of length dt (s) under a held torque: `substeps` RK4
// steps of dt / substeps (sim/plant.py's TickPlant.step, with det_sin).
inline PlantState tick_step(const Pendulum& p, PlantState x, double torque, double dt,
                            int substeps) {
  const double h = dt / static_cast<double>(substeps);
  for (int i = 0; i < substeps; ++i) x = rk4_step(p, x, torque, h);
  return x;
}

// Taylor series of the solution about a point, to order kTaylorOrder: the
// "better than RK4" integrator of the sweep. The coefficients come from the
// recurrences of eq. (5) with s = sin(theta), q = cos(theta) carried along
// (s' = q theta', q' = -s theta'), so one det_sin and one det_cos per step
// and the rest is multiply-add; theta(t0 + tau) = sum_k x[k] tau^k, and the
// polynomial is the dense output the crossing refinement solves on.
constexpr int kTaylorOrder = 18;

struct TaylorSeries {
  double x[kTaylorOrder + 1];  ///< theta coefficients (rad / s^k)
  double w[kTaylorOrder + 1];  ///< omega coefficients
};

void taylor_series(const Pendulum& p, const PlantState& x0, double torque, TaylorSeries* out);

// The series at tau (s): Horner, highest order first.
PlantState taylor_eval(const TaylorSeries& s, double tau);

// tau in [0, h] where the series' theta is zero, by Newton from the chord
// (theta(0) = theta0, theta(h) = theta_end of opposite signs); at most
// kCrossingIterations iterations.
double taylor_crossing(const TaylorSeries& s, double h, double theta_end);

// Time tau in (0, h] at which theta of the RK4 step from x crosses zero,
// given that the full step of length h changes theta's sign. Newton's method
// on tau -> theta(rk4_step(x, tau)), whose derivative is that step's omega;
// at most kCrossingIterations steps. The state there is rk4_step(x, tau)
// with theta set to exactly 0.
constexpr int kCrossingIterations = 8;
double crossing_time(const Pendulum& p, const PlantState& x, double torque, double h,
                     double theta_end);

}  // namespace plant
}  // namespace legswing

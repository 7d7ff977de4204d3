#include "legswing/plant/pendulum.hpp"

namespace legswing {
namespace plant {

double crossing_time(const Pendulum& p, const PlantState& x, double torque, double h,
                     double theta_end) {
  // Start from the chord: theta linear over the step.
  double tau = h * (x.theta / (x.theta - theta_end));
  for (int i = 0; i < kCrossingIterations; ++i) {
    const PlantState y = rk4_step(p, x, torque, tau);
    if (y.theta == 0.0 || y.omega == 0.0) break;
    const double next = tau - y.theta / y.omega;
    // Keep inside the step; Newton cannot leave it near a simple root, but
    // a bounded answer is cheaper than proving that.
    const double clamped = next < 0.0 ? 0.0 : (next > h ? h : next);
    if (clamped == tau) break;
    tau = clamped;
  }
  return tau;
}

void taylor_series(const Pendulum& p, const PlantState& x0, double torque, TaylorSeries* out) {
  double s[kTaylorOrder + 1];  // sin(theta) coefficients
  double q[kTaylorOrder + 1];  // cos(theta) coefficients
  double* x = out->x;
  double* w = out->w;
  const double inv_i = 1.0 / p.inertia;
  x[0] = x0.theta;
  w[0] = x0.omega;
  s[0] = det_sin(x0.theta);
  q[0] = det_cos(x0.theta);
  for (int k = 0; k < kTaylorOrder; ++k) {
    const double inv_k1 = 1.0 / static_cast<double>(k + 1);
    // theta' = omega
    x[k + 1] = w[k] * inv_k1;
    // Eq. (5): I omega' = T - c omega - G sin(theta) - k theta (T is constant).
    const double force = (k == 0 ? torque : 0.0) - p.damping * w[k] - p.gravity_moment * s[k] -
                         p.stiffness * x[k];
    w[k + 1] = force * inv_i * inv_k1;
    // (k+1) s[k+1] = sum_{j=1}^{k+1} j x[j] q[k+1-j], and likewise -q with s.
    double ds = 0.0, dq = 0.0;
    for (int j = 1; j <= k + 1; ++j) {
      const double jx = static_cast<double>(j) * x[j];
      ds += jx * q[k + 1 - j];
      dq += jx * s[k + 1 - j];
    }
    s[k + 1] = ds * inv_k1;
    q[k + 1] = -dq * inv_k1;
  }
}

PlantState taylor_eval(const TaylorSeries& s, double tau) {
  double th = s.x[kTaylorOrder], om = s.w[kTaylorOrder];
  for (int k = kTaylorOrder - 1; k >= 0; --k) {
    th = th * tau + s.x[k];
    om = om * tau + s.w[k];
  }
  return {th, om};
}

double taylor_crossing(const TaylorSeries& s, double h, double theta_end) {
  double tau = h * (s.x[0] / (s.x[0] - theta_end));
  for (int i = 0; i < kCrossingIterations; ++i) {
    // d theta / d tau of the series is the omega series (x[k+1] (k+1) = w[k]).
    const PlantState y = taylor_eval(s, tau);
    if (y.theta == 0.0 || y.omega == 0.0) break;
    const double next = tau - y.theta / y.omega;
    const double clamped = next < 0.0 ? 0.0 : (next > h ? h : next);
    if (clamped == tau) break;
    tau = clamped;
  }
  return tau;
}

}  // namespace plant
}  // namespace legswing

// From the sensor's axes to the paper's theta and omega (configuration, not
// code: AppConfig says which axis, which sign, which zero).
#pragma once

#include "legswing/app/config.hpp"
#include "legswing/app/hal.hpp"

namespace legswing {
namespace app {

constexpr double kPi = 3.141592653589793;

// theta = sign * (euler[axis] - offset), wrapped into [-pi, pi) so a heading
// axis (0..2pi) works too; omega = sign * gyro[axis]. Comparisons and
// additions only (no libm); a NaN/inf passes through for the core to flag.
inline void map_imu(const AppConfig& c, const ImuReading& r, double* theta, double* omega) {
  double th = static_cast<double>(c.theta_sign) * (r.euler[c.theta_axis] - c.theta_offset);
  // Two steps cover any input in (-3pi, 3pi); larger values are garbage the
  // core rejects against theta_max anyway.
  for (int i = 0; i < 2; ++i) {
    if (th >= kPi) {
      th -= 2.0 * kPi;
    } else if (th < -kPi) {
      th += 2.0 * kPi;
    }
  }
  *theta = th;
  *omega = static_cast<double>(c.omega_sign) * r.gyro[c.omega_axis];
}

// Joint torque (paper frame, N*m) -> motor-shaft torque through the gearing,
// then the configured one-way limits. Non-finite -> 0.
inline double joint_to_motor(const AppConfig& c, double joint_nm) {
  const double m = static_cast<double>(c.motor_sign) * joint_nm / c.gear_ratio;
  if (!(m - m == 0.0)) return 0.0;
  if (m > c.motor_max) return c.motor_max;
  if (m < c.motor_min) return c.motor_min;
  return m;
}

}  // namespace app
}  // namespace legswing

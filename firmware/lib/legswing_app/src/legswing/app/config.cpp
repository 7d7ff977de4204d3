#include "legswing/app/config.hpp"

#include "legswing/numeric.hpp"

namespace legswing {
namespace app {

AppConfig rig_config() {
  AppConfig c;
  // Mounting-dependent: confirm axes and signs on the first run (docs/rig.md).
  c.theta_axis = 2;          // BNO055 Euler z (pitch): board x axis along the pivot
  c.theta_sign = 1;
  c.theta_offset = 0.0;      // the raw angle read at rest (first-run checklist)
  c.omega_axis = 0;          // gyro x: rate about the pivot for that mounting
  c.omega_sign = 1;
  c.gear_ratio = 7.0;        // 7:1 plastic gearing (paper Sec. 4.2)
  c.motor_sign = 1;          // positive motor torque winds the cable
  c.motor_min = 0.0;         // the cable can only pull (paper Sec. 4.2)
  c.motor_max = 1.0;         // 7 N*m at the joint; the D5065 can do more, the cable cannot
  c.motor_refresh_us = 20000;
  return c;
}

bool config_valid(const AppConfig& c) {
  if (c.theta_axis > 2 || c.omega_axis > 2) return false;
  if ((c.theta_sign != 1 && c.theta_sign != -1) || (c.omega_sign != 1 && c.omega_sign != -1) ||
      (c.motor_sign != 1 && c.motor_sign != -1)) {
    return false;
  }
  if (!is_finite(c.theta_offset) || !is_finite(c.gear_ratio) || !(c.gear_ratio > 0.0)) {
    return false;
  }
  if (!is_finite(c.motor_min) || !is_finite(c.motor_max)) return false;
  if (!(c.motor_min <= 0.0 && c.motor_max >= 0.0)) return false;
  return c.motor_refresh_us >= 1000 && c.motor_refresh_us <= 1000000;
}

}  // namespace app
}  // namespace legswing

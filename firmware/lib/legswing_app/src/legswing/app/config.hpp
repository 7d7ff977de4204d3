// The firmware's fixed hardware configuration: how the IMU is mounted and
// how joint torque reaches the motor. Set once in firmware/src/main.cpp
// (the twin passes its own); reported to the host by the Config reply.
// Controller parameters are not here: they live in the core's Params and
// are set over the wire.
#pragma once

#include <stdint.h>

namespace legswing {
namespace app {

struct AppConfig {
  uint8_t theta_axis;       ///< ImuReading::euler index (0..2) that measures the swing angle
  int8_t theta_sign;        ///< +1 or -1 so that theta is the paper's CCW angle
  double theta_offset;      ///< raw angle with the pendulum hanging at rest (rad)
  uint8_t omega_axis;       ///< ImuReading::gyro index (0..2) about the pivot
  int8_t omega_sign;        ///< +1 or -1 so that omega = d(theta)/dt
  double gear_ratio;        ///< joint torque / motor torque (7 for the rig's 7:1 gearing)
  int8_t motor_sign;        ///< motor torque sign for a positive (CCW) joint torque
  double motor_min;         ///< motor-shaft torque floor (N*m); 0 for the one-way cable
  double motor_max;         ///< motor-shaft torque ceiling (N*m)
  uint32_t motor_refresh_us;///< re-send the torque at least this often (ODrive watchdog feed)
};

// The bench rig of the paper, Sec. 4.2 (axes: see docs/rig.md, first run).
AppConfig rig_config();

// Axes 0..2, signs +-1, finite offset, gear ratio > 0, finite limits with
// min <= 0 <= max (zero torque must be reachable), refresh 1 ms .. 1 s.
bool config_valid(const AppConfig& c);

}  // namespace app
}  // namespace legswing

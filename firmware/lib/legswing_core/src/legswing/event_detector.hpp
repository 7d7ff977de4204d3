// Bottom-crossing detector: theta = 0 in either direction (paper Fig. 3,
// instants i and i + 0.5).
//
// Hysteresis, not a refractory time: after an event the detector is
// disarmed until |theta| exceeds theta_arm, and only then can it fire on
// the next sign change. Noise at the bottom that never leaves
// [-theta_arm, theta_arm] cannot fire twice, whatever the swing period.
//
// Called once per fresh, filtered sample. The crossing instant and the
// angular velocity there are interpolated linearly between the previous and
// the current sample.
#pragma once

#include <stdint.h>

namespace legswing {

struct EventDetector {
  int8_t armed;       ///< -1: was below -theta_arm, +1: above +theta_arm, 0: disarmed
  bool have_prev;     ///< a previous sample exists
  double theta_prev;  ///< previous filtered theta (rad)
  double omega_prev;  ///< previous filtered omega (rad/s)
  uint32_t t_prev_us; ///< timestamp of the previous sample (us)
};

struct Crossing {
  int8_t direction;  ///< 0: none, +1: theta rising through 0 (CCW), -1: falling
  double omega;      ///< interpolated angular velocity at theta = 0 (rad/s)
  double lag_s;      ///< time from the crossing to this sample (s), >= 0
};

void detector_reset(EventDetector* d);

Crossing detector_update(EventDetector* d, double theta_arm, uint32_t t_us, double theta,
                         double omega);

}  // namespace legswing

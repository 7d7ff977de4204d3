// Bottom-crossing detector: theta = 0 in either direction (paper Fig. 3,
// instants i and i + 0.5).
//
// Hysteresis, not a refractory time: after an event the detector is
// disarmed until |theta| exceeds theta_arm, and only then can it fire on
// the next sign change. Noise at the bottom that never leaves
// [-theta_arm, theta_arm] cannot fire twice, whatever the swing period.
//
// Called once per fresh, filtered sample. The crossing instant is
// interpolated linearly between the previous and the current sample; so is
// the angular velocity there, unless samples >= 3: then it is the value at
// the crossing of a least-squares line through the last `samples` samples
// after the pendulum's own curvature at the bottom, omega'' = -curv * omega,
// is taken out (more samples average more noise; the line keeps the slope
// that damping and friction give). Too few samples, a span over
// kFitMaxSpanS or a degenerate fit: the interpolation.
#pragma once

#include <stdint.h>

namespace legswing {

constexpr int kFitMaxSamples = 8;    ///< the most samples the fit may use (params: event_samples)
constexpr double kFitMaxSpanS = 0.1; ///< a fit over a longer span falls back to the interpolation

struct EventDetector {
  int8_t armed;       ///< -1: was below -theta_arm, +1: above +theta_arm, 0: disarmed
  bool have_prev;     ///< a previous sample exists
  double theta_prev;  ///< previous filtered theta (rad)
  double omega_prev;  ///< previous filtered omega (rad/s)
  uint32_t t_prev_us; ///< timestamp of the previous sample (us)
  // The last samples before this one, for the fit: a ring, oldest first
  // from index `head`, `count` valid (the newest is the *_prev above).
  uint8_t count;
  uint8_t head;
  uint32_t t_hist_us[kFitMaxSamples];
  double omega_hist[kFitMaxSamples];
};

struct Crossing {
  int8_t direction;  ///< 0: none, +1: theta rising through 0 (CCW), -1: falling
  double omega;      ///< interpolated angular velocity at theta = 0 (rad/s)
  double lag_s;      ///< time from the crossing to this sample (s), >= 0
};

void detector_reset(EventDetector* d);

Crossing detector_update(EventDetector* d, double theta_arm, int samples, double curv, uint32_t t_us,
                         double theta, double omega);

}  // namespace legswing

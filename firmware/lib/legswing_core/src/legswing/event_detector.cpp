#include "legswing/event_detector.hpp"

namespace legswing {

void detector_reset(EventDetector* d) {
  d->armed = 0;
  d->have_prev = false;
  d->theta_prev = 0.0;
  d->omega_prev = 0.0;
  d->t_prev_us = 0;
}

Crossing detector_update(EventDetector* d, double theta_arm, uint32_t t_us, double theta,
                         double omega) {
  Crossing c = {0, 0.0, 0.0};
  if (d->have_prev) {
    const double p = d->theta_prev;
    const bool rising = d->armed < 0 && p < 0.0 && theta >= 0.0;
    const bool falling = d->armed > 0 && p > 0.0 && theta <= 0.0;
    if (rising || falling) {
      // frac in (0, 1]: where theta = 0 lies between the two samples.
      const double frac = p / (p - theta);
      const double dt_s = static_cast<double>(static_cast<uint32_t>(t_us - d->t_prev_us)) * 1e-6;
      c.direction = rising ? 1 : -1;
      c.omega = d->omega_prev + frac * (omega - d->omega_prev);
      c.lag_s = (1.0 - frac) * dt_s;
      d->armed = 0;
    }
  }
  if (theta < -theta_arm) d->armed = -1;
  if (theta > theta_arm) d->armed = 1;
  d->have_prev = true;
  d->theta_prev = theta;
  d->omega_prev = omega;
  d->t_prev_us = t_us;
  return c;
}

}  // namespace legswing

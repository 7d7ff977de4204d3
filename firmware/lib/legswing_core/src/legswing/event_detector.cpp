#include "legswing/event_detector.hpp"

namespace legswing {

namespace {

// The fit's divisor n Sxx - Sx^2 (s^2): below it the times are degenerate.
constexpr double kFitDenMin = 1e-12;

// omega at the crossing, `lag_s` before the sample (t_us, omega), from a
// line through the last `samples` samples (the history's newest, which ends
// with the previous sample, and this one) with the curvature
// -curv * omega_lin * x^2 / 2 taken out, x the time from the crossing (s).
// Returns false to keep the interpolation.
bool fit_omega(const EventDetector* d, int samples, double curv, uint32_t t_us, double omega,
               double lag_s, double omega_lin, double* out) {
  if (samples < 3 || samples > kFitMaxSamples || d->count + 1 < samples) return false;
  const int first = (d->head + d->count - (samples - 1)) % kFitMaxSamples;
  const double oldest_s =
      static_cast<double>(static_cast<uint32_t>(t_us - d->t_hist_us[first])) * 1e-6;
  if (!(oldest_s <= kFitMaxSpanS)) return false;
  const double half_kappa = 0.5 * (-curv * omega_lin);
  double sx = 0.0, sxx = 0.0, sy = 0.0, sxy = 0.0;
  for (int i = 0; i < samples; ++i) {
    double x, w;
    if (i < samples - 1) {
      const int k = (first + i) % kFitMaxSamples;
      x = lag_s - static_cast<double>(static_cast<uint32_t>(t_us - d->t_hist_us[k])) * 1e-6;
      w = d->omega_hist[k];
    } else {
      x = lag_s;
      w = omega;
    }
    const double y = w - half_kappa * (x * x);
    sx = sx + x;
    sxx = sxx + x * x;
    sy = sy + y;
    sxy = sxy + x * y;
  }
  const double n = static_cast<double>(samples);
  const double den = n * sxx - sx * sx;
  if (!(den > kFitDenMin)) return false;
  *out = (sy * sxx - sx * sxy) / den;
  return true;
}

}  // namespace

void detector_reset(EventDetector* d) {
  d->armed = 0;
  d->have_prev = false;
  d->theta_prev = 0.0;
  d->omega_prev = 0.0;
  d->t_prev_us = 0;
  d->count = 0;
  d->head = 0;
  for (int i = 0; i < kFitMaxSamples; ++i) {
    d->t_hist_us[i] = 0;
    d->omega_hist[i] = 0.0;
  }
}

Crossing detector_update(EventDetector* d, double theta_arm, int samples, double curv, uint32_t t_us,
                         double theta, double omega) {
  Crossing c = {0, 0.0, 0.0};
  if (d->have_prev) {
    // The previous sample joins the history (the ring drops its oldest).
    const int slot = (d->head + d->count) % kFitMaxSamples;
    d->t_hist_us[slot] = d->t_prev_us;
    d->omega_hist[slot] = d->omega_prev;
    if (d->count < kFitMaxSamples) {
      d->count = static_cast<uint8_t>(d->count + 1);
    } else {
      d->head = static_cast<uint8_t>((d->head + 1) % kFitMaxSamples);
    }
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
      double fitted = 0.0;
      if (fit_omega(d, samples, curv, t_us, omega, c.lag_s, c.omega, &fitted)) c.omega = fitted;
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

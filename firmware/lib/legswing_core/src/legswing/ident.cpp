#include "legswing/ident.hpp"

#include "legswing/numeric.hpp"

namespace legswing {

namespace {

// omega_f changed sign (or reached 0) between two filtered samples.
bool turned(double prev, double now) {
  return (prev > 0.0 && now <= 0.0) || (prev < 0.0 && now >= 0.0);
}

bool wants_pulse(const Params& p, const IdentState& s, double theta_f, double omega_f) {
  if (!s.crossed || !(omega_f < 0.0) || !(abs_value(omega_f) < p.ident_omega)) return false;
  if (s.last_peak < p.ident_amp) return theta_f < 0.0;  // before the negative turning point
  return theta_f > 0.0;                                 // after the positive one
}

}  // namespace

void ident_reset(IdentState* s) {
  s->started = false;
  s->start_us = 0;
  s->pulses_done = 0;
  s->crossed = false;
  s->have_prev = false;
  s->prev_theta = 0.0;
  s->prev_omega = 0.0;
  s->last_peak = 0.0;
}

IdentStep ident_step(const Params& p, IdentState* s, uint32_t t_us, bool sampled, bool primed,
                     double theta_f, double omega_f, bool pulse_on) {
  IdentStep r = {false, false};
  if (!s->started) {
    if (!primed) return r;
    s->started = true;
    s->start_us = t_us;
    s->pulses_done = 1;
    r.fire = true;
    return r;
  }
  // Microseconds, as the pulse length (core.cpp): n * 1e-6 would round.
  const double elapsed = static_cast<double>(static_cast<uint32_t>(t_us - s->start_us));
  if (elapsed > p.ident_max_s * 1e6) {
    r.done = true;
    return r;
  }
  if (!sampled) return r;
  bool turning = false;
  if (s->have_prev) {
    turning = turned(s->prev_omega, omega_f);
    if (turning) s->last_peak = abs_value(theta_f);
    if (!pulse_on && turned(s->prev_theta, theta_f)) s->crossed = true;
  }
  s->have_prev = true;
  s->prev_theta = theta_f;
  s->prev_omega = omega_f;
  if (pulse_on) return r;
  if (s->pulses_done < p.ident_pulses) {
    if (wants_pulse(p, *s, theta_f, omega_f)) {
      s->pulses_done = static_cast<uint8_t>(s->pulses_done + 1);
      s->crossed = false;
      r.fire = true;
    }
    return r;
  }
  if (turning && s->last_peak < p.ident_end_amp) r.done = true;
  return r;
}

}  // namespace legswing

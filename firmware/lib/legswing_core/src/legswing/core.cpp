#include "legswing/core.hpp"

#include "legswing/numeric.hpp"

namespace legswing {

namespace {

// Elapsed time between two wrapping microsecond stamps, in microseconds.
// Durations are compared in microseconds (t_s * 1e6 is exactly 100000 for
// t_s = 0.1, while 100000 * 1e-6 rounds below 0.1 and would add a tick).
double elapsed_us(uint32_t now_us, uint32_t then_us) {
  return static_cast<double>(static_cast<uint32_t>(now_us - then_us));
}

// Half a turn (rad). theta comes wrapped into [-pi, pi): two fresh samples
// further apart than this are joined the short way round, over the top
// (through +-pi), never through the bottom.
constexpr double kHalfTurn = 3.141592653589793;

uint32_t sample_errors(const Params& p, const State& s, const Input& in) {
  if (!is_finite(in.theta) || !is_finite(in.omega)) return kErrSensorNonFinite;
  if (abs_value(in.theta) > p.theta_max || abs_value(in.omega) > p.omega_max) {
    return kErrSensorRange;
  }
  // A wrap: the pendulum went over the top between two samples, so |theta|
  // passed pi > theta_max on the way. A range fault, never a crossing (the
  // sign change there is not theta = 0).
  if (in.fresh && s.have_sample && abs_value(in.theta - s.theta_sample) > kHalfTurn) {
    return kErrSensorRange;
  }
  return 0;
}

// Cutting a pulse short spoils the interval's regressor (dU was not applied
// for the full t_s), so the next event must not adapt on it.
void cut_pulse(State* s) {
  if (s->pulse.active) adapt_invalidate(&s->adapt);
  s->pulse.active = false;
}

void begin_pulse(State* s, uint32_t t_us, const EventResult& r) {
  s->pulse = {true, t_us, r.u_cmd, r.u_applied};
}

// Latch an error now (after step 3 already ran): the trial stops, torque 0.
void fault_now(State* s, uint32_t bit) {
  s->errors |= bit;
  if (s->mode == kModeRunning) cut_pulse(s);
  s->mode = kModeFault;
  s->start_pending = false;
}

// Everything this tick computed, finite? (The app's torque guard stays; this
// is the core's own, so a NaN never leaves the core with mode RUNNING.)
bool output_finite(const Output& o) {
  bool ok = is_finite(o.theta_f) && is_finite(o.omega_f) && is_finite(o.event_lag) &&
            is_finite(o.z) && is_finite(o.pred_error) && is_finite(o.u_cmd) &&
            is_finite(o.u_applied);
  for (int i = 0; i < 3; ++i) ok = ok && is_finite(o.a[i]) && is_finite(o.b[i]) && is_finite(o.c[i]);
  return ok;
}

// Step 4 of an identification trial: its pulses (of known torque, inside
// [u_min, u_max] by validate()) and its end, which stops the trial by itself.
void ident_tick(const Params& p, State* s, uint32_t t_us, bool sampled, Output* out) {
  const IdentStep r = ident_step(p, &s->ident, t_us, sampled, s->theta_f.primed, s->theta_f.value,
                                 s->omega_f.value, s->pulse.active);
  if (r.done) {
    s->pulse.active = false;
    s->start_pending = false;
    s->mode = kModeIdle;
    return;
  }
  if (r.fire) {
    s->start_pending = false;
    s->pulse = {true, t_us, p.ident_torque, p.ident_torque};
    out->acted = 1;
  }
}

}  // namespace

void core_reset(State* s, const Params& p) {
  s->mode = kModeIdle;
  s->errors = 0;
  s->start_pending = false;
  s->have_tick = false;
  s->t_prev_us = 0;
  s->last_fresh_us = 0;
  s->have_sample = false;
  s->theta_sample = 0.0;
  filter_reset(&s->theta_f);
  filter_reset(&s->omega_f);
  detector_reset(&s->detector);
  plaus_reset(&s->plaus);
  adapt_reset(&s->adapt, p);
  ident_reset(&s->ident);
  s->pulse = {false, 0, 0.0, 0.0};
}

double performance(const Params& p, int8_t direction, double omega) {
  if (p.perf == kPerfOmega) return static_cast<double>(direction) * omega;
  const double k = 0.5 * p.m_hat * p.l_hat * p.l_hat;
  return k * omega * omega;
}

void core_step(const Params& p, State* s, const Input& in, Output* out) {
  // 1. Timestamp, hardware flags, sample.
  if (!s->have_tick) {
    s->have_tick = true;
    s->last_fresh_us = in.t_us;
  } else if (static_cast<int32_t>(in.t_us - s->t_prev_us) <= 0) {
    s->errors |= kErrTimeNonMonotonic;
  }
  s->t_prev_us = in.t_us;
  plaus_tick(&s->plaus, in.t_us);
  s->errors |= in.hw_faults & kHwFaultMask;
  const uint32_t bad_sample = sample_errors(p, *s, in);
  s->errors |= bad_sample;
  if (in.fresh && is_finite(in.theta)) {  // the next fresh sample's neighbour, valid or not
    s->have_sample = true;
    s->theta_sample = in.theta;
  }

  // 2. Filter and detect, on fresh valid samples only; a crossing lies
  // between two consecutive valid samples, never across a rejected one.
  Crossing crossing = {0, 0.0, 0.0};
  if (in.fresh && bad_sample != 0) {
    detector_reset(&s->detector);
    plaus_break(&s->plaus);
  }
  const bool sampled = in.fresh && bad_sample == 0;
  if (sampled) {
    s->last_fresh_us = in.t_us;
    plaus_sample(p, &s->plaus, in.t_us, in.theta, in.omega);
    const double th = filter_update(&s->theta_f, in.theta, p.alpha_theta);
    const double om = filter_update(&s->omega_f, in.omega, p.alpha_omega);
    crossing = detector_update(&s->detector, p.theta_arm, p.event_samples, p.event_curv, in.t_us,
                               th, om);
  }

  // 3. Stale or implausible sensor; any latched error stops the trial with
  // zero torque.
  if (elapsed_us(in.t_us, s->last_fresh_us) > p.stale_timeout * 1e6) s->errors |= kErrSensorStale;
  s->errors |= plaus_errors(p, s->plaus, in.t_us, s->mode == kModeRunning);
  if (s->errors != 0) {
    if (s->mode == kModeRunning) cut_pulse(s);
    s->mode = kModeFault;
    s->start_pending = false;
  }

  out->event = crossing.direction;
  out->event_lag = crossing.lag_s;
  out->z = crossing.direction != 0 ? performance(p, crossing.direction, crossing.omega) : 0.0;
  out->acted = 0;
  out->adapted = 0;
  out->pred_error = 0.0;

  // 4. Controller. A trial that starts at the bottom (the bench starts at
  // rest at theta = 0, where no crossing happens by itself) treats the
  // start as a rising crossing with the current speed: the law then sees
  // dz = z - z0 and kicks the pendulum with its own deadbeat pulse.
  if (s->mode == kModeRunning && p.ident != 0) {
    ident_tick(p, s, in.t_us, sampled, out);
  } else if (s->mode == kModeRunning) {
    EventResult r = {false, 0, 0.0, 0.0, 0.0, 0.0, 0.0, false};
    if (crossing.direction != 0) {
      s->start_pending = false;
      r = on_event(p, &s->adapt, crossing.direction, out->z);
    } else if (s->start_pending && s->theta_f.primed) {
      s->start_pending = false;
      if (abs_value(s->theta_f.value) <= p.theta_arm) {
        out->z = performance(p, 1, s->omega_f.value);
        r = on_event(p, &s->adapt, 1, out->z);
      }
    }
    if (r.numeric_fault) fault_now(s, kErrNumeric);
    if (r.acted) {
      begin_pulse(s, in.t_us, r);
      out->acted = 1;
    }
    out->adapted = r.adapted;
    out->pred_error = r.pred_error;
  }

  // 5. Pulse: constant torque for t_s from the tick that set it.
  const double pulse_s = p.ident != 0 ? p.ident_pulse_s : p.t_s;
  if (s->pulse.active && !(elapsed_us(in.t_us, s->pulse.start_us) < pulse_s * 1e6)) {
    s->pulse.active = false;
  }
  const bool on = s->mode == kModeRunning && s->pulse.active;
  out->u_cmd = on ? s->pulse.u_cmd : 0.0;
  out->u_applied = on ? s->pulse.u_applied : 0.0;

  out->theta_f = s->theta_f.value;
  out->omega_f = s->omega_f.value;
  for (int i = 0; i < 3; ++i) {
    out->a[i] = s->adapt.a[i];
    out->b[i] = s->adapt.b[i];
    out->c[i] = s->adapt.c[i];
  }
  // 6. Last check of the core's own: anything non-finite faults, torque 0.
  if (!output_finite(*out)) {
    fault_now(s, kErrNumeric);
    out->u_cmd = 0.0;
    out->u_applied = 0.0;
  }
  out->mode = s->mode;
  out->errors = s->errors;
}

CommandStatus core_start(State* s, const Params& p) {
  if (s->errors != 0) return kCmdFaulted;
  if (s->mode == kModeRunning) return kCmdRunning;
  if (validate(p) != kParamOk) return kCmdInvalidParams;
  adapt_reset(&s->adapt, p);
  ident_reset(&s->ident);
  s->pulse.active = false;
  s->start_pending = true;
  s->mode = kModeRunning;
  plaus_rearm(&s->plaus);  // a reading frozen before the trial counts from its first tick
  return kCmdOk;
}

void core_stop(State* s) {
  cut_pulse(s);
  s->start_pending = false;
  if (s->mode == kModeRunning) s->mode = kModeIdle;
}

void core_estop(State* s) {
  cut_pulse(s);
  s->start_pending = false;
  s->errors |= kErrEstop;
  s->mode = kModeFault;
}

void core_clear_faults(State* s) {
  s->errors = 0;
  s->have_sample = false;  // the next sample is the new reference for the wrap check
  plaus_break(&s->plaus);   // and for the consistency check
  if (s->mode == kModeFault) s->mode = kModeIdle;
}

ParamStatus core_set_param(const State& s, Params* p, uint16_t id, double value) {
  if (s.mode == kModeRunning) return kParamBusy;
  return set_param(p, id, value);
}

}  // namespace legswing

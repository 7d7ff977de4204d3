#include "legswing/plant/event_loop.hpp"

#include "legswing/adaptive.hpp"
#include "legswing/core.hpp"

namespace legswing {
namespace plant {

namespace {

struct Segment {
  double t;      ///< time at its end (s)
  PlantState x;  ///< state at its end
  bool crossed;  ///< it ended at a theta = 0 crossing in the expected direction
};

// True when theta went from the side opposite `expect` to `expect`'s side
// (or onto zero): a crossing in the direction we wait for.
bool crossed(int8_t expect, double before, double after) {
  return expect > 0 ? (before < 0.0 && after >= 0.0) : (before > 0.0 && after <= 0.0);
}

// Integrate from (t, x) for `steps` steps of length h under `torque`, or
// until the expected crossing. The end time t_end is passed in, so a pulse
// ends exactly where on_event put it.
Segment integrate(const Pendulum& plant, int32_t integrator, double torque, double t,
                  PlantState x, int8_t expect, int64_t steps, double h, double t_end,
                  int64_t* step_count) {
  TaylorSeries series;
  for (int64_t k = 0; k < steps; ++k) {
    PlantState y;
    if (integrator == kIntegratorTaylor) {
      taylor_series(plant, x, torque, &series);
      y = taylor_eval(series, h);
    } else {
      y = rk4_step(plant, x, torque, h);
    }
    ++*step_count;
    if (crossed(expect, x.theta, y.theta)) {
      double tau;
      PlantState at;
      if (integrator == kIntegratorTaylor) {
        tau = taylor_crossing(series, h, y.theta);
        at = taylor_eval(series, tau);
      } else {
        tau = crossing_time(plant, x, torque, h, y.theta);
        at = rk4_step(plant, x, torque, tau);
      }
      at.theta = 0.0;  // the crossing is theta = 0 (as the SciPy reference sets it)
      return {t + static_cast<double>(k) * h + tau, at, true};
    }
    x = y;
  }
  return {t_end, x, false};
}

int64_t steps_for(double length, double step) {
  int64_t n = static_cast<int64_t>(length / step);
  if (static_cast<double>(n) * step < length) ++n;
  return n < 1 ? 1 : n;
}

}  // namespace

IntervalResult run_interval(const Pendulum& plant, const IntervalConfig& config) {
  IntervalResult result = {false, false, 0.0, 0.0, 0};
  const bool integrator_ok =
      config.integrator == kIntegratorTaylor || config.integrator == kIntegratorRk4;
  // Written as positive comparisons so that NaN fails them.
  const bool finite_speed = config.omega0 > -1e300 && config.omega0 < 1e300;
  const bool finite_torque = config.torque > -1e300 && config.torque < 1e300;
  if (!integrator_ok || !(plant.inertia > 0.0) || !(config.step > 0.0) ||
      !(config.horizon > 0.0 && config.horizon < 1e300) || !finite_speed ||
      config.omega0 == 0.0 || !finite_torque || !(config.t_s >= 0.0 && config.t_s < 1e300) ||
      config.crossings < 1 || config.crossings > kMaxIntervalCrossings) {
    return result;
  }
  // Bounded work: at most kMaxIntervalSteps steps per piece.
  if (!(config.horizon / config.step <= kMaxIntervalSteps) ||
      !(config.t_s / config.step <= kMaxIntervalSteps)) {
    return result;
  }
  result.valid = true;
  double t = 0.0;
  PlantState x = {0.0, config.omega0};
  int8_t expect = config.omega0 > 0.0 ? -1 : 1;
  int32_t remaining = config.crossings;
  const double pulse_end = config.t_s;
  // Each piece ends at a crossing, at the pulse's end (once) or stops the
  // run: at most crossings + 1 pieces.
  for (int32_t piece = 0; piece <= config.crossings; ++piece) {
    Segment seg;
    if (t < pulse_end) {
      const double length = pulse_end - t;
      const int64_t n = steps_for(length, config.step);
      seg = integrate(plant, config.integrator, config.torque, t, x, expect, n,
                      length / static_cast<double>(n), pulse_end, &result.steps);
    } else {
      const int64_t n = steps_for(config.horizon, config.step);
      seg = integrate(plant, config.integrator, 0.0, t, x, expect, n, config.step,
                      t + config.horizon, &result.steps);
      if (!seg.crossed) return result;
    }
    t = seg.t;
    x = seg.x;
    if (seg.crossed) {
      --remaining;
      if (remaining == 0) {
        result.arrived = true;
        result.t = t;
        result.omega = x.omega;
        return result;
      }
      expect = static_cast<int8_t>(-expect);
    }
  }
  return result;
}

EventRunResult run_event_loop(const Pendulum& plant, const Params& params,
                              const EventRunConfig& config, double* error_pct) {
  EventRunResult result = {0, 0, false, 0, 0, 0.0};
  AdaptState state;
  adapt_reset(&state, params);
  double t = 0.0;
  PlantState x = {0.0, config.omega0};
  int8_t direction = 1;
  double torque = 0.0, pulse_end = 0.0;
  // Every iteration ends at a crossing or returns: at most 2 (periods + 1).
  const int32_t max_events = 2 * (config.periods + 1);
  for (int32_t event = 0; event < max_events; ++event) {
    const double noise =
        (config.noise != nullptr && event < config.noise_count) ? config.noise[event] : 0.0;
    const double z = performance(params, direction, x.omega + noise);
    const EventResult r = on_event(params, &state, direction, z);
    ++result.events;
    if (direction > 0) {
      const double z_true = performance(params, direction, x.omega);
      error_pct[result.rising] = 100.0 * (z_true - params.z0) / params.z0;
      ++result.rising;
      if (result.rising > config.periods) return result;
    }
    if (r.acted) {
      // A new pulse replaces any pulse still running, as in core.cpp.
      torque = r.u_applied;
      ++result.pulses;
      result.abs_torque = result.abs_torque + (torque < 0.0 ? -torque : torque);
      pulse_end = t + params.t_s;
    }
    const int8_t expect = static_cast<int8_t>(-direction);
    // At most two pieces to the next crossing: the rest of the pulse, then
    // the free swing (a crossing inside the pulse ends the first).
    bool arrived = false;
    for (int piece = 0; piece < 2 && !arrived; ++piece) {
      Segment seg;
      if (t < pulse_end) {
        const double length = pulse_end - t;
        const int64_t n = steps_for(length, config.step);
        seg = integrate(plant, config.integrator, torque, t, x, expect, n, length / static_cast<double>(n),
                        pulse_end, &result.steps);
      } else {
        const int64_t n = steps_for(config.horizon, config.step);
        seg = integrate(plant, config.integrator, 0.0, t, x, expect, n, config.step, t + config.horizon,
                        &result.steps);
        if (!seg.crossed) {
          result.stopped = true;
          return result;
        }
      }
      t = seg.t;
      x = seg.x;
      arrived = seg.crossed;
    }
    direction = expect;
  }
  return result;
}

}  // namespace plant
}  // namespace legswing

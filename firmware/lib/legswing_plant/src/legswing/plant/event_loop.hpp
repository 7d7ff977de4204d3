// Event-level closed loop: the paper's simulation (Sec. 4.1) in C++.
//
// The same loop as sim/event_loop.py (the SciPy reference): the pendulum
// swings between bottom crossings; at each crossing the control core's own
// legswing::on_event (adaptive.cpp, the firmware's code) measures z, adapts
// and sets the next pulse, which starts at the crossing and lasts t_s. The
// plant is integrated with fixed steps (pendulum.hpp: a Taylor series of
// order kTaylorOrder by default, or classical RK4); each pulse interval is
// cut into equal steps that end exactly where the pulse ends, and each
// crossing is refined by Newton's method inside its step.
//
// Measurement noise: the controller sees omega + noise[k] at event k (both
// directions counted); the recorded error is that of the true z.
#pragma once

#include <stdint.h>

#include "legswing/params.hpp"
#include "legswing/plant/pendulum.hpp"

namespace legswing {
namespace plant {

enum Integrator : int32_t { kIntegratorTaylor = 0, kIntegratorRk4 = 1 };

struct EventRunConfig {
  int32_t integrator;   ///< Integrator
  double step;          ///< step (s), > 0; pulses use t_s / ceil(t_s / step)
  double horizon;       ///< a crossing later than this after the last one: stopped (s)
  double omega0;        ///< bottom speed of the rising start crossing (rad/s)
  int32_t periods;      ///< swing periods after the start, >= 1
  const double* noise;  ///< omega noise per event (rad/s), or nullptr for none
  int32_t noise_count;  ///< entries of noise; events beyond it see no noise
};

struct EventRunResult {
  int32_t rising;    ///< rising events recorded (periods + 1 unless stopped)
  int32_t events;    ///< events of both directions
  bool stopped;      ///< the pendulum stopped swinging before the end
  int64_t steps;      ///< integrator steps (crossing refinements not counted)
  int32_t pulses;     ///< pulses applied (the last event's is not: the run ends there)
  double abs_torque;  ///< sum of |U applied| over those pulses (N*m): the torque used
};

// One interval of the event-to-event map F(z, U) (sim/linearize.py): start
// at theta = 0 with the signed bottom speed omega0, apply the constant
// torque for t_s, coast, and stop at the `crossings`-th bottom crossing
// after the start (crossings alternate in direction, the first one opposite
// to omega0). The same integrators, pulse cut and crossing refinement as
// run_event_loop.
constexpr int32_t kMaxIntervalCrossings = 64;
constexpr double kMaxIntervalSteps = 1e7;  ///< per piece: horizon / step and t_s / step

struct IntervalConfig {
  int32_t integrator;  ///< Integrator
  double step;         ///< step (s), > 0; the pulse uses t_s / ceil(t_s / step)
  double horizon;      ///< no crossing this long after the last one: stopped (s), > 0
  double omega0;       ///< signed bottom speed at the start (rad/s), != 0
  double torque;       ///< constant torque over the pulse (N*m)
  double t_s;          ///< pulse duration (s), >= 0
  int32_t crossings;   ///< 1..kMaxIntervalCrossings
};

struct IntervalResult {
  bool valid;      ///< the configuration passed validation
  bool arrived;    ///< the closing crossing was reached (false: the pendulum stopped)
  double t;        ///< time of the closing crossing (s)
  double omega;    ///< signed speed there (rad/s)
  int64_t steps;   ///< integrator steps (crossing refinements not counted)
};

IntervalResult run_interval(const Pendulum& plant, const IntervalConfig& config);

// Run one closed loop; error_pct[k] = 100 (z_k - z0) / z0 at rising event k
// (k = 0 is the start), for k < result.rising. error_pct needs periods + 1
// entries.
EventRunResult run_event_loop(const Pendulum& plant, const Params& params,
                              const EventRunConfig& config, double* error_pct);

}  // namespace plant
}  // namespace legswing

// The identification trial (param ident = 1): pulses of known torque, then a
// free decay, so that `legswing fit` can tell the inertia from the gravity
// moment and the friction (issue 21, Build 6).
//
// A Start with ident = 1 runs this in place of the controller:
//   1. the first pulse at the first filtered sample (the pendulum at rest);
//   2. each later pulse near a turning point, once the pendulum has been
//      through the bottom since the last one and -ident_omega < omega_f < 0:
//      while the last turning point was below ident_amp, before the negative
//      turning point (the pull, counter-clockwise, turns the swing and then
//      follows it: pumps; omega takes both signs under the pulse, so its
//      torque is not a multiple of sign(omega) and cannot pass for Coulomb
//      friction, nor of omega for damping); at or above it, after the
//      positive turning point (the pull holds the swing back: brakes);
//   3. after the last pulse, torque off: the trial ends by itself (idle) at
//      the first turning point below ident_end_amp, or ident_max_s after its
//      first pulse, whichever comes first.
// Mirrored by sim/reference/ident.py, the same operations in the same order.
#pragma once

#include <stdint.h>

#include "legswing/params.hpp"

namespace legswing {

struct IdentState {
  bool started;         ///< the first pulse has fired
  uint32_t start_us;    ///< its tick
  uint8_t pulses_done;  ///< pulses fired so far
  bool crossed;         ///< theta_f changed sign since the last pulse ended
  bool have_prev;       ///< prev_theta / prev_omega hold a filtered sample
  double prev_theta;    ///< theta_f of the previous fresh sample (rad)
  double prev_omega;    ///< omega_f of the previous fresh sample (rad/s)
  double last_peak;     ///< |theta_f| at the last turning point (rad)
};

struct IdentStep {
  bool fire;  ///< begin a pulse of ident_torque this tick
  bool done;  ///< the trial is over: torque off, idle
};

// At every Start.
void ident_reset(IdentState* s);

// One tick of a running identification trial. sampled: this tick filtered a
// fresh valid sample (theta_f, omega_f are new); primed: the filters hold
// one; pulse_on: a pulse is being applied.
IdentStep ident_step(const Params& p, IdentState* s, uint32_t t_us, bool sampled, bool primed,
                     double theta_f, double omega_f, bool pulse_on);

}  // namespace legswing

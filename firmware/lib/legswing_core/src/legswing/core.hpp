// The portable control core: one step per 1 kHz control tick.
//
// Data plus a step function: the caller owns Params and State, passes each
// tick's timestamp and IMU sample in Input, and reads Output. No clock, no
// I/O, no heap, no exceptions; the same source compiles for the Teensy, the
// native twin, the Python binding and the QEMU harness.
//
// Tick order (mirrored exactly by sim/reference/core.py):
//   1. timestamp check, hardware fault flags, sample validation -> error bits
//   2. fresh valid sample: filter, then crossing detection
//   3. stale and plausibility checks (plausibility.hpp); any error bit ->
//      FAULT, pulse cut, torque 0
//   4. RUNNING: start event (once) or crossing -> adaptive law -> new pulse;
//      with ident = 1 the identification trial instead (ident.hpp)
//   5. pulse output: U for t_s after the event tick, then 0
//   6. any non-finite output -> kErrNumeric, FAULT, torque 0
#pragma once

#include <stdint.h>

#include "legswing/adaptive.hpp"
#include "legswing/errors.hpp"
#include "legswing/event_detector.hpp"
#include "legswing/filter.hpp"
#include "legswing/ident.hpp"
#include "legswing/params.hpp"
#include "legswing/plausibility.hpp"

namespace legswing {

enum Mode : uint8_t { kModeIdle = 0, kModeRunning = 1, kModeFault = 2 };

enum CommandStatus : uint8_t {
  kCmdOk = 0,
  kCmdFaulted = 1,        // error bits latched: clear_faults() first
  kCmdInvalidParams = 2,  // the active parameter set does not validate
  kCmdRunning = 3,        // already running
};

struct Input {
  uint32_t t_us;       ///< tick timestamp (us), wraps like micros()
  double theta;        ///< IMU angle, configured axis/sign/offset applied (rad)
  double omega;        ///< IMU angular velocity (rad/s)
  bool fresh;          ///< true if theta/omega are a new IMU sample, false if a repeat
  uint32_t hw_faults;  ///< kErrImuBus | kErrMotor | kErrLink as reported by drivers
};

struct Pulse {
  bool active;
  uint32_t start_us;  ///< tick at which the pulse began (us)
  double u_cmd;       ///< torque asked for (N*m)
  double u_applied;   ///< torque after saturation (N*m)
};

struct State {
  uint8_t mode;            ///< Mode
  uint32_t errors;         ///< latched ErrorBit word
  bool start_pending;      ///< start() called; the start event not yet resolved
  bool have_tick;          ///< a previous tick exists
  uint32_t t_prev_us;      ///< previous tick's timestamp
  uint32_t last_fresh_us;  ///< last fresh valid sample (or first tick)
  bool have_sample;        ///< theta_sample holds a fresh valid sample
  double theta_sample;     ///< theta of the last fresh valid sample (rad, unfiltered)
  ExpFilter theta_f;
  ExpFilter omega_f;
  EventDetector detector;
  Plausibility plaus;
  AdaptState adapt;
  IdentState ident;  ///< the identification trial (p.ident = 1)
  Pulse pulse;
};

struct Output {
  double theta_f;     ///< filtered theta (rad)
  double omega_f;     ///< filtered omega (rad/s)
  int8_t event;       ///< 0, +1 or -1: bottom crossing detected this tick
  double event_lag;   ///< crossing to detection (s), 0 without event
  double z;           ///< performance variable at the crossing (or start), else 0
  uint8_t acted;      ///< 1 if the controller set a new pulse this tick
  uint8_t adapted;    ///< 1..3: model adapted this tick, 0 none
  double pred_error;  ///< e(k) of the adaptation this tick, else 0
  double u_cmd;       ///< torque asked for this tick (N*m)
  double u_applied;   ///< torque applied this tick (N*m); 0 unless RUNNING
  double a[3];        ///< a-hat of models 1..3 after this tick
  double b[3];        ///< b-hat
  double c[3];        ///< c-hat (affine formulation)
  uint8_t mode;       ///< Mode after this tick
  uint32_t errors;    ///< latched error bits after this tick
};

// Power-on state: idle, no faults, estimates from p.
void core_reset(State* s, const Params& p);

// z at an event: energy 0.5*m_hat*l_hat^2*omega^2 at theta = 0 (the
// potential term vanishes there exactly), or the speed direction*omega.
double performance(const Params& p, int8_t direction, double omega);

void core_step(const Params& p, State* s, const Input& in, Output* out);

// Commands, called between ticks.
CommandStatus core_start(State* s, const Params& p);
void core_stop(State* s);
void core_estop(State* s);
void core_clear_faults(State* s);
// set_param refused while RUNNING; otherwise as legswing::set_param.
ParamStatus core_set_param(const State& s, Params* p, uint16_t id, double value);

}  // namespace legswing

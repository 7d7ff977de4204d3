// The one plant: the pendulum with friction, an offset, a delay and springs,
// with the drive in front of it, advanced one control tick at a time.
//
//   I theta'' = u(t - d) - c theta' - tau_c tanh(theta'/eps) - G sin(theta - theta0) - k theta
//
// u is the joint torque the drive delivers: joint = gear * clamp(motor,
// +-motor_limit), and 0 instead of a push when the cable is one-way. The
// torque is held over each tick (zero-order hold) and the delay d is
// (m + f) ticks: tick i sees u[i-m] for the fraction 1 - f and u[i-m-1]
// for f (the exact impulse of a held torque delayed by d; the same
// definition as sim/plant_model.py delayed_torque). Before the plant's first
// tick the torque was 0 (the pendulum is released with the motor off).
//
// The paper's pendulum (pendulum.hpp, eq. 5) is the special case
// tau_c = theta0 = d = 0, and gives the same bits as rk4_step: the
// Coulomb term is skipped when tau_c is 0, and theta - 0 is theta.
// Portable C++17: no heap, no exceptions, no libm, bounded loops.
#pragma once

#include <stdint.h>

#include "legswing/plant/pendulum.hpp"
#include "legswing/plant/trig.hpp"

namespace legswing {
namespace plant {

// The longest torque delay a tick plant holds (ticks): 0.1 s at 1 kHz,
// above any drive's latency (the fit searches up to 30 ms).
constexpr uint32_t kMaxDelayTicks = 100;
constexpr uint32_t kMaxPlantSubsteps = 1000;

struct PlantModel {
  double inertia;            ///< I about the pivot (U*s^2/rad), > 0
  double gravity_moment;     ///< G (U)
  double viscous;            ///< c (U*s/rad)
  double coulomb;            ///< tau_c (U), >= 0
  double coulomb_smoothing;  ///< eps of tanh(theta'/eps) (rad/s), > 0
  double angle_offset;       ///< theta0: the angle sensor's zero against gravity's (rad)
  double torque_delay;       ///< d (s), >= 0
  double stiffness;          ///< k (U/rad)
};

// The paper's eq. (5) pendulum as a PlantModel (no Coulomb, offset or delay).
inline PlantModel model_of(const Pendulum& p, double coulomb_smoothing = 0.05) {
  return {p.inertia, p.gravity_moment, p.damping, 0.0, coulomb_smoothing, 0.0, 0.0, p.stiffness};
}

struct Drive {
  double gear;         ///< joint torque per motor torque, signed (gear_ratio * motor_sign)
  double motor_limit;  ///< |motor torque| the motor delivers at most (N*m at the motor), > 0
  bool one_way;        ///< the cable can only pull: a negative joint torque is 0
};

// The model's theta'' (rad/s^2) under an already delayed joint torque u,
// with inv_inertia = 1 / I; the order of pendulum.hpp's accel plus the
// Coulomb term after the viscous one.
inline double model_accel(const PlantModel& p, double inv_inertia, double theta, double omega,
                          double torque) {
  double f = torque - p.viscous * omega;
  if (p.coulomb != 0.0) f = f - p.coulomb * det_tanh(omega / p.coulomb_smoothing);
  return (f - p.gravity_moment * det_sin(theta - p.angle_offset) - p.stiffness * theta) *
         inv_inertia;
}

// One classical RK4 step of length h (s) under a constant torque (rk4_step's order).
inline PlantState model_rk4_step(const PlantModel& p, const PlantState& x, double torque,
                                 double h) {
  const double inv_i = 1.0 / p.inertia;
  const double th = x.theta, om = x.omega;
  const double a1 = model_accel(p, inv_i, th, om, torque);
  const double th2 = th + 0.5 * h * om, om2 = om + 0.5 * h * a1;
  const double a2 = model_accel(p, inv_i, th2, om2, torque);
  const double th3 = th + 0.5 * h * om2, om3 = om + 0.5 * h * a2;
  const double a3 = model_accel(p, inv_i, th3, om3, torque);
  const double th4 = th + h * om3, om4 = om + h * a3;
  const double a4 = model_accel(p, inv_i, th4, om4, torque);
  return {th + h / 6.0 * (om + 2.0 * om2 + 2.0 * om3 + om4),
          om + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)};
}

// Finite numbers, I > 0, tau_c >= 0, eps > 0, 0 <= d <= kMaxDelayTicks * dt.
bool plant_model_valid(const PlantModel& p, double dt);
bool drive_valid(const Drive& d);

// The joint torque the drive delivers for a motor-torque command (N*m).
double drive_joint_torque(const Drive& d, double motor_torque);

class TickPlant {
 public:
  // A plant at rest at (0, 0); configure() before use.
  TickPlant();
  // False (and the plant unchanged) unless the model, drive, dt > 0 and
  // 1 <= substeps <= kMaxPlantSubsteps are valid.
  bool configure(const PlantModel& model, const Drive& drive, double dt, uint32_t substeps,
                 const PlantState& start);

  // One tick under this motor-torque command: drive, delay, substeps RK4 steps.
  void step_motor(double motor_torque) { step_joint(drive_joint_torque(drive_, motor_torque)); }
  // One tick under this joint torque (already through a drive).
  void step_joint(double joint_torque);

  const PlantState& state() const { return x_; }
  // The delayed joint torque the last tick integrated (N*m).
  double applied_torque() const { return applied_; }
  const Drive& drive() const { return drive_; }

 private:
  PlantModel model_;
  Drive drive_;
  PlantState x_;
  double h_;             // substep (s)
  uint32_t substeps_;
  uint32_t delay_whole_;  // m of d = (m + f) ticks
  double delay_frac_;     // f
  double history_[kMaxDelayTicks + 2];  // joint torques of the last ticks, ring
  uint32_t head_;         // where the next tick's torque goes
  double applied_;
};

}  // namespace plant
}  // namespace legswing

#include "legswing/plant/tick_plant.hpp"

namespace legswing {
namespace plant {

namespace {
bool finite(double x) { return x - x == 0.0; }
constexpr uint32_t kHistory = kMaxDelayTicks + 2;
}  // namespace

bool plant_model_valid(const PlantModel& p, double dt) {
  if (!(finite(p.inertia) && p.inertia > 0.0 && finite(p.gravity_moment) && finite(p.viscous) &&
        finite(p.coulomb) && p.coulomb >= 0.0 && finite(p.coulomb_smoothing) &&
        p.coulomb_smoothing > 0.0 && finite(p.angle_offset) && finite(p.stiffness))) {
    return false;
  }
  // The delay in ticks, compared without dividing (dt > 0 checked by the caller).
  return finite(p.torque_delay) && p.torque_delay >= 0.0 &&
         p.torque_delay <= static_cast<double>(kMaxDelayTicks) * dt;
}

bool drive_valid(const Drive& d) {
  return finite(d.gear) && finite(d.motor_limit) && d.motor_limit > 0.0;
}

double drive_joint_torque(const Drive& d, double motor_torque) {
  double m = motor_torque;
  if (m > d.motor_limit) m = d.motor_limit;
  if (m < -d.motor_limit) m = -d.motor_limit;
  const double joint = d.gear * m;
  return d.one_way && joint < 0.0 ? 0.0 : joint;
}

TickPlant::TickPlant()
    : model_{1.0, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0},
      drive_{1.0, 1.0, false},
      x_{0.0, 0.0},
      h_(1e-4),
      substeps_(10),
      delay_whole_(0),
      delay_frac_(0.0),
      history_(),
      head_(0),
      applied_(0.0) {}

bool TickPlant::configure(const PlantModel& model, const Drive& drive, double dt,
                          uint32_t substeps, const PlantState& start) {
  if (!(finite(dt) && dt > 0.0) || substeps < 1 || substeps > kMaxPlantSubsteps) return false;
  if (!plant_model_valid(model, dt) || !drive_valid(drive)) return false;
  if (!finite(start.theta) || !finite(start.omega)) return false;
  model_ = model;
  drive_ = drive;
  x_ = start;
  substeps_ = substeps;
  h_ = dt / static_cast<double>(substeps);
  const double ticks = model.torque_delay / dt;  // 0 .. kMaxDelayTicks (validated)
  uint32_t whole = static_cast<uint32_t>(ticks);  // floor: ticks >= 0
  if (whole > kMaxDelayTicks) whole = kMaxDelayTicks;
  delay_whole_ = whole;
  delay_frac_ = whole == kMaxDelayTicks ? 0.0 : ticks - static_cast<double>(whole);
  for (uint32_t i = 0; i < kHistory; ++i) history_[i] = 0.0;
  head_ = 0;
  applied_ = 0.0;
  return true;
}

void TickPlant::step_joint(double joint_torque) {
  history_[head_] = joint_torque;
  // u[i - lag] sits lag slots behind head_ in the ring.
  const uint32_t now = head_ + kHistory;
  const double u_m = history_[(now - delay_whole_) % kHistory];
  double u = u_m;
  if (delay_frac_ != 0.0) {
    const double u_m1 = history_[(now - delay_whole_ - 1) % kHistory];
    // sim/plant_model.py delayed_torque: (1 - f) u[i-m] + f u[i-m-1].
    u = (1.0 - delay_frac_) * u_m + delay_frac_ * u_m1;
  }
  head_ = (head_ + 1) % kHistory;
  applied_ = u;
  for (uint32_t i = 0; i < substeps_; ++i) x_ = model_rk4_step(model_, x_, u, h_);
}

}  // namespace plant
}  // namespace legswing

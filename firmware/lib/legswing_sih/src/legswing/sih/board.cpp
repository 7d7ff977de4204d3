#include "legswing/sih/board.hpp"

#include "legswing/app/odrive_ascii.hpp"
#include "legswing/params.hpp"

namespace legswing {
namespace sih {

namespace {
bool finite(double x) { return x - x == 0.0; }
}  // namespace

SihSetup default_sih_setup() {
  SihSetup s;
  // Pendulum.point_mass(m, c, length=1): I = m l l, G = m g l (sim/pendulum.py).
  const double m = 1.889, c = 0.0889, l = 1.0, g = 9.81;
  s.sim.model = plant::model_of({m * l * l, m * g * l, c, 0.0});
  // z = 0.5 m_hat l_hat^2 omega^2 at the bottom: +30 % energy is sqrt(1.3) x speed.
  const Params p = default_params();
  const double omega0 = det_sqrt(2.0 * p.z0 / (p.m_hat * p.l_hat * p.l_hat));
  s.sim.theta0 = 0.0;
  s.sim.omega0 = omega0 * det_sqrt(1.0 + 0.30);
  s.sim.substeps = 10;
  s.sim.one_way = false;
  // sim/imu.py ImuConfig() scaled by the paper plant's noise 0.2.
  s.sim.imu = {10, 0, 0.005 * 0.2, 0.05 * 0.2, 0.0, 0, kEulerPitch, true, kImuFaultNone, 0};
  s.app = app::rig_config();
  s.app.gear_ratio = 1.0;
  s.app.motor_min = -100.0;
  s.app.motor_max = 100.0;
  s.sim.motor_limit = 100.0;  // the firmware's own limit: the motor never clips further
  s.device = app::DeviceId();  // unknown: the bare Teensy reports its own (main_sih.cpp)
  return s;
}

bool sih_setup_valid(const SihSetup& s) {
  if (!plant::plant_model_valid(s.sim.model, kTickS)) return false;
  if (!(finite(s.sim.motor_limit) && s.sim.motor_limit > 0.0)) return false;
  if (!finite(s.sim.theta0) || !finite(s.sim.omega0)) return false;
  if (s.sim.substeps < 1 || s.sim.substeps > kMaxSubsteps) return false;
  return imu_config_valid(s.sim.imu) && app::config_valid(s.app);
}

app::ImuStatus SihImu::read(uint32_t, app::ImuReading* out) {
  const ImuSample s = model_.read(tick_, truth_.theta, truth_.omega);
  if (!s.fresh) return app::kImuNoSample;
  *out = app::ImuReading{};
  // map_imu computes theta = sign * (raw - offset): raw = sign * theta + offset
  // (exact for the SIH's own configurations: offset 0, signs +1).
  out->euler[app_.theta_axis] = static_cast<double>(app_.theta_sign) * s.theta + app_.theta_offset;
  out->gyro[app_.omega_axis] = static_cast<double>(app_.omega_sign) * s.omega;
  return app::kImuFresh;
}

bool SihMotor::update(uint32_t, double motor_nm) {
  const double q = static_cast<double>(app::quantise_torque(motor_nm)) * 1e-4;
  const bool changed = !sent_any_ || q != sent_nm_;
  sent_any_ = true;
  sent_nm_ = q;
  // The ODrive parses the torque with sscanf("%f"): a float32.
  torque_ = static_cast<double>(static_cast<float>(q));
  if (changed) ++commands_;
  return changed;
}

SihBoard::SihBoard(const SihSetup& setup)
    : setup_(setup),
      plant_(),
      imu_(setup_.sim.imu, setup_.app, plant_.state()),
      motor_(),
      tick_(0),
      held_(true) {
  // Valid by construction (decode_setup and default_sih_setup check it); an
  // invalid one leaves the plant at rest at (0, 0) rather than undefined.
  plant_.configure(setup_.sim.model, drive(), kTickS, setup_.sim.substeps,
                   {setup_.sim.theta0, setup_.sim.omega0});
}

plant::Drive SihBoard::drive() const {
  return {setup_.app.gear_ratio * static_cast<double>(setup_.app.motor_sign), setup_.sim.motor_limit,
          setup_.sim.one_way};
}

double SihBoard::joint_torque() const { return plant::drive_joint_torque(plant_.drive(), motor_.torque()); }

void SihBoard::end_tick(bool running) {
  if (held_) {
    held_ = !running;  // released by the tick that started the trial
    if (!held_) imu_.release(tick_ + 1);
  } else {
    plant_.step_joint(joint_torque());
  }
  ++tick_;
}

}  // namespace sih
}  // namespace legswing

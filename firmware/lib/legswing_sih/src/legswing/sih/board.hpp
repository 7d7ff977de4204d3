// SIH (simulation in hardware): the pendulum and its sensor on the board.
//
// The firmware's App sees the usual hal.hpp interfaces; behind them the SIH
// build puts the C++ plant (legswing_plant's tick_plant.hpp: the one plant
// model with its drive) and the IMU model (imu_model.hpp), stepped once per 1 kHz tick, and a
// motor that hands the commanded torque straight to the plant. Nothing here
// touches a UART to an ODrive: the SIH build has no motor output at all.
//
// One tick, in the order the twin steps its native device:
//   1. App::tick: the IMU reads the plant's state before this tick,
//      the core decides, the motor takes the torque;
//   2. the plant advances one tick (substeps RK4 steps) under that torque
//      through the drive: joint = gear_ratio * motor_sign * motor torque
//      limited to +-motor_limit (a one-way cable cannot push), then the
//      plant's torque delay.
// The plant is held at its initial state until the first tick the core
// runs a trial (the pendulum is released by the Start command, as the twin
// releases it).
#pragma once

#include <stdint.h>

#include "legswing/app/config.hpp"
#include "legswing/app/hal.hpp"
#include "legswing/plant/tick_plant.hpp"
#include "legswing/sih/imu_model.hpp"

namespace legswing {
namespace sih {

constexpr uint32_t kTickUs = 1000;
constexpr double kTickS = 1e-3;
constexpr uint32_t kMaxSubsteps = plant::kMaxPlantSubsteps;

struct SihConfig {
  plant::PlantModel model;  ///< the pendulum (torque in N*m at the joint)
  double motor_limit;       ///< |motor torque| the simulated motor delivers (N*m), > 0
  double theta0;       ///< initial angle (rad), held until the trial starts
  double omega0;       ///< initial speed (rad/s)
  uint32_t substeps;   ///< RK4 steps per tick, 1 .. kMaxSubsteps (TickPlant: 10)
  bool one_way;        ///< the cable can only pull: negative joint torque is 0
  ImuModelConfig imu;
};

// What the SIH image simulates and how the firmware is configured.
struct SihSetup {
  SihConfig sim;
  app::AppConfig app;
  app::DeviceId device;  ///< the Identity reply's serial and boot id (from the host's setup)
};

// The default of the SIH image on a bare Teensy, and of `legswing twin`:
// the paper's true plant (m = 1.889 kg, c = 0.0889 N*m*s/rad, l = 1 m,
// point mass), starting at the bottom 30 % above the target energy of the
// default parameters, IMU noise 0.2 x the BNO055 model, seed 0; direct
// drive (gear 1, +-100 N*m).
SihSetup default_sih_setup();

// The plant model valid (plant::plant_model_valid at 1 kHz), motor_limit > 0,
// substeps in range, IMU config valid, the firmware configuration valid
// (app::config_valid).
bool sih_setup_valid(const SihSetup& s);

class SihImu final : public app::Imu {
 public:
  SihImu(const ImuModelConfig& config, const app::AppConfig& app, const plant::PlantState& truth)
      : model_(config), app_(app), truth_(truth), tick_(0) {}
  // The BNO055's view: theta into euler[theta_axis], omega into
  // gyro[omega_axis], undoing the configured sign and offset.
  app::ImuStatus read(uint32_t now_us, app::ImuReading* out) override;
  void set_tick(uint32_t tick) { tick_ = tick; }
  void release(uint32_t tick) { model_.release(tick); }

 private:
  ImuModel model_;
  const app::AppConfig& app_;
  const plant::PlantState& truth_;
  uint32_t tick_;
};

// The motor: the torque the firmware commands, with the ODrive's resolution
// (the driver's 1e-4 N*m text quantum, then the ODrive's float32), applied
// from the next plant step on. Always ready, never faulted.
class SihMotor final : public app::Motor {
 public:
  bool update(uint32_t now_us, double motor_nm) override;
  bool faulted() const override { return false; }
  bool ready() const override { return true; }
  double last_sent_nm() const override { return sent_nm_; }
  uint32_t commands_sent() const override { return commands_; }
  uint8_t state() const override { return 5; }  // proto::kMotorStateSimulated: no ODrive
  double torque() const { return torque_; }  ///< motor-shaft torque being applied (N*m)

 private:
  double sent_nm_ = 0.0;
  double torque_ = 0.0;
  uint32_t commands_ = 0;
  bool sent_any_ = false;
};

class SihBoard {
 public:
  explicit SihBoard(const SihSetup& setup);

  app::Imu& imu() { return imu_; }
  app::Motor& motor() { return motor_; }
  const app::AppConfig& app_config() const { return setup_.app; }

  // Before App::tick: the IMU reads this tick's state.
  void begin_tick() { imu_.set_tick(tick_); }
  // After App::tick: advance the plant (running = the core runs a trial).
  void end_tick(bool running);

  uint32_t tick() const { return tick_; }
  uint32_t now_us() const { return kTickUs * (tick_ + 1); }  ///< this tick's timestamp (wraps)
  const plant::PlantState& state() const { return plant_.state(); }
  bool held() const { return held_; }
  double joint_torque() const;  ///< joint torque the plant gets from the motor (N*m)

 private:
  plant::Drive drive() const;

  SihSetup setup_;
  plant::TickPlant plant_;
  SihImu imu_;
  SihMotor motor_;
  uint32_t tick_;
  bool held_;
};

}  // namespace sih
}  // namespace legswing

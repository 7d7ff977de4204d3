#include "legswing/sih/setup_block.hpp"

#include <string.h>

namespace legswing {
namespace sih {

namespace {

// Little-endian reads at a cursor (both targets are little-endian; memcpy
// keeps unaligned access legal).
class Reader {
 public:
  explicit Reader(const uint8_t* p) : p_(p) {}
  uint32_t u32() { return take<uint32_t>(); }
  uint64_t u64() { return take<uint64_t>(); }
  double f64() { return take<double>(); }
  uint8_t u8() { return take<uint8_t>(); }
  int8_t i8() { return take<int8_t>(); }
  void skip(size_t n) { p_ += n; }
  // n bytes into a NUL-terminated string (dst holds n + 1); stops at a NUL.
  void str(char* dst, size_t n) {
    size_t i = 0;
    for (; i < n && p_[i] != 0; ++i) dst[i] = static_cast<char>(p_[i]);
    dst[i] = 0;
    p_ += n;
  }

 private:
  template <typename T>
  T take() {
    T v;
    memcpy(&v, p_, sizeof v);
    p_ += sizeof v;
    return v;
  }
  const uint8_t* p_;
};

}  // namespace

SetupStatus decode_setup(const uint8_t* data, size_t n, SihSetup* out) {
  if (n != kSetupBytes) return kSetupBadHeader;
  Reader r(data);
  if (r.u32() != kSetupMagic || r.u32() != kSetupVersion || r.u32() != kSetupBytes) {
    return kSetupBadHeader;
  }
  r.skip(4);
  SihSetup s;
  s.sim.model.inertia = r.f64();
  s.sim.model.gravity_moment = r.f64();
  s.sim.model.viscous = r.f64();
  s.sim.model.stiffness = r.f64();
  s.sim.theta0 = r.f64();
  s.sim.omega0 = r.f64();
  s.sim.imu.theta_noise_sd = r.f64();
  s.sim.imu.omega_noise_sd = r.f64();
  s.sim.imu.theta_bias = r.f64();
  s.sim.imu.seed = r.u64();
  s.sim.substeps = r.u32();
  s.sim.imu.period_ticks = r.u32();
  s.sim.imu.latency_ticks = r.u32();
  const uint32_t one_way = r.u32();
  s.sim.one_way = one_way != 0;
  s.app.theta_offset = r.f64();
  s.app.gear_ratio = r.f64();
  s.app.motor_min = r.f64();
  s.app.motor_max = r.f64();
  s.app.theta_axis = r.u8();
  s.app.theta_sign = r.i8();
  s.app.omega_axis = r.u8();
  s.app.omega_sign = r.i8();
  s.app.motor_sign = r.i8();
  s.sim.imu.euler_axis = r.u8();
  const uint8_t quantise = r.u8();
  s.sim.imu.quantise = quantise != 0;
  r.skip(1);
  s.app.motor_refresh_us = r.u32();
  const uint32_t fault = r.u32();
  s.sim.imu.fault = static_cast<uint8_t>(fault);
  s.sim.imu.fault_delay_ticks = r.u32();
  r.skip(4);
  s.device = app::DeviceId();
  r.str(s.device.serial, app::DeviceId::kSerialMax);
  s.device.boot_hi = r.u32();
  s.device.boot_lo = r.u32();
  s.sim.model.coulomb = r.f64();
  s.sim.model.coulomb_smoothing = r.f64();
  s.sim.model.angle_offset = r.f64();
  s.sim.model.torque_delay = r.f64();
  s.sim.motor_limit = r.f64();
  if (one_way > 1 || quantise > 1 || fault > kImuFaultNoisy || !sih_setup_valid(s)) {
    return kSetupInvalid;
  }
  *out = s;
  return kSetupOk;
}

}  // namespace sih
}  // namespace legswing

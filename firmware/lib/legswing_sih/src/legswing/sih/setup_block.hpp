// The SIH setup as bytes: how the host hands one SihSetup to the QEMU image
// (over its clock UART) and to the binding, through the same decoder.
// Little-endian, 248 bytes; host/twin/sih_setup.py packs it (its struct
// format mirrors the field order below).
//
//   u32 magic "LSWS", u32 version, u32 size (248), u32 reserved
//   f64 inertia, gravity_moment, viscous, stiffness, theta0, omega0 (initial state)
//   f64 imu theta_noise_sd, omega_noise_sd, theta_bias
//   u64 imu seed
//   u32 substeps, imu period_ticks, imu latency_ticks, one_way (0/1)
//   f64 app theta_offset, gear_ratio, motor_min, motor_max
//   u8 theta_axis, i8 theta_sign, u8 omega_axis, i8 omega_sign, i8 motor_sign,
//   u8 imu euler_axis (0 pitch, 1 roll), u8 imu quantise (0/1), pad
//   u32 motor_refresh_us, u32 imu fault (0 none, 1 frozen, 2 noisy),
//   u32 imu fault delay (ticks after the release), u32 reserved
//   char serial[32] (NUL-padded), u32 boot id high, u32 boot id low
//   f64 coulomb, coulomb_smoothing, angle_offset, torque_delay, motor_limit
//   (version 3: the IMU fault; version 4: the Identity reply's serial and boot
//   id; version 5: the plant's Coulomb friction, offset, delay and the motor limit)
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "legswing/sih/board.hpp"

namespace legswing {
namespace sih {

constexpr uint32_t kSetupMagic = 0x5357534Cu;  // "LSWS"
constexpr uint32_t kSetupVersion = 5;
constexpr size_t kSetupBytes = 248;

enum SetupStatus : uint8_t {
  kSetupOk = 0,
  kSetupBadHeader = 1,  ///< magic, version or size
  kSetupInvalid = 2,    ///< decoded, but sih_setup_valid() refused it
};

SetupStatus decode_setup(const uint8_t* data, size_t n, SihSetup* out);

}  // namespace sih
}  // namespace legswing

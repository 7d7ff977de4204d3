// The firmware loop (legswing::app::App) on the Cortex-M7 under QEMU, for
// bench/bench_loop.py: the same App the Teensy runs (core, protocol,
// telemetry, commands, safety) over scripted hardware (firmware/test/fakes.hpp:
// an IMU, a USB link, a clock and a motor that is always ready), one
// App::tick per input record, called from one call site so that the TCG
// plugin can count its instructions.
//
//   legswing_in.bin : AppInHeader | rx_len bytes (host frames, fed at tick 0)
//                     | n_ticks x InRecord (harness.hpp)
//   legswing_out.bin: AppOut
#include <new>
#include <string.h>

#include "../harness.hpp"
#include "../semihosting.hpp"
#include "fakes.hpp"
#include "legswing/app/config.hpp"
#include "legswing/app/firmware.hpp"

namespace harness {

namespace {

using legswing::app::App;

constexpr uint32_t kAppMagic = 0x4157534Cu;  // "LSWA"
constexpr uint32_t kChunk = 1024;            // records per read
constexpr uint32_t kMaxRx = 512;

struct AppInHeader {
  uint32_t magic;    ///< kAppMagic
  uint32_t n_ticks;  ///< InRecords after the rx bytes
  uint32_t rx_len;   ///< host frame bytes, at most kMaxRx
  uint32_t reserved;
};

struct AppOut {
  uint32_t magic;           ///< kAppMagic
  uint32_t ticks;           ///< App::tick calls
  uint32_t mode;            ///< core mode after the last tick
  uint32_t errors;          ///< core error word after the last tick
  uint32_t telemetry_sent;  ///< telemetry frames written
  uint32_t commands;        ///< commands applied (SetParam, Start)
  uint32_t acted;           ///< ticks on which the controller set a pulse
  uint32_t motor_updates;   ///< torque changes handed to the motor
  uint32_t stack_used;      ///< main stack high-water mark (bytes)
  uint32_t reserved[3];
};

InRecord g_in[kChunk];
uint8_t g_rx[kMaxRx];

// Static storage, constructed in place: the harness runs no constructors.
struct Rig {
  fakes::Imu imu;
  fakes::Motor motor;
  fakes::Link<kMaxRx, 4096> host;
  fakes::Clock clock;
};
alignas(Rig) uint8_t g_rig_storage[sizeof(Rig)];
alignas(App) uint8_t g_app_storage[sizeof(App)];

}  // namespace

// The one call of App::tick (bench_loop.py counts from its entry to here).
// The empty asm after the call keeps it a call (bl), not a tail jump.
__attribute__((noinline)) void tick_once(App* app) {
  app->tick(0);
  __asm__ volatile("" ::: "memory");
}

uint32_t harness_main() {
  const int32_t in = host_open(kInPath, kOpenReadBinary);
  if (in < 0) return kExitIo;
  AppInHeader h;
  if (host_read(in, &h, sizeof h) != 0) return kExitIo;
  const int32_t length = host_flen(in);
  const uint64_t expected = sizeof h + uint64_t{h.rx_len} + uint64_t{h.n_ticks} * sizeof(InRecord);
  if (h.magic != kAppMagic || h.rx_len > kMaxRx || length < 0 ||
      static_cast<uint64_t>(length) != expected) {
    return kExitBadInput;
  }
  if (h.rx_len > 0 && host_read(in, g_rx, h.rx_len) != 0) return kExitIo;

  Rig* rig = new (g_rig_storage) Rig();
  const legswing::app::AppConfig config = legswing::app::rig_config();
  App* app = new (g_app_storage)
      App(rig->imu, rig->motor, rig->host, rig->clock, config, {"legswing qemu", "-"});
  app->begin();
  rig->host.give(g_rx, h.rx_len);

  AppOut out = {kAppMagic, 0, 0, 0, 0, 0, 0, 0, 0, {0, 0, 0}};
  for (uint32_t done = 0; done < h.n_ticks;) {
    const uint32_t n = h.n_ticks - done < kChunk ? h.n_ticks - done : kChunk;
    if (host_read(in, g_in, n * sizeof(InRecord)) != 0) return kExitIo;
    for (uint32_t i = 0; i < n; ++i) {
      const InRecord& r = g_in[i];
      rig->clock.set(r.t_us);
      if (r.fresh) {
        rig->imu.status = legswing::app::kImuFresh;
        rig->imu.r.euler[config.theta_axis] = r.theta;
        rig->imu.r.gyro[config.omega_axis] = r.omega;
      }
      tick_once(app);
      rig->host.tx_len = 0;  // the host drains the link every tick
      out.acted += app->output().acted;
    }
    done += n;
  }
  host_close(in);
  out.ticks = h.n_ticks;
  out.mode = app->state().mode;
  out.errors = app->state().errors;
  out.telemetry_sent = app->counters().telemetry_sent;
  out.commands = app->counters().commands_applied;
  out.motor_updates = rig->motor.commands_sent();
  out.stack_used = stack_used_bytes();
  const int32_t fd = host_open(kOutPath, kOpenWriteBinary);
  if (fd < 0) return kExitIo;
  if (host_write(fd, &out, sizeof out) != 0) return kExitIo;
  host_close(fd);
  return kExitOk;
}

}  // namespace harness

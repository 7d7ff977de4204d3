// The firmware loop, portable: everything the Teensy runs except the four
// hardware drivers (hal.hpp). main.cpp wires one static App to the Teensy
// drivers; the twin (bindings/firmware.cpp) wires one to simulated ones.
//
// One tick (1 kHz, called from the main loop when the timer flag is set):
//   1. link: read every byte the link holds (up to kRxBytesPerTick, at least
//      the link's own buffering), frame them; an Estop acts at once and
//      discards the commands that arrived before it; other frames wait in a
//      bounded queue, and at most one of them executes per tick (core
//      commands are applied before this tick's core_step and logged)
//   2. IMU: fresh sample, repeat or bus error -> core Input
//   3. core_step (motor fault -> hw_faults)
//   4. joint torque -> motor torque (gear ratio, sign, one-way limit) -> ODrive,
//      which is asked to be armed (closed loop) only while a trial runs clean
//      or a Start waits for it
//   5. log the tick; every 5th tick send one Telemetry frame (200 Hz)
//   6. loop timing: longest tick, overruns
// Host-link watchdog: a trial the logger armed (a Heartbeat during the
// trial, or within host_timeout_s before its Start) stops with zero torque
// and kErrLink latched once host_timeout_s pass without any valid host
// frame (a command-stream message: an echoed device frame does not count):
// a dead logger leaves the device safe. A trial started without a
// logger (no heartbeat) is not watched: nothing on the host promised to
// stay. docs/rig.md and docs/host.md say why.
// A Start waits for the motor driver to arm (the ODrive's closed loop, at
// most kArmTimeoutUs): its Ack, and the start op in the telemetry, come in
// the tick the trial starts; one refused meanwhile (an error, a Stop, the
// timeout) is answered faulted and not logged: it never ran.
// Memory is static: every buffer is a fixed-size member of the App object.
#pragma once

#include <stdint.h>

#include "legswing/app/config.hpp"
#include "legswing/app/hal.hpp"
#include "legswing/core.hpp"
#include "legswing/proto/frame.hpp"
#include "legswing/proto/autogen/messages.hpp"

namespace legswing {
namespace app {

struct BuildInfo {
  const char* firmware_version;  ///< e.g. "legswing 0.1.0"
  const char* build_flags;       ///< the compiler flags, for the Identity reply
};

struct AppCounters {
  uint32_t overruns;           ///< ticks longer than the period, plus missed timer ticks
  uint32_t loop_max_us;        ///< longest tick since the last telemetry frame
  uint32_t loop_max_total_us;  ///< longest tick since boot
  uint32_t imu_samples;        ///< fresh IMU samples
  uint32_t imu_errors;         ///< IMU bus errors
  uint32_t rx_frames;          ///< command frames accepted (CRC ok, this version)
  uint32_t rx_errors;          ///< frames rejected by COBS, CRC, size or version
  uint32_t tx_dropped;         ///< frames the link had no room for
  uint32_t telemetry_sent;     ///< telemetry frames written
  uint32_t commands_applied;   ///< core commands that executed (status 0): start, stop,
                               ///< estop, clear_faults, accepted set_param
  uint32_t rx_dropped;         ///< intact command frames not executed: the queue was
                               ///< full, or an e-stop superseded them
};

class App {
 public:
  // board: the serial number and boot id of the Identity reply; nullptr
  // reports both as unknown (empty).
  App(Imu& imu, Motor& motor, Link& host, Clock& clock, const AppConfig& config,
      const BuildInfo& build, Board* board = nullptr);

  // Power-on: default parameters, core_reset, configuration check, the
  // board's identity.
  void begin();

  // One control tick. missed = timer periods that elapsed without a tick
  // since the previous call (each counts as an overrun).
  void tick(uint32_t missed);

  const Params& params() const { return params_; }
  const State& state() const { return state_; }
  const Output& output() const { return out_; }
  const AppCounters& counters() const { return counters_; }
  bool config_ok() const { return config_ok_; }
  const DeviceId& device_id() const { return device_id_; }
  bool link_watched() const { return link_watch_; }  ///< this trial's watchdog is armed

 private:
  // Bytes framed per tick: at least everything the link can hold (the
  // Teensy 4's USB serial buffers 8 x 512 B; the twin's link the same), so
  // an e-stop that has arrived is seen in the tick after its last byte.
  static constexpr int kRxBytesPerTick = 4096;
  // Commands waiting to execute, one per tick; more are dropped and counted.
  static constexpr int kCommandQueue = 32;
  // A Start waits this long for the motor to arm (the ODrive enters closed
  // loop within milliseconds).
  static constexpr uint32_t kArmTimeoutUs = 1000000;

  struct QueuedCommand {
    proto::FrameHeader header;
    uint8_t payload[proto::kMaxCommandFrame];
    uint8_t payload_len;
  };

  void poll_link(uint32_t now_us);
  void take_frame(uint32_t now_us, bool* estopped);
  void take_estop(uint32_t seq, uint32_t now_us, bool* estopped);
  void handle_frame(const QueuedCommand& c, uint32_t now_us);
  void log_command(uint8_t op, uint16_t id, double value, uint8_t status);
  uint8_t start_refusal() const;
  uint8_t start_trial(uint32_t now_us);
  void take_start(uint32_t seq, uint32_t now_us);
  void wait_for_arming(uint32_t now_us);
  void send_odrive_info(uint32_t req_seq, uint32_t now_us);
  void take_heartbeat(uint32_t now_us);
  bool host_silent(uint32_t now_us);
  void send_identity(uint32_t req_seq, uint32_t now_us);
  void send_telemetry(uint32_t now_us);

  template <typename T>
  void send(const T& msg, uint32_t now_us) {
    const size_t n = proto::encode_frame(msg, seq_[T::kStream]++, now_us, raw_, sizeof raw_,
                                         enc_, sizeof enc_);
    if (n == 0 || !host_.write(enc_, n)) ++counters_.tx_dropped;
  }

  Imu& imu_;
  Motor& motor_;
  Link& host_;
  Clock& clock_;
  AppConfig config_;
  BuildInfo build_;
  Board* board_;
  DeviceId device_id_;
  bool config_ok_;

  uint32_t last_host_us_;       ///< when the last valid host frame arrived
  uint32_t last_heartbeat_us_;  ///< when the last Heartbeat arrived
  bool heartbeat_recent_;       ///< a Heartbeat within host_timeout_s: a Start arms the watchdog
  bool link_watch_;             ///< this trial stops if the host falls silent

  bool start_pending_;          ///< a Start waits for the motor to arm
  uint32_t start_seq_;
  uint32_t start_us_;
  double motor_asked_;          ///< motor torque asked at the last tick (N*m)
  uint32_t settings_gen_;       ///< the motor driver's settings last sent (OdriveInfo)

  Params params_;
  State state_;
  Output out_;

  double theta_;  ///< last IMU sample, passed again on repeat ticks (rad)
  double omega_;  ///< (rad/s)
  uint8_t k_;     ///< index of the current tick within the telemetry frame
  uint8_t imu_fault_in_frame_;
  proto::Telemetry tel_;
  uint32_t seq_[proto::kStreamCount];
  AppCounters counters_;

  proto::FrameReader reader_;
  QueuedCommand queue_[kCommandQueue];
  int queue_head_;
  int queue_count_;
  uint8_t raw_[proto::kMaxFrame];
  uint8_t enc_[proto::kMaxEncodedFrame];
};

}  // namespace app
}  // namespace legswing

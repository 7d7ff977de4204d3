#include "legswing/app/firmware.hpp"

#include <type_traits>

#include "legswing/app/imu_map.hpp"

namespace legswing {

// Motor::state() (hal.hpp) returns these codes without including the protocol.
static_assert(proto::kMotorStateSilent == 0 && proto::kMotorStateIdle == 1 &&
                  proto::kMotorStateClosedLoop == 2 && proto::kMotorStateAxisError == 3 &&
                  proto::kMotorStateOther == 4 && proto::kMotorStateSimulated == 5,
              "hal.hpp Motor::state() codes != schema MotorState");
namespace app {

static_assert(proto::kOdriveReasonOk == kReasonOk && proto::kOdriveReasonReading == kReasonReading &&
                  proto::kOdriveReasonSilent == kReasonSilent &&
                  proto::kOdriveReasonFirmwareVersion == kReasonFirmwareVersion &&
                  proto::kOdriveReasonControlMode == kReasonControlMode &&
                  proto::kOdriveReasonInputMode == kReasonInputMode &&
                  proto::kOdriveReasonWatchdogOff == kReasonWatchdogOff &&
                  proto::kOdriveReasonWatchdogTimeout == kReasonWatchdogTimeout &&
                  proto::kOdriveReasonTorqueConstant == kReasonTorqueConstant &&
                  proto::kOdriveReasonCurrentLim == kReasonCurrentLim &&
                  proto::kOdriveReasonVelLimit == kReasonVelLimit &&
                  proto::kOdriveReasonAxisError == kReasonAxisError &&
                  proto::kOdriveReasonNotClosedLoop == kReasonNotClosedLoop &&
                  proto::kOdriveReasonSimulated == kReasonSimulated,
              "hal.hpp kReason* != schema OdriveReason");

namespace {

// Copy a C string into a fixed wire string, truncating at cap.
template <size_t N>
uint8_t copy_str(char (&dst)[N], const char* src) {
  size_t n = 0;
  while (src != nullptr && src[n] != 0 && n < N) {
    dst[n] = src[n];
    ++n;
  }
  return static_cast<uint8_t>(n);
}

// 16 lowercase hex digits of hi:lo into dst (no NUL); "" for 0:0 (unknown).
uint8_t hex_boot_id(char (&dst)[16], uint32_t hi, uint32_t lo) {
  if (hi == 0 && lo == 0) return 0;
  static const char kHex[] = "0123456789abcdef";
  for (int i = 0; i < 8; ++i) {
    dst[i] = kHex[(hi >> (28 - 4 * i)) & 0xFu];
    dst[8 + i] = kHex[(lo >> (28 - 4 * i)) & 0xFu];
  }
  return 16;
}

// A host -> device message type. Only these show the host alive: a device
// frame coming back (a tty left echoing) is not the logger.
bool is_command_type(uint8_t type) {
  bool command = false;
  proto::with_message_type(type, [&command](auto* tag) {
    using T = typename std::remove_pointer<decltype(tag)>::type;
    command = T::kStream == proto::kStreamCommand;
  });
  return command;
}

// host_timeout_s in microseconds; validate() keeps it in [0.25, 10] s or 0.
uint32_t timeout_us(const Params& p) { return static_cast<uint32_t>(p.host_timeout_s * 1e6); }

}  // namespace

// ParamAll carries every parameter.
static_assert(kParamCount <= sizeof(proto::ParamAll{}.values) / sizeof(double),
              "schema.toml: ParamAll.values max is below the parameter count");
static_assert(DeviceId::kSerialMax == sizeof(proto::Identity{}.serial),
              "schema.toml: Identity.serial max != DeviceId::kSerialMax");

App::App(Imu& imu, Motor& motor, Link& host, Clock& clock, const AppConfig& config,
         const BuildInfo& build, Board* board)
    : imu_(imu),
      motor_(motor),
      host_(host),
      clock_(clock),
      config_(config),
      build_(build),
      board_(board),
      device_id_(),
      config_ok_(false),
      last_host_us_(0),
      last_heartbeat_us_(0),
      heartbeat_recent_(false),
      link_watch_(false),
      start_pending_(false),
      start_seq_(0),
      start_us_(0),
      motor_asked_(0.0),
      settings_gen_(0),
      params_(default_params()),
      state_(),
      out_(),
      theta_(0.0),
      omega_(0.0),
      k_(0),
      imu_fault_in_frame_(0),
      tel_(),
      seq_{},
      counters_(),
      reader_(),
      queue_{},
      queue_head_(0),
      queue_count_(0),
      raw_{},
      enc_{} {}

void App::begin() {
  params_ = default_params();
  core_reset(&state_, params_);
  out_ = Output();
  config_ok_ = config_valid(config_);
  theta_ = 0.0;
  omega_ = 0.0;
  k_ = 0;
  tel_ = proto::Telemetry();
  for (uint32_t& s : seq_) s = 0;
  counters_ = AppCounters();
  reader_ = proto::FrameReader();
  queue_head_ = 0;
  queue_count_ = 0;
  last_host_us_ = 0;
  last_heartbeat_us_ = 0;
  heartbeat_recent_ = false;
  link_watch_ = false;
  start_pending_ = false;
  motor_asked_ = 0.0;
  settings_gen_ = 0;
  device_id_ = DeviceId();
  if (board_ != nullptr) {
    board_->read(&device_id_);
    device_id_.serial[DeviceId::kSerialMax] = 0;  // whatever the board wrote
  }
}

void App::log_command(uint8_t op, uint16_t id, double value, uint8_t status) {
  if (status == 0) ++counters_.commands_applied;
  // At most one core command per tick (an e-stop, or else one queued
  // command), so the list (one slot per tick) never fills.
  if (tel_.cmds_count >= proto::kTicksPerFrame) return;
  proto::AppliedCommand& c = tel_.cmds[tel_.cmds_count++];
  c.tick = k_;
  c.op = op;
  c.param_id = id;
  c.value = value;
  c.status = status;
}

// A trial starts only from a clean, valid state; then the core is reset so
// that the trial replays from its start command alone (docs/protocol.md).
uint8_t App::start_refusal() const {
  if (!config_ok_) return kCmdInvalidParams;
  if (state_.errors != 0 || !motor_.can_arm()) return kCmdFaulted;
  if (state_.mode == kModeRunning || start_pending_) return kCmdRunning;
  if (validate(params_) != kParamOk) return kCmdInvalidParams;
  return kCmdOk;
}

// A Start: refused at once, started at once on an armed motor, or left
// waiting for the motor to arm (wait_for_arming).
void App::take_start(uint32_t seq, uint32_t now_us) {
  uint8_t status = start_refusal();
  if (status == kCmdOk) {
    motor_.set_closed_loop(true);
    if (!motor_.ready()) {
      start_pending_ = true;
      start_seq_ = seq;
      start_us_ = now_us;
      return;
    }
    status = start_trial(now_us);
  }
  log_command(proto::kOpStart, 0, 0.0, status);
  send(proto::Ack{seq, proto::kMsgStart, status}, now_us);
}

void App::wait_for_arming(uint32_t now_us) {
  if (!start_pending_) return;
  uint8_t status = kCmdFaulted;
  if (motor_.ready()) {
    start_pending_ = false;  // start_refusal() must not see it
    status = start_trial(now_us);
  } else if (state_.errors == 0 && !motor_.faulted() &&
             static_cast<uint32_t>(now_us - start_us_) <= kArmTimeoutUs) {
    return;  // still arming
  }
  start_pending_ = false;
  // A refused one never ran, and may share its tick with an e-stop's log entry.
  if (status == kCmdOk) log_command(proto::kOpStart, 0, 0.0, status);
  send(proto::Ack{start_seq_, proto::kMsgStart, status}, now_us);
}

uint8_t App::start_trial(uint32_t now_us) {
  const uint8_t refused = start_refusal();
  if (refused != kCmdOk) return refused;
  if (!motor_.ready()) return kCmdFaulted;
  core_reset(&state_, params_);
  const uint8_t status = core_start(&state_, params_);
  // A logger that sent a heartbeat just before the Start watches this trial
  // from its first tick; its next heartbeat would arm it anyway.
  last_host_us_ = now_us;
  link_watch_ = status == kCmdOk && heartbeat_recent_;
  return status;
}

// A Heartbeat: no reply, no queue slot (it must not wait behind commands).
void App::take_heartbeat(uint32_t now_us) {
  last_heartbeat_us_ = now_us;
  heartbeat_recent_ = true;
  if (state_.mode == kModeRunning) link_watch_ = true;
}

// True once, in the first tick of a watched trial in which the host has
// been silent (no valid frame) for more than host_timeout_s.
bool App::host_silent(uint32_t now_us) {
  const uint32_t limit = timeout_us(params_);
  if (heartbeat_recent_ && static_cast<uint32_t>(now_us - last_heartbeat_us_) > limit) {
    heartbeat_recent_ = false;  // checked every tick, so the u32 difference never wraps
  }
  if (state_.mode != kModeRunning) link_watch_ = false;
  if (!link_watch_ || limit == 0) return false;
  if (static_cast<uint32_t>(now_us - last_host_us_) <= limit) return false;
  link_watch_ = false;  // the core latches kErrLink: the trial is over
  return true;
}

void App::send_identity(uint32_t req_seq, uint32_t now_us) {
  using namespace proto;
  Identity r = {};
  r.req_seq = req_seq;
  r.firmware_version_count = copy_str(r.firmware_version, build_.firmware_version);
  r.build_flags_count = copy_str(r.build_flags, build_.build_flags);
  r.protocol_version = kProtocolVersion;
  r.param_count = kParamCount;
  r.ticks_per_frame = kTicksPerFrame;
  r.tick_us = kTickUs;
  r.serial_count = copy_str(r.serial, device_id_.serial);
  r.boot_id_count = hex_boot_id(r.boot_id, device_id_.boot_hi, device_id_.boot_lo);
  send(r, now_us);
}

void App::handle_frame(const QueuedCommand& c, uint32_t now_us) {
  using namespace proto;
  const FrameHeader& h = c.header;
  const uint8_t* p = c.payload;
  const size_t n = c.payload_len;
  Nack nack = {h.seq, h.type, kNackReasonBadLength};
  switch (h.type) {
    case kMsgIdentify: {
      Identify m;
      if (!decode_payload(p, n, &m)) break;
      send_identity(h.seq, now_us);
      return;
    }
    case kMsgGetParam: {
      GetParam m;
      if (!decode_payload(p, n, &m)) break;
      ParamValue r = {h.seq, m.id, 0.0, kParamOk};
      if (!get_param(params_, m.id, &r.value)) r.status = kParamUnknownId;
      send(r, now_us);
      return;
    }
    case kMsgSetParam: {
      SetParam m;
      if (!decode_payload(p, n, &m)) break;
      const uint8_t status = core_set_param(state_, &params_, m.id, m.value);
      log_command(kOpSetParam, m.id, m.value, status);
      ParamValue r = {h.seq, m.id, 0.0, status};
      get_param(params_, m.id, &r.value);  // unknown id leaves 0
      send(r, now_us);
      return;
    }
    case kMsgGetAllParams: {
      GetAllParams m;
      if (!decode_payload(p, n, &m)) break;
      ParamAll r = {};
      r.req_seq = h.seq;
      static_assert(kParamCount <= sizeof(r.values) / sizeof(r.values[0]),
                    "ParamAll.values (schema.toml max) must hold every parameter");
      r.values_count = static_cast<uint8_t>(kParamCount);
      for (uint16_t i = 0; i < kParamCount; ++i) get_param(params_, i, &r.values[i]);
      send(r, now_us);
      return;
    }
    case kMsgStart:
    case kMsgStop:
    case kMsgEstop:
    case kMsgClearFaults: {
      // All four have empty payloads; decode one to check the length.
      Start m;
      if (!decode_payload(p, n, &m)) break;
      if (h.type == kMsgStart) {
        take_start(h.seq, now_us);
        return;
      }
      uint8_t op = 0;
      const uint8_t status = kCmdOk;
      if (h.type == kMsgStop) {
        op = kOpStop;
        core_stop(&state_);
        if (start_pending_) {  // the waiting Start is refused, and not logged: it never ran
          start_pending_ = false;
          send(Ack{start_seq_, kMsgStart, kCmdFaulted}, now_us);
        }
      } else if (h.type == kMsgEstop) {
        op = kOpEstop;
        core_estop(&state_);
      } else {
        op = kOpClearFaults;
        motor_.clear_faults();
        core_clear_faults(&state_);
      }
      log_command(op, 0, 0.0, status);
      send(Ack{h.seq, h.type, status}, now_us);
      return;
    }
    case kMsgGetConfig: {
      GetConfig m;
      if (!decode_payload(p, n, &m)) break;
      Config r = {h.seq,
                  config_.theta_axis,
                  config_.theta_sign,
                  config_.theta_offset,
                  config_.omega_axis,
                  config_.omega_sign,
                  config_.gear_ratio,
                  config_.motor_sign,
                  config_.motor_min,
                  config_.motor_max,
                  config_.motor_refresh_us,
                  static_cast<uint8_t>(config_ok_ ? 1 : 0)};
      send(r, now_us);
      send_odrive_info(h.seq, now_us);
      return;
    }
    case kMsgHeartbeat:
      break;  // a well-formed one never queues (take_frame): this one has a payload
    default:
      nack.reason = kNackReasonUnknownType;
      break;
  }
  send(nack, now_us);
}

// An e-stop acts the moment its frame is complete. Every command that
// arrived before it is discarded: a queued clear_faults or start must not
// undo it. Several e-stops in one tick latch once and each gets its Ack.
void App::take_estop(uint32_t seq, uint32_t now_us, bool* estopped) {
  counters_.rx_dropped += static_cast<uint32_t>(queue_count_);
  queue_head_ = 0;
  queue_count_ = 0;
  if (!*estopped) {
    core_estop(&state_);
    log_command(proto::kOpEstop, 0, 0.0, kCmdOk);
    *estopped = true;
  }
  send(proto::Ack{seq, proto::kMsgEstop, kCmdOk}, now_us);
}

void App::take_frame(uint32_t now_us, bool* estopped) {
  const proto::FrameHeader& h = reader_.header();
  const size_t n = reader_.payload_len();
  if (h.type == proto::kMsgEstop && n == 0) {
    take_estop(h.seq, now_us, estopped);
    return;
  }
  if (h.type == proto::kMsgHeartbeat && n == 0) {
    take_heartbeat(now_us);
    return;
  }
  if (queue_count_ == kCommandQueue) {
    ++counters_.rx_dropped;
    return;
  }
  QueuedCommand& c = queue_[(queue_head_ + queue_count_) % kCommandQueue];
  c.header = h;
  c.payload_len = static_cast<uint8_t>(n);  // n <= kMaxCommandFrame - header - crc
  const uint8_t* p = reader_.payload();
  for (size_t i = 0; i < n; ++i) c.payload[i] = p[i];
  ++queue_count_;
}

void App::poll_link(uint32_t now_us) {
  bool estopped = false;
  for (int i = 0; i < kRxBytesPerTick; ++i) {
    const int b = host_.read();
    if (b < 0) break;
    const proto::FrameStatus st = reader_.push(static_cast<uint8_t>(b));
    if (st == proto::kFrameNone) continue;
    if (st == proto::kFrameOk) {
      ++counters_.rx_frames;
      if (is_command_type(reader_.header().type)) last_host_us_ = now_us;  // the host is alive
      take_frame(now_us, &estopped);
      continue;
    }
    ++counters_.rx_errors;
    if (st == proto::kFrameBadVersion) {
      // Intact frame of another version: say so, change nothing.
      const proto::Nack nack = {reader_.header().seq, reader_.header().type,
                                proto::kNackReasonBadVersion};
      send(nack, now_us);
    }
  }
  // One queued command per tick, and none in a tick that took an e-stop.
  if (estopped || queue_count_ == 0) return;
  const QueuedCommand& c = queue_[queue_head_];
  queue_head_ = (queue_head_ + 1) % kCommandQueue;
  --queue_count_;
  handle_frame(c, now_us);
}

// The motor driver's settings (OdriveInfo); nothing for a driver that reads none.
void App::send_odrive_info(uint32_t req_seq, uint32_t now_us) {
  DriveSettings d = {};
  if (motor_.settings(&d) == 0) return;
  proto::OdriveInfo m = {};
  m.req_seq = req_seq;
  m.complete = d.complete ? 1 : 0;
  m.fw_version_major = d.fw_major;
  m.fw_version_minor = d.fw_minor;
  m.fw_version_revision = d.fw_revision;
  m.torque_constant = d.torque_constant;
  m.current_lim = d.current_lim;
  m.control_mode = d.control_mode;
  m.input_mode = d.input_mode;
  m.enable_watchdog = d.enable_watchdog;
  m.watchdog_timeout = d.watchdog_timeout;
  m.enable_torque_mode_vel_limit = d.enable_torque_mode_vel_limit;
  m.vel_limit = d.vel_limit;
  m.motor_max = config_.motor_max;
  m.motor_cap = d.cap_nm < config_.motor_max ? d.cap_nm : config_.motor_max;
  m.min_vel_limit = d.min_vel_limit;
  m.min_watchdog_timeout = d.min_watchdog_timeout;
  m.max_watchdog_timeout = d.max_watchdog_timeout;
  m.reason = d.reason;
  send(m, now_us);
}

void App::send_telemetry(uint32_t now_us) {
  proto::Telemetry& t = tel_;
  t.theta_f = out_.theta_f;
  t.omega_f = out_.omega_f;
  for (int i = 0; i < 3; ++i) {
    t.a[i] = out_.a[i];
    t.b[i] = out_.b[i];
    t.c[i] = out_.c[i];
  }
  t.u_cmd = out_.u_cmd;
  t.u_applied = out_.u_applied;
  t.mode = out_.mode;
  t.errors = out_.errors;
  t.app_flags = static_cast<uint8_t>((config_ok_ ? 0 : proto::kAppFlagConfigInvalid) |
                                     (motor_.faulted() ? proto::kAppFlagMotorFault : 0) |
                                     (imu_fault_in_frame_ ? proto::kAppFlagImuFault : 0));
  t.motor_state = motor_.state();
  t.motor_torque = motor_.last_sent_nm();
  t.motor_asked = motor_asked_;
  const double cap = motor_.cap_nm();
  t.motor_cap = cap < config_.motor_max ? cap : config_.motor_max;
  t.motor_reason = motor_.reason();
  t.motor_cmds = motor_.commands_sent();
  t.loop_max_us = counters_.loop_max_us;
  t.loop_max_total_us = counters_.loop_max_total_us;
  t.overruns = counters_.overruns;
  t.imu_samples = counters_.imu_samples;
  t.imu_errors = counters_.imu_errors;
  t.rx_frames = counters_.rx_frames;
  t.rx_errors = counters_.rx_errors;
  t.tx_dropped = counters_.tx_dropped;
  t.rx_dropped = counters_.rx_dropped;
  send(t, now_us);
  ++counters_.telemetry_sent;
  counters_.loop_max_us = 0;
  t.cmds_count = 0;
  t.decisions_count = 0;
  imu_fault_in_frame_ = 0;
}

void App::tick(uint32_t missed) {
  const uint32_t t0 = clock_.now_us();
  counters_.overruns += missed;

  // 1. An e-stop at once, else at most one queued command, before this tick's step;
  //    a Start that waits for the motor starts once it is armed.
  poll_link(t0);
  wait_for_arming(t0);

  // 2. IMU: a repeat tick passes the last sample again with fresh = false.
  ImuReading reading;
  const ImuStatus imu = imu_.read(t0, &reading);
  bool fresh = false;
  uint32_t hw = 0;
  if (host_silent(t0)) hw |= kErrLink;
  if (imu == kImuFresh) {
    map_imu(config_, reading, &theta_, &omega_);
    fresh = true;
    ++counters_.imu_samples;
  } else if (imu == kImuError) {
    hw |= kErrImuBus;
    ++counters_.imu_errors;
    imu_fault_in_frame_ = 1;
  }

  // 3. Controller.
  if (motor_.faulted()) hw |= kErrMotor;
  const Input in = {t0, theta_, omega_, fresh, hw};
  core_step(params_, &state_, in, &out_);

  // 4. Torque: zero unless the core runs clean and the configuration is valid.
  const bool on = config_ok_ && out_.errors == 0 && out_.mode == kModeRunning;
  motor_asked_ = on ? joint_to_motor(config_, out_.u_applied) : 0.0;
  motor_.set_closed_loop(on || start_pending_);  // off: zero, then idle
  motor_.update(t0, motor_asked_);
  // The driver's settings, once read (and whenever they change), unasked.
  DriveSettings settings = {};
  const uint32_t gen = motor_.settings(&settings);
  if (gen != settings_gen_ && settings.complete) send_odrive_info(0, t0);
  settings_gen_ = gen;

  // 5. Log the tick exactly as the core saw it.
  proto::TickRecord& r = tel_.ticks[k_];
  r.t_us = t0;
  r.theta = theta_;
  r.omega = omega_;
  r.fresh = fresh ? 1 : 0;
  r.hw_faults = hw;
  if ((out_.event != 0 || out_.acted != 0 || out_.adapted != 0) &&
      tel_.decisions_count < proto::kTicksPerFrame) {
    proto::Decision& d = tel_.decisions[tel_.decisions_count++];
    d.tick = k_;
    d.event = out_.event;
    d.event_lag = out_.event_lag;
    d.z = out_.z;
    d.acted = out_.acted;
    d.adapted = out_.adapted;
    d.pred_error = out_.pred_error;
    d.u_cmd = out_.u_cmd;
    d.u_applied = out_.u_applied;
    for (int i = 0; i < 3; ++i) {
      d.a[i] = out_.a[i];
      d.b[i] = out_.b[i];
      d.c[i] = out_.c[i];
    }
  }
  if (++k_ == proto::kTicksPerFrame) {
    send_telemetry(t0);
    k_ = 0;
  }

  // 6. Timing of this tick's work.
  const uint32_t dt = static_cast<uint32_t>(clock_.now_us() - t0);
  if (dt > counters_.loop_max_us) counters_.loop_max_us = dt;
  if (dt > counters_.loop_max_total_us) counters_.loop_max_total_us = dt;
  if (dt > proto::kTickUs) ++counters_.overruns;
}

}  // namespace app
}  // namespace legswing

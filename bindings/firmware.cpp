// The firmware loop (legswing::app::App) compiled natively, with simulated
// IMU, host link, clock and ODrive behind the same interfaces the Teensy
// uses: the twin's device. Time is simulated: every tick's timestamp comes
// from Python. docs/protocol.md documents the Python API.
//
// The ODrive is simulated at the byte level: the firmware's real OdriveAscii
// driver writes ASCII lines into a 64-byte UART transmit buffer that drains
// at the configured baud rate (115200 -> 11.52 bytes/ms); the simulated
// ODrive parses each complete line as the real one does (GCode checksum,
// `c <axis> <torque>` parsed to a float32, `r axis0.error`,
// `r axis0.current_state`), answers queries, and enforces its watchdog.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdlib>
#include <cstdio>
#include <utility>
#include <deque>
#include <memory>
#include <string>
#include <stdexcept>
#include <vector>

#include "legswing/app/firmware.hpp"
#include "legswing/app/odrive_ascii.hpp"
#include "legswing/proto/cobs.hpp"
#include "legswing/proto/crc16.hpp"
#include "legswing/proto/frame.hpp"
#include "odrive_upstream.hpp"

namespace py = pybind11;
using namespace legswing;

namespace legswing_bind {
py::dict state_dict(const lsod_state& s);  // odrive_upstream.cpp
}

namespace {

constexpr uint32_t kAxisErrorWatchdog = 0x800;  // ODrive 0.5.x AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
constexpr uint32_t kStateIdle = 1;
constexpr uint32_t kStateClosedLoop = 8;

class SimClock : public app::Clock {
 public:
  // The tick starts at t; every later read in the same tick returns t + work.
  void set(uint32_t t, uint32_t work) {
    t_ = t;
    work_ = work;
    calls_ = 0;
  }
  uint32_t now_us() override { return calls_++ == 0 ? t_ : t_ + work_; }

 private:
  uint32_t t_ = 0;
  uint32_t work_ = 0;
  int calls_ = 0;
};

class SimImu : public app::Imu {
 public:
  app::ImuStatus status = app::kImuNoSample;
  app::ImuReading reading{};
  app::ImuStatus read(uint32_t, app::ImuReading* out) override {
    if (status == app::kImuFresh) *out = reading;
    return status;
  }
};

// The next received byte, or -1 (app::Link::read's contract) when none waits.
int pop_byte(std::deque<uint8_t>& q) {
  if (q.empty()) return -1;
  const int b = q.front();
  q.pop_front();
  return b;
}

// USB: the device holds at most kRxCap received bytes (the Teensy 4's USB
// serial buffers, 8 x 512 B); the rest waits on the host side, as USB flow
// control keeps it there, and moves in as the firmware reads (nothing is
// lost). The firmware's bytes collect in tx until the tick returns them.
class SimHostLink : public app::Link {
 public:
  static constexpr size_t kRxCap = 4096;
  std::deque<uint8_t> host_side;  // written by the host, not yet on the device
  std::deque<uint8_t> rx;         // on the device
  std::string tx;
  void refill() {
    while (rx.size() < kRxCap && !host_side.empty()) {
      rx.push_back(host_side.front());
      host_side.pop_front();
    }
  }
  int read() override { return pop_byte(rx); }
  bool write(const uint8_t* data, size_t n) override {
    tx.append(reinterpret_cast<const char*>(data), n);
    return true;
  }
};

// The Teensy's end of the UART to the ODrive.
class SimUart : public app::Link {
 public:
  static constexpr size_t kTxCap = 64;  // Teensy 4 HardwareSerial transmit buffer
  std::deque<uint8_t> tx;               // waiting to go out on the wire
  std::deque<uint8_t> rx;               // received from the ODrive
  std::string log;                      // everything sent, for take_uart()
  int read() override { return pop_byte(rx); }
  bool write(const uint8_t* data, size_t n) override {
    if (tx.size() + n > kTxCap) return false;
    for (size_t i = 0; i < n; ++i) tx.push_back(data[i]);
    log.append(reinterpret_cast<const char*>(data), n);
    return true;
  }
};

uint8_t xor_sum(const std::string& s) {
  uint8_t x = 0;
  for (char c : s) x = static_cast<uint8_t>(x ^ static_cast<uint8_t>(c));
  return x;
}

// The ODrive end: receives bytes at the baud rate, executes lines.
class SimOdrive {
 public:
  SimOdrive(SimUart& uart, uint32_t baud, uint32_t watchdog_us)
      : uart_(uart), bytes_per_s_(baud / 10), watchdog_us_(watchdog_us) {}

  uint32_t external_error = 0;  // set by Python each tick
  double torque = 0.0;          // torque being applied (N*m, motor shaft)
  uint32_t lines = 0;           // lines executed
  uint32_t bad_lines = 0;       // dropped: checksum mismatch or unparsable
  uint32_t torque_cmds = 0;
  bool torque_cmd_this_tick = false;

  uint32_t error() const { return external_error | latched_; }
  uint32_t state() const { return error() != 0 ? kStateIdle : kStateClosedLoop; }
  void clear() { latched_ = 0; }

  void advance(uint32_t now_us) {
    torque_cmd_this_tick = false;
    const uint32_t dt = have_t_ ? now_us - t_ : 1000;
    have_t_ = true;
    t_ = now_us;
    credit_ += static_cast<uint64_t>(dt) * bytes_per_s_;
    while (credit_ >= 1000000 && !uart_.tx.empty()) {
      credit_ -= 1000000;
      const uint8_t b = uart_.tx.front();
      uart_.tx.pop_front();
      if (b == '\n') {
        execute(line_, now_us);
        line_.clear();
      } else if (line_.size() < 255) {
        line_.push_back(static_cast<char>(b));
      }
    }
    if (uart_.tx.empty() && credit_ > 1000000) credit_ = 1000000;  // an idle line banks nothing
    if (fed_ && now_us - last_feed_ > watchdog_us_) latched_ |= kAxisErrorWatchdog;
    if (error() != 0) torque = 0.0;
  }

 private:
  void respond(const std::string& value, bool checksum) {
    std::string out = value;
    if (checksum) out += "*" + std::to_string(xor_sum(value));
    out += "\r\n";
    for (char c : out) uart_.rx.push_back(static_cast<uint8_t>(c));
  }

  void execute(std::string line, uint32_t now_us) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t star = line.find('*');
    const bool checksum = star != std::string::npos;
    if (checksum) {
      const std::string cs = line.substr(star + 1);
      line = line.substr(0, star);
      char* end = nullptr;
      const unsigned long want = std::strtoul(cs.c_str(), &end, 10);
      if (cs.empty() || *end != 0 || want != xor_sum(line)) {
        ++bad_lines;
        return;
      }
    }
    ++lines;
    if (line.rfind("c 0 ", 0) == 0) {
      char* end = nullptr;
      const double v = std::strtod(line.c_str() + 4, &end);
      if (end == line.c_str() + 4) {
        respond("invalid command format", checksum);
        return;
      }
      feed(now_us);
      ++torque_cmds;
      torque_cmd_this_tick = true;
      // The ODrive parses with sscanf("%f"): the torque it applies is a float32.
      if (error() == 0) torque = static_cast<double>(static_cast<float>(v));
    } else if (line == "u 0") {
      feed(now_us);
    } else if (line == "r axis0.error") {
      respond(std::to_string(error()), checksum);
    } else if (line == "r axis0.current_state") {
      respond(std::to_string(state()), checksum);
    } else if (line.rfind("r ", 0) == 0 && !setting(line.substr(2)).empty()) {
      respond(setting(line.substr(2)), checksum);
    } else {
      respond("unknown command", checksum);
    }
  }

  // The settings the driver reads at connect, as docs/rig.md sets them ("%f"
  // for floats, as upstream prints them), but for current_lim: this ODrive
  // clamps no torque, so it reports a limit no test's motor_max reaches.
  // "" for any other property.
  std::string setting(const std::string& name) const {
    char wd[32];
    std::snprintf(wd, sizeof wd, "%f", static_cast<double>(watchdog_us_) * 1e-6);
    const std::pair<const char*, std::string> table[] = {
        {"fw_version_major", "0"}, {"fw_version_minor", "5"}, {"fw_version_revision", "6"},
        {"axis0.motor.config.torque_constant", "0.030630"},
        {"axis0.motor.config.current_lim", "1000.000000"},
        {"axis0.controller.config.control_mode", "1"}, {"axis0.controller.config.input_mode", "1"},
        {"axis0.config.enable_watchdog", "1"}, {"axis0.config.watchdog_timeout", wd},
        {"axis0.controller.config.enable_torque_mode_vel_limit", "1"},
        {"axis0.controller.config.vel_limit", "10.000000"}};
    for (const auto& e : table) {
      if (name == e.first) return e.second;
    }
    return "";
  }

  void feed(uint32_t now_us) {
    fed_ = true;
    last_feed_ = now_us;
  }

  SimUart& uart_;
  uint64_t bytes_per_s_;
  uint32_t watchdog_us_;
  uint64_t credit_ = 0;  // byte * 1e6, the UART's sending allowance
  bool have_t_ = false;
  uint32_t t_ = 0;
  bool fed_ = false;
  uint32_t last_feed_ = 0;
  uint32_t latched_ = 0;
  std::string line_;
};

app::AppConfig config_from(const py::dict& d) {
  app::AppConfig c = app::rig_config();
  for (auto item : d) {
    const std::string k = py::str(item.first);
    const py::handle v = item.second;
    if (k == "theta_axis") c.theta_axis = v.cast<uint8_t>();
    else if (k == "theta_sign") c.theta_sign = v.cast<int8_t>();
    else if (k == "theta_offset") c.theta_offset = v.cast<double>();
    else if (k == "omega_axis") c.omega_axis = v.cast<uint8_t>();
    else if (k == "omega_sign") c.omega_sign = v.cast<int8_t>();
    else if (k == "gear_ratio") c.gear_ratio = v.cast<double>();
    else if (k == "motor_sign") c.motor_sign = v.cast<int8_t>();
    else if (k == "motor_min") c.motor_min = v.cast<double>();
    else if (k == "motor_max") c.motor_max = v.cast<double>();
    else if (k == "motor_refresh_us") c.motor_refresh_us = v.cast<uint32_t>();
    else throw py::key_error("unknown firmware config key '" + k + "'");
  }
  return c;
}

py::dict config_dict(const app::AppConfig& c) {
  py::dict d;
  d["theta_axis"] = c.theta_axis;
  d["theta_sign"] = c.theta_sign;
  d["theta_offset"] = c.theta_offset;
  d["omega_axis"] = c.omega_axis;
  d["omega_sign"] = c.omega_sign;
  d["gear_ratio"] = c.gear_ratio;
  d["motor_sign"] = c.motor_sign;
  d["motor_min"] = c.motor_min;
  d["motor_max"] = c.motor_max;
  d["motor_refresh_us"] = c.motor_refresh_us;
  return d;
}

// The serial and boot id the twin gives (Identity reply).
class SimBoard : public app::Board {
 public:
  SimBoard(const std::string& serial, uint64_t boot_id) : id_() {
    if (serial.size() > static_cast<size_t>(app::DeviceId::kSerialMax)) {
      throw py::value_error("serial longer than 32 characters");
    }
    for (size_t i = 0; i < serial.size(); ++i) id_.serial[i] = serial[i];
    id_.boot_hi = static_cast<uint32_t>(boot_id >> 32);
    id_.boot_lo = static_cast<uint32_t>(boot_id);
  }
  void read(app::DeviceId* out) override { *out = id_; }

 private:
  app::DeviceId id_;
};

class FirmwareSim {
 public:
  FirmwareSim(const py::dict& config, std::string firmware_version, std::string build_flags,
              double watchdog_s, uint32_t baud, const std::string& serial, uint64_t boot_id,
              const py::object& upstream)
      : version_(std::move(firmware_version)),
        flags_(std::move(build_flags)),
        config_(config_from(config)),
        board_(serial, boot_id),
        odrive_(uart_, app::odrive_default_config(config_.motor_refresh_us, config_.motor_max)),
        app_(imu_, odrive_, host_, clock_, config_, app::BuildInfo{version_.c_str(), flags_.c_str()},
             &board_),
        sim_odrive_(uart_, baud, static_cast<uint32_t>(watchdog_s * 1e6)) {
    if (!(watchdog_s > 0.0 && watchdog_s < 4000.0)) throw py::value_error("watchdog_s out of range");
    if (baud < 1200) throw py::value_error("baud below 1200");
    if (!upstream.is_none()) {
      wire_ = std::make_unique<legswing_bind::OdriveWire>(
          upstream.cast<std::shared_ptr<legswing_bind::UpstreamOdrive>>());
    }
    app_.begin();
  }

  py::tuple tick(uint32_t t_us, const py::object& imu, const py::bytes& rx, bool imu_error,
                 uint32_t motor_error, uint32_t work_us, uint32_t missed) {
    if (wire_) {
      // An injected motor failure reaches upstream once, as a real one would.
      if (motor_error != 0 && motor_error != injected_) wire_->odrive().motor_fault(motor_error);
      injected_ = motor_error;
      wire_->advance(t_us, uart_.tx, uart_.rx);
    } else {
      sim_odrive_.external_error = motor_error;
      sim_odrive_.advance(t_us);
    }
    imu_.status = app::kImuNoSample;
    if (imu_error) {
      imu_.status = app::kImuError;
    } else if (!imu.is_none()) {
      const std::vector<double> v = imu.cast<std::vector<double>>();
      app::ImuReading r{};
      if (v.size() == 2) {
        r.euler[config_.theta_axis] = v[0];
        r.gyro[config_.omega_axis] = v[1];
      } else if (v.size() == 6) {
        for (int i = 0; i < 3; ++i) {
          r.euler[i] = v[i];
          r.gyro[i] = v[3 + i];
        }
      } else {
        throw py::value_error("imu: give (theta, omega) or (euler x, y, z, gyro x, y, z)");
      }
      imu_.reading = r;
      imu_.status = app::kImuFresh;
    }
    const std::string data = rx;
    for (char c : data) host_.host_side.push_back(static_cast<uint8_t>(c));
    host_.refill();
    clock_.set(t_us, work_us);
    host_.tx.clear();
    app_.tick(missed);
    if (wire_) {
      // Upstream does not tell when a `c` line ran: the third item is False.
      return py::make_tuple(py::bytes(host_.tx), static_cast<double>(wire_->odrive().state().motor_torque),
                            false);
    }
    return py::make_tuple(py::bytes(host_.tx), sim_odrive_.torque,
                          sim_odrive_.torque_cmd_this_tick);
  }

  size_t rx_waiting() const { return host_.host_side.size(); }

  std::vector<double> params() const {
    std::vector<double> v(kParamCount);
    for (uint16_t i = 0; i < kParamCount; ++i) get_param(app_.params(), i, &v[i]);
    return v;
  }

  py::dict counters() const {
    const app::AppCounters& c = app_.counters();
    py::dict d;
    d["overruns"] = c.overruns;
    d["loop_max_us"] = c.loop_max_us;
    d["loop_max_total_us"] = c.loop_max_total_us;
    d["imu_samples"] = c.imu_samples;
    d["imu_errors"] = c.imu_errors;
    d["rx_frames"] = c.rx_frames;
    d["rx_errors"] = c.rx_errors;
    d["rx_dropped"] = c.rx_dropped;
    d["tx_dropped"] = c.tx_dropped;
    d["telemetry_sent"] = c.telemetry_sent;
    d["commands_applied"] = c.commands_applied;
    d["motor_cmds"] = odrive_.commands_sent();
    d["odrive_missed_replies"] = odrive_.missed_replies();
    return d;
  }

  py::dict output() const {
    const Output& o = app_.output();
    py::dict d;
    d["theta_f"] = o.theta_f;
    d["omega_f"] = o.omega_f;
    d["event"] = o.event;
    d["event_lag"] = o.event_lag;
    d["z"] = o.z;
    d["acted"] = o.acted;
    d["adapted"] = o.adapted;
    d["pred_error"] = o.pred_error;
    d["u_cmd"] = o.u_cmd;
    d["u_applied"] = o.u_applied;
    d["a"] = std::vector<double>(o.a, o.a + 3);
    d["b"] = std::vector<double>(o.b, o.b + 3);
    d["c"] = std::vector<double>(o.c, o.c + 3);
    d["mode"] = o.mode;
    d["errors"] = o.errors;
    return d;
  }

  py::dict odrive() const {
    if (wire_) {
      py::dict d = legswing_bind::state_dict(wire_->odrive().state());
      d["driver_ready"] = odrive_.ready();
      d["driver_faulted"] = odrive_.faulted();
      d["driver_reason"] = odrive_.reason();
      d["driver_cap"] = odrive_.cap_nm();
      d["driver_armed"] = odrive_.armed();
      return d;
    }
    py::dict d;
    d["torque"] = sim_odrive_.torque;
    d["error"] = sim_odrive_.error();
    d["state"] = sim_odrive_.state();
    d["lines"] = sim_odrive_.lines;
    d["bad_lines"] = sim_odrive_.bad_lines;
    d["torque_cmds"] = sim_odrive_.torque_cmds;
    d["driver_ready"] = odrive_.ready();
    d["driver_faulted"] = odrive_.faulted();
    return d;
  }

  py::bytes take_uart() {
    py::bytes out(uart_.log);
    uart_.log.clear();
    return out;
  }

  void odrive_clear() {
    if (wire_) wire_->odrive().clear_errors();
    else sim_odrive_.clear();
  }
  uint8_t mode() const { return app_.state().mode; }
  uint32_t errors() const { return app_.state().errors; }
  py::dict config() const { return config_dict(config_); }
  bool config_ok() const { return app_.config_ok(); }

 private:
  std::string version_;
  std::string flags_;
  app::AppConfig config_;
  SimClock clock_;
  SimImu imu_;
  SimHostLink host_;
  SimUart uart_;
  SimBoard board_;
  app::OdriveAscii odrive_;
  app::App app_;
  SimOdrive sim_odrive_;
  std::unique_ptr<legswing_bind::OdriveWire> wire_;  // upstream's ODrive, when given
  uint32_t injected_ = 0;
};

// Decode one frame (no delimiter) into its generated struct and encode it
// again: proves the C++ codec reads exactly what the Python codec wrote.
py::tuple proto_reencode(const py::bytes& frame) {
  static uint8_t raw[proto::kMaxFrame];
  static uint8_t out[proto::kMaxEncodedFrame];
  const std::string enc = frame;
  proto::FrameHeader h{};
  size_t payload_len = 0;
  const proto::FrameStatus st =
      proto::decode_frame(reinterpret_cast<const uint8_t*>(enc.data()), enc.size(), raw,
                          sizeof raw, &h, &payload_len);
  if (st != proto::kFrameOk) return py::make_tuple(static_cast<int>(st), py::bytes());
  // Copy the payload: encoding reuses raw.
  std::vector<uint8_t> payload(raw + proto::kHeaderSize, raw + proto::kHeaderSize + payload_len);
  size_t n = 0;
  bool decoded = false;
  const bool known = proto::with_message_type(h.type, [&](auto* tag) {
    using T = std::remove_pointer_t<decltype(tag)>;
    static T msg;
    msg = T{};
    decoded = proto::decode_payload(payload.data(), payload.size(), &msg);
    if (decoded) n = proto::encode_frame(msg, h.seq, h.t_us, raw, sizeof raw, out, sizeof out);
  });
  if (!known) return py::make_tuple(7, py::bytes());
  if (!decoded) return py::make_tuple(8, py::bytes());
  return py::make_tuple(0, py::bytes(reinterpret_cast<const char*>(out), n));
}

}  // namespace

void bind_firmware(py::module_& m) {
  py::class_<FirmwareSim>(m, "Firmware",
                          "The firmware loop with simulated IMU, USB link, clock and ODrive")
      .def(py::init<const py::dict&, std::string, std::string, double, uint32_t,
                    const std::string&, uint64_t, const py::object&>(),
           py::arg("config") = py::dict(), py::arg("firmware_version") = "legswing twin",
           py::arg("build_flags") = "native", py::arg("watchdog_s") = 0.1,
           py::arg("baud") = 115200, py::arg("serial") = "", py::arg("boot_id") = 0,
           py::arg("odrive") = py::none())
      .def("tick", &FirmwareSim::tick, py::arg("t_us"), py::arg("imu") = py::none(),
           py::arg("rx") = py::bytes(), py::arg("imu_error") = false,
           py::arg("motor_error") = 0, py::arg("work_us") = 0, py::arg("missed") = 0,
           "One 1 kHz tick -> (bytes to the host, ODrive torque (N*m), torque line executed)")
      .def("rx_waiting", [](const FirmwareSim& f) { return f.rx_waiting(); },
           "host bytes not yet on the device (held back by USB flow control)")
      .def("params", &FirmwareSim::params)
      .def("counters", &FirmwareSim::counters)
      .def("output", &FirmwareSim::output)
      .def("odrive", &FirmwareSim::odrive)
      .def("take_uart", &FirmwareSim::take_uart)
      .def("odrive_clear", &FirmwareSim::odrive_clear)
      .def_property_readonly("mode", &FirmwareSim::mode)
      .def_property_readonly("errors", &FirmwareSim::errors)
      .def_property_readonly("config_ok", &FirmwareSim::config_ok)
      .def("config", &FirmwareSim::config);
  m.def("proto_reencode", &proto_reencode,
        "C++ decode + re-encode of one frame (no 0x00) -> (status, frame bytes)");
  m.def("proto_crc16", [](const py::bytes& b) {
    const std::string s = b;
    return proto::crc16(reinterpret_cast<const uint8_t*>(s.data()), s.size());
  });
  // The host's bulk telemetry test (host/wire/bulk.py), one call per read:
  // each chunk (a frame's COBS bytes, no delimiter) decoded by the firmware's
  // own COBS decoder, kept only if it is exactly `size` bytes of protocol
  // `version` and message `type`, with zero command entries and decisions
  // (the two bytes at `n_at`) and a right CRC (the firmware's crc16, stored
  // little-endian in the last two bytes); None for every other chunk, which
  // the host decodes (and counts) itself.
  m.def("proto_plain_frames", [](const py::list& chunks, size_t size, uint8_t version,
                                 uint8_t type, size_t n_at) {
    if (size < 4 || n_at + 2 > size - 2) throw std::invalid_argument("bad plain frame layout");
    const size_t n_chunks = static_cast<size_t>(py::len(chunks));
    py::list out(n_chunks);
    std::vector<uint8_t> raw(size);
    for (size_t i = 0; i < n_chunks; ++i) {
      PyObject* item = PyList_GET_ITEM(chunks.ptr(), static_cast<Py_ssize_t>(i));
      if (!PyBytes_Check(item)) throw std::invalid_argument("chunks must be bytes");
      const auto* in = reinterpret_cast<const uint8_t*>(PyBytes_AS_STRING(item));
      const size_t n = static_cast<size_t>(PyBytes_GET_SIZE(item));
      size_t len = 0;
      const bool plain =
          n > 0 && proto::cobs_decode(in, n, raw.data(), raw.size(), &len) && len == size &&
          raw[0] == version && raw[1] == type && raw[n_at] == 0 && raw[n_at + 1] == 0 &&
          proto::crc16(raw.data(), size - 2) ==
              static_cast<uint16_t>(raw[size - 2] | (raw[size - 1] << 8));
      out[i] = plain ? py::object(py::bytes(reinterpret_cast<const char*>(raw.data()), size))
                     : py::object(py::none());
    }
    return out;
  }, py::arg("chunks"), py::arg("size"), py::arg("version"), py::arg("type"), py::arg("n_at"),
     "[decoded plain telemetry frame or None] for each COBS chunk (host/wire/bulk.py)");
  m.def("proto_cobs_encode", [](const py::bytes& b) {
    const std::string s = b;
    std::vector<uint8_t> out(proto::cobs_max_encoded(s.size()));
    const size_t n = proto::cobs_encode(reinterpret_cast<const uint8_t*>(s.data()), s.size(),
                                        out.data(), out.size());
    return py::bytes(reinterpret_cast<const char*>(out.data()), n);
  });
  m.def("proto_cobs_decode", [](const py::bytes& b) -> py::object {
    const std::string s = b;
    std::vector<uint8_t> out(s.size() + 1);
    size_t n = 0;
    if (!proto::cobs_decode(reinterpret_cast<const uint8_t*>(s.data()), s.size(), out.data(),
                            out.size(), &n)) {
      return py::none();
    }
    return py::bytes(reinterpret_cast<const char*>(out.data()), n);
  });
  m.def("odrive_torque_command", [](uint8_t axis, double nm, bool checksum) {
    char buf[32];
    const uint8_t n = app::format_torque_command(buf, sizeof buf, axis,
                                                 app::quantise_torque(nm), checksum);
    return std::string(buf, n);
  });
}

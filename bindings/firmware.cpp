// The firmware loop (legswing::app::App) compiled natively, with simulated
// IMU, host link and clock behind the same interfaces the Teensy uses: the
// twin's device. Time is simulated: every tick's timestamp comes from Python.
// docs/protocol.md documents the Python API.
//
// The motor side is one of two, chosen explicitly by the caller:
// - upstream ODrive fw-v0.5.6 itself (odrive=UpstreamOdrive): the real
//   OdriveAscii driver writes into the Teensy's Serial1 transmit buffer,
//   which drains at the baud rate into upstream's UART server
//   (bindings/odrive_upstream.hpp); its replies come back at the baud rate;
// - no motor driver (odrive=None): the SIH image's motor (legswing_sih's
//   SihMotor: always ready, the commanded torque at the ODrive's resolution,
//   telemetry motor_state "simulated"), for tests of the host side only.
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
#include "legswing/sih/board.hpp"
#include "odrive_upstream.hpp"

namespace py = pybind11;
using namespace legswing;

namespace legswing_bind {
py::dict state_dict(const lsod_state& s);  // odrive_upstream.cpp
}

namespace {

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

// The Teensy's end of the UART to the ODrive. Its transmit buffer is the
// rig's: Serial1's own 64 bytes (SERIAL1_TX_BUFFER_SIZE in the Teensy 4 core)
// plus the 128 that firmware/src/main.cpp adds with addMemoryForWrite, a ring
// of 192 that holds at most 191 (HardwareSerial::availableForWrite), which
// StreamLink::write checks before writing a line.
class SimUart : public app::Link {
 public:
  static constexpr size_t kTxCap = 191;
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

// odrive=None or an UpstreamOdrive; anything else is refused.
std::unique_ptr<legswing_bind::OdriveWire> wire_for(const py::object& odrive) {
  if (odrive.is_none()) return nullptr;
  return std::make_unique<legswing_bind::OdriveWire>(
      odrive.cast<std::shared_ptr<legswing_bind::UpstreamOdrive>>());
}

class FirmwareSim {
 public:
  FirmwareSim(const py::dict& config, std::string firmware_version, std::string build_flags,
              const std::string& serial, uint64_t boot_id, const py::object& odrive)
      : version_(std::move(firmware_version)),
        flags_(std::move(build_flags)),
        config_(config_from(config)),
        board_(serial, boot_id),
        wire_(wire_for(odrive)),
        odrive_(uart_, app::odrive_default_config(config_.motor_refresh_us, config_.motor_max)),
        app_(imu_, motor(), host_, clock_, config_,
             app::BuildInfo{version_.c_str(), flags_.c_str()}, &board_) {
    app_.begin();
  }

  py::tuple tick(uint32_t t_us, const py::object& imu, const py::bytes& rx, bool imu_error,
                 uint32_t motor_error, uint32_t work_us, uint32_t missed) {
    if (wire_) {
      // An injected motor failure reaches upstream once, as a real one would.
      if (motor_error != 0 && motor_error != injected_) wire_->odrive().motor_fault(motor_error);
      injected_ = motor_error;
      wire_->advance(t_us, uart_.tx, uart_.rx);
    } else if (motor_error != 0) {
      throw py::value_error("motor_error needs an ODrive: Firmware(..., odrive=upstream_odrive())");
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
    const uint32_t sent_before = motor().commands_sent();
    app_.tick(missed);
    const bool sent = motor().commands_sent() != sent_before;
    const double torque = wire_ ? static_cast<double>(wire_->odrive().state().motor_torque)
                                : no_driver_.torque();
    return py::make_tuple(py::bytes(host_.tx), torque, sent);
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
    d["motor_cmds"] = motor().commands_sent();
    d["odrive_missed_replies"] = wire_ ? odrive_.missed_replies() : 0u;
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

  // Upstream's axis0 and the driver's view of it; None without an ODrive.
  py::object odrive() const {
    if (!wire_) return py::none();
    py::dict d = legswing_bind::state_dict(wire_->odrive().state());
    d["driver_ready"] = odrive_.ready();
    d["driver_faulted"] = odrive_.faulted();
    d["driver_reason"] = odrive_.reason();
    d["driver_cap"] = odrive_.cap_nm();
    d["driver_armed"] = odrive_.armed();
    return std::move(d);
  }

  py::bytes take_uart() {
    py::bytes out(uart_.log);
    uart_.log.clear();
    return out;
  }

  void odrive_clear() {
    if (!wire_) throw py::value_error("odrive_clear needs an ODrive: Firmware(..., odrive=...)");
    wire_->odrive().clear_errors();
  }
  uint8_t mode() const { return app_.state().mode; }
  uint32_t errors() const { return app_.state().errors; }
  py::dict config() const { return config_dict(config_); }
  bool config_ok() const { return app_.config_ok(); }

 private:
  app::Motor& motor() { return wire_ ? static_cast<app::Motor&>(odrive_) : no_driver_; }
  const app::Motor& motor() const {
    return wire_ ? static_cast<const app::Motor&>(odrive_) : no_driver_;
  }

  std::string version_;
  std::string flags_;
  app::AppConfig config_;
  SimClock clock_;
  SimImu imu_;
  SimHostLink host_;
  SimUart uart_;
  SimBoard board_;
  std::unique_ptr<legswing_bind::OdriveWire> wire_;  // upstream's ODrive; null: no motor driver
  app::OdriveAscii odrive_;                          // the driver, used only with wire_
  sih::SihMotor no_driver_;
  app::App app_;
  uint32_t injected_ = 0;
};

// The firmware's ODrive driver alone on the UART to upstream's ODrive: what
// App::tick does with the motor (one OdriveAscii::update per tick), with the
// torque given by the caller, which the App's laws cannot change every tick
// (bench/bench_odrive_poll.py).
class DriverSim {
 public:
  DriverSim(const std::shared_ptr<legswing_bind::UpstreamOdrive>& odrive, uint32_t refresh_us,
            double need_nm)
      : wire_(odrive), driver_(uart_, app::odrive_default_config(refresh_us, need_nm)) {}

  // One tick at t_us: the wire since the last tick, then the driver with this
  // tick's torque and whether the drive is wanted armed (as App::tick gives
  // them); true if a torque line left.
  bool tick(uint32_t t_us, double motor_nm, bool closed_loop) {
    wire_.advance(t_us, uart_.tx, uart_.rx);
    driver_.set_closed_loop(closed_loop);
    return driver_.update(t_us, motor_nm);
  }
  py::bytes take_uart() {
    py::bytes out(uart_.log);
    uart_.log.clear();
    return out;
  }
  bool ready() const { return driver_.ready(); }
  bool faulted() const { return driver_.faulted(); }
  uint32_t missed_replies() const { return driver_.missed_replies(); }
  uint32_t commands_sent() const { return driver_.commands_sent(); }

 private:
  SimUart uart_;
  legswing_bind::OdriveWire wire_;
  app::OdriveAscii driver_;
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
                          "The firmware loop with simulated IMU, USB link and clock; upstream's ODrive or none")
      .def(py::init<const py::dict&, std::string, std::string, const std::string&, uint64_t,
                    const py::object&>(),
           py::arg("config") = py::dict(), py::arg("firmware_version") = "legswing twin",
           py::arg("build_flags") = "native", py::arg("serial") = "", py::arg("boot_id") = 0,
           py::kw_only(), py::arg("odrive"),
           "odrive: an UpstreamOdrive on the UART (legswing.host.twin.odrive_upstream), or None "
           "for no motor driver (the SIH image's motor; host-side tests only)")
      .def("tick", &FirmwareSim::tick, py::arg("t_us"), py::arg("imu") = py::none(),
           py::arg("rx") = py::bytes(), py::arg("imu_error") = false,
           py::arg("motor_error") = 0, py::arg("work_us") = 0, py::arg("missed") = 0,
           "One 1 kHz tick -> (bytes to the host, motor torque applied (N*m), a torque command left)")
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
  py::class_<DriverSim>(m, "OdriveDriver",
                        "The firmware's OdriveAscii alone, on the UART to an UpstreamOdrive")
      .def(py::init<const std::shared_ptr<legswing_bind::UpstreamOdrive>&, uint32_t, double>(),
           py::arg("odrive"), py::arg("refresh_us") = 20000, py::arg("need_nm") = 1.0)
      .def("tick", &DriverSim::tick, py::arg("t_us"), py::arg("motor_nm"),
           py::arg("closed_loop") = true,
           "one 1 kHz tick: the wire, then the driver's update -> a torque line left")
      .def("take_uart", &DriverSim::take_uart, "the ASCII sent to the ODrive since the last call")
      .def_property_readonly("ready", &DriverSim::ready)
      .def_property_readonly("faulted", &DriverSim::faulted)
      .def_property_readonly("missed_replies", &DriverSim::missed_replies)
      .def_property_readonly("commands_sent", &DriverSim::commands_sent);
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

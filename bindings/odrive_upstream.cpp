// bindings/odrive_upstream.hpp's loader and wire, and the Python class
// _native.UpstreamOdrive (a setup dict in, axis0's state out).
#include "odrive_upstream.hpp"

#include <dlfcn.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

namespace py = pybind11;

namespace legswing_bind {

namespace {

constexpr uint32_t kStepUs = 125;

template <typename F>
F symbol(void* handle, const char* name) {
  void* p = dlsym(handle, name);
  if (p == nullptr) throw std::runtime_error(std::string("upstream ODrive library lacks ") + name);
  return reinterpret_cast<F>(p);
}

// A private copy of the library: dlopen of the same path would share its globals.
std::string private_copy(const std::string& library) {
  const char* dir = std::getenv("TMPDIR");
  std::string path = std::string(dir != nullptr && *dir != 0 ? dir : "/tmp") + "/legswing-odrive-XXXXXX";
  const int fd = mkstemp(path.data());
  if (fd < 0) throw std::runtime_error("cannot create a copy of the upstream ODrive library");
  close(fd);
  std::ifstream in(library, std::ios::binary);
  if (!in) {
    std::remove(path.c_str());
    throw std::runtime_error("upstream ODrive library not found: " + library);
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << in.rdbuf();
  out.close();
  return path;
}

}  // namespace

UpstreamOdrive::UpstreamOdrive(const std::string& library, const lsod_setup& setup,
                               ReplyFormat format)
    : baud_(setup.baud), format_(format) {
  const std::string copy = private_copy(library);
  handle_ = dlopen(copy.c_str(), RTLD_NOW | RTLD_LOCAL);
  std::remove(copy.c_str());  // mapped: the file is no longer needed
  if (handle_ == nullptr) throw std::runtime_error(std::string("cannot load ") + library + ": " + dlerror());
  if (symbol<int (*)()>(handle_, "lsod_abi_version")() != LSOD_ABI_VERSION) {
    throw std::runtime_error("upstream ODrive library of another ABI: rebuild it");
  }
  rx_ = symbol<decltype(rx_)>(handle_, "lsod_rx");
  step_ = symbol<decltype(step_)>(handle_, "lsod_step");
  tx_ = symbol<decltype(tx_)>(handle_, "lsod_tx");
  state_ = symbol<decltype(state_)>(handle_, "lsod_state_of");
  motor_fault_ = symbol<decltype(motor_fault_)>(handle_, "lsod_motor_fault");
  clear_errors_ = symbol<decltype(clear_errors_)>(handle_, "lsod_clear_errors");
  request_state_ = symbol<decltype(request_state_)>(handle_, "lsod_request_state");
  if (symbol<int (*)(const lsod_setup*)>(handle_, "lsod_boot")(&setup) != 0) {
    throw std::invalid_argument("upstream ODrive refused the setup (baud below 1200?)");
  }
}

UpstreamOdrive::~UpstreamOdrive() {
  // Not dlclose'd: upstream's threads' stacks live in the copy. Each copy is
  // about 0.6 MB, mapped until the process ends.
}

void UpstreamOdrive::rx(const uint8_t* data, size_t n) {
  if (format_ != ReplyFormat::k056) {
    for (size_t i = 0; i < n; ++i) {
      const char c = static_cast<char>(data[i]);
      if (c == '\n' || c == '\r' || c == '!') {
        if (rx_line_.rfind("r fw_version_revision", 0) == 0) revision_next_ = true;
        rx_line_.clear();
      } else if (rx_line_.size() < 64) {
        rx_line_.push_back(c);
      }
    }
  }
  rx_(data, n);
}

void UpstreamOdrive::tx(std::deque<uint8_t>& out) {
  uint8_t buf[256];
  for (size_t n; (n = tx_(buf, sizeof buf)) > 0;) {
    if (format_ == ReplyFormat::k056) {
      out.insert(out.end(), buf, buf + n);
      continue;
    }
    for (size_t i = 0; i < n; ++i) {
      line_.push_back(static_cast<char>(buf[i]));
      if (buf[i] == '\n') reformat(out);
    }
  }
}

// One 0.5.6 reply line in line_ -> the older firmware's bytes.
void UpstreamOdrive::reformat(std::deque<uint8_t>& out) {
  std::string body = line_.substr(0, line_.find_first_of("\r\n"));
  line_.clear();
  const size_t star = body.find('*');
  std::string value = body.substr(0, star);
  const bool whole = !value.empty() && value.find_first_not_of("0123456789") == std::string::npos;
  if (whole && revision_next_) {
    value = format_ == ReplyFormat::k053 ? "3" : "2";
    revision_next_ = false;
  }
  std::string text = value;
  if (whole) text += "d";
  if (star != std::string::npos) {
    uint8_t x = 0;
    for (char c : text) x = static_cast<uint8_t>(x ^ static_cast<uint8_t>(c));
    text += "*" + std::to_string(x);
    if (format_ != ReplyFormat::k052) text += "\r\n";
  } else {
    text += "\r\n";
  }
  out.insert(out.end(), text.begin(), text.end());
}

void OdriveWire::advance(uint32_t now_us, std::deque<uint8_t>& teensy_tx,
                         std::deque<uint8_t>& teensy_rx) {
  const uint32_t dt = have_t_ ? now_us - t_ : 1000;
  have_t_ = true;
  t_ = now_us;
  const uint64_t bytes_per_s = odrive_->baud() / 10;
  for (uint32_t done = 0; done < dt; done += kStepUs) {
    const uint32_t slice = dt - done < kStepUs ? dt - done : kStepUs;
    credit_ += static_cast<uint64_t>(slice) * bytes_per_s;
    while (credit_ >= 1000000 && !teensy_tx.empty()) {
      credit_ -= 1000000;
      const uint8_t b = teensy_tx.front();
      teensy_tx.pop_front();
      odrive_->rx(&b, 1);
    }
    if (teensy_tx.empty() && credit_ > 1000000) credit_ = 1000000;  // an idle line banks nothing
    odrive_->step(slice);
    odrive_->tx(teensy_rx);
  }
}

namespace {

lsod_setup setup_from(const py::dict& d) {
  // Defaults: the rig's set-up as docs/rig.md gives it (current_lim left at
  // upstream's default of 10 A).
  lsod_setup s{10.0f, 8.27f / 270.0f, 0.1f, 1, 1, 1, 1, 10.0f, 115200};
  for (auto item : d) {
    const std::string k = py::str(item.first);
    const py::handle v = item.second;
    if (k == "current_lim") s.current_lim = v.cast<float>();
    else if (k == "torque_constant") s.torque_constant = v.cast<float>();
    else if (k == "watchdog_timeout") s.watchdog_timeout = v.cast<float>();
    else if (k == "enable_watchdog") s.enable_watchdog = v.cast<bool>() ? 1 : 0;
    else if (k == "control_mode") s.control_mode = v.cast<int32_t>();
    else if (k == "input_mode") s.input_mode = v.cast<int32_t>();
    else if (k == "enable_torque_mode_vel_limit") s.enable_torque_mode_vel_limit = v.cast<bool>() ? 1 : 0;
    else if (k == "vel_limit") s.vel_limit = v.cast<float>();
    else if (k == "baud") s.baud = v.cast<uint32_t>();
    else throw py::key_error("unknown ODrive setup key '" + k + "'");
  }
  return s;
}

}  // namespace

py::dict state_dict(const lsod_state& s) {
  py::dict d;
  d["error"] = s.axis_error;
  d["state"] = s.current_state;
  d["requested_state"] = s.requested_state;
  d["motor_error"] = s.motor_error;
  d["controller_error"] = s.controller_error;
  d["input_torque"] = s.input_torque;
  d["torque_setpoint"] = s.torque_setpoint;
  d["effective_current_lim"] = s.effective_current_lim;
  d["armed"] = s.is_armed != 0;
  d["control_loops"] = s.control_loops;
  d["torque"] = s.motor_torque;
  return d;
}

}  // namespace legswing_bind

using legswing_bind::UpstreamOdrive;

void bind_odrive_upstream(py::module_& m) {
  py::class_<UpstreamOdrive, std::shared_ptr<UpstreamOdrive>>(
      m, "UpstreamOdrive", "Upstream ODrive fw-v0.5.6 built for the host, booted with a setup")
      .def(py::init([](const std::string& library, const py::dict& setup,
                       const std::string& reply_format) {
             legswing_bind::ReplyFormat f = legswing_bind::ReplyFormat::k056;
             if (reply_format == "0.5.3") f = legswing_bind::ReplyFormat::k053;
             else if (reply_format == "0.5.2") f = legswing_bind::ReplyFormat::k052;
             else if (reply_format != "0.5.6") throw py::value_error("reply_format: 0.5.6, 0.5.3 or 0.5.2");
             return std::make_shared<UpstreamOdrive>(library, legswing_bind::setup_from(setup), f);
           }),
           py::arg("library"), py::arg("setup") = py::dict(), py::arg("reply_format") = "0.5.6",
           "reply_format emulates older firmware's replies (0.5.3: enum 'd' suffix; 0.5.2: and no "
           "line end after the checksum)")
      .def("rx", [](UpstreamOdrive& o, const py::bytes& b) {
             const std::string s = b;
             o.rx(reinterpret_cast<const uint8_t*>(s.data()), s.size());
           }, "bytes that finished arriving on the ODrive's RX")
      .def("step", &UpstreamOdrive::step, py::arg("us"), "advance time (us)")
      .def("tx", [](UpstreamOdrive& o) {
             std::deque<uint8_t> q;
             o.tx(q);
             return py::bytes(std::string(q.begin(), q.end()));
           }, "bytes that finished leaving the ODrive's TX since the last call")
      .def("state", [](const UpstreamOdrive& o) { return legswing_bind::state_dict(o.state()); })
      .def("motor_fault", &UpstreamOdrive::motor_fault, py::arg("motor_error"),
           "an injected motor failure: upstream's disarm_with_error(bits)")
      .def("clear_errors", &UpstreamOdrive::clear_errors, "odrivetool: odrv0.clear_errors()")
      .def("request_state", &UpstreamOdrive::request_state, py::arg("state"),
           "odrivetool: odrv0.axis0.requested_state = state");
}

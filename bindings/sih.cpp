// Python binding of the SIH firmware (firmware/lib/legswing_sih): the App
// with the C++ plant and IMU model behind its interfaces, exactly as the
// QEMU image and the bare Teensy run it. The twin's `--target native`
// device; `--target qemu` runs the same code on the Cortex-M7.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "legswing/sih/device.hpp"
#include "legswing/sih/imu_model.hpp"
#include "legswing/sih/random.hpp"
#include "legswing/sih/setup_block.hpp"

namespace py = pybind11;
using namespace legswing;

namespace {

class StringSink final : public sih::TxSink {
 public:
  std::string data;
  bool put(const uint8_t* p, size_t n) override {
    data.append(reinterpret_cast<const char*>(p), n);
    return true;
  }
};

sih::SihSetup setup_from(const py::bytes& block) {
  const std::string b = block;
  sih::SihSetup s;
  const sih::SetupStatus st =
      sih::decode_setup(reinterpret_cast<const uint8_t*>(b.data()), b.size(), &s);
  if (st == sih::kSetupBadHeader) throw py::value_error("SIH setup block: bad magic, version or size");
  if (st == sih::kSetupInvalid) throw py::value_error("SIH setup block: the setup is not valid");
  return s;
}

class SihFirmware {
 public:
  SihFirmware(const py::bytes& setup, std::string build_flags)
      : flags_(std::move(build_flags)),
        device_(setup_from(setup), sink_, app::BuildInfo{sih::kSihFirmwareVersion, flags_.c_str()}) {
    device_.begin();
  }

  // One tick with these host bytes arriving first -> the bytes it sent.
  py::bytes tick(const py::bytes& rx) {
    const std::string data = rx;
    for (char c : data) device_.push_rx(static_cast<uint8_t>(c));
    sink_.data.clear();
    device_.tick();
    return py::bytes(sink_.data);
  }

  py::dict state() const {
    const sih::SihBoard& b = device_.board();
    py::dict d;
    d["tick"] = b.tick();
    d["theta"] = b.state().theta;
    d["omega"] = b.state().omega;
    d["held"] = b.held();
    d["joint_torque"] = b.joint_torque();
    return d;
  }

  py::dict counters() const {
    const app::AppCounters& c = device_.app().counters();
    py::dict d;
    d["telemetry_sent"] = c.telemetry_sent;
    d["rx_frames"] = c.rx_frames;
    d["rx_errors"] = c.rx_errors;
    d["tx_dropped"] = c.tx_dropped;
    d["imu_samples"] = c.imu_samples;
    d["commands_applied"] = c.commands_applied;
    d["rx_overruns"] = device_.link().rx_overruns();
    return d;
  }

  uint8_t mode() const { return device_.app().state().mode; }
  size_t rx_waiting() const { return device_.link().rx_waiting(); }

 private:
  std::string flags_;
  StringSink sink_;
  sih::SihDevice device_;
};

// The SIH plant, drive and IMU model without the App: the one simulator
// behind the twin's odrive target, whose firmware is the rig's (with the
// motor-driver path) and runs in bindings/firmware.cpp. One tick, in the
// SIH board's order: read_imu() (the state before the tick), the firmware
// decides, step(motor torque) advances the plant unless it is held.
class SihPlant {
 public:
  explicit SihPlant(const py::bytes& block) : setup_(setup_from(block)), imu_(setup_.sim.imu) {
    const plant::Drive drive = {
        setup_.app.gear_ratio * static_cast<double>(setup_.app.motor_sign), setup_.sim.motor_limit,
        setup_.sim.one_way};
    if (!plant_.configure(setup_.sim.model, drive, sih::kTickS, setup_.sim.substeps,
                          {setup_.sim.theta0, setup_.sim.omega0})) {
      throw py::value_error("SIH setup block: the plant is not valid");
    }
  }
  py::tuple read_imu() {
    const sih::ImuSample s = imu_.read(tick_, plant_.state().theta, plant_.state().omega);
    return py::make_tuple(s.theta, s.omega, s.fresh);
  }
  py::tuple step(double motor_torque) {
    if (!held_) plant_.step_motor(motor_torque);
    ++tick_;
    return py::make_tuple(plant_.state().theta, plant_.state().omega);
  }
  void release() {
    if (held_) imu_.release(tick_);
    held_ = false;
  }
  double joint_torque(double motor_torque) const {
    return plant::drive_joint_torque(plant_.drive(), motor_torque);
  }
  double theta() const { return plant_.state().theta; }
  double omega() const { return plant_.state().omega; }
  uint32_t tick() const { return tick_; }
  bool held() const { return held_; }

 private:
  sih::SihSetup setup_;
  plant::TickPlant plant_;
  sih::ImuModel imu_;
  uint32_t tick_ = 0;
  bool held_ = true;
};

}  // namespace

void bind_sih(py::module_& m) {
  py::class_<SihFirmware>(m, "SihFirmware",
                          "The SIH firmware: App + C++ plant + IMU model (firmware/lib/legswing_sih)")
      .def(py::init<const py::bytes&, std::string>(), py::arg("setup"),
           py::arg("build_flags") = "native")
      .def("tick", &SihFirmware::tick, py::arg("rx") = py::bytes(),
           "One 1 kHz tick with these host bytes -> the bytes sent to the host")
      .def("state", &SihFirmware::state)
      .def("counters", &SihFirmware::counters)
      .def("rx_waiting", &SihFirmware::rx_waiting, "host bytes in the link's ring, not yet read")
      .def_property_readonly("mode", &SihFirmware::mode);
  py::class_<sih::ImuModel>(m, "SihImuModel", "The SIH IMU model (sim/imu.py's, in C++)")
      .def(py::init([](uint32_t period, uint32_t latency, double theta_sd, double omega_sd,
                       double bias, uint64_t seed, uint8_t euler_axis, bool quantise) {
             const sih::ImuModelConfig c{period, latency, theta_sd, omega_sd, bias, seed, euler_axis,
                                         quantise};
             if (!sih::imu_config_valid(c)) throw py::value_error("invalid SIH IMU configuration");
             return sih::ImuModel(c);
           }),
           py::arg("period_ticks"), py::arg("latency_ticks"), py::arg("theta_noise_sd"),
           py::arg("omega_noise_sd"), py::arg("theta_bias"), py::arg("seed"), py::arg("euler_axis"),
           py::arg("quantise"))
      .def("read", [](sih::ImuModel& m, uint32_t tick, double theta, double omega) {
        const sih::ImuSample s = m.read(tick, theta, omega);
        return py::make_tuple(s.theta, s.omega, s.fresh);
      });
  py::class_<SihPlant>(m, "SihPlant",
                       "The SIH plant, drive and IMU model from a setup block, without the App")
      .def(py::init<const py::bytes&>(), py::arg("setup"))
      .def("read_imu", &SihPlant::read_imu,
           "this tick's IMU sample of the state before the tick -> (theta, omega, fresh)")
      .def("step", &SihPlant::step, py::arg("motor_torque"),
           "end the tick: the plant advances under this motor torque (unless held) -> (theta, omega)")
      .def("release", &SihPlant::release, "the trial started: the plant swings from the next step")
      .def("joint_torque", &SihPlant::joint_torque, py::arg("motor_torque"),
           "the joint torque the drive delivers for this motor torque (N*m)")
      .def_property_readonly("theta", &SihPlant::theta)
      .def_property_readonly("omega", &SihPlant::omega)
      .def_property_readonly("tick", &SihPlant::tick)
      .def_property_readonly("held", &SihPlant::held);
  m.attr("SIH_FIRMWARE_VERSION") = sih::kSihFirmwareVersion;
  m.attr("SIH_SETUP_BYTES") = sih::kSetupBytes;
  m.def("sih_default_setup_valid", [] { return sih::sih_setup_valid(sih::default_sih_setup()); });
  m.def("sih_gaussian", [](uint64_t seed, int n) {
    sih::Xoshiro256 rng(seed);
    std::vector<double> out;
    out.reserve(static_cast<size_t>(n) * 2);
    for (int i = 0; i < n; ++i) {
      double a, b;
      sih::gaussian_pair(&rng, &a, &b);
      out.push_back(a);
      out.push_back(b);
    }
    return out;
  }, py::arg("seed"), py::arg("pairs"), "pairs x 2 standard normal deviates of the SIH IMU noise");
  m.def("sih_log", &sih::det_log, "the SIH noise's own natural log (no libm)");
}

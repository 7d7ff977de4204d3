// Upstream ODrive fw-v0.5.6 built for the host (host/target/odrive_build.py),
// loaded from its shared library, and the UART between it and the Teensy.
// docs/protocol.md ("odrive=") says what is upstream's and what is stood in for.
#ifndef LEGSWING_BINDINGS_ODRIVE_UPSTREAM_HPP
#define LEGSWING_BINDINGS_ODRIVE_UPSTREAM_HPP

#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include "../firmware/odrive_upstream/host_api.h"

namespace legswing_bind {

// How replies look on the wire. Upstream 0.5.6 sends "<value>[*NN]\r\n";
// 0.5.1-0.5.3 printed enum values with a 'd' suffix ("2048d*106", fixed in
// 0.5.4: CHANGELOG.md), and 0.5.2 sent no line end after a checksum
// (upstream issue #596, fixed in 0.5.3). Emulated on 0.5.6's replies: every
// whole-number reply is taken as an enum, and `r fw_version_revision` is
// answered with the emulated release's own (3 or 2).
enum class ReplyFormat { k056, k053, k052 };

// One simulated ODrive: a private copy of the library (upstream keeps its
// objects in globals, so each ODrive needs its own), booted with `setup`.
class UpstreamOdrive {
 public:
  UpstreamOdrive(const std::string& library, const lsod_setup& setup,
                 ReplyFormat format = ReplyFormat::k056);
  ~UpstreamOdrive();
  UpstreamOdrive(const UpstreamOdrive&) = delete;
  UpstreamOdrive& operator=(const UpstreamOdrive&) = delete;

  void rx(const uint8_t* data, size_t n);
  void step(uint32_t us) { step_(us); }
  // Reply bytes, in `format` (whole lines only unless 0.5.6).
  void tx(std::deque<uint8_t>& out);
  lsod_state state() const {
    lsod_state s{};
    state_(&s);
    return s;
  }
  void motor_fault(uint64_t bits) { motor_fault_(bits); }
  void clear_errors() { clear_errors_(); }
  void request_state(uint32_t s) { request_state_(s); }
  uint32_t baud() const { return baud_; }

 private:
  void* handle_ = nullptr;
  uint32_t baud_;
  ReplyFormat format_;
  std::string line_;  // a reply line not yet complete (older formats)
  std::string rx_line_;     // the line arriving (older formats)
  bool revision_next_ = false;  // the next reply answers `r fw_version_revision`
  void (*rx_)(const uint8_t*, size_t) = nullptr;
  void (*step_)(uint32_t) = nullptr;
  size_t (*tx_)(uint8_t*, size_t) = nullptr;
  void reformat(std::deque<uint8_t>& out);
  void (*state_)(lsod_state*) = nullptr;
  void (*motor_fault_)(uint64_t) = nullptr;
  void (*clear_errors_)() = nullptr;
  void (*request_state_)(uint32_t) = nullptr;
};

// The wire between the Teensy's Serial1 and the ODrive's UART: the Teensy's
// transmit buffer drains at the baud rate into the ODrive, which runs in
// 125 us steps (its control loop period); its replies come back at the baud
// rate too (timed inside the library).
class OdriveWire {
 public:
  explicit OdriveWire(std::shared_ptr<UpstreamOdrive> odrive) : odrive_(std::move(odrive)) {}
  void advance(uint32_t now_us, std::deque<uint8_t>& teensy_tx, std::deque<uint8_t>& teensy_rx);
  UpstreamOdrive& odrive() { return *odrive_; }
  const UpstreamOdrive& odrive() const { return *odrive_; }

 private:
  std::shared_ptr<UpstreamOdrive> odrive_;
  bool have_t_ = false;
  uint32_t t_ = 0;
  uint64_t credit_ = 0;  // byte * 1e6: the Teensy's sending allowance
};

}  // namespace legswing_bind

#endif

// Scripted hardware for the native tests: fixed-size buffers, no heap.
#pragma once

#include <string.h>

#include "legswing/app/hal.hpp"

namespace fakes {

using namespace legswing::app;

class Clock : public legswing::app::Clock {
 public:
  uint32_t t = 0;      ///< tick start
  uint32_t work = 0;   ///< added to reads after the first in a tick
  int calls = 0;
  void set(uint32_t now, uint32_t w = 0) {
    t = now;
    work = w;
    calls = 0;
  }
  uint32_t now_us() override { return calls++ == 0 ? t : t + work; }
};

class Imu : public legswing::app::Imu {
 public:
  ImuStatus status = kImuNoSample;
  ImuReading r = {{0, 0, 0}, {0, 0, 0}};
  ImuStatus read(uint32_t, ImuReading* out) override {
    if (status == kImuFresh) *out = r;
    const ImuStatus s = status;
    status = kImuNoSample;  // one sample per set
    return s;
  }
};

// Byte pipe with fixed buffers; rx is what the device reads, tx what it wrote.
template <size_t kRx, size_t kTx>
class Link : public legswing::app::Link {
 public:
  uint8_t rx[kRx];
  size_t rx_len = 0, rx_pos = 0;
  uint8_t tx[kTx];
  size_t tx_len = 0;
  bool accept = true;
  void give(const uint8_t* d, size_t n) {
    if (rx_pos == rx_len) rx_pos = rx_len = 0;
    for (size_t i = 0; i < n && rx_len < kRx; ++i) rx[rx_len++] = d[i];
  }
  int read() override { return rx_pos < rx_len ? rx[rx_pos++] : -1; }
  bool write(const uint8_t* d, size_t n) override {
    if (!accept || tx_len + n > kTx) return false;
    memcpy(tx + tx_len, d, n);
    tx_len += n;
    return true;
  }
};

class Motor : public legswing::app::Motor {
 public:
  double torque = 0.0;
  uint32_t sent = 0;
  bool fault = false;
  bool is_ready = true;
  bool update(uint32_t, double nm) override {
    if (nm != torque || sent == 0) {
      torque = nm;
      ++sent;
      return true;
    }
    return false;
  }
  bool faulted() const override { return fault; }
  bool ready() const override { return is_ready && !fault; }
  double last_sent_nm() const override { return torque; }
  uint32_t commands_sent() const override { return sent; }
  uint8_t state() const override { return fault ? 3 : 2; }
};

}  // namespace fakes

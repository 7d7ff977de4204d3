// The Teensy 4.1 implementations of the firmware's hardware interfaces
// (legswing/app/hal.hpp). Thin on purpose: everything that can be tested
// natively lives in the portable library; these only move bytes.
#pragma once

#include <Adafruit_BNO055.h>
#include <Arduino.h>
#include <Wire.h>

#include "legswing/app/hal.hpp"

namespace teensy {

// BNO055 over I2C. begin() uses the Adafruit library (chip check, reset,
// IMUPLUS fusion mode, external crystal) and sets UNIT_SEL itself; read() does its own 12-byte burst of
// the gyro (0x14..0x19) and Euler (0x1A..0x1F) registers through Wire so that
// a bus error is seen: Adafruit's getVector() returns zeros on a failed read.
// Units as in getVector(): 16 LSB per deg/s and per degree (its
// getEvent(VECTOR_GYROSCOPE) converts to rad/s; we convert both to rad).
// The fused output updates at 100 Hz, so read() touches the bus only every
// period_us and says kImuNoSample in between.
class Bno055Imu : public legswing::app::Imu {
 public:
  Bno055Imu(TwoWire& wire, uint8_t address, uint8_t reset_pin, uint32_t period_us);
  // Hardware reset through RST first: after a Teensy 4 reset or upload
  // without a power cycle the BNO055 can stay unresponsive to I2C, and only
  // a pulse on its RST pin (>= 20 ns low, then 650 ms boot) recovers it.
  // Blocks ~1 s; call from setup(). False if the chip did not answer.
  bool begin();
  legswing::app::ImuStatus read(uint32_t now_us, legswing::app::ImuReading* out) override;

 private:
  bool write_register(uint8_t reg, uint8_t value);
  int read_register(uint8_t reg);  // -1 on a bus error

  TwoWire& wire_;
  Adafruit_BNO055 bno_;
  uint8_t address_;
  uint8_t reset_pin_;
  uint32_t period_us_;
  uint32_t last_us_;
  bool started_;
};

// A byte stream over any Arduino Stream with availableForWrite(): the USB
// serial link to the host (Serial) and the UART to the ODrive (Serial1).
// write() queues a whole frame or nothing, never blocks.
class StreamLink : public legswing::app::Link {
 public:
  explicit StreamLink(Stream& stream) : stream_(stream) {}
  int read() override { return stream_.available() > 0 ? stream_.read() : -1; }
  bool write(const uint8_t* data, size_t n) override {
    if (static_cast<size_t>(stream_.availableForWrite()) < n) return false;
    stream_.write(data, n);
    return true;
  }

 private:
  Stream& stream_;
};

class MicrosClock : public legswing::app::Clock {
 public:
  uint32_t now_us() override { return micros(); }
};

}  // namespace teensy

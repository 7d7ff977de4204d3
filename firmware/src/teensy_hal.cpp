#include "teensy_hal.hpp"

namespace teensy {

namespace {
constexpr uint8_t kGyroXLsb = 0x14;  // BNO055 GYR_DATA_X_LSB; Euler follows at 0x1A
constexpr double kRadPerLsb = 3.141592653589793 / 180.0 / 16.0;  // 1/16 deg (/s) per LSB
}  // namespace

Bno055Imu::Bno055Imu(TwoWire& wire, uint8_t address, uint8_t reset_pin, uint32_t period_us)
    : wire_(wire),
      bno_(55, address, &wire),
      address_(address),
      reset_pin_(reset_pin),
      period_us_(period_us),
      last_us_(0),
      started_(false) {}

bool Bno055Imu::begin() {
  pinMode(reset_pin_, OUTPUT);
  digitalWrite(reset_pin_, LOW);
  delay(10);
  digitalWrite(reset_pin_, HIGH);
  delay(700);  // datasheet: 650 ms from reset to configuration mode
  started_ = bno_.begin();  // default mode: OPERATION_MODE_NDOF (9-axis fusion, 100 Hz)
  if (started_) bno_.setExtCrystalUse(true);
  wire_.setClock(400000);  // one 12-byte burst then takes ~0.35 ms
  return started_;
}

legswing::app::ImuStatus Bno055Imu::read(uint32_t now_us, legswing::app::ImuReading* out) {
  if (static_cast<uint32_t>(now_us - last_us_) < period_us_) return legswing::app::kImuNoSample;
  last_us_ = now_us;
  if (!started_) return legswing::app::kImuError;  // never came up: fault, zero torque
  wire_.beginTransmission(address_);
  wire_.write(kGyroXLsb);
  if (wire_.endTransmission(false) != 0) return legswing::app::kImuError;
  if (wire_.requestFrom(address_, static_cast<uint8_t>(12)) != 12) return legswing::app::kImuError;
  int16_t raw[6];
  for (int i = 0; i < 6; ++i) {
    const uint8_t lo = static_cast<uint8_t>(wire_.read());
    const uint8_t hi = static_cast<uint8_t>(wire_.read());
    raw[i] = static_cast<int16_t>(static_cast<uint16_t>(lo) | (static_cast<uint16_t>(hi) << 8));
  }
  for (int i = 0; i < 3; ++i) {
    out->gyro[i] = static_cast<double>(raw[i]) * kRadPerLsb;       // x, y, z
    out->euler[i] = static_cast<double>(raw[3 + i]) * kRadPerLsb;  // heading, roll, pitch
  }
  return legswing::app::kImuFresh;
}

}  // namespace teensy

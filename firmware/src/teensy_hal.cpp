#include "teensy_hal.hpp"

namespace teensy {

namespace {
constexpr uint8_t kGyroXLsb = 0x14;  // BNO055 GYR_DATA_X_LSB; Euler follows at 0x1A
constexpr uint8_t kUnitSelReg = 0x3B;  // BNO055 UNIT_SEL (page 0, CONFIG mode only)
// Windows orientation (bit 7 = 0: pitch -180..+180 deg about x, roll -90..+90
// about y), Celsius, Euler in degrees, gyro in deg/s, m/s^2: the 16 LSB per
// unit read() converts. Adafruit 1.6.3 leaves UNIT_SEL at its reset value
// (its write is commented out); we set it and read it back.
constexpr uint8_t kUnitSelValue = 0x00;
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
  // IMUPLUS: accelerometer + gyro fusion at 100 Hz, no magnetometer (the
  // BLDC motor's magnets and phase currents sit next to it; docs/bno055.md).
  started_ = bno_.begin(OPERATION_MODE_IMUPLUS);
  if (started_) {
    bno_.setMode(OPERATION_MODE_CONFIG);
    started_ = write_register(kUnitSelReg, kUnitSelValue) && read_register(kUnitSelReg) == kUnitSelValue;
    bno_.setMode(OPERATION_MODE_IMUPLUS);
  }
  if (started_) bno_.setExtCrystalUse(true);  // returns to IMUPLUS itself
  wire_.setClock(400000);  // one 12-byte burst then takes ~0.35 ms
  return started_;
}

bool Bno055Imu::write_register(uint8_t reg, uint8_t value) {
  wire_.beginTransmission(address_);
  wire_.write(reg);
  wire_.write(value);
  return wire_.endTransmission() == 0;
}

int Bno055Imu::read_register(uint8_t reg) {
  wire_.beginTransmission(address_);
  wire_.write(reg);
  if (wire_.endTransmission(false) != 0) return -1;
  if (wire_.requestFrom(address_, static_cast<uint8_t>(1)) != 1) return -1;
  return wire_.read();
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

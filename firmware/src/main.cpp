// legswing firmware for the Teensy 4.1 bench rig (paper Sec. 4.2): wiring only.
//
// BNO055 on I2C (Wire: SDA 18, SCL 19, RST on pin 2), ODrive on Serial1
// (TX1 pin 1 -> ODrive GPIO2/RX, RX1 pin 0 <- ODrive GPIO1/TX, 115200 baud),
// host on USB. docs/rig.md has the wiring table and the ODrive set-up.
//
// A 1 kHz IntervalTimer only counts ticks; loop() runs one App tick per
// count and reports the ones it missed as overruns.
#include <Arduino.h>
#include <IntervalTimer.h>
#include <Wire.h>

#include "legswing/app/config.hpp"
#include "legswing/app/firmware.hpp"
#include "legswing/app/fp_mode.hpp"
#include "legswing/app/odrive_ascii.hpp"
#include "teensy_board.hpp"
#include "teensy_hal.hpp"

#ifdef __FAST_MATH__
#error "-ffast-math breaks the core's bit-exact agreement with the Python reference"
#endif

namespace {

using namespace legswing::app;

constexpr uint8_t kBnoResetPin = 2;
constexpr uint32_t kOdriveBaud = 115200;

// Reported by the Identity reply: the build's own flags, handed over by
// platformio.ini ([legswing] identity) as a -D, so there is no second copy.
#ifndef LEGSWING_BUILD_FLAGS
#error "LEGSWING_BUILD_FLAGS comes from platformio.ini's build_flags: build with `pio run`"
#endif
constexpr const char* kBuildFlags = LEGSWING_BUILD_FLAGS;

uint8_t odrive_tx_extra[128];  // Serial1's own transmit buffer is small

teensy::MicrosClock clock_hw;
teensy::TeensyBoard board_id;  // serial (fused unique id) and boot id (TRNG)
teensy::Bno055Imu bno055(Wire,            // I2C bus
                      0x28,            // BNO055 address (ADR pin low)
                      kBnoResetPin,    // RST, for the Teensy 4 start-up problem
                      10000);          // read period (us): the 100 Hz fused output
teensy::StreamLink host(Serial);       // USB serial; the baud rate is ignored
teensy::StreamLink odrive_uart(Serial1);
const AppConfig kConfig = rig_config();  // axes, signs, 7:1 gearing, one-way cable
OdriveAscii odrive(odrive_uart,                                         // UART to the ODrive
                   odrive_default_config(kConfig.motor_refresh_us,  // axis 0, checksums
                                         kConfig.motor_max,
                                         kOdriveBaud));  // paces its lines on the wire
App app(bno055,    // Imu
        odrive,    // Motor
        host,      // Link to the host
        clock_hw,  // Clock
        kConfig,   // hardware configuration
        BuildInfo{"legswing 0.1.0", kBuildFlags},
        &board_id);  // Board: the Identity reply's serial and boot id

IntervalTimer tick_timer;
volatile uint32_t ticks_pending = 0;

// The only interrupt work: count the tick.
void on_tick() { ticks_pending = ticks_pending + 1; }

}  // namespace

void setup() {
  set_ieee_fp_mode();  // before any control arithmetic: the mode the reference assumes
  Serial.begin(0);
  Serial1.begin(kOdriveBaud);
  Serial1.addMemoryForWrite(odrive_tx_extra, sizeof odrive_tx_extra);
  bno055.begin();  // a failure shows as IMU bus errors: latched fault, zero torque
  app.begin();
  tick_timer.begin(on_tick, 1000);  // 1 kHz
}

void loop() {
  noInterrupts();
  const uint32_t pending = ticks_pending;
  ticks_pending = 0;
  interrupts();
  if (pending == 0) return;
  app.tick(pending - 1);
}

// The hardware behind the firmware loop: five small interfaces.
//
// The portable loop (firmware.hpp) only sees these. firmware/src/ holds the
// Teensy implementations (BNO055 over I2C, USB serial, HardwareSerial,
// micros()); bindings/firmware.cpp holds the simulated ones of the twin.
// Every call is made from the main loop, never from an interrupt, and must
// not block: a call that cannot complete now returns and is retried on a
// later tick.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace legswing {
namespace app {

// One fused IMU sample in the sensor's own axes.
struct ImuReading {
  double euler[3];  ///< orientation angles (rad), BNO055 Euler x/y/z (heading, roll, pitch)
  double gyro[3];   ///< angular rate about the sensor axes x/y/z (rad/s)
};

enum ImuStatus : uint8_t {
  kImuNoSample = 0,  ///< no new sample is due this tick (the BNO055 fuses at 100 Hz)
  kImuFresh = 1,     ///< *out holds a new sample
  kImuError = 2,     ///< bus error (I2C NAK, timeout, short read); *out untouched
};

// Orientation sensor.
// Called once per 1 kHz tick with the tick time. Returns kImuFresh about
// every 10 ms, kImuNoSample in between; kImuError means the bus failed and
// becomes the core's kErrImuBus (zero torque, latched). Units: rad and rad/s
// (the BNO055's own registers are in 1/16 deg and 1/16 deg/s; the
// implementation converts). Must return within ~0.5 ms (one 12-byte I2C
// burst at 400 kHz takes ~0.35 ms).
class Imu {
 public:
  virtual ImuStatus read(uint32_t now_us, ImuReading* out) = 0;

 protected:
  ~Imu() = default;
};

// A non-blocking byte stream: the USB link to the host, or the UART to the
// ODrive.
// read(): the next received byte 0..255, or -1 if none has arrived.
// write(): queues all n bytes and returns true, or queues nothing and
// returns false when there is not room for all of them now (the caller
// counts a dropped frame or retries next tick) — a frame is never split.
// A broken or unplugged link looks like: no bytes, and write() false or
// bytes silently lost; the framing and the counters make that visible.
class Link {
 public:
  virtual int read() = 0;
  virtual bool write(const uint8_t* data, size_t n) = 0;

 protected:
  ~Link() = default;
};

// Why a motor driver cannot arm, or faulted: proto::OdriveReason codes
// (Motor::reason(); the app does not include the protocol; firmware.cpp
// checks them against the schema).
constexpr uint8_t kReasonOk = 0;
constexpr uint8_t kReasonReading = 1;
constexpr uint8_t kReasonSilent = 2;
constexpr uint8_t kReasonFirmwareVersion = 3;
constexpr uint8_t kReasonControlMode = 4;
constexpr uint8_t kReasonInputMode = 5;
constexpr uint8_t kReasonWatchdogOff = 6;
constexpr uint8_t kReasonWatchdogTimeout = 7;
constexpr uint8_t kReasonTorqueConstant = 8;
constexpr uint8_t kReasonCurrentLim = 9;
constexpr uint8_t kReasonVelLimit = 10;
constexpr uint8_t kReasonAxisError = 11;
constexpr uint8_t kReasonNotClosedLoop = 12;
constexpr uint8_t kReasonSimulated = 13;

// The drive's settings a driver read at connect (the OdriveInfo reply), and
// its verdict (a proto::OdriveReason code: 0 = it can arm).
struct DriveSettings {
  bool complete;                  ///< every field below was read
  uint8_t fw_major, fw_minor, fw_revision;
  double torque_constant;         ///< N*m/A
  double current_lim;             ///< A
  uint8_t control_mode, input_mode, enable_watchdog, enable_torque_mode_vel_limit;
  double watchdog_timeout;        ///< s
  double vel_limit;               ///< turn/s
  double min_vel_limit;           ///< what the driver accepts (turn/s) ...
  double min_watchdog_timeout;    ///< ... and (s)
  double max_watchdog_timeout;
  double cap_nm;                  ///< the most torque it commands (N*m); 0 until read
  uint8_t reason;
};

// Motor driver (the ODrive in torque mode).
// update(): called once per tick after the controller with the motor-shaft
// torque wanted now (N*m, already limited; 0 = no torque). The driver sends
// it when it changes and re-sends it at least every refresh period (which
// feeds the driver's watchdog); it returns true if a torque command left
// this tick.
// faulted(): true while the driver reports an error, is not in closed-loop
// control, or stopped answering; it becomes the core's kErrMotor.
// ready(): true once the driver has confirmed closed-loop control with no
// error; a trial does not start before.
// The rest has defaults for a motor that is always on (the SIH image, test
// fakes): set_closed_loop() says each tick whether the App wants the drive
// armed (a Start waits for ready(), a Stop, e-stop or fault disarms it);
// can_arm() is false while arming could not succeed (settings not read or
// wrong: reason() says which); clear_faults() asks the drive to clear its
// errors (ClearFaults); cap_nm() is the most torque it commands; settings()
// fills *out and returns a number that changes whenever they change (0 =
// the driver reads no settings).
class Motor {
 public:
  virtual void set_closed_loop(bool) {}
  virtual bool can_arm() const { return ready(); }
  virtual void clear_faults() {}
  virtual double cap_nm() const { return 1e9; }
  virtual uint8_t reason() const { return kReasonSimulated; }
  virtual uint32_t settings(DriveSettings*) const { return 0; }
  virtual bool update(uint32_t now_us, double motor_nm) = 0;
  virtual bool faulted() const = 0;
  virtual bool ready() const = 0;
  virtual double last_sent_nm() const = 0;  ///< torque in the last command sent (N*m)
  virtual uint32_t commands_sent() const = 0;
  /// What the driver knows of the drive: a proto::MotorState code (0 silent,
  /// 1 idle, 2 closed loop, 3 axis error, 4 other state, 5 simulated).
  virtual uint8_t state() const = 0;

 protected:
  ~Motor() = default;
};

// Microsecond clock, wrapping at 2^32 like micros(). Monotonic apart from the
// wrap. Any context.
class Clock {
 public:
  virtual uint32_t now_us() = 0;

 protected:
  ~Clock() = default;
};

// Who the board is, and which power-on this is: the Identity reply's serial
// and boot id, by which the logger tells a reboot of its device (same
// serial, new boot id) from another device on the same port.
struct DeviceId {
  static constexpr int kSerialMax = 32;
  char serial[kSerialMax + 1];  ///< ASCII, NUL-terminated, the same at every boot; "" = unknown
  uint32_t boot_hi;             ///< 64 bits drawn at power-on, a new value at every boot;
  uint32_t boot_lo;             ///< 0 and 0 = unknown
};

// Board identity. read() is called once, from App::begin() in setup(),
// before the first tick; it may take a few milliseconds (the Teensy's TRNG
// gathers entropy) but is bounded. It fills every field.
class Board {
 public:
  virtual void read(DeviceId* out) = 0;

 protected:
  ~Board() = default;
};

}  // namespace app
}  // namespace legswing

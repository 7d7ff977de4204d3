// ODrive (firmware 0.5.4 - 0.5.6) in torque control over its UART ASCII protocol.
//
//   c <axis> <torque> *NN   set torque control mode, the motor torque (N*m) and
//                           feed the axis watchdog (no reply)
//   r <property>            reply: its value, decimal
//   w axis<N>.requested_state 8 | 1   closed loop | idle
//   sc                      clear every error
//
// At 115200 baud one line takes about 1.4 ms, so the torque is sent when it
// changes and re-sent every refresh period, never more than the wire takes.
// At most one line is in flight: the driver writes a line only once the one
// before has left the wire by its own count (the line's bytes x 10 bits /
// baud, plus 1/32 for a UART a little slower than nominal), so the UART's
// buffer never holds a queue of stale torques. The newest torque goes out
// when the wire is free; a change to zero (Stop, e-stop, fault) goes at
// once, behind only the rest of the line on the wire (docs/rig.md, "UART
// budget", derives the bounds). The re-send is
// a full `c` command rather than `u <axis>` (watchdog feed only): a UART line
// has no delivery guarantee, and re-asserting the torque bounds the life of
// a damaged command to one refresh period. With `checksum` every line
// carries the GCode checksum `*NN` (XOR of the bytes before '*', decimal) and
// the replies' checksums are verified here. Upstream checks a line's
// checksum only if the line still has one: `;` (a comment) and `!` (a line
// end) cut the line and what is left runs unchecked, so a damaged torque
// line can run a decimal prefix of its number: a torque of the same sign and
// at most the magnitude asked for, or leave the previous one in force, until
// the next refresh. The space before `*` makes a lost `*` harmless (the
// checksum digits are not read as more digits of the torque), and a change
// to zero torque is sent twice, so one damaged line cannot keep the old
// torque for a refresh period after a stop.
//
// Connecting: the driver first reads the settings it relies on (firmware
// version, torque_constant, current_lim, control and input mode, watchdog
// enable and timeout, the torque-mode velocity limit) and judges them
// (reason()); a drive with a wrong one never arms. The torque it commands is
// capped at current_lim x torque_constant (what upstream's torque mode
// allows), read with the rounding of the reply text taken off, and it
// refuses to arm when that cap is below need_nm.
// Upstream feeds its watchdog once at boot and checks it from then on, idle
// axes included, and the Teensy's first line comes later, so every power-up
// latches WATCHDOG_TIMER_EXPIRED (0x800): while disarmed, and when arming,
// a watchdog-only error is cleared (`sc`) and is no fault.
// Arming (set_closed_loop(true)): clear a watchdog-only latch, request
// closed loop, ready() once it is confirmed (at once if the drive is in
// closed loop with no error and no idle request is out). Disarming: zero
// torque (twice), then idle is requested, again every retry period while the
// drive reports closed loop, if this driver armed it. Armed, any error or a
// state other than closed loop is a fault.
// Older firmware: 0.5.1-0.5.3 print enums with a 'd' suffix and 0.5.2 ends
// a reply with no line end; both are read (an unterminated reply is taken
// at the reply timeout) so that the version can be refused by name.
//
// Torque is quantised to 0.1 mN*m (4 decimals) by the text format; that
// quantised value is what last_sent_nm() reports and what the ODrive gets.
#pragma once

#include <stdint.h>

#include "legswing/app/hal.hpp"

namespace legswing {
namespace app {

struct OdriveConfig {
  uint8_t axis;               ///< ODrive axis 0 or 1
  uint32_t refresh_us;        ///< re-send the torque at least this often (watchdog feed)
  uint32_t poll_us;           ///< one status query per this period (error, state alternate)
  uint32_t reply_timeout_us;  ///< a query unanswered this long counts as missed
  uint8_t max_missed;         ///< this many consecutive missed replies = fault
  bool checksum;              ///< append and require GCode checksums
  double need_nm;             ///< current_lim x torque_constant must reach this (N*m)
  double min_vel_limit;       ///< torque-mode velocity limit: on, and at least this (turn/s)
  double min_watchdog_s;      ///< watchdog_timeout accepted from ...
  double max_watchdog_s;      ///< ... to (s)
  uint32_t arm_timeout_us;    ///< closed loop not confirmed this long after arming: reason
  uint32_t baud;              ///< the UART's rate: a line's time on the wire (8N1)
};

// need_nm: the largest torque the firmware asks (AppConfig motor_max).
OdriveConfig odrive_default_config(uint32_t refresh_us, double need_nm, uint32_t baud = 115200);

// Microseconds n bytes take on the wire at baud (10 bits each, 8N1), plus
// 1/32, rounded up: how long the driver counts a line in flight.
uint32_t wire_time_us(uint32_t n, uint32_t baud);

// Motor torque in units of 1e-4 N*m, rounded half away from zero; 0 for a
// non-finite value, clamped to +-1e8 (10 kN*m, far beyond any ODrive).
int32_t quantise_torque(double nm);

// "c <axis> <q/1e4 with 4 decimals>[ *NN]\n" into buf; returns its length,
// or 0 if cap is too small (cap >= 32 always suffices).
uint8_t format_torque_command(char* buf, uint8_t cap, uint8_t axis, int32_t q, bool checksum);

// A reply value "[-]digits[.digits]" (at most 18 digits), or an integer with
// the 'd' suffix of 0.5.1-0.5.3; false on anything else.
bool parse_reply_number(const char* s, uint8_t n, double* out);

class OdriveAscii : public Motor {
 public:
  OdriveAscii(Link& uart, const OdriveConfig& config);

  bool update(uint32_t now_us, double motor_nm) override;
  bool faulted() const override;
  bool ready() const override;
  double last_sent_nm() const override { return static_cast<double>(last_q_) * 1e-4; }
  uint32_t commands_sent() const override { return sent_count_; }
  uint8_t state() const override;
  void set_closed_loop(bool on) override;
  bool can_arm() const override;
  void clear_faults() override;
  double cap_nm() const override { return static_cast<double>(cap_q_) * 1e-4; }
  uint8_t reason() const override;
  uint32_t settings(DriveSettings* out) const override;

  uint32_t axis_error() const { return axis_error_; }
  uint32_t axis_state() const { return axis_state_; }
  uint32_t missed_replies() const { return missed_total_; }
  bool connected() const { return read_ == kSettingCount; }
  bool armed() const { return confirmed_; }

  enum Setting : uint8_t {
    kFwMajor, kFwMinor, kFwRevision, kTorqueConstant, kCurrentLim, kControlMode, kInputMode,
    kEnableWatchdog, kWatchdogTimeout, kTorqueVelLimit, kVelLimit, kSettingCount
  };

 private:
  static constexpr uint8_t kLineCap = 40;
  static constexpr int kRxBytesPerTick = 64;
  static constexpr uint32_t kClosedLoop = 8;  // AXIS_STATE_CLOSED_LOOP_CONTROL
  static constexpr uint32_t kIdle = 1;        // AXIS_STATE_IDLE
  static constexpr uint32_t kWatchdogExpired = 0x800;  // AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
  static constexpr uint8_t kMaxClears = 3;    // per arming
  static constexpr uint32_t kRequestRetryUs = 500000;
  static constexpr uint32_t kRequestTakesUs = 5000;  // upstream's axis thread acts within a tick
  static constexpr uint8_t kQueryError = kSettingCount;
  static constexpr uint8_t kQueryState = kSettingCount + 1;

  void receive(uint32_t now_us);
  void handle_line();
  void take_setting(double v);
  uint8_t judge() const;
  bool send_query(uint32_t now_us);
  bool send_state_step(uint32_t now_us);
  bool send_text(const char* text, const char* suffix);
  bool send_request(uint32_t state);
  bool send_line(const char* buf, uint8_t n);
  bool wire_free(uint32_t now_us) const;
  bool fault_error() const;

  Link& uart_;
  OdriveConfig cfg_;
  bool sent_any_;
  int32_t last_q_;
  uint32_t last_sent_us_;
  uint32_t sent_count_;
  bool zero_again_;       ///< a change to zero goes out twice
  bool waiting_;
  bool stale_;            ///< the outstanding reply predates a clear or an arming
  uint8_t pending_query_;
  uint8_t next_status_;   ///< kQueryError or kQueryState
  uint32_t query_us_;
  bool polled_any_;
  uint32_t last_poll_us_;
  uint8_t missed_;
  uint32_t missed_total_;
  bool have_error_;
  uint32_t axis_error_;
  bool have_state_;
  uint32_t axis_state_;
  char line_[kLineCap];
  uint8_t line_len_;
  bool line_overflow_;
  double values_[kSettingCount];
  uint8_t read_;          ///< settings read so far (in order)
  uint8_t verdict_;       ///< judge() once all are read
  int32_t cap_q_;         ///< torque cap in 1e-4 N*m; 0 until read
  uint32_t settings_gen_;
  bool want_closed_;
  bool confirmed_;        ///< closed loop with no error seen since arming
  uint8_t clears_;
  bool clear_asked_;      ///< ClearFaults: an `sc` is due
  bool requested_;        ///< the request matching want_closed_ is out
  uint32_t request_us_;
  uint32_t arm_us_;
  uint32_t now_us_;
  uint32_t idle_clear_us_;
  bool idle_cleared_;
  bool ours_;             ///< this driver armed the drive, and it has not been seen idle since
  bool idle_sent_;        ///< an idle request went out since the disarming
  uint32_t wire_sent_us_; ///< when the last line was written ...
  uint32_t wire_line_us_; ///< ... and its time on the wire (0: none yet)
};

}  // namespace app
}  // namespace legswing

#include "legswing/app/odrive_ascii.hpp"

#include "legswing/numeric.hpp"

namespace legswing {
namespace app {

namespace {

uint8_t put_char(char* buf, uint8_t cap, uint8_t n, char c) {
  if (n < cap) buf[n] = c;
  return static_cast<uint8_t>(n + 1);
}

uint8_t put_uint(char* buf, uint8_t cap, uint8_t n, uint32_t v, int min_digits) {
  char digits[10];
  int k = 0;
  do {
    digits[k++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v != 0 && k < 10);
  while (k < min_digits && k < 10) digits[k++] = '0';
  while (k > 0) n = put_char(buf, cap, n, digits[--k]);
  return n;
}

uint8_t put_str(char* buf, uint8_t cap, uint8_t n, const char* s) {
  while (*s != 0) n = put_char(buf, cap, n, *s++);
  return n;
}

// GCode checksum as the ODrive computes it: XOR of every byte before '*'.
uint8_t xor_sum(const char* s, uint8_t n) {
  uint8_t x = 0;
  for (uint8_t i = 0; i < n; ++i) x = static_cast<uint8_t>(x ^ static_cast<uint8_t>(s[i]));
  return x;
}

// Append "*NN\n" (or just "\n"); returns the final length or 0 if over cap.
uint8_t finish_line(char* buf, uint8_t cap, uint8_t n, bool checksum) {
  if (checksum) {
    const uint8_t x = xor_sum(buf, n < cap ? n : cap);
    n = put_char(buf, cap, n, '*');
    n = put_uint(buf, cap, n, x, 1);
  }
  n = put_char(buf, cap, n, '\n');
  return n <= cap ? n : 0;
}

// Unsigned decimal of the whole string s[0..n); false on anything else.
bool parse_uint(const char* s, uint8_t n, uint32_t* out) {
  if (n == 0 || n > 10) return false;
  uint64_t v = 0;
  for (uint8_t i = 0; i < n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    v = v * 10 + static_cast<uint64_t>(s[i] - '0');
  }
  if (v > 0xFFFFFFFFull) return false;
  *out = static_cast<uint32_t>(v);
  return true;
}

// The settings read at connect, in order: names after "r " ('.' first: after
// "axis<N>"), and for each whether its reply is a whole number.
struct SettingQuery {
  const char* name;
  bool per_axis;
  bool whole;
};
const SettingQuery kSettingQueries[] = {
    {"fw_version_major", false, true},
    {"fw_version_minor", false, true},
    {"fw_version_revision", false, true},
    {".motor.config.torque_constant", true, false},
    {".motor.config.current_lim", true, false},
    {".controller.config.control_mode", true, true},
    {".controller.config.input_mode", true, true},
    {".config.enable_watchdog", true, true},
    {".config.watchdog_timeout", true, false},
    {".controller.config.enable_torque_mode_vel_limit", true, true},
    {".controller.config.vel_limit", true, false},
};
static_assert(sizeof kSettingQueries / sizeof kSettingQueries[0] == OdriveAscii::kSettingCount,
              "one query per OdriveAscii::Setting");

// The text of a %f reply is rounded to 6 decimals: take that off, so that
// the cap is never above the ODrive's own current_lim x torque_constant.
constexpr double kReplyRounding = 5e-7;

uint8_t u8_of(double v) { return v >= 0.0 && v <= 255.0 ? static_cast<uint8_t>(v) : 255; }

}  // namespace

OdriveConfig odrive_default_config(uint32_t refresh_us, double need_nm, uint32_t baud) {
  OdriveConfig c;
  c.axis = 0;
  c.refresh_us = refresh_us;
  c.poll_us = 25000;          // error and state each every 50 ms
  c.reply_timeout_us = 20000; // a 10-byte reply takes ~1 ms at 115200 baud
  c.max_missed = 3;
  c.checksum = true;
  c.need_nm = need_nm;
  c.min_vel_limit = 10.0;     // docs/rig.md: the swing stays well below 10 turn/s at the motor
  // Two refresh periods without a feed may pass; a dead Teensy's torque
  // lives at most 0.5 s.
  c.min_watchdog_s = 2.0 * static_cast<double>(refresh_us) * 1e-6;
  c.max_watchdog_s = 0.5;
  c.arm_timeout_us = 1000000;
  c.baud = baud;
  return c;
}

uint32_t wire_time_us(uint32_t n, uint32_t baud) {
  if (baud == 0) return 0xFFFFFFFFu;
  const uint64_t bit_us = static_cast<uint64_t>(n) * 10u * 1000000u * 33u;
  return static_cast<uint32_t>(bit_us / (32ull * baud) + 1u);
}

int32_t quantise_torque(double nm) {
  if (!is_finite(nm)) return 0;
  const double scaled = nm * 1e4;
  if (scaled >= 1e8) return 100000000;
  if (scaled <= -1e8) return -100000000;
  return static_cast<int32_t>(scaled >= 0.0 ? scaled + 0.5 : scaled - 0.5);
}

uint8_t format_torque_command(char* buf, uint8_t cap, uint8_t axis, int32_t q, bool checksum) {
  uint8_t n = 0;
  n = put_str(buf, cap, n, "c ");
  n = put_uint(buf, cap, n, axis, 1);
  n = put_char(buf, cap, n, ' ');
  uint32_t mag = q < 0 ? static_cast<uint32_t>(-static_cast<int64_t>(q)) : static_cast<uint32_t>(q);
  if (q < 0) n = put_char(buf, cap, n, '-');
  n = put_uint(buf, cap, n, mag / 10000, 1);
  n = put_char(buf, cap, n, '.');
  n = put_uint(buf, cap, n, mag % 10000, 4);
  // A lost '*' then leaves "<torque> NN": the ODrive's "%f" stops at the space.
  if (checksum) n = put_char(buf, cap, n, ' ');
  return finish_line(buf, cap, n, checksum);
}

bool parse_reply_number(const char* s, uint8_t n, double* out) {
  const bool suffix = n > 0 && s[n - 1] == 'd';  // 0.5.1-0.5.3 enums
  if (suffix) --n;
  uint8_t i = 0;
  const bool negative = i < n && s[i] == '-';
  if (negative) ++i;
  uint64_t mant = 0;
  int digits = 0;
  int decimals = 0;
  bool point = false;
  for (; i < n; ++i) {
    if (s[i] == '.' && !point) {
      point = true;
      continue;
    }
    if (s[i] < '0' || s[i] > '9' || digits == 18) return false;
    mant = mant * 10 + static_cast<uint64_t>(s[i] - '0');
    ++digits;
    if (point) ++decimals;
  }
  if (digits == 0 || (suffix && point)) return false;
  double scale = 1.0;
  for (int k = 0; k < decimals; ++k) scale *= 10.0;  // exact up to 1e22
  const double v = static_cast<double>(mant) / scale;
  *out = negative ? -v : v;
  return true;
}

OdriveAscii::OdriveAscii(Link& uart, const OdriveConfig& config)
    : uart_(uart),
      cfg_(config),
      sent_any_(false),
      last_q_(0),
      last_sent_us_(0),
      sent_count_(0),
      zero_again_(false),
      waiting_(false),
      stale_(false),
      pending_query_(0),
      next_status_(kQueryError),
      query_us_(0),
      polled_any_(false),
      last_poll_us_(0),
      missed_(0),
      missed_total_(0),
      have_error_(false),
      axis_error_(0),
      have_state_(false),
      axis_state_(0),
      line_{},
      line_len_(0),
      line_overflow_(false),
      values_{},
      read_(0),
      verdict_(kReasonReading),
      cap_q_(0),
      settings_gen_(0),
      want_closed_(false),
      confirmed_(false),
      clears_(0),
      clear_asked_(false),
      requested_(false),
      request_us_(0),
      arm_us_(0),
      now_us_(0),
      idle_clear_us_(0),
      idle_cleared_(false),
      ours_(false),
      idle_sent_(false),
      wire_sent_us_(0),
      wire_line_us_(0) {}

// The settings' verdict, the first failing check (proto::OdriveReason codes).
uint8_t OdriveAscii::judge() const {
  const double* v = values_;
  if (v[kFwMajor] != 0.0 || v[kFwMinor] != 5.0 || v[kFwRevision] < 4.0 || v[kFwRevision] > 6.0) {
    return kReasonFirmwareVersion;
  }
  if (v[kControlMode] != 1.0) return kReasonControlMode;  // CONTROL_MODE_TORQUE_CONTROL
  if (v[kInputMode] != 1.0) return kReasonInputMode;      // INPUT_MODE_PASSTHROUGH
  if (v[kEnableWatchdog] != 1.0) return kReasonWatchdogOff;
  if (!(v[kWatchdogTimeout] >= cfg_.min_watchdog_s && v[kWatchdogTimeout] <= cfg_.max_watchdog_s)) {
    return kReasonWatchdogTimeout;
  }
  if (!(v[kTorqueConstant] > kReplyRounding)) return kReasonTorqueConstant;
  if (!(static_cast<double>(cap_q_) * 1e-4 >= cfg_.need_nm)) return kReasonCurrentLim;
  if (v[kTorqueVelLimit] != 1.0 || !(v[kVelLimit] >= cfg_.min_vel_limit)) return kReasonVelLimit;
  return kReasonOk;
}

void OdriveAscii::take_setting(double v) {
  values_[read_++] = v;
  if (read_ < kSettingCount) return;
  const double lim = values_[kCurrentLim] - kReplyRounding;
  const double kt = values_[kTorqueConstant] - kReplyRounding;
  const double cap = lim > 0.0 && kt > 0.0 ? lim * kt * 1e4 : 0.0;
  cap_q_ = cap >= 1e8 ? 100000000 : static_cast<int32_t>(cap);  // floor: never above upstream's
  verdict_ = judge();
  ++settings_gen_;
}

bool OdriveAscii::fault_error() const {
  if (!have_error_ || axis_error_ == 0) return false;
  if (confirmed_) return true;  // armed: any error
  // Disarmed or arming: only a watchdog-only latch is the driver's to clear.
  return !(axis_error_ == kWatchdogExpired && clears_ < kMaxClears);
}

bool OdriveAscii::faulted() const {
  if (missed_ >= cfg_.max_missed) return true;
  if (read_ < kSettingCount) return false;  // connecting
  if (fault_error()) return true;
  return confirmed_ && have_state_ && axis_state_ != kClosedLoop;  // dropped out of closed loop
}

uint8_t OdriveAscii::reason() const {
  if (missed_ >= cfg_.max_missed) return kReasonSilent;
  if (read_ < kSettingCount) return kReasonReading;
  if (verdict_ != kReasonOk) return verdict_;
  if (fault_error()) return kReasonAxisError;
  if (confirmed_ && have_state_ && axis_state_ != kClosedLoop) return kReasonNotClosedLoop;
  if (want_closed_ && !confirmed_ &&
      static_cast<uint32_t>(now_us_ - arm_us_) > cfg_.arm_timeout_us) {
    return kReasonNotClosedLoop;
  }
  return kReasonOk;
}

// proto::MotorState codes (hal.hpp); the app does not include the protocol.
uint8_t OdriveAscii::state() const {
  if (!have_state_ || missed_ >= cfg_.max_missed) return 0;  // silent
  if (have_error_ && axis_error_ != 0) return 3;               // axis error
  if (axis_state_ == kClosedLoop) return 2;
  if (axis_state_ == kIdle) return 1;
  return 4;  // calibrating, startup, ...
}

// A status not read again yet (after a clear) is for the arming to wait for.
bool OdriveAscii::can_arm() const {
  return read_ == kSettingCount && verdict_ == kReasonOk && !faulted();
}

bool OdriveAscii::ready() const { return want_closed_ && confirmed_ && can_arm(); }

void OdriveAscii::set_closed_loop(bool on) {
  if (on == want_closed_) return;
  const bool idle_out = !want_closed_ && requested_;
  want_closed_ = on;
  confirmed_ = false;
  requested_ = false;
  idle_sent_ = false;
  clears_ = 0;
  arm_us_ = now_us_;
  // Already in closed loop with no error, and no idle request out: armed.
  if (on && !idle_out && have_state_ && have_error_ && axis_state_ == kClosedLoop &&
      axis_error_ == 0) {
    confirmed_ = true;
    return;
  }
  // What the drive said before this moment says nothing about the request.
  have_state_ = false;
  stale_ = waiting_;
}

void OdriveAscii::clear_faults() {
  // A drive that answers with no error has nothing to clear (an e-stop is the core's).
  if (missed_ < cfg_.max_missed && have_error_ && axis_error_ == 0) return;
  clear_asked_ = true;
  missed_ = 0;
  clears_ = 0;
  have_error_ = false;  // read again after the clear
  stale_ = waiting_;
}

uint32_t OdriveAscii::settings(DriveSettings* out) const {
  DriveSettings& d = *out;
  const double* v = values_;
  d.complete = read_ == kSettingCount;
  d.fw_major = u8_of(v[kFwMajor]);
  d.fw_minor = u8_of(v[kFwMinor]);
  d.fw_revision = u8_of(v[kFwRevision]);
  d.torque_constant = v[kTorqueConstant];
  d.current_lim = v[kCurrentLim];
  d.control_mode = u8_of(v[kControlMode]);
  d.input_mode = u8_of(v[kInputMode]);
  d.enable_watchdog = u8_of(v[kEnableWatchdog]);
  d.watchdog_timeout = v[kWatchdogTimeout];
  d.enable_torque_mode_vel_limit = u8_of(v[kTorqueVelLimit]);
  d.vel_limit = v[kVelLimit];
  d.min_vel_limit = cfg_.min_vel_limit;
  d.min_watchdog_timeout = cfg_.min_watchdog_s;
  d.max_watchdog_timeout = cfg_.max_watchdog_s;
  d.cap_nm = cap_nm();
  d.reason = reason();
  return settings_gen_ + 1;  // 1: not read yet
}

void OdriveAscii::handle_line() {
  uint8_t n = line_len_;
  if (n > 0 && line_[n - 1] == '\r') --n;
  if (cfg_.checksum) {
    // "<value>*<checksum>": verify, then keep only the value.
    uint8_t star = 0;
    while (star < n && line_[star] != '*') ++star;
    uint32_t want = 0;
    if (star == n || !parse_uint(line_ + star + 1, static_cast<uint8_t>(n - star - 1), &want) ||
        want != xor_sum(line_, star)) {
      return;  // corrupted or not a checksummed reply: the timeout counts it
    }
    n = star;
  }
  if (!waiting_) return;
  double value = 0.0;
  if (!parse_reply_number(line_, n, &value)) return;  // e.g. "invalid property"
  waiting_ = false;
  missed_ = 0;
  if (stale_) {
    stale_ = false;
    return;
  }
  if (pending_query_ < kSettingCount) {
    // A whole-number setting with a fraction is not taken: asked again.
    const bool whole = value == static_cast<double>(static_cast<int64_t>(value));
    if (pending_query_ == read_ && (whole || !kSettingQueries[read_].whole)) take_setting(value);
    return;
  }
  if (!(value >= 0.0 && value <= 4294967295.0) || value != static_cast<double>(static_cast<uint32_t>(value))) {
    return;
  }
  if (pending_query_ == kQueryError) {
    have_error_ = true;
    axis_error_ = static_cast<uint32_t>(value);
  } else {
    have_state_ = true;
    axis_state_ = static_cast<uint32_t>(value);
  }
  if (want_closed_ && have_error_ && have_state_ && axis_error_ == 0 && axis_state_ == kClosedLoop) {
    confirmed_ = true;
    ours_ = true;
  }
  if (!want_closed_ && pending_query_ == kQueryState) {
    if (axis_state_ == kIdle) ours_ = false;
    // Still in closed loop when asked well after the idle request: it was
    // not taken (it is sent again later), so an arming need not wait for it.
    if (requested_ && axis_state_ == kClosedLoop &&
        static_cast<uint32_t>(query_us_ - request_us_) >= kRequestTakesUs) {
      requested_ = false;
    }
  }
}

void OdriveAscii::receive(uint32_t now_us) {
  for (int i = 0; i < kRxBytesPerTick; ++i) {
    const int b = uart_.read();
    if (b < 0) break;
    if (b == '\n') {
      if (!line_overflow_) handle_line();
      line_len_ = 0;
      line_overflow_ = false;
    } else if (line_len_ < kLineCap) {
      line_[line_len_++] = static_cast<char>(b);
    } else {
      line_overflow_ = true;
    }
  }
  if (waiting_ && static_cast<uint32_t>(now_us - query_us_) > cfg_.reply_timeout_us) {
    // 0.5.2 ends a reply with no line end: what arrived is taken as a line.
    if (line_len_ > 0 && !line_overflow_) handle_line();
    line_len_ = 0;
    line_overflow_ = false;
  }
  if (waiting_ && static_cast<uint32_t>(now_us - query_us_) > cfg_.reply_timeout_us) {
    waiting_ = false;
    stale_ = false;
    if (missed_ < 255) ++missed_;
    ++missed_total_;
  }
}

bool OdriveAscii::send_query(uint32_t now_us) {
  char buf[64];
  uint8_t n = 0;
  uint8_t query = next_status_;
  n = put_str(buf, sizeof buf, n, "r ");
  if (read_ < kSettingCount) {
    query = read_;
    const SettingQuery& q = kSettingQueries[read_];
    if (q.per_axis) {
      n = put_str(buf, sizeof buf, n, "axis");
      n = put_uint(buf, sizeof buf, n, cfg_.axis, 1);
    }
    n = put_str(buf, sizeof buf, n, q.name);
  } else {
    n = put_str(buf, sizeof buf, n, "axis");
    n = put_uint(buf, sizeof buf, n, cfg_.axis, 1);
    n = put_str(buf, sizeof buf, n, query == kQueryError ? ".error" : ".current_state");
  }
  n = finish_line(buf, sizeof buf, n, cfg_.checksum);
  if (!send_line(buf, n)) return false;
  waiting_ = true;
  pending_query_ = query;
  if (query >= kSettingCount) next_status_ = query == kQueryError ? kQueryState : kQueryError;
  query_us_ = now_us;
  last_poll_us_ = now_us;
  polled_any_ = true;
  return true;
}

bool OdriveAscii::send_text(const char* text, const char* suffix) {
  char buf[40];
  uint8_t n = 0;
  n = put_str(buf, sizeof buf, n, text);
  n = put_str(buf, sizeof buf, n, suffix);
  n = finish_line(buf, sizeof buf, n, cfg_.checksum);
  return send_line(buf, n);
}

// Every line goes through here: it is in flight for its time on the wire.
bool OdriveAscii::send_line(const char* buf, uint8_t n) {
  if (n == 0 || !uart_.write(reinterpret_cast<const uint8_t*>(buf), n)) return false;
  const uint32_t elapsed = static_cast<uint32_t>(now_us_ - wire_sent_us_);
  const uint32_t left = elapsed < wire_line_us_ ? wire_line_us_ - elapsed : 0;  // a zero's queue
  const uint32_t own = wire_time_us(n, cfg_.baud);
  wire_line_us_ = left > 0xFFFFFFFFu - own ? 0xFFFFFFFFu : left + own;
  wire_sent_us_ = now_us_;
  return true;
}

// Elapsed time, unsigned: safe across the 71-minute wrap of micros().
bool OdriveAscii::wire_free(uint32_t now_us) const {
  return static_cast<uint32_t>(now_us - wire_sent_us_) >= wire_line_us_;
}

bool OdriveAscii::send_request(uint32_t state) {
  char prop[32];
  uint8_t n = 0;
  n = put_str(prop, sizeof prop, n, "w axis");
  n = put_uint(prop, sizeof prop, n, cfg_.axis, 1);
  n = put_str(prop, sizeof prop, n, ".requested_state ");
  n = put_uint(prop, sizeof prop, n, state, 1);
  prop[n < sizeof prop ? n : sizeof prop - 1] = 0;
  return send_text(prop, "");
}

// One line that moves the drive towards what the App wants, when one is
// due (see the header); true if sent.
bool OdriveAscii::send_state_step(uint32_t now_us) {
  if (read_ < kSettingCount || !sent_any_) return false;
  if (clear_asked_) {
    if (!send_text("sc", "")) return false;
    clear_asked_ = false;
    return true;
  }
  if (!have_error_) return false;
  const bool retry = requested_ && static_cast<uint32_t>(now_us - request_us_) >= kRequestRetryUs;
  if (want_closed_) {
    if (verdict_ != kReasonOk || confirmed_) return false;
    if (axis_error_ == kWatchdogExpired && clears_ < kMaxClears) {
      if (!send_text("sc", "")) return false;
      ++clears_;
      have_error_ = false;  // read both again after the clear
      have_state_ = false;
      requested_ = false;
      stale_ = waiting_;
      return true;
    }
    if (!have_state_ || axis_error_ != 0 || axis_state_ != kIdle || (requested_ && !retry)) {
      return false;
    }
    if (!send_request(kClosedLoop)) return false;
  } else {
    // The power-up latch, cleared while disarmed (at most every retry period).
    if (axis_error_ == kWatchdogExpired &&
        (!idle_cleared_ || static_cast<uint32_t>(now_us - idle_clear_us_) >= kRequestRetryUs)) {
      if (!send_text("sc", "")) return false;
      idle_cleared_ = true;
      idle_clear_us_ = now_us;
      have_error_ = false;
      stale_ = waiting_;
      return true;
    }
    // Idle, once the zero torque went out, for a drive this driver armed
    // (one found in closed loop at power-up is not ours to change).
    if (!ours_ || !have_state_ || axis_state_ != kClosedLoop || last_q_ != 0 || zero_again_ ||
        (idle_sent_ && static_cast<uint32_t>(now_us - request_us_) < kRequestRetryUs)) {
      return false;
    }
    if (!send_request(kIdle)) return false;
    idle_sent_ = true;
  }
  requested_ = true;
  request_us_ = now_us;
  return true;
}

bool OdriveAscii::update(uint32_t now_us, double motor_nm) {
  now_us_ = now_us;
  receive(now_us);
  // Nothing but zero unless armed, or arming, with settings judged good;
  // never more than the drive's own cap.
  const bool may = want_closed_ && read_ == kSettingCount && verdict_ == kReasonOk;
  int32_t q = may ? quantise_torque(motor_nm) : 0;
  if (q > cap_q_) q = cap_q_;
  if (q < -cap_q_) q = -cap_q_;
  // One line per tick at most, and one line in flight (the header): a line
  // is written once the one before has left the wire, except a change to
  // zero (Stop, e-stop, fault), which goes at once, behind only the rest of
  // the line on the wire. Then a status query two poll periods late (a
  // torque that changes every tick would otherwise starve the polls,
  // issue 22), then the torque, then a state step or the regular query.
  const bool to_zero = sent_any_ && q == 0 && last_q_ != 0;
  if (!to_zero && !wire_free(now_us)) return false;
  const bool poll_late =
      !waiting_ && sent_any_ &&
      (!polled_any_ || static_cast<uint32_t>(now_us - last_poll_us_) >= 2 * cfg_.poll_us);
  if (!to_zero && !zero_again_ && poll_late && send_query(now_us)) return false;
  const bool due = !sent_any_ || q != last_q_ || zero_again_ ||
                   static_cast<uint32_t>(now_us - last_sent_us_) >= cfg_.refresh_us;
  if (due) {
    char buf[32];
    const uint8_t n = format_torque_command(buf, sizeof buf, cfg_.axis, q, cfg_.checksum);
    if (send_line(buf, n)) {
      zero_again_ = q == 0 && sent_any_ && last_q_ != 0;
      sent_any_ = true;
      last_q_ = q;
      last_sent_us_ = now_us;
      ++sent_count_;
      return true;
    }
    return false;  // UART busy: retried next tick
  }
  if (send_state_step(now_us)) return false;
  // Settings one after the other, an unknown status at once, else one
  // query per poll period.
  if (!waiting_ && (!polled_any_ || static_cast<uint32_t>(now_us - last_poll_us_) >= cfg_.poll_us ||
                    read_ < kSettingCount || !have_error_ || !have_state_)) {
    send_query(now_us);
  }
  return false;
}

}  // namespace app
}  // namespace legswing

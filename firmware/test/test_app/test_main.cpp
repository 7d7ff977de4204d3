// Native tests of the portable firmware: IMU mapping, torque path, ODrive
// ASCII driver, and the App loop on scripted hardware.
#include <string.h>

#include "../fakes.hpp"
#include "../harness.hpp"
#include "legswing/app/firmware.hpp"
#include "legswing/app/imu_map.hpp"
#include "legswing/app/odrive_ascii.hpp"

using namespace legswing;
using namespace legswing::app;

namespace {

bool str_eq(const char* a, uint8_t n, const char* b) {
  return n == strlen(b) && memcmp(a, b, n) == 0;
}

void test_torque_format_and_quantisation() {
  char buf[32];
  // "c 0 0.0000 ": XOR of its bytes is 109 (77 for the digits, then the space;
  // computed by hand: the ODrive's rule)
  CHECK(str_eq(buf, format_torque_command(buf, sizeof buf, 0, 0, true), "c 0 0.0000 *109\n"));
  CHECK(str_eq(buf, format_torque_command(buf, sizeof buf, 1, -12345, false), "c 1 -1.2345\n"));
  CHECK(str_eq(buf, format_torque_command(buf, sizeof buf, 0, 7, false), "c 0 0.0007\n"));
  CHECK(quantise_torque(4.55542) == 45554 && quantise_torque(-0.00005) == -1);
  CHECK(quantise_torque(0.0 / 0.0) == 0 && quantise_torque(1e300) == 100000000);
  CHECK(format_torque_command(buf, 8, 0, 12345, true) == 0);  // too small: refused
  // n x 10 bits / 115200 baud, + 1/32, rounded up (docs/rig.md's table)
  CHECK(wire_time_us(16, 115200) == 1433 && wire_time_us(30, 115200) == 2686);
}

void test_imu_map_axes_sign_offset_wrap() {
  AppConfig c = rig_config();
  c.theta_axis = 0;
  c.theta_sign = -1;
  c.theta_offset = 6.0;  // a heading axis near 2 pi at rest
  c.omega_axis = 1;
  c.omega_sign = -1;
  ImuReading r = {{0.1, 0.0, 0.0}, {0.0, 2.0, 0.0}};
  double th = 0, om = 0;
  map_imu(c, r, &th, &om);
  // -(0.1 - 6.0) = 5.9 > pi: wrapped by -2 pi, same operations as map_imu
  CHECK(th == -1.0 * (0.1 - 6.0) - 2.0 * kPi);
  CHECK(th < kPi && th >= -kPi);
  CHECK(om == -2.0);
}

void test_joint_to_motor() {
  AppConfig c = rig_config();  // 7:1, sign +1, [0, 1] N*m
  CHECK(joint_to_motor(c, 3.5) == 0.5);
  CHECK(joint_to_motor(c, -3.5) == 0.0);  // the cable cannot push
  CHECK(joint_to_motor(c, 70.0) == 1.0);
  CHECK(joint_to_motor(c, 1.0 / 0.0) == 0.0);
  c.motor_sign = -1;
  CHECK(joint_to_motor(c, -3.5) == 0.5);
  CHECK(config_valid(rig_config()));
  c = rig_config();
  c.motor_min = 0.1;  // zero torque unreachable
  CHECK(!config_valid(c));
  c = rig_config();
  c.theta_axis = 3;
  CHECK(!config_valid(c));
}

using Uart = fakes::Link<256, 4096>;

// The ODrive end of the UART, as upstream 0.5.6 answers the driver's lines
// ("<value>*<xor>\r\n"; `older` adds 0.5.3's 'd' to whole numbers, and
// `no_line_end` drops the line end as 0.5.2 does). `sc` clears the error,
// a closed-loop request with no error enters it, an idle request leaves it.
struct FakeOdrive {
  const char* names[OdriveAscii::kSettingCount] = {
      "fw_version_major", "fw_version_minor", "fw_version_revision",
      "axis0.motor.config.torque_constant", "axis0.motor.config.current_lim",
      "axis0.controller.config.control_mode", "axis0.controller.config.input_mode",
      "axis0.config.enable_watchdog", "axis0.config.watchdog_timeout",
      "axis0.controller.config.enable_torque_mode_vel_limit", "axis0.controller.config.vel_limit"};
  const char* values[OdriveAscii::kSettingCount] = {
      "0", "5", "6", "0.030630", "35.000000", "1", "1", "1", "0.100000", "1", "10.000000"};
  uint32_t error = 0;
  uint32_t state = 1;
  bool older = false;
  bool no_line_end = false;
  int clears = 0;
  int closed_requests = 0;
  int idle_requests = 0;
  int torque_lines = 0;

  void reply(Uart& u, const char* value) {
    char v[48];
    int n = 0;
    bool whole = true;
    for (const char* c = value; *c != 0 && n < 30; ++c) {
      if (*c < '0' || *c > '9') whole = false;
      v[n++] = *c;
    }
    if (older && whole) v[n++] = 'd';
    uint8_t cs = 0;
    for (int q = 0; q < n; ++q) cs = static_cast<uint8_t>(cs ^ static_cast<uint8_t>(v[q]));
    v[n++] = '*';
    if (cs >= 100) v[n++] = static_cast<char>('0' + cs / 100);
    if (cs >= 10) v[n++] = static_cast<char>('0' + cs / 10 % 10);
    v[n++] = static_cast<char>('0' + cs % 10);
    if (!no_line_end) {
      v[n++] = '\r';
      v[n++] = '\n';
    }
    u.give(reinterpret_cast<const uint8_t*>(v), static_cast<size_t>(n));
  }

  void answer(Uart& u) {
    for (size_t i = 0; i < u.tx_len;) {
      size_t j = i;
      while (j < u.tx_len && u.tx[j] != '\n') ++j;
      char line[80] = {};
      size_t n = 0;
      while (i + n < j && u.tx[i + n] != '*' && n < sizeof line - 1) {
        line[n] = static_cast<char>(u.tx[i + n]);
        ++n;
      }
      while (n > 0 && line[n - 1] == ' ') line[--n] = 0;
      char num[16];
      if (strcmp(line, "sc") == 0) {
        ++clears;
        error = 0;
      } else if (strcmp(line, "w axis0.requested_state 8") == 0) {
        ++closed_requests;
        if (error == 0) state = 8;
      } else if (strcmp(line, "w axis0.requested_state 1") == 0) {
        ++idle_requests;
        state = 1;
      } else if (strncmp(line, "c 0 ", 4) == 0) {
        ++torque_lines;
      } else if (strcmp(line, "r axis0.error") == 0 || strcmp(line, "r axis0.current_state") == 0) {
        uint32_t x = line[8] == 'e' ? error : state;
        int k = 0;
        char d[10];
        do {
          d[k++] = static_cast<char>('0' + x % 10);
          x /= 10;
        } while (x);
        int m = 0;
        while (k) num[m++] = d[--k];
        num[m] = 0;
        reply(u, num);
      } else if (strncmp(line, "r ", 2) == 0) {
        for (int s = 0; s < OdriveAscii::kSettingCount; ++s) {
          if (strcmp(line + 2, names[s]) == 0) reply(u, values[s]);
        }
      }
      i = j + 1;
    }
    u.tx_len = 0;
  }
};

// Lines the driver sent (still in u.tx) that start with `prefix`.
int count_lines(Uart& u, const char* prefix) {
  int n = 0;
  const size_t len = strlen(prefix);
  for (size_t i = 0; i < u.tx_len;) {
    size_t j = i;
    while (j < u.tx_len && u.tx[j] != '\n') ++j;
    if (j - i >= len && memcmp(u.tx + i, prefix, len) == 0) ++n;
    i = j + 1;
  }
  return n;
}

void run(OdriveAscii& od, Uart& u, FakeOdrive& f, uint32_t* t, int ticks, double nm) {
  for (int i = 0; i < ticks; ++i, *t += 1000) {
    od.update(*t, nm);
    f.answer(u);
  }
}

void test_reply_numbers() {
  double v = 0;
  CHECK(parse_reply_number("0.030630", 8, &v) && v == 30630.0 / 1e6);
  CHECK(parse_reply_number("2048d", 5, &v) && v == 2048.0);  // 0.5.3's enums
  CHECK(parse_reply_number("-1.25", 5, &v) && v == -1.25);
  CHECK(!parse_reply_number("1.5d", 4, &v) && !parse_reply_number("", 0, &v));
  CHECK(!parse_reply_number("nan", 3, &v) && !parse_reply_number("1e5", 3, &v));
  CHECK(!parse_reply_number("invalid property", 16, &v));
}

void test_odrive_reads_its_settings_then_arms() {
  Uart u;
  FakeOdrive f;
  OdriveAscii od(u, odrive_default_config(20000, 1.0));
  uint32_t t = 0;
  run(od, u, f, &t, 100, 0.5);  // disarmed: connects, stays idle, zero torque
  CHECK(od.connected() && od.can_arm() && !od.ready() && !od.faulted());
  CHECK(od.reason() == kReasonOk && od.last_sent_nm() == 0.0);
  CHECK(od.cap_nm() == 1.072);  // floor of (35 - 5e-7) x (0.030630 - 5e-7), 1e-4 steps
  DriveSettings d = {};
  CHECK(od.settings(&d) > 1 && d.complete && d.fw_revision == 6 && d.current_lim == 35.0);
  CHECK(f.closed_requests == 0 && f.state == 1);
  od.set_closed_loop(true);
  run(od, u, f, &t, 100, 0.5);
  CHECK(f.closed_requests == 1 && od.ready() && od.last_sent_nm() == 0.5);
  run(od, u, f, &t, 100, 2.0);  // above the cap: the cap
  CHECK(od.last_sent_nm() == 1.072);
  // disarmed: zero twice, then idle
  od.set_closed_loop(false);
  const int before = f.torque_lines;
  run(od, u, f, &t, 3, 0.0);
  CHECK(f.torque_lines - before == 2 && f.idle_requests == 0);
  run(od, u, f, &t, 50, 0.0);
  CHECK(f.idle_requests == 1 && f.state == 1 && !od.faulted() && od.can_arm());
}

void test_odrive_refuses_a_wrong_setting() {
  struct Case {
    int setting;
    const char* value;
    uint8_t reason;
  } cases[] = {
      {OdriveAscii::kFwRevision, "3", kReasonFirmwareVersion},
      {OdriveAscii::kFwMinor, "6", kReasonFirmwareVersion},
      {OdriveAscii::kControlMode, "2", kReasonControlMode},
      {OdriveAscii::kInputMode, "3", kReasonInputMode},
      {OdriveAscii::kEnableWatchdog, "0", kReasonWatchdogOff},
      {OdriveAscii::kWatchdogTimeout, "0.010000", kReasonWatchdogTimeout},
      {OdriveAscii::kWatchdogTimeout, "2.000000", kReasonWatchdogTimeout},
      {OdriveAscii::kTorqueConstant, "0.000000", kReasonTorqueConstant},
      {OdriveAscii::kCurrentLim, "10.000000", kReasonCurrentLim},  // upstream's default: 0.306 N*m
      {OdriveAscii::kTorqueVelLimit, "0", kReasonVelLimit},
      {OdriveAscii::kVelLimit, "2.000000", kReasonVelLimit},
  };
  for (const Case& c : cases) {
    Uart u;
    FakeOdrive f;
    f.values[c.setting] = c.value;
    OdriveAscii od(u, odrive_default_config(20000, 1.0));
    uint32_t t = 0;
    od.set_closed_loop(true);
    run(od, u, f, &t, 200, 0.5);
    CHECK(od.connected() && !od.can_arm() && !od.ready() && od.reason() == c.reason);
    CHECK(od.last_sent_nm() == 0.0 && f.closed_requests == 0);
  }
}

void test_odrive_reads_older_replies_to_refuse_them_by_version() {
  for (int no_line_end = 0; no_line_end < 2; ++no_line_end) {
    Uart u;
    FakeOdrive f;
    f.older = true;
    f.no_line_end = no_line_end != 0;
    f.values[OdriveAscii::kFwRevision] = no_line_end ? "2" : "3";
    OdriveAscii od(u, odrive_default_config(20000, 1.0));
    uint32_t t = 0;
    run(od, u, f, &t, 400, 0.0);
    DriveSettings d = {};
    od.settings(&d);
    CHECK(od.connected() && od.reason() == kReasonFirmwareVersion);
    CHECK(d.fw_revision == (no_line_end ? 2 : 3) && d.control_mode == 1);
  }
}

void test_odrive_bad_checksum_reply_is_not_taken() {
  Uart u;
  OdriveAscii od(u, odrive_default_config(20000, 1.0));
  od.update(0, 0.0);  // first call sends the torque
  u.tx_len = 0;
  od.update(1000, 0.0);  // its 16 bytes still on the wire (1.43 ms): nothing
  od.update(2000, 0.0);  // then the first setting query
  CHECK(count_lines(u, "r fw_version_major") == 1);
  const char reply[] = "0*99\r\n";  // wrong checksum for "0"
  u.give(reinterpret_cast<const uint8_t*>(reply), sizeof reply - 1);
  od.update(3000, 0.0);
  DriveSettings d = {};
  od.settings(&d);
  CHECK(!d.complete && od.reason() == kReasonReading && !od.faulted());
}

void test_odrive_power_up_latch_and_faults() {
  Uart u;
  FakeOdrive f;
  f.error = 0x800;  // upstream's power-up watchdog latch, axis idle
  OdriveAscii od(u, odrive_default_config(20000, 1.0));
  uint32_t t = 0;
  for (int i = 0; i < 100; ++i, t += 1000) {
    od.update(t, 0.0);
    CHECK(!od.faulted());  // the latch is the driver's to clear
    f.answer(u);
  }
  CHECK(f.clears == 1 && f.error == 0 && od.can_arm() && od.state() == 1);
  od.set_closed_loop(true);
  run(od, u, f, &t, 100, 0.2);
  CHECK(od.ready());
  od.clear_faults();  // nothing to clear: no `sc`, still armed
  run(od, u, f, &t, 30, 0.2);
  CHECK(od.ready() && f.clears == 1);
  // armed: a motor failure is a fault, at the next error poll
  f.error = 0x40;
  f.state = 1;
  run(od, u, f, &t, 60, 0.2);
  CHECK(od.faulted() && !od.ready() && od.reason() == kReasonAxisError);
  od.set_closed_loop(false);
  run(od, u, f, &t, 60, 0.0);
  CHECK(od.faulted() && f.clears == 1);  // not the driver's to clear by itself
  od.clear_faults();  // ClearFaults
  CHECK(!od.faulted());
  run(od, u, f, &t, 60, 0.0);
  CHECK(f.clears == 2 && !od.faulted() && od.can_arm());
  od.set_closed_loop(true);
  run(od, u, f, &t, 100, 0.2);
  CHECK(od.ready() && od.last_sent_nm() == 0.2);
  // silence: three missed replies are a fault even with good old values
  for (int i = 0; i < 200; ++i, t += 1000) {
    od.update(t, 0.2);
    u.tx_len = 0;  // nothing answers
  }
  CHECK(od.faulted() && od.missed_replies() >= 3 && od.reason() == kReasonSilent);
}

void test_odrive_polls_are_not_starved_by_a_torque_changing_every_tick() {
  Uart u;
  FakeOdrive f;
  OdriveAscii od(u, odrive_default_config(20000, 1.0));
  uint32_t t = 0;
  od.set_closed_loop(true);
  run(od, u, f, &t, 200, 0.0);
  CHECK(od.ready());
  int polls = 0;
  int torque_lines = 0;
  for (int i = 0; i < 2000; ++i, t += 1000) {
    if (od.update(t, 0.1 + 1e-3 * (i % 100))) ++torque_lines;
    polls += count_lines(u, "r axis0.");
    f.answer(u);
  }
  // a query at least every 2 x 25 ms: 40 in 2 s; one line in flight: a
  // torque line (16 bytes, 1.43 ms) every other tick, less the polls'
  CHECK(polls >= 39);
  CHECK(torque_lines >= 900);
}

bool arrived(const Uart& u, const char* line) {
  const size_t n = strlen(line);
  for (size_t i = 0; i + n <= u.tx_len; ++i) {
    if (memcmp(u.tx + i, line, n) == 0) return true;
  }
  return false;
}

// The rig's Serial1 to the ODrive: the driver's lines wait in a 191-byte
// transmit buffer (Serial1's 64 + the 128 of addMemoryForWrite, a ring of
// 192) that drains at 115200 baud, 10 bits a byte, into `far`, which the
// FakeOdrive answers once a whole line has arrived.
struct WireUart : public legswing::app::Link {
  static constexpr size_t kCap = 191;
  Uart far;
  uint8_t q[kCap];
  size_t len = 0;
  uint64_t wire = 0;     // the wire's clock, in byte times since t = 0
  uint64_t written = 0;
  const char* watch = nullptr;  // set `seen` once this whole line has arrived
  bool seen = false;
  int read() override { return far.read(); }
  bool write(const uint8_t* d, size_t n) override {
    if (len + n > kCap) return false;
    memcpy(q + len, d, n);
    len += n;
    written += n;
    return true;
  }
  // The wire up to t_us (the transmitter never idles while bytes wait);
  // then the ODrive answers the lines that arrived.
  void advance(uint32_t t_us, FakeOdrive& f) {
    const uint64_t may = static_cast<uint64_t>(t_us) * 115200 / 10 / 1000000;
    while (len > 0 && wire < may) {
      far.tx[far.tx_len++] = q[0];
      memmove(q, q + 1, --len);
      ++wire;
    }
    if (len == 0 && wire < may) wire = may;  // idle: the next line starts when written
    size_t last = far.tx_len;
    while (last > 0 && far.tx[last - 1] != '\n') --last;
    const size_t rest = far.tx_len - last;
    uint8_t tail[64];
    memcpy(tail, far.tx + last, rest);
    far.tx_len = last;
    if (watch != nullptr && arrived(far, watch)) seen = true;
    f.answer(far);
    memcpy(far.tx, tail, rest);
    far.tx_len = rest;
  }
};

// The longest line the driver sends armed: "w axis0.requested_state 8*NN\n".
constexpr size_t kLongestLine = 30;

void test_odrive_keeps_one_line_in_flight_with_a_torque_changing_every_tick() {
  WireUart w;
  FakeOdrive f;
  OdriveAscii od(w, odrive_default_config(20000, 1.0));
  uint32_t t = 0;
  od.set_closed_loop(true);
  for (int i = 0; i < 300; ++i, t += 1000) {
    w.advance(t, f);
    od.update(t, 0.0);
  }
  CHECK(od.ready());
  size_t most_queued = 0;
  int polls = 0;
  int torque_lines = 0;
  uint32_t last_poll = t;
  uint32_t widest_gap = 0;
  for (int i = 0; i < 2000; ++i, t += 1000) {
    w.advance(t, f);
    const size_t before = w.written;
    if (od.update(t, 0.1 + 1e-4 * (i % 100))) ++torque_lines;
    if (w.len > most_queued) most_queued = w.len;
    if (w.written != before && memcmp(w.q + w.len - (w.written - before), "r axis0.", 8) == 0) {
      ++polls;
      if (t - last_poll > widest_gap) widest_gap = t - last_poll;
      last_poll = t;
    }
  }
  // One line in flight, never a queue of stale torques behind it (before:
  // the 191 bytes full, each torque 17 ms late).
  CHECK(most_queued <= kLongestLine);
  CHECK(!od.faulted() && od.missed_replies() == 0);
  // Polls at their fixed minimum rate: one at least every 2 x 25 ms plus the
  // line ahead of it; the rest of the wire is the torque's (16 bytes, 1.43 ms:
  // a line every other tick).
  CHECK(polls >= 39 && widest_gap <= 53000);
  CHECK(torque_lines >= 900);
}

void test_odrive_estop_zero_goes_behind_at_most_the_line_on_the_wire() {
  // The e-stop at each phase of the line pattern: torque lines and polls.
  for (int phase = 0; phase < 60; ++phase) {
    WireUart w;
    FakeOdrive f;
    OdriveAscii od(w, odrive_default_config(20000, 1.0));
    uint32_t t = 0;
    od.set_closed_loop(true);
    for (int i = 0; i < 305 + phase; ++i, t += 1000) {
      w.advance(t, f);
      od.update(t, i < 300 ? 0.0 : 0.1 + 1e-4 * i);
    }
    CHECK(od.ready() && od.last_sent_nm() > 0.0);
    const uint32_t stop = t;
    w.watch = "c 0 0.0000 *109\n";
    uint32_t zero_at = 0;
    for (int i = 0; i < 40 && zero_at == 0; ++i, t += 1000) {
      w.advance(t, f);
      if (w.seen) zero_at = t;
      od.set_closed_loop(false);  // Stop, e-stop, fault: App::tick's zero and disarm
      od.update(t, 0.0);
    }
    // Bound: the zero is written at once, behind the rest of the line on
    // the wire (the longest, 30 bytes, 2.69 ms, written a tick before: 1.69
    // ms left), then its own 16 bytes (1.43 ms): 3.1 ms, seen at the 4 ms
    // tick (before: up to ~20 ms behind the queued torques).
    CHECK(zero_at != 0 && zero_at - stop <= 4000);
  }
}

struct Bench {
  fakes::Imu imu;
  fakes::Motor motor;
  fakes::Link<512, 65536> host;
  fakes::Clock clock;
  App app;
  uint32_t t = 1000;
  Bench() : app(imu, motor, host, clock, rig_config(), BuildInfo{"test", "-O2"}) { app.begin(); }
  void tick(bool fresh) {
    if (fresh) {
      imu.status = kImuFresh;
      imu.r.euler[2] = 0.0;
    }
    clock.set(t);
    app.tick(0);
    t += 1000;
  }
};

void test_app_telemetry_every_fifth_tick() {
  static Bench b;
  for (int i = 0; i < 100; ++i) b.tick(i % 10 == 0);
  CHECK(b.app.counters().telemetry_sent == 20);
  // every frame on the wire decodes with a good CRC
  proto::FrameReader r;
  int ok = 0;
  uint8_t raw[proto::kMaxFrame];
  size_t start = 0;
  for (size_t i = 0; i < b.host.tx_len; ++i) {
    if (b.host.tx[i] != 0) continue;
    proto::FrameHeader h;
    size_t plen = 0;
    if (proto::decode_frame(b.host.tx + start, i - start, raw, sizeof raw, &h, &plen) ==
        proto::kFrameOk) {
      proto::Telemetry t;
      if (h.type == proto::kMsgTelemetry && proto::decode_payload(raw + 10, plen, &t) &&
          h.seq == static_cast<uint32_t>(ok)) {
        ++ok;
      }
    }
    start = i + 1;
  }
  CHECK(ok == 20);
  (void)r;
}

void test_app_link_full_counts_drops() {
  static Bench b;
  b.host.accept = false;
  for (int i = 0; i < 50; ++i) b.tick(i % 10 == 0);
  CHECK(b.app.counters().tx_dropped == 10);
}

template <typename T>
void send_to(Bench& b, const T& msg, uint32_t seq) {
  static uint8_t raw[proto::kMaxFrame];
  static uint8_t enc[proto::kMaxEncodedFrame];
  const size_t n = proto::encode_frame(msg, seq, 0, raw, sizeof raw, enc, sizeof enc);
  b.host.give(enc, n);
}

// The host-link watchdog (firmware.hpp): a trial the Heartbeat armed stops
// with kErrLink at the first tick more than host_timeout_s (1 s) after the
// last host frame; one nobody armed runs on.
void test_app_host_silence_stops_an_armed_trial() {
  static Bench b;
  b.tick(true);
  // The bench's IMU reads a leg at rest: with z0 = 0 (parameter 4, no motion
  // asked for) the frozen-reading check (plausibility.hpp) stays out of it.
  send_to(b, proto::SetParam{4, 0.0}, 1);
  b.tick(true);
  send_to(b, proto::Start{}, 3);
  b.tick(true);
  CHECK(b.app.state().mode == kModeRunning);
  for (int i = 0; i < 1500; ++i) b.tick(i % 10 == 0);  // nobody armed it: runs on
  CHECK(b.app.state().mode == kModeRunning && !b.app.link_watched());
  send_to(b, proto::Heartbeat{}, 4);
  const uint32_t t_last = b.t;
  int k = 0;
  b.tick(++k % 10 == 0);  // a fresh IMU sample every 10 ms, as the BNO055's
  CHECK(b.app.link_watched());
  while (b.t <= t_last + 1000000) b.tick(++k % 10 == 0);
  CHECK(b.app.state().mode == kModeRunning);  // exactly 1 s: not yet
  b.tick(++k % 10 == 0);
  CHECK(b.app.state().mode == kModeFault && (b.app.state().errors & kErrLink) != 0);
  CHECK(b.motor.torque == 0.0);
}

}  // namespace

TEST_MAIN_BEGIN()
RUN(test_torque_format_and_quantisation);
RUN(test_imu_map_axes_sign_offset_wrap);
RUN(test_joint_to_motor);
RUN(test_reply_numbers);
RUN(test_odrive_reads_its_settings_then_arms);
RUN(test_odrive_refuses_a_wrong_setting);
RUN(test_odrive_reads_older_replies_to_refuse_them_by_version);
RUN(test_odrive_bad_checksum_reply_is_not_taken);
RUN(test_odrive_power_up_latch_and_faults);
RUN(test_odrive_polls_are_not_starved_by_a_torque_changing_every_tick);
RUN(test_odrive_keeps_one_line_in_flight_with_a_torque_changing_every_tick);
RUN(test_odrive_estop_zero_goes_behind_at_most_the_line_on_the_wire);
RUN(test_app_telemetry_every_fifth_tick);
RUN(test_app_link_full_counts_drops);
RUN(test_app_host_silence_stops_an_armed_trial);
TEST_MAIN_END()

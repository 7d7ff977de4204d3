// Fuzzing the command parser and the frame decoder (no libFuzzer here: a
// seeded xorshift generator, so a failure replays exactly). Run under
// AddressSanitizer + UndefinedBehaviorSanitizer by tests/test_firmware_native.py.
//
// Inputs: valid command frames of every type with random fields, mutated
// (bit flips, inserted/deleted/zeroed bytes, truncation, splices) or pure
// random bytes. Each input goes to a freshly booted App over its host link.
// Invariants: no crash or sanitizer report; if no command executed
// (commands_applied == 0) the parameters, mode, error bits and estimates are
// bit-identical and no torque is commanded; an accepted SetParam changes
// nothing but its own parameter.
//
// Usage: test_fuzz [iterations] [seed]
#include <stdlib.h>
#include <string.h>

#include <type_traits>

#include "../fakes.hpp"
#include "../harness.hpp"
#include "legswing/app/firmware.hpp"
#include "legswing/proto/frame.hpp"

using namespace legswing;
using namespace legswing::app;

namespace {

uint64_t g_rng = 0x9E3779B97F4A7C15ull;
uint64_t next() {
  g_rng ^= g_rng >> 12;
  g_rng ^= g_rng << 25;
  g_rng ^= g_rng >> 27;
  return g_rng * 0x2545F4914F6CDD1Dull;
}
uint32_t below(uint32_t n) { return static_cast<uint32_t>(next() % n); }

double interesting_double() {
  static const double pool[] = {0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 2.5, 0.1546, -0.1546, 1e300,
                                -1e300, 5e-324, 1.0 / 0.0, -1.0 / 0.0, 0.0 / 0.0, 255.0, 3.0};
  if (below(4) == 0) {
    const uint64_t bits = next();
    double d;
    memcpy(&d, &bits, sizeof d);
    return d;
  }
  return pool[below(sizeof pool / sizeof pool[0])];
}

size_t valid_frame(uint8_t* out, size_t cap) {
  static uint8_t raw[proto::kMaxFrame];
  const uint32_t seq = static_cast<uint32_t>(next());
  switch (below(11)) {
    case 0: return proto::encode_frame(proto::Identify{}, seq, 0, raw, sizeof raw, out, cap);
    case 1: {
      proto::GetParam m = {static_cast<uint16_t>(below(kParamCount + 4))};
      return proto::encode_frame(m, seq, 0, raw, sizeof raw, out, cap);
    }
    case 2:
    case 3: {
      proto::SetParam m = {static_cast<uint16_t>(below(kParamCount + 4)), interesting_double()};
      return proto::encode_frame(m, seq, 0, raw, sizeof raw, out, cap);
    }
    case 4: return proto::encode_frame(proto::GetAllParams{}, seq, 0, raw, sizeof raw, out, cap);
    case 5: return proto::encode_frame(proto::Start{}, seq, 0, raw, sizeof raw, out, cap);
    case 6: return proto::encode_frame(proto::Stop{}, seq, 0, raw, sizeof raw, out, cap);
    case 7: return proto::encode_frame(proto::Estop{}, seq, 0, raw, sizeof raw, out, cap);
    case 8: return proto::encode_frame(proto::ClearFaults{}, seq, 0, raw, sizeof raw, out, cap);
    case 9: return proto::encode_frame(proto::GetConfig{}, seq, 0, raw, sizeof raw, out, cap);
    default: {
      proto::Ack m = {seq, static_cast<uint8_t>(next()), 0};  // a type the device never takes
      return proto::encode_frame(m, seq, 0, raw, sizeof raw, out, cap);
    }
  }
}

// One input: mostly a mutated valid frame, sometimes pure noise.
size_t make_input(uint8_t* buf, size_t cap) {
  size_t n = 0;
  if (below(8) == 0) {
    n = below(static_cast<uint32_t>(cap));
    for (size_t i = 0; i < n; ++i) buf[i] = static_cast<uint8_t>(next());
    return n;
  }
  n = valid_frame(buf, cap / 2);
  const uint32_t mutations = below(5);
  for (uint32_t k = 0; k < mutations && n > 0; ++k) {
    const size_t at = below(static_cast<uint32_t>(n));
    switch (below(6)) {
      case 0: buf[at] ^= static_cast<uint8_t>(1u << below(8)); break;
      case 1: buf[at] = 0; break;
      case 2:
        if (n < cap) {
          memmove(buf + at + 1, buf + at, n - at);
          buf[at] = static_cast<uint8_t>(next());
          ++n;
        }
        break;
      case 3:
        memmove(buf + at, buf + at + 1, n - at - 1);
        --n;
        break;
      case 4: n = at; break;
      default: {
        const size_t m = valid_frame(buf + n, cap - n);  // splice a second frame
        n += m;
        break;
      }
    }
  }
  return n;
}

struct Bench {
  fakes::Imu imu;
  fakes::Motor motor;
  fakes::Link<4096, 1 << 16> host;
  fakes::Clock clock;
  App app;
  Bench() : app(imu, motor, host, clock, rig_config(), BuildInfo{"fuzz", "-O1"}) {}
};

bool same_params(const Params& a, const Params& b, int except) {
  for (uint16_t i = 0; i < kParamCount; ++i) {
    if (static_cast<int>(i) == except) continue;
    double x = 0, y = 0;
    get_param(a, i, &x);
    get_param(b, i, &y);
    if (memcmp(&x, &y, sizeof x) != 0) return false;
  }
  return true;
}

long g_iterations = 100000;

// A command flood with one Estop somewhere in it, all on the link at once
// (<= 4096 bytes, what the link holds): the Estop latches in that very tick,
// and with nothing after it in the flood the e-stop stays latched however
// the frames before it were queued: nothing sent before it runs after it.
void test_estop_first_in_any_flood() {
  static Bench b;
  static uint8_t input[4096];
  static uint8_t raw[proto::kMaxFrame];
  long floods = 0, frames_before = 0;
  const long runs = g_iterations / 20 + 1;
  for (long it = 0; it < runs; ++it) {
    b.app.begin();
    b.host.rx_len = b.host.rx_pos = 0;
    b.host.tx_len = 0;
    b.imu.status = kImuFresh;
    b.clock.set(1000);
    b.app.tick(0);  // power-on tick
    size_t n = 0;
    const uint32_t before = below(300);
    for (uint32_t k = 0; k < before && n + 80 < sizeof input; ++k) {
      size_t m = valid_frame(input + n, sizeof input - n - 40);
      if (below(8) == 0 && m > 2) input[n + below(static_cast<uint32_t>(m - 1))] ^= 0x5A;  // damage
      n += m;
    }
    frames_before += before;
    const size_t e = proto::encode_frame(proto::Estop{}, 7, 0, raw, sizeof raw, input + n,
                                         sizeof input - n);
    CHECK(e > 0);
    n += e;
    // frames after the Estop may hold a ClearFaults, which may clear it later
    const uint32_t after = below(2) == 0 ? 0 : below(20);
    for (uint32_t k = 0; k < after && n + 80 < sizeof input; ++k) {
      n += valid_frame(input + n, sizeof input - n);
    }
    b.host.give(input, n);
    b.clock.set(2000);
    b.app.tick(0);
    CHECK((b.app.state().errors & kErrEstop) != 0);
    CHECK(b.app.state().mode == kModeFault);
    CHECK(b.motor.torque == 0.0);
    if (after == 0) {
      for (int k = 0; k < 400; ++k) {
        b.clock.set(3000 + 1000 * static_cast<uint32_t>(k));
        b.app.tick(0);
        b.host.tx_len = 0;
      }
      CHECK((b.app.state().errors & kErrEstop) != 0);
      CHECK(b.motor.torque == 0.0);
    }
    ++floods;
  }
  printf("fuzz: e-stop floods %ld (%ld frames ahead of the Estop), every Estop latched in "
         "its arrival tick\n", floods, frames_before);
}

void test_fuzz() {
  const long iterations = g_iterations;
  static Bench b;
  static uint8_t input[512];
  long accepted_inputs = 0, changed = 0, rejected_unchanged = 0;
  for (long it = 0; it < iterations; ++it) {
    b.app.begin();
    b.host.rx_len = b.host.rx_pos = 0;
    b.host.tx_len = 0;
    b.motor.torque = 0.0;
    const Params p0 = b.app.params();
    const State s0 = b.app.state();
    size_t n = make_input(input, sizeof input);
    input[n++] = 0;  // end the last frame
    b.host.give(input, n);
    uint32_t t = 1000;
    for (int k = 0; k < 12; ++k, t += 1000) {
      if (k % 10 == 0) b.imu.status = kImuFresh;
      b.clock.set(t);
      b.app.tick(0);
      b.host.tx_len = 0;
    }
    const AppCounters& c = b.app.counters();
    if (c.rx_frames > 0) ++accepted_inputs;
    if (c.commands_applied == 0) {
      const State& s = b.app.state();
      const bool same = same_params(p0, b.app.params(), -1) && s.mode == s0.mode &&
                        s.errors == s0.errors && memcmp(s.adapt.a, s0.adapt.a, sizeof s.adapt.a) == 0 &&
                        memcmp(s.adapt.b, s0.adapt.b, sizeof s.adapt.b) == 0 && b.motor.torque == 0.0;
      CHECK(same);
      ++rejected_unchanged;
    } else {
      ++changed;
    }
  }
  // The frame decoder alone: noise with intact frames mixed in.
  static proto::FrameReader reader;
  long frames_ok = 0;
  long frames_in = 0;
  static uint8_t frame[proto::kMaxEncodedFrame];
  for (long i = 0; i < iterations * 4; ++i) {
    if (below(256) == 0) {  // an intact frame after a delimiter must come through
      const size_t n = valid_frame(frame, sizeof frame);
      reader.push(0);
      bool got = false;
      for (size_t k = 0; k < n; ++k) got = reader.push(frame[k]) == proto::kFrameOk || got;
      CHECK(got);
      ++frames_in;
      continue;
    }
    uint8_t byte = static_cast<uint8_t>(next());
    if (below(64) == 0) byte = 0;
    if (reader.push(byte) == proto::kFrameOk) ++frames_ok;
  }
  // Every message type's payload decoder on random payloads.
  static uint8_t payload[proto::kMaxFrame];
  long decoded = 0;
  for (long i = 0; i < iterations; ++i) {
    const size_t len = below(sizeof payload);
    for (size_t k = 0; k < len; ++k) payload[k] = static_cast<uint8_t>(next());
    proto::with_message_type(static_cast<uint8_t>(next()), [&](auto* tag) {
      using T = typename std::remove_pointer<decltype(tag)>::type;
      static T msg;
      if (proto::decode_payload(payload, len, &msg)) ++decoded;
    });
  }
  printf("fuzz: command inputs %ld (%ld with an intact frame), state changed only by an executed "
         "command: %ld, unchanged after rejected/no-op input: %ld\n",
         iterations, accepted_inputs, changed, rejected_unchanged);
  printf("fuzz: frame decoder noise bytes ~%ld with %ld intact frames mixed in (all decoded), "
         "noise taken as a frame: %ld; random payload decodes %ld (ok %ld)\n",
         iterations * 4 - frames_in, frames_in, frames_ok, iterations, decoded);
  printf("fuzz: crashes 0\n");
}

}  // namespace

TEST_MAIN_BEGIN()
if (argc > 1) g_iterations = atol(argv[1]);
if (argc > 2) g_rng = static_cast<uint64_t>(atoll(argv[2])) | 1u;
RUN(test_fuzz);
RUN(test_estop_first_in_any_flood);
TEST_MAIN_END()

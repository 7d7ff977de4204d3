// The replay harness: the portable core, cross-compiled for the Cortex-M7,
// stepped over a sensor stream read through semihosting.
//
// It does on the target what sim._native.replay does on the host (and
// sim/reference/replay.py in Python): build the parameter set, reset, start
// a trial before the first tick, then one core_step per input record. Static
// buffers only; every size and count from the host is checked first.
#include <string.h>

#include "harness.hpp"
#include "legswing/core.hpp"
#include "semihosting.hpp"

namespace harness {

namespace {

using legswing::Params;

constexpr uint32_t kInChunk = 2048;   // records per read (48 KiB)
constexpr uint32_t kOutChunk = 512;   // records per write (72 KiB)

InRecord g_in[kInChunk];
OutRecord g_out[kOutChunk];
double g_values[legswing::kParamCount];

bool read_exact(int32_t fd, void* buf, uint32_t n) { return host_read(fd, buf, n) == 0; }
bool write_exact(int32_t fd, const void* buf, uint32_t n) { return host_write(fd, buf, n) == 0; }

bool same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

// The FPSCR mode bits the reference assumes zero: AHP(26), DN(25), FZ(24),
// RMode(23:22).
bool fp_mode_is_ieee() {
  uint32_t fpscr;
  __asm__ volatile("vmrs %0, fpscr" : "=r"(fpscr));
  return (fpscr & (0x1Fu << 22)) == 0;
}

bool assign_u8(uint8_t* field, double value) {
  if (!(value >= 0.0 && value <= 255.0)) return false;
  const uint8_t v = static_cast<uint8_t>(value);
  if (static_cast<double>(v) != value) return false;
  *field = v;
  return true;
}

// The set the host asked for, from values in table order. It is assembled
// field by field and validated as a whole (as the native binding does):
// set_param's one-value-at-a-time path cannot reach some valid sets from the
// defaults, e.g. a b interval that changes sign. Then the firmware's own
// parameter API must agree with it: every get_param returns the bits sent,
// and set_param of each value on the set is accepted and changes nothing.
uint32_t build_params(const double* values, Params* out) {
  Params p = legswing::default_params();
  uint16_t index = 0;
  bool integral = true;
#define HARNESS_SET_D(name) p.name = values[index];
#define HARNESS_SET_U8(name) integral = assign_u8(&p.name, values[index]) && integral;
#define HARNESS_SET(name, kind, dflt, lo, hi, unit, doc) HARNESS_SET_##kind(name) ++index;
  LEGSWING_PARAMS(HARNESS_SET)
#undef HARNESS_SET
#undef HARNESS_SET_U8
#undef HARNESS_SET_D
  if (!integral) return legswing::kParamNotInteger;
  const uint32_t status = legswing::validate(p);
  if (status != legswing::kParamOk) return status;
  for (uint16_t id = 0; id < legswing::kParamCount; ++id) {
    double got = 0.0;
    if (!legswing::get_param(p, id, &got) || !same_bits(got, values[id])) {
      return kStatusApiMismatch;
    }
    if (legswing::set_param(&p, id, values[id]) != legswing::kParamOk) {
      return kStatusApiMismatch;
    }
    if (!legswing::get_param(p, id, &got) || !same_bits(got, values[id])) {
      return kStatusApiMismatch;
    }
  }
  *out = p;
  return legswing::kParamOk;
}

void fill(OutRecord* r, uint32_t t_us, const legswing::Output& o) {
  memset(r, 0, sizeof *r);
  r->t_us = t_us;
  r->errors = o.errors;
  r->event = o.event;
  r->acted = o.acted;
  r->adapted = o.adapted;
  r->mode = o.mode;
  r->theta_f = o.theta_f;
  r->omega_f = o.omega_f;
  r->event_lag = o.event_lag;
  r->z = o.z;
  r->pred_error = o.pred_error;
  r->u_cmd = o.u_cmd;
  r->u_applied = o.u_applied;
  for (int k = 0; k < 3; ++k) {
    r->abc[3 * k] = o.a[k];
    r->abc[3 * k + 1] = o.b[k];
    r->abc[3 * k + 2] = o.c[k];
  }
}

uint32_t replay(int32_t in, int32_t out, const InHeader& h) {
  if (!read_exact(in, g_values, sizeof g_values)) return kExitIo;
  Params p;
  const uint32_t status = build_params(g_values, &p);
  const OutHeader oh = {kOutMagic, kFormatVersion, sizeof(OutRecord), legswing::kParamCount,
                        status, status == legswing::kParamOk ? h.n_ticks : 0u, {0, 0}};
  if (!write_exact(out, &oh, sizeof oh)) return kExitIo;
  if (status != legswing::kParamOk) return kExitParams;

  legswing::State s;
  legswing::core_reset(&s, p);
  if (legswing::core_start(&s, p) != legswing::kCmdOk) return kExitStart;

  uint32_t done = 0;
  uint32_t pending = 0;
  while (done < h.n_ticks) {
    const uint32_t left = h.n_ticks - done;
    const uint32_t n = left < kInChunk ? left : kInChunk;
    if (!read_exact(in, g_in, n * sizeof(InRecord))) return kExitIo;
    for (uint32_t i = 0; i < n; ++i) {
      const InRecord& r = g_in[i];
      const legswing::Input input = {r.t_us, r.theta, r.omega, r.fresh != 0, 0};
      legswing::Output o;
      legswing::core_step(p, &s, input, &o);
      fill(&g_out[pending], r.t_us, o);
      if (++pending == kOutChunk) {
        if (!write_exact(out, g_out, pending * sizeof(OutRecord))) return kExitIo;
        pending = 0;
      }
    }
    done += n;
  }
  if (pending > 0 && !write_exact(out, g_out, pending * sizeof(OutRecord))) return kExitIo;
  const OutTrailer t = {kEndMagic, done, stack_used_bytes(), 0};
  if (!write_exact(out, &t, sizeof t)) return kExitIo;
  return kExitOk;
}

}  // namespace

uint32_t harness_main() {
  if (!fp_mode_is_ieee()) return kExitFpMode;
  const int32_t in = host_open(kInPath, kOpenReadBinary);
  if (in < 0) return kExitIo;
  InHeader h;
  if (!read_exact(in, &h, sizeof h)) return kExitIo;
  const uint64_t expected = sizeof(InHeader) + uint64_t{h.param_count} * sizeof(double) +
                            uint64_t{h.n_ticks} * sizeof(InRecord);
  const int32_t length = host_flen(in);
  if (h.magic != kInMagic || h.version != kFormatVersion ||
      h.param_count != legswing::kParamCount || h.record_size != sizeof(InRecord) ||
      length < 0 || static_cast<uint64_t>(length) != expected) {
    return kExitBadInput;
  }
  if (h.command == kRunSelftestFault) {
    __asm__ volatile("udf #0");
  }
  if (h.command == kRunSelftestHang) {
    for (;;) {
      __asm__ volatile("" ::: "memory");
    }
  }
  if (h.command != kRunReplay) return kExitBadInput;
  const int32_t out = host_open(kOutPath, kOpenWriteBinary);
  if (out < 0) return kExitIo;
  const uint32_t rc = replay(in, out, h);
  host_close(out);
  host_close(in);
  return rc;
}

}  // namespace harness

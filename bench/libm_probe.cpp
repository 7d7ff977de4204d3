// libm probe: the bits of sin, cos, exp, log, atan2 and sqrt over the same
// pseudo-random arguments, from whichever C library this is linked with
// (glibc natively, newlib on the Cortex-M7 under QEMU). bench/bench_libm.py
// builds it both ways and counts the results that differ: the reason the
// SIH plant and noise carry their own det_sin/det_cos/det_log.
//
// Output (stdout natively, legswing_libm.bin under QEMU): for each function
// in the order above, kCount little-endian doubles.
#include <math.h>
#include <stdint.h>
#include <string.h>

namespace {

constexpr int kCount = 20000;
constexpr int kFunctions = 6;
double g_out[kFunctions][kCount];

uint64_t next(uint64_t* s) {  // xorshift64*: the same arguments on both sides
  *s ^= *s >> 12;
  *s ^= *s << 25;
  *s ^= *s >> 27;
  return *s * 0x2545F4914F6CDD1Dull;
}

double unit(uint64_t* s) {  // [0, 1), exact on both (two 32-bit halves)
  const uint64_t x = next(s) >> 11;
  return (static_cast<double>(static_cast<uint32_t>(x >> 32)) * 4294967296.0 +
          static_cast<double>(static_cast<uint32_t>(x))) * 0x1.0p-53;
}

}  // namespace

void probe() {
  uint64_t s = 0x9E3779B97F4A7C15ull;
  for (int i = 0; i < kCount; ++i) {
    const double a = 8.0 * unit(&s) - 4.0;  // pendulum angles
    const double p = unit(&s) + 0x1.0p-60;   // (0, 1]: the polar method's s
    const double e = 10.0 * unit(&s) - 5.0;
    const double y = 2.0 * unit(&s) - 1.0;
    g_out[0][i] = sin(a);
    g_out[1][i] = cos(a);
    g_out[2][i] = exp(e);
    g_out[3][i] = log(p);
    g_out[4][i] = atan2(y, a);
    g_out[5][i] = sqrt(100.0 * p);
  }
}

#ifdef LIBM_PROBE_QEMU
#include "harness.hpp"
#include "semihosting.hpp"

uint32_t harness::harness_main() {
  probe();
  const int32_t fd = harness::host_open("legswing_libm.bin", harness::kOpenWriteBinary);
  if (fd < 0) return harness::kExitIo;
  const bool ok = harness::host_write(fd, g_out, sizeof g_out) == 0;
  harness::host_close(fd);
  return ok ? harness::kExitOk : harness::kExitIo;
}
#else
#include <stdio.h>

int main() {
  probe();
  return fwrite(g_out, sizeof g_out, 1, stdout) == 1 ? 0 : 1;
}
#endif

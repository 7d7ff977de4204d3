// Deterministic, portable noise for the simulated IMU: no libm.
//
// The SIH image must give the same bits on the Cortex-M7 (newlib) as in the
// host binding (glibc), so nothing here calls the C library:
//   - uniform bits: xoshiro256** (Blackman & Vigna 2018), seeded through
//     SplitMix64; integer arithmetic only, identical on every platform;
//   - uniform doubles: the top 53 bits times 2^-53 (exact);
//   - Gaussian pairs: Marsaglia's polar method. It needs ln and sqrt:
//     ln is det_log (fdlibm's e_log.c algorithm in plain binary64
//     arithmetic, fixed order), and sqrt is the IEEE-754 square root, which
//     is correctly rounded on both targets (x86-64 sqrtsd, Cortex-M7
//     FPv5-D16 vsqrt.f64), so it is the same bits everywhere. No libm sqrt
//     is linked: on ARM it is the instruction itself (det_sqrt).
// The polar method's rejection loop is bounded (kPolarTries); a pair that
// is rejected that often (probability 0.2146^32 ~ 4e-22) comes out as 0, 0.
#pragma once

#include <stdint.h>
#include <string.h>

namespace legswing {
namespace sih {

// SplitMix64: the seeding generator the xoshiro authors recommend.
inline uint64_t splitmix64(uint64_t* x) {
  uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

class Xoshiro256 {
 public:
  explicit Xoshiro256(uint64_t seed = 0) { reseed(seed); }

  void reseed(uint64_t seed) {
    uint64_t x = seed;
    for (uint64_t& w : s_) w = splitmix64(&x);
  }

  uint64_t next() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform on [0, 1): 53 random bits, exact. Converted as two 32-bit
  // halves (hardware vcvt on the M7; a 64-bit conversion would call
  // libgcc's soft-float __aeabi_ul2d), each step exact.
  double uniform() {
    const uint64_t x = next() >> 11;
    const double hi = static_cast<double>(static_cast<uint32_t>(x >> 32));
    const double lo = static_cast<double>(static_cast<uint32_t>(x));
    return (hi * 4294967296.0 + lo) * 0x1.0p-53;
  }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

// Natural logarithm of a positive, finite, normal x (fdlibm e_log.c, the
// general path; x <= 0, subnormal, inf and NaN are not handled: the polar
// method only passes s in (0, 1] with s >= 2^-106).
double det_log(double x);

// The IEEE-754 square root (correctly rounded), x >= 0.
inline double det_sqrt(double x) {
#if defined(__arm__) && defined(__ARM_FP) && (__ARM_FP & 8)
  double r;
  __asm__("vsqrt.f64 %P0, %P1" : "=w"(r) : "w"(x));
  return r;
#else
  return __builtin_sqrt(x);  // sqrtsd on x86-64; errno path never taken for x >= 0
#endif
}

constexpr int kPolarTries = 32;

// Two independent standard normal deviates (Marsaglia's polar method).
void gaussian_pair(Xoshiro256* rng, double* n1, double* n2);

}  // namespace sih
}  // namespace legswing

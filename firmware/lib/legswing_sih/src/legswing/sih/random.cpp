#include "legswing/sih/random.hpp"

namespace legswing {
namespace sih {

namespace {

// fdlibm e_log.c: ln2 split in two, and the minimax polynomial of
// R(z) ~ (log(1+f) - 2s) / s on [0, 0.1716] (s = f / (2 + f), z = s^2).
constexpr double kLn2Hi = 6.93147180369123816490e-01;
constexpr double kLn2Lo = 1.90821492927058770002e-10;
constexpr double kLg1 = 6.666666666666735130e-01;
constexpr double kLg2 = 3.999999999940941908e-01;
constexpr double kLg3 = 2.857142874366239149e-01;
constexpr double kLg4 = 2.222219843214978396e-01;
constexpr double kLg5 = 1.818357216161805012e-01;
constexpr double kLg6 = 1.531383769920937332e-01;
constexpr double kLg7 = 1.479819860511658591e-01;

uint64_t bits_of(double x) {
  uint64_t u;
  memcpy(&u, &x, sizeof u);
  return u;
}

double from_bits(uint64_t u) {
  double x;
  memcpy(&x, &u, sizeof x);
  return x;
}

}  // namespace

double det_log(double x) {
  // x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)).
  const uint64_t u = bits_of(x);
  int32_t hx = static_cast<int32_t>(u >> 32);
  const uint32_t lx = static_cast<uint32_t>(u);
  int32_t k = (hx >> 20) - 1023;
  hx &= 0x000fffff;
  const int32_t i = (hx + 0x95f64) & 0x100000;
  const uint64_t m = (static_cast<uint64_t>(static_cast<uint32_t>(hx | (i ^ 0x3ff00000))) << 32) | lx;
  k += i >> 20;
  const double f = from_bits(m) - 1.0;
  const double s = f / (2.0 + f);
  const double dk = static_cast<double>(k);
  const double z = s * s;
  const double w = z * z;
  const double t1 = w * (kLg2 + w * (kLg4 + w * kLg6));
  const double t2 = z * (kLg1 + w * (kLg3 + w * (kLg5 + w * kLg7)));
  const double r = t2 + t1;
  const int32_t j = (hx - 0x6147a) | (0x6b851 - hx);
  if (j > 0) {
    const double hfsq = 0.5 * f * f;
    return dk * kLn2Hi - ((hfsq - (s * (hfsq + r) + dk * kLn2Lo)) - f);
  }
  return dk * kLn2Hi - ((s * (f - r) - dk * kLn2Lo) - f);
}

void gaussian_pair(Xoshiro256* rng, double* n1, double* n2) {
  for (int i = 0; i < kPolarTries; ++i) {
    const double u = 2.0 * rng->uniform() - 1.0;
    const double v = 2.0 * rng->uniform() - 1.0;
    const double s = u * u + v * v;
    if (s >= 1.0 || s == 0.0) continue;
    // sqrt(-2 ln s / s): both deviates share it.
    const double scale = det_sqrt(-2.0 * det_log(s) / s);
    *n1 = u * scale;
    *n2 = v * scale;
    return;
  }
  *n1 = 0.0;
  *n2 = 0.0;
}

}  // namespace sih
}  // namespace legswing

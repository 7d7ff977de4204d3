// Deterministic sine, cosine and tanh for the plant: no libm.
//
// The plant runs natively (glibc), in the Python binding and, later, on the
// Cortex-M7 (newlib); libm's sin differs between those in the last bit, so
// the plant carries its own. Pure binary64 arithmetic in a fixed order:
// with -ffp-contract=off the same input gives the same bits everywhere.
//
// Method: Cody-Waite reduction by pi/2 with pi/2 split in three parts
// (33 + 33 + 53 bits; n * part is exact for |n| < 2^20), then the fdlibm
// minimax polynomials on [-pi/4, pi/4] (degree 13 for sin, 14 for cos).
// Accuracy against glibc's sin/cos (itself within 1 ulp), measured by
// tests/test_plant_native.py: within 1 ulp for |x| <= 1000 rad (every
// pendulum angle), within 2 ulp up to kTrigMaxArg (the reduced argument
// carries no tail, so it loses a bit there).
// Outside that domain, and for NaN or infinity, the result is NaN.
#pragma once

namespace legswing {
namespace plant {

// Largest |x| the reduction handles exactly: 2^19 * pi/2 (rad).
constexpr double kTrigMaxArg = 823549.6645826427;

// Inline: the RK4 step calls it four times per step.
namespace detail {

// pi/2 = kPio2Hi + kPio2Mid + kPio2Lo; the first two have 33 significant bits.
constexpr double kPio2Hi = 1.57079632673412561417e+00;
constexpr double kPio2Mid = 6.07710050630396597660e-11;
constexpr double kPio2Lo = 2.02226624879595063154e-21;
constexpr double kTwoOverPi = 6.36619772367581382433e-01;

// fdlibm k_sin.c: sin(r) ~ r + r^3 (S1 + r^2 (S2 + ... + r^2 S6)), |r| <= pi/4.
constexpr double kS1 = -1.66666666666666324348e-01;
constexpr double kS2 = 8.33333333332248946124e-03;
constexpr double kS3 = -1.98412698298579493134e-04;
constexpr double kS4 = 2.75573137070700676789e-06;
constexpr double kS5 = -2.50507602534068634195e-08;
constexpr double kS6 = 1.58969099521155010221e-10;

// fdlibm k_cos.c: cos(r) ~ 1 - r^2/2 + r^4 (C1 + r^2 (C2 + ... + r^2 C6)).
constexpr double kC1 = 4.16666666666666019037e-02;
constexpr double kC2 = -1.38888888888741095749e-03;
constexpr double kC3 = 2.48015872894767294178e-05;
constexpr double kC4 = -2.75573143513906633035e-07;
constexpr double kC5 = 2.08757232129817482790e-09;
constexpr double kC6 = -1.13596475577881948265e-11;

inline double kernel_sin(double r) {
  const double z = r * r;
  const double v = z * r;
  const double p = kS2 + z * (kS3 + z * (kS4 + z * (kS5 + z * kS6)));
  return r + v * (kS1 + z * p);
}

inline double kernel_cos(double r) {
  const double z = r * r;
  const double p = z * (kC1 + z * (kC2 + z * (kC3 + z * (kC4 + z * (kC5 + z * kC6)))));
  const double hz = 0.5 * z;
  const double w = 1.0 - hz;
  // w + ((1 - w) - hz) recovers the rounding of 1 - hz (FreeBSD k_cos.c).
  return w + (((1.0 - w) - hz) + z * p);
}

// x = n * pi/2 + r with |r| <= ~pi/4; returns false outside the domain.
inline bool reduce(double x, double* r, int* quadrant) {
  if (!(x <= kTrigMaxArg && x >= -kTrigMaxArg)) return false;  // also NaN
  const double q = x * kTwoOverPi;
  // Round to nearest without libm: |q| < 2^20 fits an int.
  const int n = static_cast<int>(q < 0.0 ? q - 0.5 : q + 0.5);
  const double dn = static_cast<double>(n);
  *r = ((x - dn * kPio2Hi) - dn * kPio2Mid) - dn * kPio2Lo;
  *quadrant = n & 3;
  return true;
}

constexpr double kNaN = __builtin_nan("");

}  // namespace detail

inline double det_sin(double x) {
  double r;
  int quadrant;
  if (!detail::reduce(x, &r, &quadrant)) return detail::kNaN;
  switch (quadrant) {
    case 0: return detail::kernel_sin(r);
    case 1: return detail::kernel_cos(r);
    case 2: return -detail::kernel_sin(r);
    default: return -detail::kernel_cos(r);
  }
}

inline double det_cos(double x) {
  double r;
  int quadrant;
  if (!detail::reduce(x, &r, &quadrant)) return detail::kNaN;
  switch (quadrant) {
    case 0: return detail::kernel_cos(r);
    case 1: return -detail::kernel_sin(r);
    case 2: return -detail::kernel_cos(r);
    default: return detail::kernel_sin(r);
  }
}

// tanh, for the plant's smooth Coulomb friction tau_c tanh(omega / eps).
//
// tanh(|x|) = t / (t + 2) with t = expm1(2 |x|): no cancellation anywhere
// (t >= 0), so the relative error is that of expm1 plus two roundings.
// expm1(y) = 2^k (expm1(r) + 1) - 1 with y = k ln2 + r, |r| <= ln2 / 2
// (Cody-Waite, ln2 split hi/lo as fdlibm's e_exp.c), expm1(r) from fdlibm's
// exp rational form r + r c / (2 - c). Odd by construction; |x| >= 22 gives
// +-1 (tanh is 1 within half an ulp there); NaN gives NaN, +-0 itself.
// Within 3 ulp of glibc's tanh (tests/test_one_plant.py): expm1's ulp,
// t + 2 and the division.
namespace detail {

constexpr double kLn2Hi = 6.93147180369123816490e-01;  // 32 bits: k * kLn2Hi exact for k < 2^20
constexpr double kLn2Lo = 1.90821492927058770002e-10;
constexpr double kInvLn2 = 1.44269504088896338700e+00;
constexpr double kP1 = 1.66666666666666019037e-01;  // fdlibm e_exp.c
constexpr double kP2 = -2.77777777770155933842e-03;
constexpr double kP3 = 6.61375632143793436117e-05;
constexpr double kP4 = -1.65339022054652515390e-06;
constexpr double kP5 = 4.13813679705723846039e-08;
constexpr double kTanhSaturate = 22.0;

// expm1(r) for |r| <= ln2 / 2 (about 0.347).
inline double expm1_reduced(double r) {
  const double t = r * r;
  const double c = r - t * (kP1 + t * (kP2 + t * (kP3 + t * (kP4 + t * kP5))));
  return r + (r * c) / (2.0 - c);
}

// 2^k for 0 <= k <= 64, exactly: k doublings (bounded loop, no bit tricks).
inline double pow2(int k) {
  double p = 1.0;
  for (int i = 0; i < k && i < 64; ++i) p *= 2.0;
  return p;
}

// expm1(y) for 0 <= y <= 2 kTanhSaturate.
inline double expm1_nonneg(double y) {
  const int k = static_cast<int>(y * kInvLn2 + 0.5);  // round to nearest, y >= 0
  const double dk = static_cast<double>(k);
  const double r = (y - dk * kLn2Hi) - dk * kLn2Lo;
  const double e = expm1_reduced(r);
  if (k == 0) return e;
  const double scale = pow2(k);
  return scale * e + (scale - 1.0);
}

}  // namespace detail

inline double det_tanh(double x) {
  if (x != x || x == 0.0) return x;  // NaN; +-0 keeps its sign
  const double ax = x < 0.0 ? -x : x;
  double y;
  if (ax >= detail::kTanhSaturate) {
    y = 1.0;
  } else {
    const double t = detail::expm1_nonneg(2.0 * ax);
    y = t / (t + 2.0);
  }
  return x < 0.0 ? -y : y;
}

}  // namespace plant
}  // namespace legswing

// Deterministic sine and cosine for the plant: no libm.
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

}  // namespace plant
}  // namespace legswing

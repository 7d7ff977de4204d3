// Arithmetic helpers shared by every part of the core.
//
// No libm call: std::isfinite and std::fmin/fmax differ in NaN handling
// between toolchains, and the Python reference (sim/reference/numeric.py)
// mirrors these definitions line for line instead.
#pragma once

namespace legswing {

// True for every finite double; false for NaN and +-inf (inf - inf is NaN,
// and NaN compares unequal to everything). Needs IEEE semantics: no
// -ffast-math, which would fold this to `true`.
inline bool is_finite(double x) { return (x - x) == 0.0; }

// Projection onto [lo, hi] (eqs. 10-11). Assigns the bound itself rather
// than h + (bound - h), which can miss the bound by one rounding.
inline double clamp(double x, double lo, double hi) {
  if (x > hi) return hi;
  if (x < lo) return lo;
  return x;
}

inline double abs_value(double x) { return x < 0.0 ? -x : x; }

}  // namespace legswing

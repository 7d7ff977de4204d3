// Exponential smoothing of one IMU signal (paper Sec. 4.2, ref. [39]).
//
//   y[n] = y[n-1] + alpha * (x[n] - y[n-1]),   y[0] = x[0]
//
// Updated only on ticks that carry a fresh IMU sample: the BNO055 fuses at
// 100 Hz while the loop runs at 1 kHz, and feeding the nine repeats would
// make the filter's time constant depend on the loop rate.
#pragma once

namespace legswing {

struct ExpFilter {
  double value;  ///< filtered value, unit of the input
  bool primed;   ///< false until the first sample
};

inline void filter_reset(ExpFilter* f) {
  f->value = 0.0;
  f->primed = false;
}

inline double filter_update(ExpFilter* f, double x, double alpha) {
  if (!f->primed) {
    f->value = x;
    f->primed = true;
  } else {
    f->value = f->value + alpha * (x - f->value);
  }
  return f->value;
}

}  // namespace legswing

// Parameter sets from Python: doubles in table (wire id) order, the one
// conversion every binding uses (core, plant/sweep).
#pragma once

#include <stdexcept>
#include <string>

#include "legswing/params.hpp"

namespace legswing {
namespace bind {

// values[0 .. kParamCount): integer kinds are truncated as the wire does.
inline Params params_from_doubles(const double* values) {
  Params p = default_params();
  uint16_t index = 0;
#define LEGSWING_BIND_SET_D(name) p.name = values[index];
#define LEGSWING_BIND_SET_U8(name) p.name = static_cast<uint8_t>(values[index]);
#define LEGSWING_BIND_SET(name, kind, dflt, lo, hi, unit, doc) LEGSWING_BIND_SET_##kind(name) ++index;
  LEGSWING_PARAMS(LEGSWING_BIND_SET)
#undef LEGSWING_BIND_SET
#undef LEGSWING_BIND_SET_U8
#undef LEGSWING_BIND_SET_D
  return p;
}

// p itself, or std::invalid_argument (ValueError in Python) naming validate()'s status.
inline Params validated(const Params& p) {
  const ParamStatus status = validate(p);
  if (status != kParamOk) {
    throw std::invalid_argument("invalid parameter set (ParamStatus " + std::to_string(status) + ")");
  }
  return p;
}

}  // namespace bind
}  // namespace legswing

#include "legswing/params.hpp"

#include "legswing/numeric.hpp"

namespace legswing {

const ParamInfo kParamTable[kParamCount] = {
#define LEGSWING_PARAM_INFO(name, kind, dflt, lo, hi, unit, doc) \
  {#name, kKind##kind, dflt, lo, hi, unit, doc},
    LEGSWING_PARAMS(LEGSWING_PARAM_INFO)
#undef LEGSWING_PARAM_INFO
};

Params default_params() {
  Params p;
#define LEGSWING_PARAM_DEFAULT_D(name, dflt) p.name = dflt;
#define LEGSWING_PARAM_DEFAULT_U8(name, dflt) p.name = static_cast<uint8_t>(dflt);
#define LEGSWING_PARAM_DEFAULT(name, kind, dflt, lo, hi, unit, doc) \
  LEGSWING_PARAM_DEFAULT_##kind(name, dflt)
  LEGSWING_PARAMS(LEGSWING_PARAM_DEFAULT)
#undef LEGSWING_PARAM_DEFAULT
#undef LEGSWING_PARAM_DEFAULT_U8
#undef LEGSWING_PARAM_DEFAULT_D
  return p;
}

namespace {

// Every parameter with named codes (params.toml `values`) at or below its last.
bool enums_in_range(const Params& p) {
  bool ok = true;
#define LEGSWING_PARAM_ENUM_OK(name, last) ok = ok && p.name <= (last);
  LEGSWING_PARAM_ENUMS(LEGSWING_PARAM_ENUM_OK)
#undef LEGSWING_PARAM_ENUM_OK
  return ok;
}

bool all_finite(const Params& p) {
  bool ok = true;
#define LEGSWING_PARAM_FINITE_D(name) ok = ok && is_finite(p.name);
#define LEGSWING_PARAM_FINITE_U8(name)
#define LEGSWING_PARAM_FINITE(name, kind, dflt, lo, hi, unit, doc) LEGSWING_PARAM_FINITE_##kind(name)
  LEGSWING_PARAMS(LEGSWING_PARAM_FINITE)
#undef LEGSWING_PARAM_FINITE
#undef LEGSWING_PARAM_FINITE_U8
#undef LEGSWING_PARAM_FINITE_D
  return ok;
}

// Every value inside its table range [min, max].
bool all_in_range(const Params& p) {
  bool ok = true;
#define LEGSWING_PARAM_RANGE(name, kind, dflt, lo, hi, unit, doc) \
  ok = ok && static_cast<double>(p.name) >= (lo) && static_cast<double>(p.name) <= (hi);
  LEGSWING_PARAMS(LEGSWING_PARAM_RANGE)
#undef LEGSWING_PARAM_RANGE
  return ok;
}

// Eq. 4 asks 0 < lambda < 2; a tiny positive lambda (a subnormal) passes
// that and silently switches adaptation off.
bool learning_rate_ok(double lambda) { return lambda >= kLambdaMin && lambda < 2.0; }

// (0, 1] in the filter's equation; below kAlphaMin the filter is frozen.
bool filter_gain_ok(double alpha) { return alpha >= kAlphaMin && alpha <= 1.0; }

// One model's bounds: ordered, b keeps one sign, initial values inside.
struct ModelView {
  double a, b, c, a_lo, a_hi, b_lo, b_hi, c_lo, c_hi;
};

ModelView model_view(const Params& p, int i) {
  if (i == 0) return {p.a1, p.b1, p.c1, p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi, p.c1_lo, p.c1_hi};
  if (i == 1) return {p.a2, p.b2, p.c2, p.a2_lo, p.a2_hi, p.b2_lo, p.b2_hi, p.c2_lo, p.c2_hi};
  return {p.a3, p.b3, p.c3, p.a3_lo, p.a3_hi, p.b3_lo, p.b3_hi, p.c3_lo, p.c3_hi};
}

bool inside(double x, double lo, double hi) { return x >= lo && x <= hi; }

}  // namespace

ParamStatus validate(const Params& p) {
  if (!enums_in_range(p)) return kParamBadEnum;
  if (!all_finite(p)) return kParamNonFinite;
  if (!learning_rate_ok(p.lambda_a) || !learning_rate_ok(p.lambda_b) ||
      !learning_rate_ok(p.lambda_c)) {
    return kParamLambda;
  }
  if (!(p.eps > 0.0) || !(p.c_scale > 0.0)) return kParamEps;
  // The RLS trace bound must admit the initial covariance (its own range,
  // like every other scale of the laws, is the table's).
  if (!(p.rls_p_max >= p.rls_p0)) return kParamRlsTrace;
  if (!(p.t_s > 0.0)) return kParamPulse;
  for (int i = 0; i < 3; ++i) {
    const ModelView m = model_view(p, i);
    if (m.a_lo > m.a_hi || m.b_lo > m.b_hi || m.c_lo > m.c_hi) return kParamUnordered;
  }
  for (int i = 0; i < 3; ++i) {
    const ModelView m = model_view(p, i);
    // b is the control sensitivity: if its interval held 0 (or came near
    // it) the deadbeat law -(a/b) dz could divide by zero, and the sign of
    // the correction flip.
    if (!(m.b_lo >= kBMinMagnitude || m.b_hi <= -kBMinMagnitude)) return kParamBIncludesZero;
  }
  for (int i = 0; i < 3; ++i) {
    const ModelView m = model_view(p, i);
    if (!inside(m.a, m.a_lo, m.a_hi) || !inside(m.b, m.b_lo, m.b_hi) ||
        !inside(m.c, m.c_lo, m.c_hi)) {
      return kParamInitOutside;
    }
  }
  if (p.u_min > p.u_max || !(p.torque_limit > 0.0) || p.u_max > p.torque_limit ||
      p.u_min < -p.torque_limit) {
    return kParamLimits;
  }
  // An identification pulse is the torque asked for only inside the drive's limits.
  if (p.ident != 0 && (p.ident_torque < p.u_min || p.ident_torque > p.u_max)) return kParamLimits;
  if (!filter_gain_ok(p.alpha_theta) || !filter_gain_ok(p.alpha_omega)) return kParamFilter;
  if (!(p.theta_arm > 0.0) || !(p.theta_max > p.theta_arm) || !(p.omega_max > 0.0) ||
      !(p.stale_timeout > 0.0)) {
    return kParamSafety;
  }
  if (!(p.host_timeout_s == 0.0 || p.host_timeout_s >= kHostTimeoutMin)) return kParamSafety;
  // The pulses aim below the sensor's range, and the decay ends below their aim.
  if (p.ident != 0 && !(p.ident_end_amp < p.ident_amp && p.ident_amp < p.theta_max)) {
    return kParamSafety;
  }
  if (!(p.m_hat > 0.0) || !(p.l_hat > 0.0)) return kParamModel;
  if (!all_in_range(p)) return kParamRange;
  return kParamOk;
}

bool get_param(const Params& p, uint16_t id, double* value) {
  uint16_t index = 0;
#define LEGSWING_PARAM_GET(name, kind, dflt, lo, hi, unit, doc) \
  if (id == index) {                                   \
    *value = static_cast<double>(p.name);              \
    return true;                                       \
  }                                                    \
  ++index;
  LEGSWING_PARAMS(LEGSWING_PARAM_GET)
#undef LEGSWING_PARAM_GET
  return false;
}

namespace {

bool assign_d(double* field, double value) {
  *field = value;
  return true;
}

bool assign_u8(uint8_t* field, double value) {
  // Only exact small integers: 1.5 or NaN must not silently truncate.
  if (!(value >= 0.0 && value <= 255.0)) return false;
  const uint8_t v = static_cast<uint8_t>(value);
  if (static_cast<double>(v) != value) return false;
  *field = v;
  return true;
}

}  // namespace

ParamStatus set_param(Params* active, uint16_t id, double value) {
  if (id >= kParamCount) return kParamUnknownId;
  Params proposed = *active;
  uint16_t index = 0;
  bool assigned = false;
#define LEGSWING_PARAM_SET_D(name) assigned = assign_d(&proposed.name, value);
#define LEGSWING_PARAM_SET_U8(name) assigned = assign_u8(&proposed.name, value);
#define LEGSWING_PARAM_SET(name, kind, dflt, lo, hi, unit, doc) \
  if (id == index) {                                   \
    LEGSWING_PARAM_SET_##kind(name)                    \
  }                                                    \
  ++index;
  LEGSWING_PARAMS(LEGSWING_PARAM_SET)
#undef LEGSWING_PARAM_SET
#undef LEGSWING_PARAM_SET_U8
#undef LEGSWING_PARAM_SET_D
  if (!assigned) {
    return is_finite(value) ? kParamNotInteger : kParamNonFinite;
  }
  const ParamStatus status = validate(proposed);
  if (status == kParamOk) *active = proposed;
  return status;
}

}  // namespace legswing
